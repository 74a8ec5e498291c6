"""Carry a study's records over to the same study written another way (e.g. the child's cases on the
general path instead of the child's own scenario kind), so that its finished runs stay finished.

    python benchmarks/migrate_study_records.py OLD_STUDY.toml NEW_STUDY.toml OUT [--results DIR] [--apply] [--json REPORT.json]

For every run the two studies share (by name, in dependency order), both scenarios are built at
their own mesh. The run's records in the study folder ``OUT`` (``run.json`` of a finished run,
``attempt.json`` and ``run.json`` of an interrupted one in ``runs/<run>.partial/``) are marked
with the new study's fingerprint only when the old and the new NLP are the same computation:

- their objective-and-constraint functions serialize to the same bytes (CasADi expression graphs);
- their variable and constraint bounds are bitwise equal;
- every initial guess gives a bitwise equal initial point (a guess naming a run reads that run's
  result in the study folder ``--results``, default ``OUT``: e.g. the full study folder while ``OUT``
  is its committed copy, which keeps only the selected runs' solutions);
- their solver options and the right heel-strike threshold of the analysis agree;
- every run it depends on has a finished record of the new study (or gets one here): its solution
  started from theirs.

Then IPOPT takes the same iterates from either scenario and a record of the old one is a record of
the new one. A record that is not of the old study's run fingerprint is left alone, and so is every
record of a run whose proof fails. Without ``--apply`` nothing is written. Each re-marked record
keeps the fingerprint it had as ``migrated_from``.
"""
from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict, replace
from pathlib import Path

RECORDS = (("", "run.json"), (".partial", "run.json"), (".partial", "attempt.json"))


def _resolved(sc, out: Path):
    """``sc`` with each ``{run = ...}`` guess read from that run's folder in the study folder ``out``."""
    return replace(sc, guesses=tuple(g.resolved(out / "runs" / g.run) if g.kind == "run" else g for g in sc.guesses))


def same_computation(old_sc, new_sc) -> dict:
    """Which parts of the proof (module docstring) hold for two validated scenarios."""
    from predgait.study.prepare import prepare

    return compare_prepared(prepare(old_sc), prepare(new_sc), old_sc, new_sc)


def compare_prepared(a, b, old_sc, new_sc) -> dict:
    """:func:`same_computation` of the prepared runs ``a`` and ``b`` of the scenarios ``old_sc`` and ``new_sc``."""
    import casadi as ca
    import numpy as np

    fa, fb = (ca.Function("fg", [r.nlp.w], [r.nlp.f, r.nlp.g]) for r in (a, b))
    bounds = all(np.array_equal(np.asarray(getattr(a.nlp, k), float), np.asarray(getattr(b.nlp, k), float))
                 for k in ("lbw", "ubw", "lbg", "ubg"))
    guesses = [g[0] for g in a.guesses] == [g[0] for g in b.guesses] and all(
        np.array_equal(np.asarray(a.nlp.initial_guess(ga[1], tf=ga[2]), float),
                       np.asarray(b.nlp.initial_guess(gb[1], tf=gb[2]), float))
        for ga, gb in zip(a.guesses, b.guesses))
    checks = {"functions": fa.serialize() == fb.serialize(), "bounds": bounds, "initial_points": guesses,
              "solver_options": asdict(old_sc.solver) == asdict(new_sc.solver),
              "analysis": old_sc.right_heel_strike_threshold == new_sc.right_heel_strike_threshold}
    return {**checks, "same": all(checks.values())}


