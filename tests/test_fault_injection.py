"""Fault injection: ``kill -9`` at random points of a small ``simulate`` into a folder that holds
a complete result. After every kill the folder is the old complete result or a new complete
one, never a mix; a staging folder may be left, marked partial."""
from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from predgait.analysis.folders import check_result_folder, fingerprint_files, staging_folder

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "gait2d_predictive.toml"
KILLS = 20


def _cmd(out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "predgait.cli", "simulate", str(CONFIG), "--out", str(out), "--quiet",
            "--set", "mesh_intervals=10", "--set", 'guess.kinds=["data"]', "--set", "solver.n_threads=1",
            "--set", "solver.checkpoint_every_s=0", *extra]


def _complete(out: Path) -> str:
    """The fingerprint of the complete result in ``out`` (asserting that it is one)."""
    s = json.loads((out / "summary.json").read_text())
    check_result_folder(out, s)
    assert s["success"] and s["fingerprint"] == fingerprint_files(out)
    return s["fingerprint"]


def test_kill_9_never_leaves_a_mixed_or_lost_result(tmp_path):
    out = tmp_path / "walk"
    env = {**os.environ, "PREDGAIT_MALLOC_TUNING": "0", "MPLBACKEND": "Agg"}
    t0 = time.perf_counter()
    subprocess.run(_cmd(out), check=True, env=env, capture_output=True)
    duration = time.perf_counter() - t0
    seen = {_complete(out)}
    rng = random.Random(0)
    for k in range(KILLS):
        proc = subprocess.Popen(_cmd(out, "--overwrite", "--set", f"problem.speed={1.1 + 0.005 * k}"), env=env,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        time.sleep(rng.uniform(0.2, 1.6) * duration)   # in the solve, in the writing, or after the run
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        fp = _complete(out)      # never missing, never mixed: the old result or a new complete one
        seen.add(fp)
        stage = staging_folder(out)
        if stage.exists() and (stage / "summary.json").is_file():
            with pytest.raises(Exception):
                check_result_folder(stage)
    assert len(seen) >= 2, "no kill came after a run had completed: the test did not vary the kill points"


STUDY_KILLS = 5


def _study_file(tmp_path: Path) -> Path:
    p = tmp_path / "study.toml"
    p.write_text(f'name = "faults"\nscenario = "{CONFIG}"\n'
                 'set = ["mesh_intervals=10", \'guess.kinds=["data"]\', "solver.n_threads=1", '
                 '"solver.checkpoint_every_s=0"]\n[grid]\n"problem.speed" = [1.1, 1.15, 1.2]\n')
    return p


def _solving(out: Path, since: float) -> bool:
    """Whether a run of the study in ``out`` has started an attempt after ``since`` (s, epoch)."""
    return any(f.stat().st_mtime > since for f in (out / "runs").glob("*.partial/attempt.json")) \
        if (out / "runs").is_dir() else False


def _killpg(pid: int) -> None:
    try:
        os.killpg(pid, signal.SIGKILL)
    except ProcessLookupError:   # it had finished already
        pass


def _children(pid: int) -> list[int]:
    out = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout.split()
    return [int(x) for x in out]


def test_killing_workers_and_the_scheduler_loses_and_duplicates_nothing(tmp_path):
    """A study on a local cluster of 2 workers: its worker processes or the whole study (with its
    scheduler) are killed with SIGKILL at random moments; after a final rerun every run has
    converged, each with one record and one result folder, listed once in study.json."""
    study, out = _study_file(tmp_path), tmp_path / "out"
    env = {**os.environ, "PREDGAIT_MALLOC_TUNING": "0", "MPLBACKEND": "Agg"}
    cmd = [sys.executable, "-m", "predgait.cli", "study", str(study), "--out", str(out), "--workers", "2", "--quiet"]
    rng = random.Random(1)
    converged: list[int] = []
    for k in range(STUDY_KILLS):
        started = time.time()
        proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                start_new_session=True)
        while time.time() - started < 60 and proc.poll() is None and not _solving(out, started):
            time.sleep(0.05)   # until a run of this launch has started solving
        time.sleep(rng.uniform(0.0, 1.0))
        if k % 2 == 1:   # a worker (and whatever it runs): Dask replaces it and reruns its task
            victims = [c for p in _children(proc.pid) for c in [p, *_children(p)]]
            for v in victims[-2:]:
                try:
                    os.kill(v, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            try:
                proc.wait(timeout=120)
            except subprocess.TimeoutExpired:
                _killpg(proc.pid)
                proc.wait()
        else:            # the scheduler: it lives in the study's own process
            _killpg(proc.pid)
            proc.wait()
        try:
            index = json.loads((out / "study.json").read_text())
            converged.append(sum(r.get("state") == "converged" for r in index["runs"]))
        except (OSError, ValueError):
            converged.append(0)
    assert min(converged) < 3, converged   # the first kill (of the scheduler) came while runs were solving
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    index = json.loads((out / "study.json").read_text())
    names = [r["run"] for r in index["runs"]]
    assert sorted(names) == sorted(set(names)) and len(names) == 3
    assert all(r["state"] == "converged" for r in index["runs"])
    for name in names:
        folder = out / "runs" / name
        assert json.loads((folder / "run.json").read_text())["state"] == "converged"
        _complete(folder)
    leftovers = sorted(p.name for p in (out / "runs").iterdir())
    assert all(p in names or p.endswith(".partial") for p in leftovers), leftovers
