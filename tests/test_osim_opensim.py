"""read_osim against OpenSim itself (through the bridge): parsed values and the joint convention."""
from __future__ import annotations

import numpy as np
import pytest

from predgait import bridge
from predgait.osim import read_osim

pytestmark = [pytest.mark.opensim,
              pytest.mark.skipif(not bridge.available(), reason="opensim not importable by the bridge python")]

MOTION = {1: "rotational", 2: "translational", 3: "coupled"}


@pytest.fixture(scope="module", params=["cp", "gait2d"])
def pair(request, cp_model_path, gait2d_model_path):
    path = cp_model_path if request.param == "cp" else gait2d_model_path
    return read_osim(path, opensim4_rounding=True), bridge.call("osim_model_info", model=path), path


def test_parsed_values_equal_opensim(pair):
    m, info, _ = pair
    assert np.array_equal(m.gravity, info["gravity"])
    assert m.total_mass() == pytest.approx(info["total_mass"], rel=1e-14)
    assert [b for b in m.bodies if b != "ground"] == list(info["bodies"])  # OpenSim's BodySet lacks ground
    for name, ob in info["bodies"].items():
        b = m.bodies[name]
        assert b.mass == ob["mass"] and np.array_equal(b.com, ob["com"])
        assert np.array_equal(b.inertia, ob["inertia"]), name
    assert [(j.name, j.type, j.parent, j.child, j.coordinates) for j in m.joints] == \
        [(j["name"], j["type"], j["parent"], j["child"], tuple(j["coordinates"])) for j in info["joints"]]
    assert list(m.coordinates) == [c["name"] for c in info["coordinates"]]
    for oc in info["coordinates"]:
        c = m.coordinates[oc["name"]]
        assert (c.joint, c.motion_type, c.default_value, c.locked, c.clamped) == \
            (oc["joint"], MOTION[oc["motion_type"]], oc["default_value"], oc["locked"], oc["clamped"])
        assert np.array_equal(c.range, oc["range"])
    assert [c.name for c in m.couplers] == [k["name"] for k in info["constraints"]
                                            if k["type"] == "CoordinateCouplerConstraint" and k["enabled"]]
    assert [(x.type, x.name) for x in m.muscles] == [(x["type"], x["name"]) for x in info["muscles"]]
    for om in info["muscles"]:
        mu = m.muscle(om["name"])
        for key in ("max_isometric_force", "optimal_fiber_length", "tendon_slack_length",
                    "pennation_angle", "max_contraction_velocity"):
            assert getattr(mu, key) == om[key], (om["name"], key)
        assert len(mu.path) == om["n_path_points"]
    modelled = {(x.type, x.name) for x in m.muscles} | {(f.type, f.name) for f in m.contact_forces}
    assert sorted(set(map(tuple, info["forces"])) - modelled) == sorted(m.other_forces)
    assert [mk.name for mk in m.markers] == info["markers"]


# ---------------------------------------------------------------------- joint convention
def _rot(a, t):
    a = np.asarray(a, float)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(t) * K + (1 - np.cos(t)) * K @ K


def _euler_xyz(o):
    return _rot((1, 0, 0), o[0]) @ _rot((0, 1, 0), o[1]) @ _rot((0, 0, 1), o[2])


def forward_kinematics(model, q: dict):
    """Ground poses {body: (R, p)} per the convention documented in predgait.osim.model."""
    pose = {"ground": (np.eye(3), np.zeros(3))}
    for j in model.joints:
        R_F, p_F = _euler_xyz(j.parent_offset.orientation), j.parent_offset.translation
        R_M, p_M = _euler_xyz(j.child_offset.orientation), j.child_offset.translation
        R_FM, p_FM = np.eye(3), np.zeros(3)
        for ax in j.spatial_transform:
            v = float(ax.value(*[q[c] for c in ax.coordinates]))
            if ax.kind == "rotation":
                R_FM = R_FM @ _rot(ax.axis, v)
            else:
                p_FM = p_FM + v * ax.axis
        R_GP, p_GP = pose[j.parent]
        R_MB = R_M.T
        pose[j.child] = (R_GP @ R_F @ R_FM @ R_MB, p_GP + R_GP @ (p_F + R_F @ (p_FM - R_FM @ R_MB @ p_M)))
    return pose


def test_joint_convention_matches_opensim(pair):
    """Random poses (coupler dependents and locked coordinates set freely) vs OpenSim body poses."""
    m, _, path = pair
    rng = np.random.default_rng(7)
    names = list(m.coordinates)
    lo = np.array([max(m.coordinates[n].range[0], -1.5) for n in names])
    hi = np.array([min(m.coordinates[n].range[1], 1.5) for n in names])
    Q = lo + (hi - lo) * rng.random((12, len(names)))
    Q[0] = 0.0
    Q[1] = hi + 0.2  # outside the ranges: spline extrapolation
    ref = bridge.call("osim_body_transforms", model=path, coordinates=names, values=Q)
    err_R = err_p = 0.0
    for s in range(Q.shape[0]):
        pose = forward_kinematics(m, dict(zip(names, Q[s])))
        for k, b in enumerate(ref["bodies"]):
            err_R = max(err_R, np.max(np.abs(pose[b][0] - ref["R"][s, k])))
            err_p = max(err_p, np.max(np.abs(pose[b][1] - ref["p"][s, k])))
    print(f"{m.name}: max |R - R_osim| = {err_R:.1e}, max |p - p_osim| = {err_p:.1e} m")
    assert err_R < 1e-12 and err_p < 1e-12


def test_opensim3_rounding_is_what_opensim_does(cp_model_path):
    """Without opensim4_rounding the child model differs from OpenSim's by up to ~1e-7 (6 digits)."""
    exact, rounded = read_osim(cp_model_path), read_osim(cp_model_path, opensim4_rounding=True)
    assert exact.bodies["pelvis"].inertia[0] == 0.0238289107 and rounded.bodies["pelvis"].inertia[0] == 0.0238289
    ankle = exact.joint_of("talus_r").parent_offset.translation[1]
    assert ankle == -0.386028856205262 and rounded.joint_of("talus_r").parent_offset.translation[1] == -0.386029
    names = list(exact.coordinates)
    q = {n: 0.3 for n in names}
    pe, pr = forward_kinematics(exact, q), forward_kinematics(rounded, q)
    dev = max(np.max(np.abs(pe[b][1] - pr[b][1])) for b in pe)
    print(f"subject1_MRI: exact vs OpenSim-rounded body origins differ by up to {dev:.1e} m")
    assert 1e-8 < dev < 1e-6
