"""Contact force vs OpenSim 4.6 ``SmoothSphereHalfSpaceForce`` (Simbody 3.9) on a free body.

OpenSim 4.6's element computes the *reference* friction law, ``min(v_r, 1)`` included (Simbody's
``SmoothSphereHalfSpaceForceImpl::calcForce``), so ``friction_law="reference"`` must match it to
round-off everywhere. ``friction_law="smooth"`` matches it for slip speeds away from v_t and
differs near v_slip = v_t (documented in docs/physics-vs-opensim.md).
"""
import numpy as np
import pytest

from predgait import bridge
from predgait.physics import contact as C

pytestmark = [pytest.mark.opensim,
              pytest.mark.skipif(not bridge.available(), reason="opensim not importable by the bridge")]

LOC = np.array([0.1, -0.02, 0.01])  # sphere centre in the body (m)
DEPTHS = np.array([-0.004, 0.0, 0.0005, 0.002, 0.005, 0.01, 0.003, 0.006])


def _os_props(p: C.ContactParameters) -> dict:
    return dict(stiffness=p.stiffness, dissipation=p.dissipation, static_friction=p.static_friction,
                dynamic_friction=p.dynamic_friction, viscous_friction=p.viscous_friction,
                transition_velocity=p.transition_velocity, constant_contact_force=p.constant_contact_force,
                hertz_smoothing=p.hertz_smoothing, hunt_crossley_smoothing=p.hunt_crossley_smoothing)


def _run(p: C.ContactParameters, seed: int, speed_scale: float):
    rng = np.random.default_rng(seed)
    n = len(DEPTHS)
    q = np.column_stack([rng.uniform(-0.3, 0.3, (n, 3)), rng.uniform(-0.5, 0.5, n), np.zeros(n),
                         rng.uniform(-0.5, 0.5, n)])
    u = np.column_stack([rng.uniform(-2, 2, (n, 3)), speed_scale * rng.uniform(-1, 1, (n, 3))])
    u[:, 4] = rng.uniform(-0.3, 0.2, n)  # vertical speed: mostly penetrating
    os = bridge.call("smooth_sphere_contact", contact=_os_props(p), radius=p.radius, sphere_location=LOC, q=q, u=u,
                     centre_height=p.radius - DEPTHS)
    ours_F, ours_T, vslip = [], [], []
    for c, O, w, v in zip(os["centre"], os["origin"], os["omega"], os["velocity"]):
        F, ps = C.contact_force(c, lambda x: v + np.cross(w, x - O), p)
        ours_F.append(F)
        ours_T.append(np.cross(ps - O, F))
        pv = v + np.cross(w, ps - O)
        vslip.append(np.hypot(pv[0], pv[2]))
    return os, np.array(ours_F), np.array(ours_T), np.array(vslip)


@pytest.mark.parametrize("params", [C.ContactParameters(),
                                    C.ContactParameters(static_friction=0.9, dynamic_friction=0.6,
                                                        viscous_friction=0.2, dissipation=1.0, radius=0.02)],
                         ids=["spec", "stribeck"])
@pytest.mark.parametrize("speed_scale", [0.05, 1.0], ids=["slow-slip", "fast-slip"])
def test_reference_law_matches_opensim(params, speed_scale):
    os, F, T, vslip = _run(params, seed=11, speed_scale=speed_scale)
    assert np.all(np.abs(os["centre"][:, 1] - (params.radius - DEPTHS)) < 1e-12)
    scale = np.max(np.abs(os["force"]))
    assert scale > 10.0  # real contact forces were exercised
    assert np.allclose(F, os["force"], rtol=1e-10, atol=1e-9 * scale)
    assert np.allclose(T, os["torque"], rtol=1e-10, atol=1e-9 * scale)
    if speed_scale < 0.1:
        assert np.any((vslip < params.transition_velocity) & (DEPTHS > 0))  # the min(v_r, 1) < 1 branch
    else:
        assert np.any((vslip > params.transition_velocity) & (DEPTHS > 0))


def test_smooth_law_vs_opensim():
    p = C.ContactParameters(friction_law="smooth")
    for scale in (0.05, 1.0):
        os, F, _, vslip = _run(p, seed=11, speed_scale=scale)
        vr = np.sqrt(vslip ** 2 + p.constant_contact_force) / p.transition_velocity
        far = np.abs(vr - 1) > 0.5
        # normal components coincide exactly; tangential ones where v_slip is far from v_t
        assert np.allclose(F[:, 1], os["force"][:, 1], rtol=1e-10, atol=1e-9)
        assert np.allclose(F[far], os["force"][far], rtol=1e-7, atol=1e-7)
    # a state right below the transition: the smooth law gives more friction than OpenSim's min()
    os, F, _, vslip = _run(C.ContactParameters(), seed=11, speed_scale=0.05)
    c, O, w, v = os["centre"][4], os["origin"][4], os["omega"][4], os["velocity"][4]
    p_star, _ = C.contact_point(c)
    vv = v + np.cross(w, p_star - O)
    target = 0.95 * p.transition_velocity
    vv[[0, 2]] *= target / np.hypot(vv[0], vv[2])
    Fr, _ = C.contact_force(c, vv)
    Fs, _ = C.contact_force(c, vv, p)
    assert np.linalg.norm(Fs[[0, 2]]) > np.linalg.norm(Fr[[0, 2]]) * (1 + 1e-3)
