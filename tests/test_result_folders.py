"""Result folders: a run never destroys a complete result, a failed run stays partial, a
folder that mixes two runs is refused, and the output is checked before the work."""
from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest

from predgait.analysis.folders import fingerprint_files, staging_folder
from predgait.cli import main

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "gait2d_predictive.toml"
QUICK = ["--set", "mesh_intervals=10", "--set", 'guess.kinds=["data"]', "--set", "solver.n_threads=1", "--quiet"]


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    out = tmp_path_factory.mktemp("folders") / "walk"
    assert main(["simulate", str(CONFIG), "--out", str(out), *QUICK, "--set", "solver.max_iter=400"]) == 0
    return out


def test_a_converged_run_is_moved_into_place_with_its_fingerprint(result):
    s = json.loads((result / "summary.json").read_text())
    assert s["success"] and s["fingerprint"] == fingerprint_files(result)
    assert not staging_folder(result).exists() and (result / "solver_states").is_dir()


def test_an_existing_result_is_refused_before_the_work(result, capsys):
    stamp = (result / "summary.json").stat().st_mtime_ns
    assert main(["simulate", str(CONFIG), "--out", str(result), *QUICK]) == 2
    err = capsys.readouterr().err
    assert "--out" in err and "holds a result" in err and "--overwrite" in err and "variables" not in err
    assert (result / "summary.json").stat().st_mtime_ns == stamp


def test_a_failed_overwrite_keeps_the_earlier_result_and_stays_partial(result, tmp_path, capsys):
    out = tmp_path / "walk"
    shutil.copytree(result, out)
    before = (out / "summary.json").read_bytes()
    rc = main(["simulate", str(CONFIG), "--out", str(out), *QUICK, "--set", "solver.max_iter=2", "--overwrite"])
    assert rc == 3 and "keeps the earlier result" in capsys.readouterr().err
    assert (out / "summary.json").read_bytes() == before
    partial = json.loads((staging_folder(out) / "summary.json").read_text())
    assert partial["success"] is False and partial["status"] == "Maximum_Iterations_Exceeded"
    assert main(["compare", str(staging_folder(out))]) == 2
    assert "partial result" in capsys.readouterr().err
    assert main(["compare", str(out)]) == 0
    capsys.readouterr()
    shutil.copy(staging_folder(out) / "trajectories.nc", out / "trajectories.nc")   # two runs mixed
    assert main(["compare", str(out)]) == 2
    assert "mixes files of different runs" in capsys.readouterr().err


@pytest.mark.parametrize("make", ["file", "unwritable"])
def test_an_output_that_cannot_be_written_is_refused_before_the_work(tmp_path, capsys, make):
    out = tmp_path / "x"
    if make == "file":
        out.write_text("")
    else:
        out = Path("/proc/predgait-no-such-folder/x")
    assert main(["simulate", str(CONFIG), "--out", str(out), *QUICK]) == 2
    err = capsys.readouterr().err
    assert "--out" in err and "variables" not in err


def test_resume_with_nothing_saved_says_so_and_solves_from_the_guesses(tmp_path, capsys):
    rc = main(["simulate", str(CONFIG), "--out", str(tmp_path / "r"), *QUICK, "--resume"])
    assert rc in (0, 3) and "no interrupted solve" in capsys.readouterr().err
    out = tmp_path / "r"
    assert (out / "summary.json").is_file() or (staging_folder(out) / "summary.json").is_file()


