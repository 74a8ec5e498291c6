"""DeGroote 2016 curves and equilibrium vs OpenSim 4.6 ``DeGrooteFregly2016Muscle`` (through the bridge).

Where the constants coincide we test equality; where the spec's differ from OpenSim's we test
the documented difference (docs/physics-vs-opensim.md):
- active f_L: rows 2-3 identical, b11 = 0.81448 (spec) vs 0.81507 (OpenSim, forced f_L(1) = 1);
- passive: same numerator, denominator e^4 - 1 (spec) vs e^4 - exp(-16/3) (OpenSim);
- f_V: all four constants differ (OpenSim re-fitted d1, d4 to pass (-1, 0) and (0, 1));
- tendon: c2 = 0.995, c3 = 0.25 (spec) vs c2 = 1, c3 = 0.2 (OpenSim); kT = 35 is OpenSim's
  tendon_strain_at_one_norm_force = ln(6)/35.
"""
import math

import casadi as ca
import numpy as np
import pytest

from predgait import bridge
from predgait.physics import muscle as M

pytestmark = [pytest.mark.opensim,
              pytest.mark.skipif(not bridge.available(), reason="opensim not importable by the bridge")]

STRAIN_KT35 = math.log(6.0) / 35.0  # OpenSim kT = ln((1 + c3)/c1)/strain = 35
L = np.linspace(0.2, 1.8, 161)
V = np.linspace(-1.0, 1.0, 101)
LT = np.linspace(0.98, 1.06, 81)
FT = np.linspace(0.0, 5.0, 51)


def _os_muscle(**kw):
    base = dict(max_isometric_force=1000.0, optimal_fiber_length=0.1, tendon_slack_length=0.25,
                pennation_angle_at_optimal=0.1, max_contraction_velocity=10.0,
                tendon_strain_at_one_norm_force=STRAIN_KT35, fiber_damping=0.01)
    base.update(kw)
    return base


@pytest.fixture(scope="module")
def curves():
    return {w: bridge.call("degroote_curves", muscle=_os_muscle(active_force_width_scale=w), fl_lengths=L,
                           fv_velocities=V, tendon_lengths=LT, tendon_forces=FT) for w in (1.0, 1.5)}


def test_active_force_length(curves):
    for w, os in curves.items():
        assert np.allclose(M.active_force_length(L, w, M.OPENSIM_CURVES), os["fl"], rtol=0, atol=1e-13)
        x = ca.SX.sym("x")
        d = ca.Function("d", [x], [ca.jacobian(M.active_force_length(x, w, M.OPENSIM_CURVES), x)])
        assert np.allclose(np.asarray(d(L.reshape(1, -1))).ravel(), os["fl_deriv"], atol=1e-11)
        # spec vs OpenSim: only b11 differs -> difference is (b11_os - b11_spec) * first Gaussian
        b1, b2, b3, b4 = M.SPEC_CURVES.fl[0]
        g1 = M.active_force_length(L, w, M.CurveConstants(fl=((1.0, b2, b3, b4),), **_rest()))
        diff = os["fl"] - M.active_force_length(L, w)
        assert np.allclose(diff, (M.OPENSIM_CURVES.fl[0][0] - b1) * g1, atol=1e-13)
        assert 5e-4 < np.max(np.abs(diff)) < 6e-4


def _rest():
    c = M.SPEC_CURVES
    return dict(fv=c.fv, kpe=c.kpe, e0=c.e0, pe_offset=c.pe_offset, pe_denominator=c.pe_denominator,
                c1=c.c1, c2=c.c2, c3=c.c3)


def test_passive_force_length(curves):
    os = curves[1.0]["fpe"]
    assert np.allclose(M.passive_force_length(L, M.OPENSIM_CURVES), os, rtol=1e-13, atol=1e-15)
    ratio = (math.exp(4) - 1) / (math.exp(4) - math.exp(4 * (0.2 - 1) / 0.6))
    assert np.allclose(os, M.passive_force_length(L) * ratio, rtol=1e-13, atol=1e-15)
    # the spec curve is (e^4 - e^(-16/3))/(e^4 - 1) - 1 = 1.86 % larger everywhere (F̃pe(1.6) = 1.0186)
    assert 0.018 < 1 / ratio - 1 < 0.019


def test_force_velocity(curves):
    os = curves[1.0]["fv"]
    assert np.allclose(M.force_velocity(V, M.OPENSIM_CURVES), os, atol=1e-13)
    diff = M.force_velocity(V) - os
    # documented: spec - OpenSim ranges from -0.005 to +0.011 on [-1, 1] (largest at v = -1), 0.0021 at 0
    assert np.max(np.abs(diff)) == pytest.approx(abs(diff[0]), rel=1e-6)
    assert 0.010 < diff[0] < 0.012 and 0.001 < diff[50] < 0.003


