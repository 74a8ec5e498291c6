"""Saved solver states: a stopped or killed CP-child solve resumes where it was (iterate and
multipliers), and a state of another problem is refused with a message naming the file."""
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from predgait.cli import EXIT_ERROR, EXIT_SOLVER

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "cp_child_personalized.toml"
SMALL = ["--set", "mesh_intervals=10", "--set", "solver.guess_workers=1"]


def _cmd(config, out, *sets):
    return [sys.executable, "-m", "predgait.cli", "simulate", str(config), "--out", str(out), *SMALL,
            *[a for s in sets for a in ("--set", s)]]


def _run(config, out, *sets):
    return subprocess.run(_cmd(config, out, *sets), capture_output=True, text=True, timeout=300)


def _logged_objective(stderr: str, label: str, iteration: int) -> float:
    m = re.search(rf"\[{re.escape(label)}\]\s+iter\s+{iteration}\s+objective\s+(\S+)", stderr)
    assert m, stderr[-3000:]
    return float(m.group(1))


@pytest.fixture(scope="module")
def stopped(tmp_path_factory):
    """Both guesses, 3 iterations each (cannot converge): a result folder with two states."""
    out = tmp_path_factory.mktemp("resume") / "first"
    r = _run(CONFIG, out, "solver.max_iter=3")
    assert r.returncode == EXIT_SOLVER, r.stderr[-3000:]
    return out


def _partial(out):
    """Where a run into ``out`` that did not converge leaves its files."""
    from predgait.analysis.folders import staging_folder

    return staging_folder(out)


def test_every_guess_leaves_its_state(stopped):
    assert not stopped.exists()   # no result folder for a run that did not converge
    for label in ("td", "cp"):
        with np.load(_partial(stopped) / "solver_states" / f"{label}.npz") as z:
            assert int(z["iterations"]) == 3 and str(z["status"]) == "Maximum_Iterations_Exceeded"
            assert z["w"].size == z["lam_x"].size and np.all(np.isfinite(z["lam_g"])) and np.any(z["lam_g"] != 0)


def test_resume_starts_at_the_saved_iterate_and_counts_on(stopped, tmp_path):
    """The resumed solve's first iterate is the saved one (same objective), and iterations and
    phases add up over both runs."""
    with np.load(_partial(stopped) / "solver_states" / "cp.npz") as z:
        saved = float(z["objective"])
    out = tmp_path / "resumed"
    r = _run(_partial(stopped) / "scenario.toml", out, f'guess.kinds=[{{resume = "{stopped}", guess = "cp"}}]', "solver.max_iter=5")
    assert r.returncode == EXIT_SOLVER, r.stderr[-3000:]
    assert "resuming" in r.stderr and "Traceback" not in r.stderr
    label = f"resume:{stopped.name}:cp"
    assert _logged_objective(r.stderr, label, 3) == pytest.approx(saved, rel=1e-5)
    s = json.loads((_partial(out) / "summary.json").read_text())
    (g,) = s["guesses"]
    assert g["guess"] == label and g["iterations"] == 5
    assert g["phases"][0]["resumed_from"].endswith("cp.npz") and g["phases"][0]["iterations"] == 3
    assert sum(p["iterations"] for p in g["phases"]) == 5


def test_resume_of_another_problem_is_refused(stopped, tmp_path):
    r = _run(_partial(stopped) / "scenario.toml", tmp_path / "x", f'guess.kinds=[{{resume = "{stopped}", guess = "cp"}}]',
             "mesh_intervals=12")
    assert r.returncode == EXIT_ERROR and "Traceback" not in r.stderr
    assert "cp.npz" in r.stderr and "another problem" in r.stderr


def test_resume_needs_a_known_guess(stopped, tmp_path):
    r = _run(_partial(stopped) / "scenario.toml", tmp_path / "x", f'guess.kinds=[{{resume = "{stopped}", guess = "nope"}}]')
    assert r.returncode == EXIT_ERROR and "nope.npz" in r.stderr and "Traceback" not in r.stderr


