"""Spindle feedback dynamics of the spasticity variant (spec §1.14)."""
import casadi as ca
import numpy as np
import pytest

from predgait.errors import ConfigError
from predgait.physics import spasticity as S

P = S.SUBJECT1_SPASTICITY


def test_parameters_from_spec_and_mirroring():
    assert P.muscles == ("bi_fem_lh", "semimem", "semiten", "gas_med", "gas_lat")
    assert P.g_force[0] == 0.3335317015 and P.theta_force[3] == 0.0292421025 and P.g_force_rate[4] == 0.0318570276
    assert np.all(P.theta_force_rate == 0) and P.tau == 0.03 and P.b == 100
    m = P.mirrored()
    assert m.muscles[:5] == tuple(f"{x}_l" for x in P.muscles) and m.muscles[5:] == tuple(f"{x}_r" for x in P.muscles)
    assert np.array_equal(m.g_force[:5], m.g_force[5:])
    with pytest.raises(ConfigError, match="SpasticityParameters.g_force"):
        S.SpasticityParameters(("a",), [1.0, 2.0], [1.0], [0.0])


def test_dynamics_values():
    a = np.full(5, 0.1)
    # far above threshold: sigma -> 1, da/dt = (-a + g s)/tau; far below: -> -a/tau
    s = P.theta_force + 0.5
    assert np.allclose(S.force_feedback_dynamics(a, s, P), (-a + P.g_force * s) / 0.03, rtol=1e-12)
    s = P.theta_force - 0.5
    assert np.allclose(S.force_feedback_dynamics(a, s, P), -a / 0.03, rtol=1e-12)
    # at the threshold sigma = 1/2
    s = P.theta_force
    assert np.allclose(S.force_feedback_dynamics(a, s, P), (-a + 0.5 * P.g_force * s) / 0.03)
    # force-rate feedback: threshold 0, negative rates give no feedback
    assert np.allclose(S.force_rate_feedback_dynamics(a, -np.ones(5), P), -a / 0.03)
    assert np.allclose(S.total_activation(0.2, 0.1, 0.05), 0.35)


def test_casadi_gradient():
    a, s = ca.SX.sym("a", 5), ca.SX.sym("s", 5)
    e = S.force_feedback_dynamics(a, s, P)
    f = ca.Function("f", [a, s], [e, ca.jacobian(e, ca.vertcat(a, s))])
    v, J = f(np.full(5, 0.1), P.theta_force)
    assert np.allclose(np.asarray(v).ravel(), S.force_feedback_dynamics(np.full(5, 0.1), P.theta_force, P))
    assert np.all(np.isfinite(np.asarray(J)))
