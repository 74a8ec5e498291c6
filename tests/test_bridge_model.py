"""OpenSim bridge handlers: model_info, inverse_dynamics (incl. coordinate↔U mapping),
point_kinematics, coupled_coordinates. All through the subprocess; results cached on disk."""
from __future__ import annotations

import numpy as np
import pytest

from predgait import bridge

pytestmark = [pytest.mark.opensim,
              pytest.mark.skipif(not bridge.available(), reason="opensim not available to the bridge python")]

G = 9.80665


@pytest.fixture(scope="module")
def cp_info(cp_model_path):
    return bridge.call("model_info", model=cp_model_path)


@pytest.fixture(scope="module")
def g2_info(gait2d_model_path):
    return bridge.call("model_info", model=gait2d_model_path)


def test_model_info_child(cp_info):
    info = cp_info
    assert len(info["coordinates"]) == 31 and info["nq"] == info["nu"] == 31
    assert info["coordinates"][:3] == ["lower_torso_RX", "lower_torso_RY", "lower_torso_RZ"]
    dep = [n for n, d in zip(info["coordinates"], info["dependent"]) if d]
    assert sorted(dep) == sorted(f"tib_pat_{s}_{c}" for s in "rl" for c in ("r3", "tx", "ty", "tz"))
    assert len(info["couplers"]) == 8
    assert all(c["independent"] in (["knee_flex_r"], ["knee_flex_l"]) for c in info["couplers"])
    locked = [n for n, lk in zip(info["coordinates"], info["locked"]) if lk]
    assert locked == ["toe_angle_r", "toe_angle_l"]
    assert info["motion_type"][info["coordinates"].index("lower_torso_TY")] == "translational"
    assert len(info["muscles"]) == 88 and set(info["muscle_type"]) == {"Thelen2003Muscle"}
    assert np.all(info["FMo"] > 0) and np.all(info["lMo"] > 0) and np.all(info["lTs"] > 0)
    assert np.allclose(info["gravity"], [0, -G, 0])
    assert info["total_mass"] == pytest.approx(info["body_mass"].sum())
    # the SimTK U order is not the CoordinateSet order in this model
    assert sorted(info["u_index"]) == list(range(31)) and list(info["u_index"]) != list(range(31))


def test_model_info_gait2d(g2_info):
    info = g2_info
    assert info["coordinates"] == ["pelvis_tilt", "pelvis_tx", "pelvis_ty", "hip_flexion_r",
                                   "knee_angle_r", "ankle_angle_r", "hip_flexion_l", "knee_angle_l",
                                   "ankle_angle_l", "lumbar_extension"]
    assert not info["dependent"].any() and not info["locked"].any() and info["couplers"] == []
    assert len(info["muscles"]) == 18
    assert info["total_mass"] == pytest.approx(75.1646, abs=1e-3)
    assert list(info["u_index"]) != list(range(10))  # hip_flexion_l precedes knee_angle_r in U


def _zero_pose(info, names):
    q = np.zeros((1, len(names)))
    for j, n in enumerate(names):
        q[0, j] = info["default_value"][info["coordinates"].index(n)]
    return q


def test_id_static_gravity_gait2d(gait2d_model_path, g2_info):
    names = g2_info["coordinates"][::-1]  # any order is accepted
    q = _zero_pose(g2_info, names)
    out = bridge.call("inverse_dynamics", model=gait2d_model_path, coordinates=names, q=q,
                      qd=0 * q, qdd=0 * q)
    tau = dict(zip(names, out["tau"][0]))
    # holding the model up against gravity: pelvis_ty force = +m·g (OpenSim's sign), no tx force
    assert tau["pelvis_ty"] == pytest.approx(g2_info["total_mass"] * G, rel=1e-9)
    assert abs(tau["pelvis_tx"]) < 1e-9
    # pure accelerations: τ = M·q̈ with M's ty diagonal = total mass
    qdd = 0 * q
    qdd[0, names.index("pelvis_ty")] = 1.0
    out2 = bridge.call("inverse_dynamics", model=gait2d_model_path, coordinates=names, q=q,
                       qd=0 * q, qdd=qdd, mass_matrix=True)
    j = names.index("pelvis_ty")
    assert out2["tau"][0, j] - out["tau"][0, j] == pytest.approx(g2_info["total_mass"], rel=1e-9)
    assert out2["M"][0, j, j] == pytest.approx(g2_info["total_mass"], rel=1e-9)