def test_a_killed_solve_resumes_from_its_checkpoint(tmp_path):
    """SIGKILL (no chance to write anything at the end) mid-solve: the periodic checkpoint holds
    an iterate with its multipliers, and a resumed run continues from it."""
    out = tmp_path / "killed"
    env = {**os.environ, "PREDGAIT_MALLOC_TUNING": "0"}
    proc = subprocess.Popen(_cmd(CONFIG, out, 'guess.kinds=["td"]', "solver.max_iter=100000",
                                 "solver.checkpoint_every_s=0"), stderr=subprocess.PIPE, text=True, env=env,
                            start_new_session=True)
    t0 = time.time()
    for line in proc.stderr:
        if "iter    20" in line or time.time() - t0 > 120:
            break
    os.killpg(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=60)
    assert not (out / "summary.json").exists() and not (_partial(out) / "summary.json").exists()
    with np.load(_partial(out) / "solver_states" / "td.npz") as z:
        assert str(z["status"]) == "checkpoint"
        n, saved = int(z["iterations"]), float(z["objective"])
    assert n >= 10
    r = subprocess.run(_cmd(CONFIG, out, 'guess.kinds=["td"]', f"solver.max_iter={n + 2}") + ["--resume"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == EXIT_SOLVER, r.stderr[-3000:]
    assert "resuming" in r.stderr
    assert _logged_objective(r.stderr, "td", n) == pytest.approx(saved, rel=1e-5)
    s = json.loads((_partial(out) / "summary.json").read_text())
    assert s["iterations"] == n + 2 and s["guesses"][0]["guess"] == "td"


def test_only_interrupted_solves_are_continued(stopped):
    """An IPOPT failure (here the iteration limit) starts over on a study rerun, and is continued
    only when asked to (``limits``, what --resume passes); a checkpoint or a signal stop is
    always continued."""
    from predgait.scenario import load_scenario
    from predgait.study.simulate import continue_saved

    sc = load_scenario(_partial(stopped) / "scenario.toml")
    assert all(g.state is None for g in continue_saved(sc, stopped).guesses)
    assert [g.state.name for g in continue_saved(sc, stopped, limits=True).guesses] == ["td.npz", "cp.npz"]
    import shutil

    other = stopped.parent / "stopped_by_signal"
    shutil.copytree(_partial(stopped), _partial(other))
    f = _partial(other) / "solver_states" / "cp.npz"
    with np.load(f) as z:
        data = {k: z[k] for k in z.files}
    np.savez(f, **{**data, "status": np.array("User_Requested_Stop")})
    assert [g.state for g in continue_saved(sc, other).guesses] == [None, f]


def test_resume_continues_a_solve_stopped_by_its_iteration_limit(stopped, tmp_path):
    """--resume on a folder whose solves hit max_iter continues them from their saved iterates
    (it once started over from the guesses and overwrote the states with early iterates)."""
    import shutil

    out = tmp_path / "limit"
    shutil.copytree(_partial(stopped), _partial(out))
    with np.load(_partial(out) / "solver_states" / "td.npz") as z:
        saved = float(z["objective"])
    r = subprocess.run(_cmd(_partial(out) / "scenario.toml", out, 'guess.kinds=["td"]', "solver.max_iter=5") + ["--resume"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == EXIT_SOLVER, r.stderr[-3000:]
    assert "resuming" in r.stderr and "no interrupted solve" not in r.stderr
    assert _logged_objective(r.stderr, "td", 3) == pytest.approx(saved, rel=1e-5)
    assert json.loads((_partial(out) / "summary.json").read_text())["iterations"] == 5


def test_checkpoint_saves_only_when_due(tmp_path):
    """A checkpoint writes every ``every_s`` seconds of a run (so the iteration callback copies
    the multipliers out only then), and afresh in each following phase."""
    from predgait.solve.state import Checkpoint

    ck = Checkpoint(tmp_path / "s.npz", "fp", every_s=300.0)
    w, lam = np.zeros(3), np.ones(2)
    assert not ck.due(299.0)
    ck(w, lam, w, 5, 299.0, 1.0)
    assert not ck.path.exists()
    assert ck.due(300.0)
    ck(w, lam, w, 6, 300.0, 1.0)
    assert ck.path.exists() and not ck.due(599.0) and ck.due(600.0)
    assert ck.phase(10, 650.0, "exact").due(300.0)
    assert Checkpoint(tmp_path / "t.npz", "fp", every_s=0.0).due(0.0)
