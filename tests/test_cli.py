"""The predgait command line: check-model and simulate (exit codes, messages, files)."""
import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

from predgait import bridge
from predgait.cli import EXIT_ERROR, EXIT_SOLVER, main
from predgait.osim.reader import read_osim

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "cp_child_personalized.toml"
REPORT_KEYS = {"n_coordinates", "n_muscles", "id_max_abs_error", "lmt_rmse_max_m", "moment_arm_rmse_max_m"}
HAVE_REPORT = importlib.util.find_spec("predgait.analysis.report") is not None


def _run(*args):
    """The installed entry point in a fresh interpreter (what a user sees)."""
    return subprocess.run([sys.executable, "-m", "predgait.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=300)


@pytest.mark.parametrize("which, n_muscles", [("gait2d_model_path", 18), ("cp_model_path", 88)])
def test_check_model_summary_without_opensim(request, which, n_muscles, tmp_path, capsys):
    path = request.getfixturevalue(which)
    rep = tmp_path / "sub" / "report.json"
    assert main(["check-model", str(path), "--json", str(rep)]) == 0
    out = capsys.readouterr().out
    model = read_osim(path)
    assert f"coordinates: {len(model.coordinates)} ({len(model.independent_coordinates())} independent" in out
    assert f"muscles: {n_muscles}" in out and "contact geometry" in out and "unsupported" in out
    data = json.loads(rep.read_text())
    assert REPORT_KEYS <= set(data)
    assert data["n_coordinates"] == len(model.coordinates) and data["n_muscles"] == n_muscles
    assert data["id_max_abs_error"] is None and data["lmt_rmse_max_m"] is None   # not measured


def test_check_model_child_lists_dependent_and_locked(cp_model_path, capsys):
    assert main(["check-model", str(cp_model_path)]) == 0
    out = capsys.readouterr().out
    dep = out.split("   dependent:")[1].split("   locked:")[0]
    assert "tib_pat_r_r3" in dep          # patella couplers are dependent coordinates


def test_check_model_malformed_file(tmp_path):
    bad = tmp_path / "broken model.osim"
    bad.write_text('<OpenSimDocument Version="30000"><Model name="m"><BodySet>')
    r = _run("check-model", bad)
    assert r.returncode == EXIT_ERROR
    assert str(bad) in r.stderr and "Traceback" not in r.stderr
    r = _run("check-model", tmp_path / "absent.osim")
    assert r.returncode == EXIT_ERROR and "file not found" in r.stderr and "Traceback" not in r.stderr


@pytest.mark.opensim
@pytest.mark.skipif(not bridge.available(), reason="opensim not importable by the bridge")
def test_check_model_against_opensim(gait2d_model_path, tmp_path):
    rep = tmp_path / "report.json"
    r = _run("check-model", gait2d_model_path, "--against-opensim", "--samples", 300, "--json", rep)
    assert r.returncode == 0, r.stderr
    data = json.loads(rep.read_text())
    assert REPORT_KEYS <= set(data)
    assert data["n_coordinates"] == 10 and data["n_muscles"] == 18
    assert data["id_n_states"] >= 50 and data["id_tau_max_abs"] > 10.0
    assert 0.0 <= data["id_max_abs_error"] <= 1e-6
    assert 0.0 < data["lmt_rmse_max_m"] < 0.05 and 0.0 < data["moment_arm_rmse_max_m"] < 0.05   # metres, not mm
    assert data["geometry"]["samples"] == 300
    assert "inverse dynamics vs OpenSim" in r.stdout and "polynomial fit" in r.stdout


def test_simulate_config_errors_exit_2(tmp_path, capsys):
    assert main(["simulate", str(CONFIG), "--out", str(tmp_path / "o"), "--set", "problem.mesh_interval=3"]) == EXIT_ERROR
    err = capsys.readouterr().err
    assert "problem.mesh_interval" in err and "unknown field" in err
    assert main(["simulate", str(CONFIG), "--out", str(tmp_path / "o"), "--set", "speed=-1"]) == EXIT_ERROR
    err = capsys.readouterr().err
    assert "problem.speed" in err and str(CONFIG) in err
    assert not (tmp_path / "o").exists()


def test_simulate_missing_data_exit_2(tmp_path, capsys):
    empty = tmp_path / "data"
    empty.mkdir()
    assert main(["simulate", str(CONFIG), "--out", str(tmp_path / "o"), "--set", f'data_root="{empty}"']) == EXIT_ERROR
    err = capsys.readouterr().err
    assert "is not a file" in err and str(empty) in err and str(CONFIG) in err


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    """predgait simulate on the shipped config, 10 intervals, 3 IPOPT iterations (cannot converge):
    its files are in the partial folder beside --out."""
    from predgait.analysis.folders import staging_folder

    out = tmp_path_factory.mktemp("smoke") / "run"
    r = _run("simulate", CONFIG, "--out", out, "--set", "mesh_intervals=10", "--set", "solver.max_iter=3")
    assert not out.exists()
    return staging_folder(out), r


@pytest.fixture(scope="module")
def small_result(tmp_path_factory):
    """A converged child result: 4 intervals, TD guess, tolerance 1e-2 (a result folder, not a gait)."""
    out = tmp_path_factory.mktemp("small") / "run"
    r = _run("simulate", CONFIG, "--out", out, "--set", "mesh_intervals=4", "--set", "solver.tol=1e-2",
             "--set", 'guess.kinds=["td"]', "--set", "solver.guess_workers=1")
    assert r.returncode == 0, r.stderr[-3000:]
    return out


@pytest.mark.skipif(not HAVE_REPORT, reason="predgait.analysis.report (write_results) not there yet")
def test_simulate_smoke_not_converged(smoke):
    out, r = smoke
    assert r.returncode == EXIT_SOLVER, r.stderr[-3000:]
    assert "Maximum_Iterations_Exceeded" in r.stderr and "Traceback" not in r.stderr
    assert "iter" in r.stderr and "objective" in r.stderr and "infeasibility" in r.stderr and "elapsed" in r.stderr
    assert (out / "trajectories.nc").is_file() and (out / "summary.json").is_file()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "Maximum_Iterations_Exceeded" and summary["success"] is False
    assert summary["scenario"]["name"] == "cp_child_personalized" and summary["scenario"]["converged"] is False
    assert summary["scenario"]["problem"]["mesh_intervals"] == 10
    guesses = summary["guesses"]
    assert [g["guess"] for g in guesses] == ["td", "cp"]
    assert all(g["iterations"] == 3 and not g["success"] for g in guesses)
    assert sum(g["selected"] for g in guesses) == 1
    eff = (out / "scenario.toml").read_text()
    assert "mesh_intervals = 10" in eff and "max_iter = 3" in eff


@pytest.mark.skipif(not HAVE_REPORT, reason="predgait.analysis.report (write_results) not there yet")
def test_simulate_from_previous_result(smoke, tmp_path):
    prev, _ = smoke
    out = tmp_path / "again"
    r = _run("simulate", prev / "scenario.toml", "--out", out, "--set", f'guess.kinds=[{{previous = "{prev}"}}]',
             "--set", "mesh_intervals=12", "--set", "max_iter=1")
    assert r.returncode == EXIT_SOLVER, r.stderr[-3000:]
    summary = json.loads((out.with_name(out.name + ".partial") / "summary.json").read_text())
    assert [g["guess"] for g in summary["guesses"]] == [f"previous:{prev.name}"]


@pytest.mark.skipif(not HAVE_REPORT, reason="predgait.analysis.report (write_results) not there yet")
def test_simulate_keeps_the_converged_guess_and_exits_0(tmp_path, monkeypatch, capsys):
    """With IPOPT replaced by a stub (td: not converged but lower objective; cp: converged), the
    converged cp solve is the one written, and the command exits 0."""
    import numpy as np

    from predgait.solve.ipopt import SolveResult
    from predgait.study import solving

    calls = []

    def fake_solve(nlp, w0, options, progress=None, progress_every=10, **warm_start):
        ok = len(calls) == 1
        calls.append(np.asarray(w0).copy())
        if progress:
            progress({"iteration": 0, "objective": 1.0, "infeasibility": 0.0, "elapsed_s": 0.0})
        return SolveResult(status="Solve_Succeeded" if ok else "Infeasible_Problem_Detected", success=ok,
                           iterations=7, objective=2.0 if ok else 1.0, w=np.asarray(w0), wall_time_s=0.1,
                           build_time_s=0.0, timing={}, max_infeasibility=0.0)

    monkeypatch.setattr(solving, "solve_nlp", fake_solve)
    out = tmp_path / "run"
    assert main(["simulate", str(CONFIG), "--out", str(out), "--set", "mesh_intervals=10",
                 "--set", "solver.guess_workers=1"]) == 0   # in this process, where the stub is
    io = capsys.readouterr()
    assert "converged from guess 'cp'" in io.out and "[cp]  iter     0" in io.err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "Solve_Succeeded" and summary["scenario"]["selected_guess"] == "cp"
    assert [(g["guess"], g["selected"]) for g in summary["guesses"]] == [("td", False), ("cp", True)]
    assert len(calls) == 2 and not np.allclose(calls[0], calls[1])   # two different guesses


@pytest.mark.parametrize("bad", ["hip_flexion_r=100:-30", "hip_flexion_r", "hip_flexion_r=a:b"])
def test_check_model_range_option_rejects_bad_ranges(gait2d_model_path, bad, capsys):
    with pytest.raises(SystemExit) as e:
        main(["check-model", str(gait2d_model_path), "--samples", "100", "--range", bad])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "COORD=LO:HI" in err or "LO < HI" in err


def test_check_model_range_option_parses_degrees():
    from predgait.cli import _coordinate_range
    name, (lo, hi) = _coordinate_range("hip_flexion_r=-30:100")
    assert name == "hip_flexion_r" and lo == pytest.approx(-0.5235987756) and hi == pytest.approx(1.745329252)


def test_compare_prints_one_row_per_folder(tmp_path, capsys):
    from predgait.cli import main

    for name, rmse in (("personalized", 12.5), ("generic", 30.25)):
        (tmp_path / name).mkdir()
        (tmp_path / name / "summary.json").write_text(json.dumps(
            {"scenario": {"name": name}, "success": True, "cot_j_per_kg_m": 3.0, "knee_rmse_deg": {"right": rmse}}))
    assert main(["compare", str(tmp_path / "personalized"), str(tmp_path / "generic")]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[2].startswith("| personalized | yes | 3.000 |") and "| 12.5 |" in out[2]
    assert out[3].startswith("| generic |") and "| 30.2 |" in out[3]
    assert main(["compare", str(tmp_path / "missing")]) == 2
    assert "missing" in capsys.readouterr().err


@pytest.mark.skipif(not HAVE_REPORT, reason="predgait.analysis.report (write_results) not there yet")
def test_compare_figures_draw_results_side_by_side(small_result, smoke, tmp_path, capsys):
    """``compare --figures``: a result twice (labels made unique), drawn over the child's
    measured gait found through the folder's scenario.toml; a partial folder is refused."""
    from predgait.cli import main
    from predgait.study.report import measured_gait

    out = small_result
    assert main(["compare", str(smoke[0]), "--figures", str(tmp_path / "f0")]) == 2
    assert "partial result" in capsys.readouterr().err
    assert measured_gait(out)["r"].Q.mean.shape[0] == 100
    assert main(["compare", str(out), str(out), "--figures", str(tmp_path / "figs")]) == 0
    printed = capsys.readouterr().out
    for name in ("kinematics", "grf", "cost_terms", "metrics"):
        f = tmp_path / "figs" / f"comparison_{name}.png"
        assert f"figure: {f}" in printed and f.stat().st_size > 10_000
    (tmp_path / "empty").mkdir()
    (tmp_path / "empty" / "summary.json").write_text("{}")
    assert main(["compare", str(tmp_path / "empty"), "--figures", str(tmp_path / "f2")]) == 2
    assert "trajectories.nc" in capsys.readouterr().err