def test_tendon_curves(curves):
    os = curves[1.0]
    assert np.allclose(M.tendon_force_length(LT, 35.0, 0.0, M.OPENSIM_CURVES), os["ft"], atol=1e-12)
    assert np.allclose(M.tendon_length_from_force(FT, 35.0, 0.0, M.OPENSIM_CURVES), os["lt_inv"], atol=1e-14)
    # spec - OpenSim = 0.2*(e^0.175 - 1)*exp(35(l - 1)) - 0.05 (same kT, shifted constants)
    diff = M.tendon_force_length(LT) - os["ft"]
    assert np.allclose(diff, 0.2 * (math.exp(0.175) - 1) * np.exp(35 * (LT - 1)) - 0.05, atol=1e-12)


MUSCLES = [dict(max_isometric_force=f, optimal_fiber_length=lo, tendon_slack_length=lt,
                pennation_angle_at_optimal=al) for f, lo, lt, al in
           [(1000.0, 0.10, 0.25, 0.10), (3500.0, 0.05, 0.30, 0.40), (400.0, 0.15, 0.05, 0.0),
            (1500.0, 0.08, 0.40, 0.25)]]
ACT = np.array([0.01, 0.2, 0.5, 1.0, 0.7, 0.05])
STRETCH = np.array([0.9, 1.0, 1.1, 1.2, 0.8, 1.35])  # lMT = ltslack*1.01 + stretch*lopt


@pytest.fixture(scope="module")
def equilibria():
    rng = np.random.default_rng(7)
    calls, inputs = [], []
    for m in MUSCLES:
        lmt = m["tendon_slack_length"] * 1.01 + STRETCH * m["optimal_fiber_length"]
        res_in = np.column_stack([m["tendon_slack_length"] * 1.01 + rng.uniform(0.7, 1.3, 20) * m["optimal_fiber_length"],
                                  rng.uniform(-0.5, 0.5, 20), rng.uniform(0.01, 1, 20),
                                  rng.uniform(0.0, 1.5, 20), rng.uniform(-5, 5, 20)])
        calls.append({"method": "degroote_equilibrium",
                      "params": dict(muscle=_os_muscle(**m), activation=ACT, lmt=lmt, residual_inputs=res_in)})
        inputs.append((lmt, res_in))
    return list(zip(MUSCLES, inputs, bridge.call_many(calls)))


def _params(m):
    return M.MuscleParameters(("m",), [m["max_isometric_force"]], [m["optimal_fiber_length"]],
                              [m["tendon_slack_length"]], [m["pennation_angle_at_optimal"]])


def test_equilibrium_residual_matches_opensim_with_opensim_curves(equilibria):
    opts = M.MuscleOptions(curves=M.OPENSIM_CURVES)
    for m, (_, rin), os in equilibria:
        p = _params(m)
        st = M.hill_equilibrium(p, rin[:, 2], rin[:, 0], rin[:, 1], rin[:, 3], rin[:, 4], opts)
        # OpenSim 4.6's calcEquilibriumResidual is normalized, F̃T - (F̃ce + F̃pe) cos α: minus ours
        assert np.allclose(-st.residual, os["residual"], rtol=1e-10, atol=1e-12)


def test_static_equilibrium_matches_opensim(equilibria):
    for m, (lmt, _), os in equilibria:
        p = _params(m)
        ours = M.static_equilibrium(p, ACT, lmt, options=M.MuscleOptions(curves=M.OPENSIM_CURVES))
        assert np.allclose(ours.FT_tilde, os["norm_tendon_force"], atol=1e-8)
        assert np.allclose(ours.lM, os["fiber_length"], atol=1e-9)
        # The spec's constants shift the equilibrium (documented): mostly through the tendon curve,
        # whose inverse differs by ln((F+0.25)/(F+0.2))/35 - 0.005, i.e. |Δl̃T| <= 0.005, so the
        # fiber length moves by about <= 0.005*ltslack (+ a little from f_L, f_PE); F̃T by < 0.02.
        spec = M.static_equilibrium(p, ACT, lmt)
        dlm = np.abs(spec.lM - os["fiber_length"])
        assert np.max(dlm) < 0.005 * m["tendon_slack_length"] + 0.005 * m["optimal_fiber_length"]
        assert np.max(dlm) > 1e-5  # the difference is real, not a test artefact
        assert np.max(np.abs(spec.FT_tilde - os["norm_tendon_force"])) < 0.02