def migrate(old_study, new_study, out, apply: bool = False, log=print, results=None) -> list[dict]:
    """One row per run the two studies share (module docstring); with ``apply`` the proven runs'
    records are re-marked. ``results``: the study folder the runs' guesses read earlier runs from
    (default ``out``)."""
    from predgait.study.runner import run_fingerprint
    from predgait.study.spec import dependency_order

    out = Path(out)
    results = Path(results) if results is not None else out
    new_runs = {r.name: r for r in new_study.runs}
    fps_old: dict[str, str] = {}
    fps_new: dict[str, str] = {}
    settled: set[str] = set()   # runs whose finished record is (or, applied, would be) of the new study
    rows = []
    for r in dependency_order(old_study.runs, old_study.file):
        old_sc = r.load()
        fps_old[r.name] = run_fingerprint(old_sc, [fps_old[a] for a in r.after])
        if r.name not in new_runs:
            rows.append({"run": r.name, "migrated": False, "reason": "not in the new study"})
            continue
        n = new_runs[r.name]
        new_sc = n.load()
        fps_new[r.name] = run_fingerprint(new_sc, [fps_new.get(a, "") for a in n.after])
        row = {"run": r.name, "fingerprint": fps_old[r.name], "new_fingerprint": fps_new[r.name], "migrated": False}
        if _fingerprint_of(out / "runs" / r.name / "run.json") == fps_new[r.name]:
            settled.add(r.name)
        found = [(suffix, name) for suffix, name in RECORDS
                 if _fingerprint_of(out / "runs" / f"{r.name}{suffix}" / name) == fps_old[r.name]]
        row["records"] = [f"runs/{r.name}{suffix}/{name}" for suffix, name in found]
        if not found:
            row["reason"] = "no record of the old scenario"
            rows.append(row)
            continue
        if tuple(r.after) != tuple(n.after):
            row["reason"] = f"other dependencies: {list(r.after)} against {list(n.after)}"
            rows.append(row)
            continue
        unsettled = [a for a in n.after if a not in settled]
        if unsettled:   # its solution started from theirs: they must be the new study's records first
            row["reason"] = f"dependencies without a record of the new study: {unsettled}"
            rows.append(row)
            continue
        try:
            row["proof"] = same_computation(_resolved(old_sc, results), _resolved(new_sc, results))
        except Exception as e:  # noqa: BLE001 - reported: the run stays as it is
            row["reason"] = f"not built: {type(e).__name__}: {e}"
            rows.append(row)
            continue
        if not row["proof"]["same"]:
            row["reason"] = "not the same computation"
        elif ("", "run.json") in found:
            settled.add(r.name)
        if row["proof"]["same"] and apply:
            for suffix, name in found:
                _remark(out / "runs" / f"{r.name}{suffix}" / name, fps_old[r.name], fps_new[r.name])
            row["migrated"] = True
        log(f"{r.name}: {row.get('reason') or ('migrated' if row['migrated'] else 'proven (not applied)')}")
        rows.append(row)
    return rows


def _fingerprint_of(path: Path) -> str | None:
    try:
        return json.loads(path.read_text(encoding="utf-8")).get("fingerprint")
    except (OSError, ValueError, AttributeError):
        return None


def _remark(path: Path, old: str, new: str) -> None:
    rec = json.loads(path.read_text(encoding="utf-8"))
    rec.update(fingerprint=new, migrated_from=old)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(rec, indent=1) + "\n", encoding="utf-8")
    tmp.replace(path)


def main(argv=None) -> int:
    from predgait.study.spec import load_study

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old", type=Path)
    ap.add_argument("new", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--results", type=Path, help="the study folder earlier runs are read from (default OUT)")
    ap.add_argument("--apply", action="store_true", help="re-mark the proven runs' records")
    ap.add_argument("--json", type=Path, help="write the rows here")
    args = ap.parse_args(argv)
    rows = migrate(load_study(args.old), load_study(args.new), args.out, args.apply, results=args.results)
    if args.json:
        args.json.write_text(json.dumps({"command": " ".join(["python", *sys.argv]), "runs": rows}, indent=1) + "\n",
                             encoding="utf-8")
    bad = [r["run"] for r in rows if r.get("records") and not r["migrated"]]
    print(f"{sum(r['migrated'] for r in rows)} run(s) migrated; with records but not migrated: {bad}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
