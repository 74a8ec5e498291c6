"""benchmarks/study_records.py: what of a study folder is copied into the repository."""
import json
from pathlib import Path

from benchmark_scripts import load


def _write(path: Path, text: str = "x") -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)


def test_checkpoints_of_unfinished_runs_are_copied_and_stale_ones_removed(tmp_path):
    src, dst = tmp_path / "study", tmp_path / "records"
    _write(src / "study.json", json.dumps({"runs": []}))
    _write(src / "runs" / "done" / "run.json", "{}")
    _write(src / "runs" / "done" / "summary.json", "{}")
    _write(src / "runs" / "done" / "solver_states" / "td.npz")
    _write(src / "runs" / "going.partial" / "attempt.json", "{}")
    _write(src / "runs" / "going.partial" / "solver_states" / "td.npz", "state")
    _write(dst / "runs" / "done.partial" / "solver_states" / "td.npz", "older state")   # committed before it finished
    records = load("study_records")
    assert records.main(str(src), str(dst)) == 0
    assert not (dst / "runs" / "going.partial").exists()   # without --checkpoints: no solver states
    assert records.main(str(src), str(dst), checkpoints=True) == 0
    assert (dst / "runs" / "going.partial" / "solver_states" / "td.npz").read_text() == "state"
    assert (dst / "runs" / "going.partial" / "attempt.json").is_file()
    assert not (dst / "runs" / "done.partial").exists()
    assert (dst / "runs" / "done" / "run.json").is_file() and not (dst / "runs" / "done" / "solver_states").exists()
