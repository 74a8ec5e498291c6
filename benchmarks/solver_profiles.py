"""Which solver profile reaches the reference's optima: cases 1 and 3 of the seed study, from both
guesses, solved with each profile (docs/solver-profiles.md).

    python benchmarks/solver_profiles.py [--out results/profiles] [--jobs 2] [--profiles reference,...]
        [--fast-study results/paper]

Each (profile, case, guess) is one ``predgait simulate`` into ``OUT/<profile>_case<NN>_<guess>``;
a folder that already holds a result is skipped, and an interrupted solve continues from its
checkpoint (``--resume``), so a rerun goes on where the last stopped.
The ``fast`` solves are the case runs of a study of ``configs/predictcpgait_paper.toml`` with
``profile = "fast"`` (``--fast-study``), and ``reference`` solves that the paper study (profile
``reference``, ``--reference-study``) has already made are taken from it.
Writes ``benchmarks/results/profiles/comparison.json``: per (case, guess) each profile's status,
iterations, wall time, objective, COT, knee RMSE and stance knee flexion, and its objective's
difference from ``reference``'s; and per profile whether it is within 1 % of the reference's
objective on every (case, guess) that both have solved.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: (case, muscle parameters, guess) of the comparison; the study's run of each is case_<NN>
CASES = ((1, "personalized", "td"), (3, "generic", "td"), (2, "personalized", "cp"), (4, "generic", "cp"))
KEYS = ("status", "iterations", "wall_time_s", "objective", "cot_j_per_kg_m", "knee_rmse_deg",
        "stance_knee_flexion_deg", "stride_length_m")
TOLERANCE = 0.01


def _command(profile: str, params: str, guess: str, out: Path) -> list[str]:
    return [sys.executable, "-m", "predgait.cli", "simulate", str(ROOT / "configs" / "cp_child_personalized.toml"),
            "--out", str(out), "--profile", profile, "--quiet", "--resume", "--set", f'guess.kinds=["{guess}"]',
            "--set", f'model.muscles.parameters="{params}"', "--set", "solver.guess_workers=1"]


def _summary(folder: Path) -> dict | None:
    try:
        s = json.loads((folder / "summary.json").read_text())
    except (OSError, ValueError):
        return None
    return {k: s.get(k) for k in KEYS}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=str(ROOT / "results" / "profiles"))
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--profiles", default="reference,reference_extended")
    ap.add_argument("--fast-study", default=str(ROOT / "results" / "paper_fast"),
                    help="a study of configs/predictcpgait_paper.toml run with profile = \"fast\"")
    ap.add_argument("--reference-study", default=str(ROOT / "results" / "paper"),
                    help="the study with profile = \"reference\": its case runs count as reference solves")
    ap.add_argument("--compare-only", action="store_true", help="write the comparison from what is there")
    a = ap.parse_args(argv)
    out = Path(a.out)
    todo = [(p, c, m, g) for c, m, g in CASES for p in a.profiles.split(",")
            if not (p == "reference" and (Path(a.reference_study) / "runs" / f"case_{c:02d}" / "summary.json").is_file())]
    if not a.compare_only:
        def run(item):
            p, c, m, g = item
            folder = out / f"{p}_case{c:02d}_{g}"
            if (folder / "summary.json").is_file():
                return
            log = out / f"{folder.name}.log"
            out.mkdir(parents=True, exist_ok=True)
            with open(log, "w") as fh:
                subprocess.run(_command(p, m, g, folder), stdout=fh, stderr=subprocess.STDOUT, cwd=ROOT)

        with ThreadPoolExecutor(max_workers=a.jobs) as ex:
            list(ex.map(run, todo))
    table = {}
    for c, m, g in CASES:
        row = {p: _summary(out / f"{p}_case{c:02d}_{g}") for p in a.profiles.split(",")}
        row["reference"] = row.get("reference") or _summary(Path(a.reference_study) / "runs" / f"case_{c:02d}")
        row["fast"] = _summary(Path(a.fast_study) / "runs" / f"case_{c:02d}")
        ref = (row.get("reference") or {}).get("objective")
        for p, s in row.items():
            if s and ref and s.get("objective") is not None:
                s["objective_rel_to_reference"] = (s["objective"] - ref) / ref
        table[f"case_{c:02d}_{g}"] = row
    verdict = {}
    for p in [*a.profiles.split(","), "fast"]:
        rel = [r[p]["objective_rel_to_reference"] for r in table.values()
               if r.get(p) and "objective_rel_to_reference" in r[p]]
        verdict[p] = {"compared": len(rel), "max_rel_diff": max(map(abs, rel)) if rel else None,
                      "within_1_percent": bool(rel) and max(map(abs, rel)) <= TOLERANCE,
                      "complete": len(rel) == len(CASES)}
    res = ROOT / "benchmarks" / "results" / "profiles"
    res.mkdir(parents=True, exist_ok=True)
    (res / "comparison.json").write_text(json.dumps({"tolerance": TOLERANCE, "cases": table, "profiles": verdict},
                                                    indent=1) + "\n")
    print(json.dumps(verdict, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