def test_a_corrupted_solver_state_is_an_error_naming_the_file(tmp_path, capsys):
    """A truncated state file (BadZipFile) under --resume: one line naming it, with the advice."""
    child = Path(__file__).resolve().parents[1] / "configs" / "cp_child_personalized.toml"
    states = staging_folder(tmp_path / "r") / "solver_states"
    states.mkdir(parents=True)
    (states / "td.npz").write_bytes(b"PK\x03\x04 truncated")
    rc = main(["simulate", str(child), "--out", str(tmp_path / "r"), "--set", 'guess.kinds=["td"]', "--resume", "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "td.npz" in err and "without --resume" in err and "Traceback" not in err


def test_a_checkpoint_that_cannot_be_written_is_an_error_with_its_path(tmp_path, capsys):
    """Not a stop reported as the user's: exit 2, the checkpoint's path named."""
    child = Path(__file__).resolve().parents[1] / "configs" / "cp_child_personalized.toml"
    stage = staging_folder(tmp_path / "r")
    stage.mkdir()
    (stage / "solver_states").write_text("a file where the states folder goes")
    rc = main(["simulate", str(child), "--out", str(tmp_path / "r"), "--set", 'guess.kinds=["td"]', "--set",
               "mesh_intervals=4", "--set", "solver.checkpoint_every_s=0", "--set", "solver.guess_workers=1", "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "cannot write the checkpoint" in err and "solver_states" in err and "Traceback" not in err


def test_a_mesh_too_large_for_memory_is_refused_before_building(tmp_path, capsys):
    child = Path(__file__).resolve().parents[1] / "configs" / "cp_child_personalized.toml"
    rc = main(["simulate", str(child), "--out", str(tmp_path / "big"), "--set", "mesh_intervals=5000000", "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "problem.mesh_intervals" in err and "GiB" in err and "Traceback" not in err


def test_the_variable_count_is_estimated_exactly():
    from child import child_problem
    from predgait.problem.nlp import estimated_variables

    for syn, n in ((0, 159_818), (4, 101_584), (3, 99_996)):   # the reference's sizes at N = 150
        assert estimated_variables(child_problem(sets=[f"problem.synergies={syn}"], N=150).ocp, 150) == n


# ---------------------------------------------------------------------- a full disk
def _files(folder: Path) -> dict:
    """Relative path -> SHA-256 of every file below ``folder``."""
    import hashlib

    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def _leftovers(stage: Path) -> list[str]:
    """Temporary files of the atomic writers left in ``stage``."""
    return [str(p) for p in stage.rglob("*") if p.name.startswith(".") or ".tmp" in p.name]


def _replayed_solve(result: Path):
    """``solve_guess`` that returns the converged solve whose state ``result`` holds: the writing
    of a result without solving again."""
    import numpy as np

    from predgait.solve.ipopt import SolveResult

    with np.load(result / "solver_states" / "data.npz") as z:
        res = SolveResult(status=str(z["status"]), success=True, iterations=int(z["iterations"]),
                          objective=float(z["objective"]), w=z["w"], wall_time_s=float(z["wall_time_s"]),
                          build_time_s=0.0, timing={}, max_infeasibility=0.0, lam_g=z["lam_g"], lam_x=z["lam_x"])
    return lambda run, coarse, index, progress, out_dir=None: (run.guesses[index][0], res, [])


class _Full:
    """A file on a full disk: every write fails with ENOSPC."""

    def __init__(self, f):
        self._f = f

    def write(self, data):
        import errno

        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    def __getattr__(self, name):
        return getattr(self._f, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._f.close()


def _disk_full_for(monkeypatch, hit) -> None:
    """Writing a file whose name satisfies ``hit`` fails as on a full disk, whichever way it is
    opened: by name (``open``: NumPy's .npz, Matplotlib's PNG) or from a descriptor (``os.fdopen``:
    the package's atomic writer)."""
    import builtins
    import io

    real_open, real_fdopen = builtins.open, os.fdopen

    def named(file, mode="r", *a, **k):
        f = real_open(file, mode, *a, **k)
        writing = any(c in mode for c in "wax+")
        return _Full(f) if writing and isinstance(file, (str, os.PathLike)) and hit(Path(file).name) else f

    def from_fd(fd, mode="r", *a, **k):
        f = real_fdopen(fd, mode, *a, **k)
        return _Full(f) if hit(Path(os.readlink(f"/proc/self/fd/{fd}")).name) else f

    monkeypatch.setattr(builtins, "open", named)
    monkeypatch.setattr(io, "open", named)
    monkeypatch.setattr(os, "fdopen", from_fd)


@pytest.mark.skipif(not Path("/proc/self/fd").is_dir(), reason="needs /proc/self/fd")
@pytest.mark.parametrize("hit, named", [
    (lambda n: n.endswith(".tmp.npz"), "solver_states/data.npz"),
    (lambda n: n.startswith(".trajectories.nc."), "trajectories.nc"),
    (lambda n: n.startswith(".grf.mot."), "grf.mot"),
    (lambda n: n.startswith(".joint_angles.png."), "figures/joint_angles.png"),
    (lambda n: n.startswith(".summary.json."), "summary.json"),
], ids=["solver-state", "trajectories", "grf-mot", "figure", "summary"])
def test_a_full_disk_while_writing_is_one_line_and_keeps_the_earlier_result(result, tmp_path, capsys, monkeypatch,
                                                                           hit, named):
    from predgait.study import simulate

    out = tmp_path / "walk"
    shutil.copytree(result, out)
    before = _files(out)
    monkeypatch.setattr(simulate, "solve_guess", _replayed_solve(result))
    _disk_full_for(monkeypatch, hit)
    rc = main(["simulate", str(CONFIG), "--out", str(out), *QUICK, "--set", "solver.max_iter=400",
               "--set", "solver.guess_workers=1", "--overwrite"])
    monkeypatch.undo()
    err = capsys.readouterr().err
    stage = staging_folder(out)
    assert rc == 2 and "Traceback" not in err and err.count("\n") == 1, err
    assert "No space left on device" in err and "keeps the earlier result" in err, err
    assert str(stage / named) in err, err
    assert _files(out) == before                      # the earlier result, byte for byte
    assert not (stage / "summary.json").exists()      # nothing claims the half-written files complete
    assert not _leftovers(stage), _leftovers(stage)


def test_a_file_size_limit_at_writing_is_one_line_and_keeps_the_earlier_result(result, tmp_path):
    """A real OS limit (RLIMIT_FSIZE: EFBIG) in a subprocess: the solver state fits under it,
    the trajectories do not."""
    import resource
    import subprocess
    import sys

    out = tmp_path / "walk"
    shutil.copytree(result, out)
    before = _files(out)
    state, nc = (result / "solver_states" / "data.npz").stat().st_size, (result / "trajectories.nc").stat().st_size
    limit = (state + nc) // 2 if state < nc else state // 2
    named = staging_folder(out) / ("trajectories.nc" if state < nc else "solver_states/data.npz")

    def limited():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    env = {**os.environ, "PREDGAIT_MALLOC_TUNING": "0", "MPLBACKEND": "Agg"}
    done = subprocess.run([sys.executable, "-m", "predgait.cli", "simulate", str(CONFIG), "--out", str(out), *QUICK,
                           "--set", "solver.max_iter=400", "--overwrite"], env=env, preexec_fn=limited,
                          capture_output=True, text=True, timeout=600)
    err = done.stderr
    assert done.returncode == 2 and "Traceback" not in err and err.count("\n") == 1, err
    assert str(named) in err and "File too large" in err, err
    assert _files(out) == before
    assert not (staging_folder(out) / "summary.json").exists() and not _leftovers(staging_folder(out))


def _can_mount_tmpfs() -> bool:
    """Whether an unprivileged user and mount namespace (``unshare -Urm``) can mount a tmpfs."""
    import shutil as sh
    import subprocess

    if sh.which("unshare") is None:
        return False
    try:
        return subprocess.run(["unshare", "-Urm", "sh", "-c", "mount -t tmpfs -o size=64k tmpfs /tmp"],
                              capture_output=True, timeout=30).returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        return False


@pytest.mark.skipif(not _can_mount_tmpfs(), reason="no unprivileged user namespaces to mount a tmpfs in")
def test_a_real_full_disk_is_one_line_and_keeps_the_earlier_result(result, tmp_path):
    """A tmpfs with room for the earlier result and a little more, in a private mount namespace:
    the run into it fills it (ENOSPC) while writing its figures."""
    import shlex
    import subprocess
    import sys

    blocks = sum(-(-p.stat().st_size // 4096) + (p.is_dir()) for p in [result, *result.rglob("*")])
    disk, after = tmp_path / "disk", tmp_path / "after"
    disk.mkdir()
    after.mkdir()
    cmd = [sys.executable, "-m", "predgait.cli", "simulate", str(CONFIG), "--out", str(disk / "walk"), *QUICK,
           "--set", "solver.max_iter=400", "--overwrite"]
    script = (f"mount -t tmpfs -o size={4 * blocks + 200}k tmpfs {shlex.quote(str(disk))} && "
              f"cp -a {shlex.quote(str(result))} {shlex.quote(str(disk / 'walk'))} || exit 99\n"
              f"{shlex.join(cmd)} 2> {shlex.quote(str(tmp_path / 'err.txt'))}\n"
              f"echo $? > {shlex.quote(str(tmp_path / 'rc.txt'))}\n"
              f"cp -a {shlex.quote(str(disk))}/. {shlex.quote(str(after))}/\n")
    env = {**os.environ, "PREDGAIT_MALLOC_TUNING": "0", "MPLBACKEND": "Agg"}
    done = subprocess.run(["unshare", "-Urm", "sh", "-c", script], env=env, capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr
    err = (tmp_path / "err.txt").read_text()
    assert (tmp_path / "rc.txt").read_text().strip() == "2", err
    assert "Traceback" not in err and err.count("\n") == 1 and "No space left on device" in err, err
    assert _files(after / "walk") == _files(result)
    stage = after / "walk.partial"
    assert not (stage / "summary.json").exists() and not _leftovers(stage)
