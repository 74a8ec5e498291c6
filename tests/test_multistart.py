"""Parallel multi-start (``solver.guess_workers``): each guess solved in its own process gives
exactly the outcome of the sequential solve, and a signal stops every running guess gracefully."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from predgait.cli import main
from predgait.errors import ConfigError
from predgait.solve.ipopt import SolverOptions

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "gait2d_predictive.toml"
BOTH = 'guess.kinds=["data", "quasi_random"]'


def _run(out, *sets):
    return main(["simulate", str(CONFIG), "--out", str(out), "--quiet", "--set", "mesh_intervals=10",
                 "--set", BOTH, "--set", "solver.parallelization=\"serial\"", "--set", "solver.n_threads=1",
                 *[a for s in sets for a in ("--set", s)]])


def test_parallel_guesses_match_the_sequential_solves(tmp_path):
    """Two guesses, 40 IPOPT iterations each: the same status, iterations and objective per
    guess whether they run one after the other or in two worker processes."""
    rc_seq = _run(tmp_path / "seq", "solver.max_iter=40")
    rc_par = _run(tmp_path / "par", "solver.max_iter=40", "solver.guess_workers=2")
    seq = json.loads((tmp_path / "seq.partial" / "summary.json").read_text())   # 40 iterations: not converged
    par = json.loads((tmp_path / "par.partial" / "summary.json").read_text())
    assert rc_seq == rc_par
    assert [g["guess"] for g in par["guesses"]] == ["data", "quasi_random"]
    for a, b in zip(seq["guesses"], par["guesses"]):
        assert (a["status"], a["iterations"], a["selected"]) == (b["status"], b["iterations"], b["selected"])
        assert a["objective"] == pytest.approx(b["objective"], rel=1e-9)
    assert par["objective"] == pytest.approx(seq["objective"], rel=1e-9)
    assert (tmp_path / "par.partial" / "trajectories.nc").is_file()


def test_guess_workers_is_validated():
    with pytest.raises(ConfigError, match="solver.guess_workers"):
        SolverOptions(guess_workers=0)
    with pytest.raises(ConfigError, match="solver.guess_workers"):
        SolverOptions(guess_workers=True)


def test_sigint_stops_every_parallel_guess_and_writes_the_partial_result(tmp_path):
    """Ctrl-C reaches the parent only (the workers have their own process groups); it forwards
    SIGTERM, both guesses stop after their current iteration with User_Requested_Stop, the best
    partial result is written and the exit code is 130."""
    out = tmp_path / "stopped"
    env = {**os.environ, "PREDGAIT_MALLOC_TUNING": "0"}
    proc = subprocess.Popen([sys.executable, "-m", "predgait.cli", "simulate", str(CONFIG), "--out", str(out),
                             "--set", BOTH, "--set", "solver.max_iter=100000", "--set", "solver.guess_workers=2",
                             "--set", "solver.n_threads=1", "--set", "solver.parallelization=\"serial\""],
                            stderr=subprocess.PIPE, text=True, env=env, start_new_session=True)
    t0 = time.time()
    seen = set()
    for line in proc.stderr:            # wait until both guesses iterate
        if "iter    20" in line:
            seen.add(line.split("]")[0])
        if len(seen) == 2 or time.time() - t0 > 180:
            break
    proc.send_signal(signal.SIGINT)
    err = proc.communicate(timeout=180)[1]
    assert proc.returncode == 130, err[-2000:]
    out = out.with_name(out.name + ".partial")   # an interrupted run stays partial
    s = json.loads((out / "summary.json").read_text())
    assert [g["status"] for g in s["guesses"]] == ["User_Requested_Stop"] * 2
    assert all(20 <= g["iterations"] < 100000 for g in s["guesses"])
    assert s["success"] is False and (out / "trajectories.nc").is_file()
