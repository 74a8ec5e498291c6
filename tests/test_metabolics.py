"""Smooth Bhargava 2004 metabolics (spec §2.6): tables, limiting cases, non-negativity, gradients."""
import casadi as ca
import numpy as np
import pytest

from predgait.physics import metabolics as E
from predgait.physics.muscle import muscle_mass

MUSCLES43 = ("glut_max1 glut_max2 glut_max3 glut_med1 glut_med2 glut_med3 glut_min1 glut_min2 glut_min3 add_long "
             "add_brev add_mag1 add_mag2 add_mag3 pectineus iliacus psoas quad_fem gemellus piri TFL gracilis semimem "
             "semiten bi_fem_lh bi_fem_sh sartorius rectus_fem vas_med vas_int vas_lat gas_med gas_lat soleus tib_post "
             "tib_ant ext_dig ext_hal flex_dig flex_hal per_brev per_long per_tert").split()
rng = np.random.default_rng(3)


def test_tables_cover_the_43_muscles_on_both_sides():
    names = [f"{m}_{s}" for s in "lr" for m in MUSCLES43]
    fst, sig = E.slow_twitch_fractions(names), E.specific_tensions(names)
    assert fst.shape == sig.shape == (86,)
    assert set(E.SLOW_TWITCH_FRACTION) == set(E.SPECIFIC_TENSION_MPA) == set(MUSCLES43)
    assert E.slow_twitch_fractions(["soleus_r"])[0] == 0.803 and E.specific_tensions(["psoas_l"])[0] == 1.5041
    assert np.array_equal(fst[:43], fst[43:])
    with pytest.raises(KeyError, match="pat_lig"):
        E.slow_twitch_fractions(["pat_lig_r"])


def _random_state(n=400, b=10.0):
    fmax, lopt = rng.uniform(100, 3000, n), rng.uniform(0.03, 0.15, n)
    mass = muscle_mass(fmax, lopt, rng.uniform(0.5, 1.5, n))
    a = rng.uniform(0, 1, n)
    lM = rng.uniform(0.4, 1.6, n)
    fl = rng.uniform(0, 1, n)
    vM = rng.uniform(-1, 1, n) * lopt * 10
    Fce = a * fl * fmax * rng.uniform(0, 1.7, n)
    Fpass = rng.uniform(0, 1, n) * fmax * (lM > 1)
    return dict(u=a, a=a, lM_tilde=lM, vM=vM, Fce=Fce, Fpass=Fpass, f_L=fl, fmax=fmax, muscle_mass=mass,
                slow_twitch_fraction=rng.uniform(0.4, 0.8, n), b=b)


def test_non_negativity_and_heat_floor():
    s = _random_state()
    r = E.bhargava2004_smooth(**s)
    m = s["muscle_mass"]
    # The smooth clamp makes heat + work = E0*sigma(b*E0) (sigma(y) = (1 + tanh y)/2), a smooth
    # max(E0, 0) that dips to min_y y*sigma(y)/b = -0.0139 W; the smooth floor q -> q + (1-q)*sigma(b(1-q))
    # stays >= 1 - 0.0139 W/kg and lowers heat above the floor by <= 0.0139 W/kg.
    assert np.all(r.heat >= (1 - 0.014) * m)
    assert np.all(r.total >= -0.014 * (1 + m))
    assert np.all(r.activation >= 0) and np.all(r.maintenance >= 0)


def test_limiting_cases():
    base = dict(fmax=1000.0, muscle_mass=0.5, slow_twitch_fraction=0.5)
    # rest: no excitation, no motion -> only the 1 W/kg floor (smooth: sigma(b*1))
    r = E.bhargava2004_smooth(0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, **base)
    assert r.activation == 0 and r.maintenance == 0 and r.work == 0
    assert r.heat == pytest.approx(0.5 * (0.5 + 0.5 * np.tanh(10.0)))
    # full excitation (u = 1): st = f_st, ft = 1 - f_st
    r = E.bhargava2004_smooth(1.0, 1.0, 0.8, 0.0, 500.0, 0.0, 1.0, **base)
    assert r.activation == pytest.approx(0.5 * (40 * 0.5 + 133 * 0.5))
    assert r.maintenance == pytest.approx(0.5 * 0.8 * (74 * 0.5 + 111 * 0.5))  # l̃M itself as length dependence
    # fast shortening: work = -Fce*v, alpha = 0.16 Fiso + 0.18 Ftot
    r = E.bhargava2004_smooth(1.0, 1.0, 1.0, -2.0, 400.0, 50.0, 0.9, **base)
    assert r.work == pytest.approx(400.0 * 2.0, rel=1e-12)
    assert r.shortening == pytest.approx((0.16 * 900 + 0.18 * 450) * 2.0, rel=1e-12)
    # fast lengthening: no work counted, alpha = 0.157 Ftot, shortening heat negative
    r = E.bhargava2004_smooth(1.0, 1.0, 1.0, 2.0, 400.0, 50.0, 0.9, **dict(base, muscle_mass=5.0))
    assert abs(r.work) < 1e-6 * 400
    assert r.shortening == pytest.approx(-0.157 * 450 * 2.0, rel=1e-12)  # A + M > -S: no clamp
    # ... and with a light muscle the total-power clamp raises the shortening heat to ~ -(A + M)
    r = E.bhargava2004_smooth(1.0, 1.0, 1.0, 2.0, 400.0, 50.0, 0.9, **base)
    assert r.shortening == pytest.approx(-(r.activation + r.maintenance), rel=1e-9)


def test_total_with_basal():
    e = np.array([[1.0, 2.0], [3.0, 4.0]])
    assert np.allclose(E.total_metabolic_rate(e, 33.01394), 1.2 * 33.01394 + np.array([4.0, 6.0]))


def test_casadi_matches_numpy_and_gradient_is_finite():
    s = _random_state(6)
    n = 6
    syms = {k: ca.SX.sym(k, n) for k in ("u", "a", "lM_tilde", "vM", "Fce", "Fpass", "f_L")}
    args = {k: s[k] for k in ("fmax", "muscle_mass", "slow_twitch_fraction")}
    for variant in ("spec", "opensim"):
        r = E.bhargava2004_smooth(**syms, **args, variant=variant)
        x = ca.vertcat(*syms.values())
        f = ca.Function("f", list(syms.values()), [r.total, ca.jacobian(r.total, x)])
        tot, J = f(*[s[k] for k in syms])
        ref = E.bhargava2004_smooth(**{k: s[k] for k in syms}, **args, variant=variant).total
        assert np.allclose(np.asarray(tot).ravel(), ref)
        assert np.all(np.isfinite(np.asarray(J)))
