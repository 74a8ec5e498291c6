"""Result folders: a run never destroys a complete result, a failed run stays partial, a
folder that mixes two runs is refused, and the output is checked before the work."""
from __future__ import annotations

import json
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


def test_resume_of_a_generated_guess_scenario_is_refused_with_the_reason(tmp_path, capsys):
    assert main(["simulate", str(CONFIG), "--out", str(tmp_path / "r"), *QUICK, "--resume"]) == 2
    assert "--resume" in capsys.readouterr().err


def test_a_corrupted_solver_state_is_an_error_naming_the_file(tmp_path, capsys):
    """A truncated state file (BadZipFile) under --resume: one line naming it, with the advice."""
    child = Path(__file__).resolve().parents[1] / "configs" / "cp_child_personalized.toml"
    states = staging_folder(tmp_path / "r") / "solver_states"
    states.mkdir(parents=True)
    (states / "td.npz").write_bytes(b"PK\x03\x04 truncated")
    rc = main(["simulate", str(child), "--out", str(tmp_path / "r"), "--set", 'guesses=["td"]', "--resume", "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "td.npz" in err and "without --resume" in err and "Traceback" not in err


def test_a_checkpoint_that_cannot_be_written_is_an_error_with_its_path(tmp_path, capsys):
    """Not a stop reported as the user's: exit 2, the checkpoint's path named."""
    child = Path(__file__).resolve().parents[1] / "configs" / "cp_child_personalized.toml"
    stage = staging_folder(tmp_path / "r")
    stage.mkdir()
    (stage / "solver_states").write_text("a file where the states folder goes")
    rc = main(["simulate", str(child), "--out", str(tmp_path / "r"), "--set", 'guesses=["td"]', "--set",
               "mesh_intervals=4", "--set", "solver.checkpoint_every_s=0", "--set", "solver.guess_workers=1", "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "cannot write the checkpoint" in err and "solver_states" in err and "Traceback" not in err


def test_a_mesh_too_large_for_memory_is_refused_before_building(tmp_path, capsys):
    child = Path(__file__).resolve().parents[1] / "configs" / "cp_child_personalized.toml"
    rc = main(["simulate", str(child), "--out", str(tmp_path / "big"), "--set", "mesh_intervals=5000000", "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "problem.mesh_intervals" in err and "GiB" in err and "Traceback" not in err


def test_the_variable_count_is_estimated_exactly():
    from predgait.data.subject import SubjectFiles
    from predgait.problem.cp_child import cp_child_problem
    from predgait.problem.nlp import estimated_variables
    from predgait.problem.settings import ProblemSettings

    files = SubjectFiles.locate().check()
    for syn, n in ((0, 159_818), (4, 101_584), (3, 99_996)):   # the reference's sizes at N = 150
        assert estimated_variables(cp_child_problem(files, ProblemSettings(mesh_intervals=150, synergies=syn)).ocp,
                                   150) == n
