"""study.prepare and study.simulate: guesses from a previous result, choice of the best solve, data checks."""

import numpy as np
import pytest

from predgait.analysis.trajectory import GaitTrajectory
from child import child_guess, child_run
from predgait.errors import DataError
from predgait.problem.transcribed import COLLOCATION
from predgait.errors import ConfigError
from predgait.scenario import TRAJECTORIES_FILE, load_scenario
from predgait.solve.ipopt import SolveResult
from predgait.study.prepare import previous_guess
from predgait.study.simulate import _best


def _problem(N):
    """(TD guess, GaitProblem, NLP) of the child on N mesh intervals."""
    run = child_run(N=N, sets=['guess.kinds=["td"]'])
    return child_guess(run, "td"), run.gp, run.nlp


@pytest.fixture(scope="module")
def previous(tmp_path_factory):
    """A 10-interval 'result' (the TD guess itself) written as trajectories.nc, and its w."""
    td, gp, nlp = _problem(10)
    w = nlp.initial_guess(td, tf=0.8)
    w[nlp.layout.w_slices()["U"]] += 0.01          # controls not all at their default guess
    folder = tmp_path_factory.mktemp("prev")
    traj = GaitTrajectory.from_solution(gp, nlp, w)
    traj.write_netcdf(folder / TRAJECTORIES_FILE)
    return folder, nlp, w, traj


def test_previous_guess_same_mesh_reproduces_w(previous):
    folder, nlp, w, _ = previous
    blocks, tf = previous_guess(folder, nlp)
    assert tf == pytest.approx(0.8)
    assert {"q", "qd", "qdd", "a", "ft", "da", "dft"} <= set(blocks)
    col = blocks.pop(COLLOCATION)
    assert np.abs(nlp.initial_guess(blocks, tf=tf) - w).max() < 1e-12     # mesh points and controls
    # collocation points: linear in t/tf between the file's mesh samples
    q = nlp.unpack(w)["states"]["q"]
    np.testing.assert_allclose(col["q"], [np.interp(nlp.collocation_times(10), np.arange(11) / 10, r) for r in q],
                               atol=1e-12)
    assert np.abs(nlp.unpack(nlp.initial_guess({**blocks, COLLOCATION: col}, tf=tf))["states_col"]["q"]
                  - col["q"]).max() < 1e-12


def test_previous_guess_resampled_to_another_mesh(previous):
    folder, nlp10, w, _ = previous
    _, _, nlp15 = _problem(15)
    blocks, _ = previous_guess(folder, nlp15)
    u10 = nlp10.unpack(w)
    assert blocks["q"].shape == (21, 16) and blocks["qdd"].shape == (21, 15)
    q10 = u10["states"]["q"]
    np.testing.assert_allclose(blocks["q"][:, [0, -1]], q10[:, [0, -1]], atol=1e-12)  # same cycle ends
    i = nlp15.layout.blocks["q"].labels.index("lower_torso_TX")
    t15, t10 = np.arange(16) / 15, np.arange(11) / 10
    np.testing.assert_allclose(blocks["q"][i], np.interp(t15, t10, q10[i]), atol=1e-12)


def test_previous_guess_of_another_model(previous, tmp_path):
    _, nlp, _, traj = previous
    traj.labels["coordinate"] = tuple(c + "_x" for c in traj.labels["coordinate"])
    try:
        traj.write_netcdf(tmp_path / TRAJECTORIES_FILE)
    finally:
        traj.labels["coordinate"] = tuple(c[:-2] for c in traj.labels["coordinate"])
    with pytest.raises(DataError, match="lacks labels"):
        previous_guess(tmp_path, nlp)
    with pytest.raises(DataError, match="no trajectories"):
        previous_guess(tmp_path / "nothing", nlp)


def _res(success, objective, inf):
    return SolveResult(status="Solve_Succeeded" if success else "Maximum_Iterations_Exceeded", success=success,
                       iterations=1, objective=objective, w=np.zeros(1), wall_time_s=0.0, build_time_s=0.0,
                       timing={}, max_infeasibility=inf)


def test_best_is_lowest_converged_else_least_infeasible():
    assert _best([("td", _res(True, 5.0, 0)), ("cp", _res(False, 1.0, 0)), ("p", _res(True, 4.0, 0))]) == 2
    assert _best([("td", _res(False, 1.0, 3.0)), ("cp", _res(False, 9.0, 0.5))]) == 1
    assert _best([("td", _res(False, 2.0, 0.5)), ("cp", _res(False, 1.0, 0.5))]) == 1


def test_missing_data_is_reported_before_any_work(tmp_path):
    """The child's config over a data root without its files: the scenario is refused when read,
    naming the file and the field, before any folder is written."""
    from child import PERSONALIZED
    from predgait.cli import main

    (tmp_path / "predictcpgait" / "OpenSimModel").mkdir(parents=True)
    cfg = tmp_path / "t.toml"
    cfg.write_text(f'data_root = "{tmp_path}"\n' + PERSONALIZED.read_text())
    with pytest.raises(ConfigError, match="is not a file") as e:
        load_scenario(cfg)
    assert e.value.file == str(cfg) and e.value.field.startswith("problem.")
    assert main(["simulate", str(cfg), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    assert not (tmp_path / "out").exists()


def test_resampled_solution_equals_the_previous_result_guess(previous):
    """The in-memory carry-over of mesh continuation gives the same guess as reading the result
    file back (both resample linearly in t/tf)."""
    folder, nlp10, w, _ = previous
    _, _, nlp15 = _problem(15)
    from_file, tf_file = previous_guess(folder, nlp15)
    in_memory, tf = nlp10.resampled(w, 15)
    assert tf == pytest.approx(tf_file)
    assert set(in_memory.pop(COLLOCATION)) == set(from_file.pop(COLLOCATION)) == {"q", "qd", "a", "ft", "a_act"}
    assert set(in_memory) == set(from_file)
    np.testing.assert_allclose(nlp15.initial_guess(in_memory, tf=tf), nlp15.initial_guess(from_file, tf=tf_file),
                               atol=1e-12)
    same, _ = nlp10.resampled(w, 10)
    assert np.abs(nlp10.initial_guess(same, tf=tf) - w).max() < 1e-12
