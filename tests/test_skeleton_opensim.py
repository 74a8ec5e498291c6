"""Skeleton vs OpenSim (through the bridge): inverse dynamics and point kinematics.

Acceptance ("Foundation"): |tau - tau_OpenSim| <= 1e-6 (N·m or N) over >= 50 random states,
and point positions/velocities within 1e-9 m (m/s), on gait10dof18musc and subject1_MRI.
For subject1 (patella couplers) OpenSim gets the full 31-coordinate state with consistent
dependent coordinates, and its full-coordinate tau is projected onto the independent
coordinates: tau_ind = J^T tau_full, J = d q_full / d q_ind.
"""
import casadi as ca
import numpy as np
import pytest

from predgait import bridge
from predgait.osim.edit import opensim4_rounding
from predgait.osim.reader import read_osim
from predgait.physics.skeleton import Skeleton

pytestmark = [pytest.mark.opensim,
              pytest.mark.skipif(not bridge.available(), reason="opensim not importable by the bridge")]

N_STATES = 60
TOL_ID = 1e-6
TOL_POINT = 1e-9


class Case:
    """A model, its skeleton, random independent states and their full-coordinate images."""

    def __init__(self, path, seed):
        self.path = path
        self.model = opensim4_rounding(read_osim(path))   # exactly as OpenSim 4 holds it
        self.skel = Skeleton(self.model)
        sk = self.skel
        names, qfull = sk.full_coordinates()
        self.full_names = names
        J = ca.jacobian(qfull, sk.q)
        qd_full = ca.mtimes(J, sk.qd)
        qdd_full = ca.mtimes(J, sk.qdd) + ca.jtimes(qd_full, sk.q, sk.qd)
        self.full = ca.Function("full", [sk.q, sk.qd, sk.qdd], [qfull, qd_full, qdd_full, J])
        rng = np.random.default_rng(seed)
        self.q, self.qd, self.qdd = (np.empty((N_STATES, sk.n)) for _ in range(3))
        for i, c in enumerate(sk.coordinate_names):
            coord = self.model.coordinates[c]
            lo, hi = coord.range
            if coord.motion_type == "translational":   # metres: keep poses and speeds human-sized
                lo, hi = max(lo, -1.0), min(hi, 1.5)
                vmax, amax = 1.0, 3.0
            else:
                vmax, amax = 3.0, 10.0
            self.q[:, i] = rng.uniform(lo, hi, N_STATES)
            self.qd[:, i] = rng.uniform(-vmax, vmax, N_STATES)
            self.qdd[:, i] = rng.uniform(-amax, amax, N_STATES)
        outs = [self.full(self.q[s], self.qd[s], self.qdd[s]) for s in range(N_STATES)]
        self.Q, self.QD, self.QDD = (np.array([np.array(o[k]).ravel() for o in outs]) for k in range(3))
        self.J = np.array([np.array(o[3]) for o in outs])


@pytest.fixture(scope="module")
def gait2d(gait2d_model_path):
    return Case(gait2d_model_path, seed=1)


@pytest.fixture(scope="module")
def child(cp_model_path):
    return Case(cp_model_path, seed=2)


@pytest.fixture(params=["gait2d", "child"])
def case(request):
    return request.getfixturevalue(request.param)


def test_child_coordinates(child):
    assert child.skel.n == 23 and len(child.full_names) == 31
    assert not {"tib_pat_r_r3", "tib_pat_l_tx"} & set(child.skel.coordinate_names)


def test_inverse_dynamics_matches_opensim(case):
    out = bridge.call("inverse_dynamics", model=case.path, coordinates=list(case.full_names),
                      q=case.Q, qd=case.QD, qdd=case.QDD)
    tau_os = np.einsum("sf,sfi->si", out["tau"], case.J)       # project onto independent coords
    fid = case.skel.id_function()
    tau = np.array([np.array(fid(case.q[s], case.qd[s], case.qdd[s])).ravel() for s in range(N_STATES)])
    err = np.abs(tau - tau_os)
    worst = np.unravel_index(np.argmax(err), err.shape)
    assert err.max() <= TOL_ID, (f"max |dtau| {err.max():.3g} at state {worst[0]}, "
                                 f"coordinate {case.skel.coordinate_names[worst[1]]}")
    assert np.abs(tau_os).max() > 10.0   # the comparison is not trivially between zeros


def test_point_kinematics_match_opensim(case):
    sk = case.skel
    bodies = [b for b in sk.body_names if b != "ground"]
    points = np.array([[0.0, 0.0, 0.0], [0.05, -0.1, 0.03]])
    calls = [{"method": "point_kinematics", "model": case.path,
              "params": dict(coordinates=list(case.full_names), q=case.Q, qd=case.QD, body=b, points=points)}
             for b in bodies]
    answers = bridge.call_many(calls)
    worst_p = worst_v = 0.0
    for b, ans in zip(bodies, answers):
        expr = [sk.point_position(b, p) for p in points] + [sk.point_velocity(b, p) for p in points]
        f = ca.Function("pk", [sk.q, sk.qd], [ca.horzcat(*expr)])
        for s in range(N_STATES):
            mine = np.array(f(case.q[s], case.qd[s]))
            worst_p = max(worst_p, np.abs(mine[:, :2].T - ans["position"][s]).max())
            worst_v = max(worst_v, np.abs(mine[:, 2:].T - ans["velocity"][s]).max())
    assert worst_p <= TOL_POINT and worst_v <= TOL_POINT, (worst_p, worst_v)


def test_coupled_coordinates_match_opensim(child):
    sk = child.skel
    out = bridge.call("coupled_coordinates", model=child.path, coordinates=list(sk.coordinate_names),
                      q_independent=child.q)
    dep = ca.Function("dep", [sk.q], [ca.vertcat(*[sk.coordinate_expression(d) for d in out["dependent"]])])
    cols = [out["coordinates_all"].index(c) for c in sk.coordinate_names]
    mine = np.array([np.array(dep(q)).ravel() for q in out["q"][:, cols]])   # at OpenSim's assembled q
    assert np.abs(mine - out["q_function"]).max() < 1e-12
    assert np.abs(mine - out["q_dependent"]).max() < 1e-6
