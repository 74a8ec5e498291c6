"""Write each finished run's ``scenario.toml`` as its study poses the run today.

    python benchmarks/rewrite_run_scenarios.py STUDY.toml OUT [--apply]

A run folder's ``scenario.toml`` is the effective scenario it was solved from; the report reads it
to find the subject's measured gait. A run whose ``run.json`` carries the fingerprint the study
computes for it today (e.g. after ``benchmarks/migrate_study_records.py`` proved the old and the
new scenario the same computation) gets its ``scenario.toml`` rewritten from the study's run, with
its ``{run = ...}`` guesses resolved to the sibling folders. Any other folder is left as it is.
Without ``--apply`` it only lists what it would rewrite.
"""
from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

from predgait.study.runner import run_fingerprint
from predgait.study.spec import dependency_order, load_study


def rewrite(study_file: str, out: str, apply: bool = False) -> list[tuple[str, str]]:
    """(run, what happened) for every run of the study at ``study_file`` with a folder in ``out``."""
    study = load_study(study_file)
    runs = Path(out) / "runs"
    fps: dict[str, str] = {}
    rows = []
    for r in dependency_order(study.runs, study.file):
        sc = r.load()
        fps[r.name] = fp = run_fingerprint(sc, [fps[a] for a in r.after])
        folder = runs / r.name
        try:
            rec = json.loads((folder / "run.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        if rec.get("fingerprint") != fp:
            rows.append((r.name, "record of another scenario, left as it is"))
            continue
        sc = replace(sc, guesses=tuple(g.resolved(runs / g.run) if getattr(g, "kind", None) == "run" else g
                                       for g in sc.guesses))
        if apply:
            tmp = folder / "scenario.toml.tmp"
            tmp.write_text(sc.to_toml(), encoding="utf-8")
            tmp.replace(folder / "scenario.toml")
        rows.append((r.name, "rewritten" if apply else "would be rewritten"))
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("study")
    ap.add_argument("out")
    ap.add_argument("--apply", action="store_true")
    a = ap.parse_args(argv)
    for name, what in rewrite(a.study, a.out, a.apply):
        print(f"{name}: {what}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
