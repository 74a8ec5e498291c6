"""Smooth Hunt-Crossley sphere/half-space contact (spec §2.7): values, geometry, friction laws, AD."""
import math

import casadi as ca
import numpy as np
import pytest

from predgait.errors import ConfigError
from predgait.physics import contact as C

P = C.ContactParameters()
R = P.radius


def sig(x):
    return 0.5 + 0.5 * np.tanh(x)


def test_hertz_constant_and_static_normal_force():
    # spec: f_H ≈ 84 327.4 (δ² + 1e-5)^(3/4) with k = ½·stiffness^(2/3) = 5000
    k = 0.5 * P.stiffness ** (2 / 3)
    assert k == pytest.approx(5000.0)
    assert (4 / 3) * k * math.sqrt(R * k) == pytest.approx(84327.4, abs=0.05)
    for d in (0.001, 0.005, 0.01):
        F, p = C.contact_force([0.3, R - d, -0.1], np.zeros(3))
        fn = 84327.4 * (d ** 2 + 1e-5) ** 0.75 * sig(300 * d) * sig(50 * 2 / (3 * 2.0))
        assert F[1] == pytest.approx(fn, rel=1e-6)
        assert F[0] == 0 and F[2] == 0
        # p* is midway: lowest sphere point + δ/2 n
        assert np.allclose(p, [0.3, -d + d / 2, -0.1])


def test_hunt_crossley_damping_and_no_pull():
    d = 0.005
    f0 = C.contact_force([0, R - d, 0], [0, 0, 0])[0][1]
    fin = C.contact_force([0, R - d, 0], [0, -0.1, 0])[0][1]  # penetrating: δ̇ = 0.1
    assert fin == pytest.approx(f0 * (1 + 1.5 * 2.0 * 0.1), rel=1e-6)
    # separating faster than 2/(3c): the smooth switch removes the (negative) force
    fout = C.contact_force([0, R - d, 0], [0, 1.0, 0])[0][1]
    assert abs(fout) < 1e-6 * f0
    # far above the plane: essentially no force
    assert np.linalg.norm(C.contact_force([0, R + 0.05, 0], [0.3, 0, 0])[0]) < 1e-9


def test_friction_reference_law():
    d = 0.004
    for vt in (0.05, 0.15, 0.3, 1.0):
        v = np.array([vt * 0.6, -0.02, -vt * 0.8])
        F, _ = C.contact_force([0, R - d, 0], v)
        fn = F[1]
        vslip = math.sqrt(vt ** 2 + 1e-5)
        ff = fn * (0.8 * min(vslip / 0.2, 1.0) + 0.5 * vslip)  # μs = μd: spec's reduced form
        assert np.allclose(F[[0, 2]], -ff * np.array([0.6, -0.8]) * vt / vslip, rtol=1e-10)


def test_smooth_and_reference_friction_coincide_away_from_transition():
    sm = C.ContactParameters(friction_law="smooth")
    d = 0.004
    for vr in (0.2, 0.5, 1.5, 3.0, 1.0):
        vt = vr * 0.2
        v = [math.sqrt(max(vt ** 2 - 1e-5, 0.0)), 0.0, 0.0]
        Fr, Fs = C.contact_force([0, R - d, 0], v)[0], C.contact_force([0, R - d, 0], v, sm)[0]
        assert Fr[1] == Fs[1]  # the normal force does not depend on the friction law
        bound = abs(1 - vr) * math.exp(-2 * sm.friction_smoothing * abs(vr - 1)) * 0.8 * Fr[1]
        assert abs(Fr[0] - Fs[0]) <= bound + 1e-9
    # near the transition they differ (the reference has a kink there, the smooth law does not)
    v = [0.95 * 0.2, 0.0, 0.0]
    Fr, Fs = C.contact_force([0, R - d, 0], v)[0], C.contact_force([0, R - d, 0], v, sm)[0]
    assert abs(Fr[0] - Fs[0]) > 1e-3 * Fr[1]


def test_smooth_law_has_continuous_gradient_reference_does_not():
    x = ca.SX.sym("x")
    for law, continuous in (("smooth", True), ("reference", False)):
        F, _ = C.contact_force(ca.vertcat(0, R - 0.004, 0), ca.vertcat(x, 0, 0), C.ContactParameters(friction_law=law))
        g = ca.Function("g", [x], [ca.jacobian(F[0], x)])
        vt = math.sqrt(0.2 ** 2 - 1e-5)  # v_slip = v_t exactly
        jump = float(g(vt + 1e-7)) - float(g(vt - 1e-7))
        assert (abs(jump) < 1.0) == continuous


def test_casadi_and_numpy_agree_and_jacobian_finite():
    c, v = ca.SX.sym("c", 3), ca.SX.sym("v", 3)
    F, p = C.contact_force(c, v)
    f = ca.Function("f", [c, v], [F, p, ca.jacobian(F, ca.vertcat(c, v))])
    cv, vv = np.array([0.1, R - 0.003, 0.05]), np.array([0.2, -0.05, 0.1])
    Fc, pc, J = f(cv, vv)
    Fn, pn = C.contact_force(cv, vv)
    assert np.allclose(np.asarray(Fc).ravel(), Fn) and np.allclose(np.asarray(pc).ravel(), pn)
    assert np.all(np.isfinite(np.asarray(J)))


def test_callable_velocity_and_tilted_plane_rotation_invariance():
    omega, vO, O = np.array([0.3, -1.0, 2.0]), np.array([0.4, -0.1, 0.2]), np.array([0.0, 0.05, 0.0])
    c = np.array([0.1, R - 0.004, 0.02])
    F1, p1 = C.contact_force(c, lambda p: vO + np.cross(omega, p - O))
    p_star, _ = C.contact_point(c)
    F2, _ = C.contact_force(c, vO + np.cross(omega, p_star - O))
    assert np.allclose(F1, F2) and np.allclose(p1, p_star)
    # rotate the whole scene: plane normal, positions, velocities -> force rotates the same way
    th = 0.4
    Rz = np.array([[math.cos(th), -math.sin(th), 0], [math.sin(th), math.cos(th), 0], [0, 0, 1]])
    tilted = C.ContactParameters(normal=tuple(Rz @ np.array([0.0, 1.0, 0.0])), offset=0.0)
    F3, p3 = C.contact_force(Rz @ c, lambda p: Rz @ vO + np.cross(Rz @ omega, p - Rz @ O), tilted)
    assert np.allclose(F3, Rz @ F1, rtol=1e-10) and np.allclose(p3, Rz @ p1)


def test_parameter_validation():
    with pytest.raises(ConfigError, match="ContactParameters.radius"):
        C.ContactParameters(radius=-1.0)
    with pytest.raises(ConfigError, match="ContactParameters.normal"):
        C.ContactParameters(normal=(0.0, 2.0, 0.0))
    with pytest.raises(ConfigError, match="ContactParameters.friction_law"):
        C.ContactParameters(friction_law="coulomb")
