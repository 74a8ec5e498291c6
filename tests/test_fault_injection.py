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
        time.sleep(rng.uniform(0.2, 1.1) * duration)
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        fp = _complete(out)      # never missing, never mixed: the old result or a new complete one
        seen.add(fp)
        stage = staging_folder(out)
        if stage.exists() and (stage / "summary.json").is_file():
            with pytest.raises(Exception):
                check_result_folder(stage)
    assert len(seen) >= 2, "no kill came after a run had completed: the test did not vary the kill points"
