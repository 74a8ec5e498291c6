"""Tracking of measured coordinates and GRFs (docs/moco-walk3d.md) on a model built from a TOML
description alone: Moco's 3D walking model stripped down to a torque-driven legs-and-trunk model,
with Moco's example data as references."""
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from predgait.data.grf import read_external_forces
from predgait.errors import ConfigError, DataError
from predgait.paths import data_root
from predgait.scenario_setup import tracking_reference
from predgait.problem.model_description import load_description
from predgait.problem.nlp import transcribe
from predgait.problem.pieces import JointBounds
from predgait.problem.systems import build_system
from predgait.problem.tracking import TrackingSpec, tracking_problem
from predgait.scenario import load_scenario

from test_model_description import DESCRIPTION, MOCO

N = 6
T0, T = 0.48, 1.13


@pytest.fixture(scope="module")
def system(tmp_path_factory):
    f = tmp_path_factory.mktemp("subject") / "walk3d.toml"
    f.write_text(DESCRIPTION)
    return build_system(load_description(f))


@pytest.fixture(scope="module")
def reference(system):
    sec = {"coordinates": str(data_root() / MOCO / "coordinates.sto"),
           "external_loads": str(data_root() / MOCO / "grf_walk.xml")}
    return tracking_reference(system, sec, T0, T, N)


def _bounds(system):
    n = len(system.coordinates)
    return JointBounds((np.full(n, -5.0), np.full(n, 5.0)), (np.full(n, -50.0), np.full(n, 50.0)),
                       (np.full(n, -1000.0), np.full(n, 1000.0)))


def test_external_loads_give_each_foot_its_measured_force():
    forces = read_external_forces(data_root() / MOCO / "grf_walk.xml")
    assert set(forces) == {"Right_GRF", "Left_GRF"}
    body, time, f = forces["Right_GRF"]
    assert body == "calcn_r" and f.shape == (len(time), 3)
    assert 700.0 < np.max(f[:, 1]) < 1300.0   # N: the vertical force peaks about one body weight


def test_references_sit_on_the_mesh(system, reference):
    assert reference.q.shape == (len(system.coordinates), N + 1) and set(reference.grf) == {"r", "l"}
    i = system.coordinates.index("pelvis_tx")
    speed = (reference.q[i, -1] - reference.q[i, 0]) / T
    assert 1.0 < speed < 1.5   # m/s, walking
    assert abs(np.mean(reference.qd[i]) - speed) < 0.1   # the speeds are the values' derivative


def test_the_cost_terms_are_the_declared_integrals(system, reference):
    wq = {"pelvis_ty": 0.0, "pelvis_ty/speed": 0.1}
    spec = TrackingSpec(_bounds(system), reference, T0, T, N, state_weights=wq)
    nlp = transcribe(tracking_problem(system, spec).ocp, N)
    q = np.nan_to_num(reference.q) + 0.01   # every coordinate 0.01 off the data
    qd = np.nan_to_num(reference.qd)
    w0 = nlp.initial_guess({"q": q, "qd": qd}, tf=T)
    cost = nlp.cost_contributions(w0)
    h = T / N
    tracked = ~np.isnan(reference.q[:, 0])
    weights = np.where(np.array(system.coordinates) == "pelvis_ty", 0.0, 1.0) * tracked
    assert cost["state_tracking"] == pytest.approx(0.05 * N * h * np.sum(weights) * 1e-4, rel=1e-9)
    # the GRF term: the model's contact force at each mesh point against the data
    n = len(system.coordinates)
    Q, QD = ca.SX.sym("q", n), ca.SX.sym("qd", n)
    out = system.skeleton(Q, QD, ca.SX.zeros(n))
    grf = ca.Function("grf", [Q, QD], [out.grf["r"], out.grf["l"]])
    expected = 0.0
    for k in range(N):
        r, l = grf(q[:, k], qd[:, k])
        expected += h * (np.sum((np.asarray(r).ravel() - reference.grf["r"][:, k]) ** 2) +
                         np.sum((np.asarray(l).ravel() - reference.grf["l"][:, k]) ** 2))
    body_weight = system.mass * 9.80665   # N: Moco divides the GRF term by the model's weight
    assert cost["grf_tracking"] == pytest.approx(5e-3 * expected / body_weight, rel=1e-9)
    assert cost["actuator_excitation"] == 0.0   # zero controls


def test_the_start_is_held_near_the_data(system, reference):
    spec = TrackingSpec(_bounds(system), reference, T0, T, N, initial_value_tolerance=0.05)
    nlp = transcribe(tracking_problem(system, spec).ocp, N)
    blocks = dict(nlp.constraint_blocks)
    rows = blocks["initial_values"]
    tracked = ~np.isnan(reference.q[:, 0])
    assert np.allclose(np.asarray(nlp.lbg)[rows], reference.q[tracked, 0] - 0.05)
    assert np.allclose(np.asarray(nlp.ubg)[rows], reference.q[tracked, 0] + 0.05)
    assert not any(b.startswith("periodicity") for b in blocks)   # not periodic unless asked


def test_unknown_state_weights_and_short_data_are_named(system, reference):
    spec = TrackingSpec(_bounds(system), reference, T0, T, N, state_weights={"pelvis_height": 0.0})
    with pytest.raises(ConfigError, match="tracking.state_weights"):
        tracking_problem(system, spec)
    sec = {"coordinates": str(data_root() / MOCO / "coordinates.sto")}
    with pytest.raises(DataError, match="not the tracked window"):
        tracking_reference(system, sec, 0.0, T, N)


CONFIG = Path(__file__).resolve().parents[1] / "configs" / "moco_walk3d_torque_tracking.toml"


