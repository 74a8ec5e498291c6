"""Bhargava 2004 smooth metabolics vs OpenSim 4.6 ``Bhargava2004SmoothedMuscleMetabolics``.

OpenSim is configured as close to the spec as it goes: use_smoothing (tanh, b = 10 for
velocity, power and heat rate), force-dependent shortening constant, no negative mechanical
work, basal 1.2 W/kg; the muscle ignores activation dynamics so excitation = activation (the
spec passes activation as excitation). Intended differences (docs/physics-vs-opensim.md):
1. maintenance length dependence: spec l̃M, OpenSim piecewise linear (equal on 0.5 <= l̃M <= 1);
2. heat floor smoothed per kg in the spec, in W in OpenSim (equal when the muscle mass is 1 kg);
3. work rate: spec uses Fce including fiber damping, OpenSim the active force only (the spec's
   work is lower by the damping power);
4. OpenSim adds 1e-16 m/s to the fiber velocity in the switches (below test tolerance).
``variant="opensim"`` of our function reproduces OpenSim everywhere.
"""
import numpy as np
import pytest

from predgait import bridge
from predgait.physics import metabolics as E
from predgait.physics.muscle import muscle_mass

pytestmark = [pytest.mark.opensim,
              pytest.mark.skipif(not bridge.available(), reason="opensim not importable by the bridge")]

FMO, LOPT, LTS, ALPHA0, FST, SIGMA_MPA, BODY = 1000.0, 0.1, 0.2, 0.1, 0.6, 0.6, 33.01394
RATES = ("activation", "maintenance", "shortening", "work")
OS_KEYS = ("activation_rate", "maintenance_rate", "shortening_rate", "work_rate")
_PROPS = dict(use_smoothing=True, smoothing_type="tanh", velocity_smoothing=10.0, power_smoothing=10.0,
              heat_rate_smoothing=10.0, use_force_dependent_shortening_prop_constant=True,
              include_negative_mechanical_work=False, forbid_negative_total_power=True,
              enforce_minimum_heat_rate_per_muscle=True, basal_coefficient=1.2, basal_exponent=1.0)


def _states(lm_lo, lm_hi, n=40, seed=0):
    rng = np.random.default_rng(seed)
    lm = rng.permutation(np.linspace(lm_lo, lm_hi, n))
    w = LOPT * np.sin(ALPHA0)
    lmt = LTS + np.sqrt((lm * LOPT) ** 2 - w ** 2)  # rigid tendon
    # include near-zero speeds (smooth switches active) and slow states near the heat floor
    vmt = np.concatenate([rng.uniform(-0.6, 0.6, n - 10), rng.uniform(-0.02, 0.02, 10)])
    act = np.concatenate([rng.uniform(0.02, 1.0, n - 10), rng.uniform(0.0, 0.02, 10)])
    return act, lmt, vmt


def _call(states, damping, mass=None):
    act, lmt, vmt = states
    mus = dict(max_isometric_force=FMO, optimal_fiber_length=LOPT, tendon_slack_length=LTS,
               pennation_angle_at_optimal=ALPHA0, max_contraction_velocity=10.0, fiber_damping=damping,
               ignore_tendon_compliance=True, ignore_activation_dynamics=True)
    met = dict(ratio_slow_twitch_fibers=FST, specific_tension=SIGMA_MPA * 1e6, muscle_mass=mass, properties=_PROPS)
    return bridge.call("bhargava_metabolics", muscle=mus, metabolics=met, activation=act, lmt=lmt, vmt=vmt,
                       body_mass=BODY)


def _ours(os, variant, spec_inputs=True):
    active, elastic, damp = os["active_fiber_force"], os["passive_elastic_force"], os["passive_damping_force"]
    Fce, Fpass = (active + damp, elastic) if spec_inputs else (active, elastic + damp)
    return E.bhargava2004_smooth(u=os["activation"], a=os["activation"], lM_tilde=os["norm_fiber_length"],
                                 vM=os["fiber_velocity"], Fce=Fce, Fpass=Fpass, f_L=os["active_fl"], fmax=FMO,
                                 muscle_mass=os["muscle_mass"], slow_twitch_fraction=FST, variant=variant)


def _close(a, b, rtol=1e-9, atol=1e-9):
    return np.allclose(a, b, rtol=rtol, atol=atol)


def test_muscle_mass_and_excitation_setup():
    os = _call(_states(0.6, 1.0), damping=0.01)
    assert os["muscle_mass"] == pytest.approx(muscle_mass(FMO, LOPT, SIGMA_MPA), rel=1e-14)
    assert np.array_equal(os["excitation"], os["activation"])
    assert os["system_mass"] == pytest.approx(BODY)


def test_spec_equals_opensim_where_they_coincide():
    # 0.5 <= l̃M <= 1, 1 kg muscle, no fiber damping: every rate identical
    os = _call(_states(0.52, 0.99), damping=0.0, mass=1.0)
    r = _ours(os, "spec")
    for ours, k in zip(RATES, OS_KEYS):
        assert _close(getattr(r, ours), os[k]), ours
    assert _close(r.total, os["muscle_rate"])
    assert _close(E.total_metabolic_rate(r.total[None, :], BODY), os["total_rate"])


def test_opensim_variant_reproduces_opensim_everywhere():
    os = _call(_states(0.35, 1.7, seed=1), damping=0.01)
    r = _ours(os, "opensim", spec_inputs=False)
    for ours, k in zip(RATES, OS_KEYS):
        assert _close(getattr(r, ours), os[k]), ours
    assert _close(r.total, os["muscle_rate"])


def test_documented_differences():
    os = _call(_states(0.35, 1.7, seed=1), damping=0.01)
    spec = _ours(os, "spec")
    lm = os["norm_fiber_length"]
    # 1. maintenance: ratio is l̃M / piecewise-linear(l̃M)
    pl = np.minimum(np.maximum(lm, 0.5), np.maximum(3 - 2 * lm, 0.0))
    inside = (lm >= 0.5) & (lm <= 1.0)
    ok = pl > 0
    assert _close(spec.maintenance[ok] * pl[ok], os["maintenance_rate"][ok] * lm[ok])
    assert _close(spec.maintenance[inside], os["maintenance_rate"][inside])
    assert np.max(np.abs(spec.maintenance[~inside] - os["maintenance_rate"][~inside])) > 1.0
    # 3. work: the spec counts the damping force (which opposes the motion) in the shortening
    #    work, so its work rate is lower by the damping power
    H = 0.5 + 0.5 * np.tanh(10 * os["fiber_velocity"])
    dW = -os["passive_damping_force"] * os["fiber_velocity"] * (1 - H)
    assert _close(spec.work - os["work_rate"], dW)
    assert np.min(dW) < -1e-3 and np.all(dW <= 1e-12)
    # 2. heat floor: with a 0.177 kg muscle, the spec's per-kg smoothing (tanh(10*(1 - q))) and
    #    OpenSim's per-W one (tanh(10*(m - heat))) agree only where both have saturated
    r_os = _ours(os, "opensim", spec_inputs=False)
    spec_os_inputs = _ours(os, "spec", spec_inputs=False)
    m = os["muscle_mass"]
    far = (r_os.heat > m + 2.0) & (r_os.heat > 3 * m) & inside
    assert _close(spec_os_inputs.heat[far], os["muscle_rate"][far] - os["work_rate"][far], rtol=1e-6)
    near = (r_os.heat < 1.2 * os["muscle_mass"]) & inside
    assert near.any()
    assert np.max(np.abs(spec_os_inputs.heat[near] - r_os.heat[near])) > 1e-4