@pytest.mark.parametrize("which", ["cp", "g2"])
def test_id_coordinate_mapping(which, cp_model_path, gait2d_model_path, cp_info, g2_info):
    """Perturbing one coordinate's acceleration changes τ by that column of M, in its own slot."""
    path, info = (cp_model_path, cp_info) if which == "cp" else (gait2d_model_path, g2_info)
    names = list(info["coordinates"])
    n = len(names)
    rng = np.random.default_rng(3)
    q = rng.uniform(-0.3, 0.3, n) + info["default_value"]
    qd = rng.normal(size=n)
    qdd = rng.normal(size=n)
    Q, QD, QDD = (np.tile(a, (n + 1, 1)) for a in (q, qd, qdd))
    QDD[1:] += np.eye(n)  # state i+1: unit extra acceleration of coordinate i
    out = bridge.call("inverse_dynamics", model=path, coordinates=names, q=Q, qd=QD, qdd=QDD,
                      mass_matrix=True)
    dtau = out["tau"][1:] - out["tau"][0]  # row i = M[:, i]
    M = out["M"][0]
    assert np.allclose(dtau.T, M, atol=1e-9 * np.abs(M).max())
    assert np.allclose(M, M.T, atol=1e-12 * np.abs(M).max())
    assert np.all(np.diag(M) > 0)
    for i in range(n):  # the largest response of a rotational DOF to its own q̈ is on the diagonal
        assert dtau[i, i] == pytest.approx(M[i, i])
    # permuting the coordinate order permutes the output
    perm = rng.permutation(n)
    out_p = bridge.call("inverse_dynamics", model=path, coordinates=[names[i] for i in perm],
                        q=Q[:1, perm], qd=QD[:1, perm], qdd=QDD[:1, perm])
    assert np.allclose(out_p["tau"][0], out["tau"][0, perm], atol=1e-10)


def test_id_errors(gait2d_model_path, g2_info):
    names = g2_info["coordinates"]
    q = np.zeros((2, len(names) - 1))
    with pytest.raises(bridge.BridgeError, match="missing"):
        bridge.call("inverse_dynamics", model=gait2d_model_path, coordinates=names[1:], q=q, qd=q, qdd=q)
    with pytest.raises(bridge.BridgeError, match="not in the model"):
        bridge.call("inverse_dynamics", model=gait2d_model_path, coordinates=names[:-1] + ["bogus"],
                    q=q, qd=q, qdd=q)


def test_point_kinematics_gait2d(gait2d_model_path, g2_info):
    names = g2_info["coordinates"]
    q = _zero_pose(g2_info, names)
    q2 = q.copy()
    q2[0, names.index("pelvis_tx")] = 0.25
    qd = np.zeros_like(q)
    qd[0, names.index("pelvis_tx")] = 1.3
    out = bridge.call("point_kinematics", model=gait2d_model_path, coordinates=names,
                      q=np.vstack([q, q2]), qd=np.vstack([qd, qd]), body="pelvis",
                      points=np.array([[0.0, 0.0, 0.0], [0.1, -0.2, 0.05]]))
    pos, vel = out["position"], out["velocity"]
    assert pos.shape == vel.shape == (2, 2, 3)
    assert pos[0, 0] == pytest.approx([0.0, 0.95, 0.0])
    assert pos[0, 1] == pytest.approx([0.1, 0.75, 0.05])
    assert pos[1] - pos[0] == pytest.approx(np.array([[0.25, 0, 0]] * 2))
    assert vel == pytest.approx(np.broadcast_to([1.3, 0, 0], (2, 2, 3)))


def test_coupled_coordinates_child(cp_model_path, cp_info):
    knees = np.deg2rad([[0.0, 5.0], [30.0, 60.0], [90.0, 110.0]])
    out = bridge.call("coupled_coordinates", model=cp_model_path,
                      coordinates=["knee_flex_r", "knee_flex_l"], q_independent=knees)
    allc = out["coordinates_all"]
    assert out["q"][:, allc.index("knee_flex_r")] == pytest.approx(knees[:, 0], abs=1e-8)
    assert out["q_dependent"].shape == (3, 8)
    assert np.abs(out["q_dependent"] - out["q_function"]).max() < 1e-6
    assert np.all(out["q_err"] < 1e-6)
    # the patella moves with the knee
    assert np.ptp(out["q_dependent"][:, out["dependent"].index("tib_pat_r_r3")]) > 0.1