@pytest.mark.parametrize("override, field", [
    ("problem.speed=1.2", "problem"),                       # a predictive problem's field
    ('tracking.periodic="yes"', "tracking.periodic"),
    ("problem.final_time=0.3", "problem.final_time"),       # ends before it starts
    ("problem.bounds.qd.mtp_angle=[5, 1]", "problem.bounds.qd"),
])
def test_bad_tracking_fields_are_named(override, field):
    with pytest.raises(ConfigError) as e:
        load_scenario(CONFIG, [override])
    assert e.value.field == field and e.value.file == str(CONFIG)


def test_the_toes_have_their_own_speed_bounds():
    sc = load_scenario(CONFIG)
    assert sc.raw["problem"]["bounds"]["qd"]["mtp_angle"] == [-1145.92, 1145.92]   # deg/s: ±20 rad/s


def test_carry_load_places_the_body_so_the_spheres_bear_the_load(system, reference):
    """Each mesh point's pelvis height puts the measured vertical load on the spheres of the
    sides named; a point without load keeps its height."""
    from predgait.problem.guesses import Guess, carry_load

    q = np.nan_to_num(reference.q)
    qd = np.zeros_like(q)
    guess = Guess("data", T, reference.time, {"q": q, "qd": qd, "qdd": np.zeros_like(q)})
    grf = {side: f.copy() for side, f in reference.grf.items()}
    grf["r"][1, 2] = grf["l"][1, 2] = 0.0   # no foot on the ground there
    load = grf["r"][1] + grf["l"][1]
    out = carry_load(system, guess, grf)
    n = len(system.coordinates)
    Q, QD = ca.SX.sym("q", n), ca.SX.sym("qd", n)
    sk = system.skeleton(Q, QD, ca.SX.zeros(n))
    fy = ca.Function("fy", [Q, QD], [sk.grf["r"][1] + sk.grf["l"][1]])
    iv = system.coordinates.index("pelvis_ty")
    for k in range(N + 1):
        if k == 2:
            assert out.blocks["q"][iv, k] == q[iv, k]
        else:
            assert float(fy(out.blocks["q"][:, k], qd[:, k])) == pytest.approx(load[k], rel=1e-3, abs=1.0)
    right_only = carry_load(system, guess, {"r": reference.grf["r"]})
    fr = ca.Function("fr", [Q, QD], [sk.grf["r"][1]])
    k = int(np.argmax(reference.grf["r"][1]))
    assert float(fr(right_only.blocks["q"][:, k], qd[:, k])) == pytest.approx(reference.grf["r"][1][k], rel=1e-3)


@pytest.mark.parametrize("override, field", [
    ('guess.hold=["mtp_angle_x"]', "guess.hold"),
    ("tracking.state_weights.pelvis_height=0.0", "tracking.state_weights.pelvis_height"),
    ("tracking.state_weights.knee_angle_r/speeds=0.0", "tracking.state_weights.knee_angle_r/speeds"),
])
def test_names_the_model_lacks_are_named_before_the_build(override, field):
    from predgait.scenario_setup import model_description
    from predgait.problem.systems import skeleton_model
    from predgait.scenario_osim import check_against_model

    sc = load_scenario(CONFIG)
    model = skeleton_model(model_description(sc.raw["model"], sc.data_root), sc.data_root)
    check_against_model(sc, model.independent_coordinates(), model.bodies)
    with pytest.raises(ConfigError) as e:
        check_against_model(load_scenario(CONFIG, [override]), model.independent_coordinates(), model.bodies)
    assert e.value.field == field and e.value.file == str(CONFIG)


def test_a_tracked_window_is_written_in_the_data_time(system, reference, tmp_path):
    """The result files of a tracking problem start at the window's start in the data's time, so
    they overlay the data and serve as a guess without a time shift."""
    from predgait.analysis.report import write_results
    from predgait.data.motion import read_motion
    from predgait.solve.ipopt import SolveResult

    spec = TrackingSpec(_bounds(system), reference, T0, T, N)
    gp = tracking_problem(system, spec)
    nlp = transcribe(gp.ocp, N)
    w0 = np.asarray(nlp.initial_guess({"q": np.nan_to_num(reference.q), "qd": np.nan_to_num(reference.qd)}, tf=T))
    res = SolveResult(status="Solve_Succeeded", success=True, iterations=0, objective=0.0, w=w0.ravel(),
                      wall_time_s=0.0, build_time_s=0.0, timing={}, max_infeasibility=0.0)
    summary = write_results(tmp_path / "run", gp, nlp, res, [])
    assert summary["time_origin_s"] == T0
    for name in ("kinematics.mot", "grf.mot"):
        t = read_motion(tmp_path / "run" / name).time
        assert t[0] == pytest.approx(T0) and t[-1] == pytest.approx(T0 + T * (N - 1) / N)


@pytest.mark.parametrize("periodic", [False, True])
def test_the_tracking_problem_is_the_one_it_was(system, reference, periodic):
    """The tracking problem at N = 6 has the NLP fingerprint (structure, bounds, cost terms and
    constraints at a probe point) that the package's code before the one builder gave this model
    and reference (``tests/data/nlp_fingerprints_N6.json``, computed with both)."""
    import json

    from predgait.solve.state import nlp_fingerprint

    spec = TrackingSpec(_bounds(system), reference, T0, T, N, periodic=periodic,
                        state_weights={"pelvis_ty": 0.0, "pelvis_ty/speed": 0.1})
    expected = json.loads((Path(__file__).with_name("data") / "nlp_fingerprints_N6.json").read_text())
    name = "walk3d_torque_tracking" + ("_periodic" if periodic else "")
    assert nlp_fingerprint(transcribe(tracking_problem(system, spec).ocp, N)) == expected[name]
