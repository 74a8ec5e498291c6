"""benchmarks/migrate_study_records.py: a study's records carried over to the same cases written on
the general path, only where the two scenarios are the same computation."""
from __future__ import annotations

import json
from pathlib import Path

from benchmark_scripts import load

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def _study(tmp_path: Path, name: str, scenario: str, runs: dict[str, list[str]]) -> Path:
    lines = [f'name = "{name}"', f'scenario = "{CONFIGS / scenario}"', 'set = ["mesh_intervals=6"]']
    for run, sets in runs.items():
        lines += ["[[run]]", f'name = "{run}"', "set = [" + ", ".join(json.dumps(s) for s in sets) + "]"]
    p = tmp_path / f"{name}.toml"
    p.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return p


def test_records_move_to_the_general_path_only_for_the_same_computation(tmp_path):
    from predgait.study.runner import _finished, run_fingerprint
    from predgait.study.spec import load_study

    mig = load("migrate_study_records")
    old = load_study(_study(tmp_path, "old", "predictcpgait_personalized.toml", {
        "a": ['guesses=["td"]'], "b": ['guesses=["td"]', "problem.synergies=4"],
        "c": ['guesses=[{run = "b", warm = "kinematics"}]']}))
    new = load_study(_study(tmp_path, "new", "cp_child_personalized.toml", {
        "a": ['guess.kinds=["td"]'], "b": ['guess.kinds=["td"]', "problem.synergies=3"],
        "c": ['guess.kinds=[{run = "b", warm = "kinematics"}]']}))
    out = tmp_path / "out"
    old_fp = {}
    for r in old.runs:   # finished runs a and c (from b), an interrupted run b, each of the old study
        old_fp[r.name] = run_fingerprint(r.load(), [old_fp[a] for a in r.after])
        folder = out / "runs" / (f"{r.name}.partial" if r.name == "b" else r.name)
        folder.mkdir(parents=True)
        name = "attempt.json" if r.name == "b" else "run.json"
        (folder / name).write_text(json.dumps({"fingerprint": old_fp[r.name], "state": "converged"}))
    dry = {row["run"]: row for row in mig.migrate(old, new, out, apply=False, log=lambda m: None)}
    assert dry["a"]["proof"]["same"] and not dry["a"]["migrated"]
    assert not dry["b"]["proof"]["same"] and not dry["b"]["proof"]["functions"]   # 4 synergies against 3
    rows = {row["run"]: row for row in mig.migrate(old, new, out, apply=True, log=lambda m: None)}
    assert rows["a"]["migrated"] and not rows["b"]["migrated"]
    assert not rows["c"]["migrated"] and "dependencies without a record" in rows["c"]["reason"]   # b is not the new b
    new_fp = {r.name: run_fingerprint(r.load(), []) for r in new.runs if not r.after}
    rec = _finished(out / "runs" / "a", new_fp["a"], False)   # the new study finds run a finished
    assert rec is not None and rec["migrated_from"] == rows["a"]["fingerprint"]
    attempt = json.loads((out / "runs" / "b.partial" / "attempt.json").read_text())
    assert attempt["fingerprint"] == rows["b"]["fingerprint"] != new_fp["b"]   # b keeps the old mark
