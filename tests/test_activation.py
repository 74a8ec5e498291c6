"""Activation dynamics: Raasch bounds, excitation recovery, De Groote 2016 explicit model, trunk."""
import casadi as ca
import numpy as np
import pytest

from predgait.physics import activation as A

rng = np.random.default_rng(1)


def test_raasch_bounds_are_the_rates_at_e0_and_e1():
    a = rng.uniform(0, 1, 50)
    vmin, vmax = A.activation_rate_bounds(a)
    lo, up = A.raasch_activation_bounds(a, vmin)
    assert np.allclose(lo, 0.0)
    lo, up = A.raasch_activation_bounds(a, vmax)
    assert np.allclose(up, 1 / A.TAU_ACTIVATION)
    # the recovered excitation at the bounds is exactly 0 and 1
    assert np.allclose(A.excitation_from_activation_rate(a, vmax), 1.0)
    assert np.allclose(A.excitation_from_activation_rate(a, vmin), 0.0, atol=1e-15)


def test_bounds_imply_excitation_in_unit_interval():
    a = rng.uniform(0, 1, 2000)
    vmin, vmax = A.activation_rate_bounds(a)
    vA = vmin + rng.uniform(0, 1, a.size) * (vmax - vmin)
    lo, up = A.raasch_activation_bounds(a, vA)
    assert np.all(lo >= -1e-12) and np.all(up <= 1 / A.TAU_ACTIVATION + 1e-9)
    e = A.excitation_from_activation_rate(a, vA)
    assert np.all(e >= -1e-12) and np.all(e <= 1 + 1e-12)
    # outside the bounds the excitation leaves [0, 1]
    assert np.all(A.excitation_from_activation_rate(a, vmax + 1.0) > 1)
    assert np.all(A.excitation_from_activation_rate(a, vmin - 1.0) < 0)


def test_excitation_recovery_inverts_raasch_model_for_activation():
    # Raasch / De Groote 2009: vA = (e - a)*(e*c1 + c2); the spec's inversion recovers e for vA > 0
    c1 = 1 / A.TAU_ACTIVATION - 1 / A.TAU_DEACTIVATION
    c2 = 1 / A.TAU_DEACTIVATION
    a = rng.uniform(0, 1, 200)
    e = a + rng.uniform(0, 1, 200) * (1 - a)
    vA = (e - a) * (e * c1 + c2)
    assert np.allclose(A.excitation_from_activation_rate(a, vA), e, atol=1e-12)
    # vA <= 0 branch: e = tau_d*vA + a, continuous at 0
    assert np.allclose(A.excitation_from_activation_rate(a, 0 * a), a)
    assert np.allclose(A.excitation_from_activation_rate(a, -a / 0.12), a - 0.06 * a / 0.12)


def test_excitation_recovery_casadi_matches_numpy():
    a, v = ca.SX.sym("a", 3), ca.SX.sym("v", 3)
    f = ca.Function("f", [a, v], [A.excitation_from_activation_rate(a, v)])
    av, vv = np.array([0.1, 0.5, 0.9]), np.array([-2.0, 3.0, 0.5])
    assert np.allclose(np.asarray(f(av, vv)).ravel(), A.excitation_from_activation_rate(av, vv))


def test_degroote2016_dynamics():
    e, a = rng.uniform(0, 1, 100), rng.uniform(0, 1, 100)
    da = A.activation_dynamics_degroote2016(e, a)
    assert np.all(np.sign(da) == np.sign(e - a))
    # at e = a the rate is 0; for e >> a with b = 0.1 f ~ 0 => both time constants weigh 1/2
    assert np.allclose(A.activation_dynamics_degroote2016(a, a), 0)
    z = 0.5 + 1.5 * 0.2
    expected = (0.5 + 0.5 * np.tanh(0.1 * 0.6)) / (0.015 * z) + z * (0.5 - 0.5 * np.tanh(0.1 * 0.6)) / 0.06
    assert A.activation_dynamics_degroote2016(0.8, 0.2) == pytest.approx(expected * 0.6)
    x = ca.SX.sym("x", 2)
    J = ca.Function("J", [x], [ca.jacobian(A.activation_dynamics_degroote2016(x[0], x[1]), x)])
    assert np.all(np.isfinite(np.asarray(J([0.3, 0.7]))))


def test_trunk_dynamics():
    assert A.trunk_activation_dynamics(1.0, 0.3) == pytest.approx(0.7 / 0.035)
    assert A.trunk_activation_dynamics(-1.0, -1.0) == 0.0
