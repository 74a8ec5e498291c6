"""Passive joint torques (spec §2.4): inverted θ indexing, damping, mapping by coordinate name."""
import casadi as ca
import numpy as np
import pytest

from predgait.physics import passive as P

T = P.PASSIVE_TORQUE_TABLE


def test_table_values_from_spec():
    assert T["knee"] == P.PassiveJointParameters(-11.03, 11.33, 6.09, -33.94, -0.13, 2.4)
    assert T["hip_flexion"].theta1 == -0.6981 and T["hip_flexion"].theta2 == 1.81
    assert T["mtp"].theta2 == pytest.approx(np.deg2rad(65))
    assert len(T) == 10


def test_inverted_theta_indexing_and_signs():
    for name, p in T.items():
        # the k1 term uses the *upper* limit θ2, the k3 term the *lower* limit θ1
        assert P.passive_torque(p.theta2, 0.0, p) == pytest.approx(p.k1 + p.k3 * np.exp(p.k4 * (p.theta2 - p.theta1)))
        assert P.passive_torque(p.theta1, 0.0, p) == pytest.approx(p.k1 * np.exp(p.k2 * (p.theta1 - p.theta2)) + p.k3)
        # beyond the upper limit the torque pushes back (negative), below the lower limit positive
        assert P.passive_torque(p.theta2 + 0.3, 0.0, p) < 0 < P.passive_torque(p.theta1 - 0.3, 0.0, p), name
    # damping: -0.001 q̇
    p = T["ankle"]
    assert P.passive_torque(0.1, 2.0, p) - P.passive_torque(0.1, 0.0, p) == pytest.approx(-0.002)


def test_mapping_vector_form_left_right_same():
    coords = ["hip_flex_l", "hip_flex_r", "knee_flex_r", "ankle_flex_l", "subt_angle_r", "lumbar_pitch",
              "lumbar_roll", "lumbar_yaw", "hip_add_r", "hip_rot_l"]
    rng = np.random.default_rng(4)
    q, qd = rng.uniform(-1, 1, len(coords)), rng.uniform(-3, 3, len(coords))
    tau = P.passive_torques(q, qd, coords)
    for i, c in enumerate(coords):
        assert tau[i] == pytest.approx(P.passive_torque(q[i], qd[i], T[P.SUBJECT1_COORDINATE_JOINT_TYPES[c]]))
    # same parameters on both sides
    assert P.passive_torques(np.array([0.4, 0.4]), np.zeros(2), ["knee_flex_l", "knee_flex_r"]).tolist() == \
        [P.passive_torque(0.4, 0.0, T["knee"])] * 2
    # samples along a second axis
    Q = rng.uniform(-1, 1, (len(coords), 5))
    assert np.allclose(P.passive_torques(Q, 0 * Q, coords)[:, 2], P.passive_torques(Q[:, 2], 0 * Q[:, 2], coords))
    # casadi with gradient
    x, xd = ca.SX.sym("q", len(coords)), ca.SX.sym("qd", len(coords))
    e = P.passive_torques(x, xd, coords)
    f = ca.Function("f", [x, xd], [e, ca.jacobian(e, ca.vertcat(x, xd))])
    val, J = f(q, qd)
    assert np.allclose(np.asarray(val).ravel(), tau) and np.all(np.isfinite(np.asarray(J)))
    with pytest.raises(KeyError, match="knee_angle_r"):
        P.passive_torques(q[:1], qd[:1], ["knee_angle_r"])
    # a custom mapping for another model's names
    assert P.passive_torques(np.array([0.2]), np.zeros(1), ["knee_angle_r"], mapping={"knee_angle_r": "knee"})[0] == \
        pytest.approx(P.passive_torque(0.2, 0.0, T["knee"]))
