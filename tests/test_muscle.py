"""DeGroote 2016 muscle (spec §2.2): curve values, smoothness, tendon inverse, equilibrium, options."""

import casadi as ca
import numpy as np
import pytest

from predgait.errors import ConfigError
from predgait.physics import muscle as M

rng = np.random.default_rng(2)


def params(n=3):
    return M.MuscleParameters(tuple(f"m{i}" for i in range(n)), fmax=rng.uniform(200, 3000, n),
                              lopt=rng.uniform(0.04, 0.15, n), ltslack=rng.uniform(0.05, 0.35, n),
                              alpha0=rng.uniform(0, 0.4, n))


def test_curve_values_at_known_points():
    # f_L(1) is ~1 with the spec's Faparam (0.99943); exactly 1 with OpenSim's modified b11
    assert M.active_force_length(1.0) == pytest.approx(1.0, abs=1e-3)
    assert M.active_force_length(1.0, curves=M.OPENSIM_CURVES) == pytest.approx(1.0, abs=1e-12)
    # passive: 0 at 0.2, ~1 at 1.6 (spec text); Fpparam values from the spec
    assert M.passive_force_length(0.2) == pytest.approx(0.0, abs=1e-15)
    assert M.passive_force_length(1.6) == pytest.approx(1.0, abs=0.02)
    assert M.SPEC_CURVES.pe_offset - 1 == pytest.approx(-0.9951720500061686, rel=1e-15)
    assert M.SPEC_CURVES.pe_denominator == pytest.approx(53.598150033144236, rel=1e-15)
    # tendon: F̃T = 0 at l̃T ≈ 1.001376 (spec)
    assert M.tendon_length_from_force(0.0) == pytest.approx(1.001376, abs=1e-6)
    assert M.tendon_force_length(M.tendon_length_from_force(0.0)) == pytest.approx(0.0, abs=1e-14)
    # force-velocity: ~0 at -1, ~1 at 0, increasing. The spec's Fvparam misses (-1, 0) and (0, 1)
    # slightly (0.0108 and 1.0021); OpenSim re-fitted d1, d4 to pass through them exactly.
    v = np.linspace(-1, 1, 201)
    fv = M.force_velocity(v)
    assert np.all(np.diff(fv) > 0)
    assert 0 < fv[0] < 0.02 and M.force_velocity(0.0) == pytest.approx(1.0, abs=0.005)
    assert M.force_velocity(-1.0, M.OPENSIM_CURVES) == pytest.approx(0.0, abs=1e-12)
    assert M.force_velocity(0.0, M.OPENSIM_CURVES) == pytest.approx(1.0, abs=1e-12)


def test_tendon_inverse_round_trip_and_shift():
    F = np.linspace(0.0, 5.0, 101)
    for kT, curves in [(35.0, M.SPEC_CURVES), (20.0, M.SPEC_CURVES), (35.0, M.OPENSIM_CURVES)]:
        shift = M.tendon_shift(kT, curves)
        lT = M.tendon_length_from_force(F, kT, shift, curves)
        assert np.allclose(M.tendon_force_length(lT, kT, shift, curves), F, atol=1e-13)
        # getShift convention: same F̃T at l̃T = 1 as for kT = 35
        assert M.tendon_force_length(1.0, kT, shift, curves) == pytest.approx(
            M.tendon_force_length(1.0, 35.0, 0.0, curves), abs=1e-15)
    assert M.tendon_shift(35.0) == 0.0
    assert M.MuscleOptions(tendon_stiffness=20).shift == pytest.approx(M.tendon_shift(20.0))
    assert M.MuscleOptions(tendon_stiffness=20, tendon_shift=0.0).shift == 0.0


def test_width_scale_follows_opensim_definition():
    l = np.linspace(0.3, 1.8, 31)
    for s in (1.0, 1.5, 2.0):
        assert np.allclose(M.active_force_length(l, s), M.active_force_length((l - 1) / s + 1))
    # wider: more force away from the optimum, same peak position
    assert np.all(M.active_force_length(l[l < 0.9], 1.5) > M.active_force_length(l[l < 0.9]))


def test_curves_smooth_casadi_derivatives():
    x = ca.SX.sym("x")
    for expr, lo, hi in [(M.active_force_length(x, 1.5), 0.3, 1.8), (M.passive_force_length(x), 0.2, 1.8),
                         (M.force_velocity(x), -1.2, 1.2), (M.tendon_force_length(x), 0.99, 1.06),
                         (M.tendon_length_from_force(x), 0.0, 5.0)]:
        d1 = ca.Function("d", [x], [ca.jacobian(expr, x)])
        d2 = ca.Function("d2", [x], [ca.hessian(expr, x)[0]])
        g = np.linspace(lo, hi, 2001)
        v1 = np.asarray(d1(g.reshape(1, -1))).ravel()
        v2 = np.asarray(d2(g.reshape(1, -1))).ravel()
        assert np.all(np.isfinite(v1)) and np.all(np.isfinite(v2))
        # continuity of the first derivative: neighbouring differences bounded by |f''| * step
        step = g[1] - g[0]
        assert np.all(np.abs(np.diff(v1)) <= np.maximum(np.abs(v2[:-1]), np.abs(v2[1:])) * step * 1.5 + 1e-9)
        # analytic derivative agrees with central differences of the numpy curve
        f = ca.Function("f", [x], [expr])
        fd = (np.asarray(f(g[1:-1] + 1e-7)).ravel() - np.asarray(f(g[1:-1] - 1e-7)).ravel()) / 2e-7
        assert np.allclose(v1[1:-1], fd, rtol=1e-5, atol=1e-5)


def test_parameters_validation_names_field():
    p = params(2)
    with pytest.raises(ConfigError, match="MuscleParameters.lopt"):
        M.MuscleParameters(p.names, p.fmax, [0.1, -0.1], p.ltslack, p.alpha0)
    with pytest.raises(ConfigError, match="MuscleParameters.fmax.*finite"):
        M.MuscleParameters(p.names, [1.0, np.nan], p.lopt, p.ltslack, p.alpha0)
    with pytest.raises(ConfigError, match="MuscleParameters.ltslack.*one value per muscle"):
        M.MuscleParameters(p.names, p.fmax, p.lopt, [0.2], p.alpha0)
    with pytest.raises(ConfigError, match="MuscleParameters.alpha0"):
        M.MuscleParameters(p.names, p.fmax, p.lopt, p.ltslack, [0.1, 2.0])
    with pytest.raises(ConfigError, match="MuscleOptions.active_force_width_scale"):
        M.MuscleOptions(active_force_width_scale=0.5)
    with pytest.raises(ConfigError, match="MuscleOptions.tendon"):
        M.MuscleOptions(tendon="stiff")
    assert np.allclose(p.vmax, 10 * p.lopt)
    t = np.vstack([p.fmax, p.lopt, p.ltslack, p.alpha0, p.vmax])
    q = M.MuscleParameters.from_table(p.names, t)
    assert np.array_equal(q.fmax, p.fmax) and q.select(["m1"]).lopt[0] == p.lopt[1]


def test_muscle_mass_formula():
    # spec §2.2: m = FMo*lMo*1059.7/(sigma*1e6)
    assert M.muscle_mass(1000.0, 0.1, 0.6) == pytest.approx(1000 * 0.1 * 1059.7 / 0.6e6)


def test_equilibrium_relations_numpy_and_casadi_agree():
    p = params(4)
    n = len(p)
    a, FT, dFT = rng.uniform(0.05, 1, n), rng.uniform(0.05, 1.2, n), rng.uniform(-3, 3, n)
    lMT = p.ltslack * 1.02 + p.lopt * rng.uniform(0.8, 1.2, n)
    vMT = rng.uniform(-0.3, 0.3, n)
    st = M.hill_equilibrium(p, a, lMT, vMT, FT, dFT)
    # definitions of §2.2
    lT = M.tendon_length_from_force(FT)
    assert np.allclose(st.lM, np.sqrt((p.lopt * np.sin(p.alpha0)) ** 2 + (lMT - p.ltslack * lT) ** 2))
    assert np.allclose(st.vT, p.ltslack * dFT / (7 * np.exp(35 * (lT - 0.995))))
    assert np.allclose(st.vM_tilde, (vMT - st.vT) * st.cos_alpha / (10 * p.lopt))
    assert np.allclose(st.residual, (st.Fce_tilde + st.Fpe_tilde) * st.cos_alpha - FT)
    assert np.allclose(st.Fce_tilde, a * st.f_L * st.f_V + 0.01 * st.vM_tilde)
    assert np.allclose(st.FT, p.fmax * FT) and np.allclose(st.Fpass, p.fmax * st.Fpe_tilde)
    syms = [ca.SX.sym(s, n) for s in ("a", "l", "v", "F", "dF")]
    sst = M.hill_equilibrium(p, *syms)
    f = ca.Function("f", syms, [sst.residual, sst.lM_tilde, ca.jacobian(sst.residual, ca.vertcat(*syms))])
    r, lm, J = f(a, lMT, vMT, FT, dFT)
    assert np.allclose(np.asarray(r).ravel(), st.residual, atol=1e-13)
    assert np.allclose(np.asarray(lm).ravel(), st.lM_tilde)
    assert np.all(np.isfinite(np.asarray(J)))
    # residual is muscle-wise: the Jacobian wrt F̃T is diagonal
    JF = np.asarray(J)[:, 3 * n:4 * n]
    assert np.allclose(JF - np.diag(np.diag(JF)), 0)


def test_options_rigid_no_passive_damping():
    p = params(3)
    a, lMT, vMT = np.full(3, 0.4), p.ltslack + p.lopt, np.array([-0.1, 0.0, 0.2])
    rig = M.hill_equilibrium(p, a, lMT, vMT, options=M.MuscleOptions(tendon="rigid"))
    assert rig.residual is None
    assert np.allclose(rig.lM, np.sqrt((p.lopt * np.sin(p.alpha0)) ** 2 + p.lopt ** 2))
    assert np.allclose(rig.vM, vMT * rig.cos_alpha)
    assert np.allclose(rig.FT_tilde, (rig.Fce_tilde + rig.Fpe_tilde) * rig.cos_alpha)
    nop = M.hill_equilibrium(p, a, lMT, vMT, options=M.MuscleOptions(tendon="rigid", ignore_passive_fiber_force=True,
                                                                     fiber_damping=0.0))
    assert np.all(nop.Fpe_tilde == 0) and np.allclose(nop.Fce_tilde, a * nop.f_L * nop.f_V)
    x = ca.SX.sym("x", 3)
    e = M.hill_equilibrium(p, x, lMT, vMT, options=M.MuscleOptions(tendon="rigid")).FT_tilde
    assert e.shape == (3, 1)


def test_static_equilibrium_solves_residual():
    p = params(5)
    a = rng.uniform(0.01, 1, (5, 4))
    lMT = (p.ltslack * 1.01 + p.lopt * 1.0)[:, None] + rng.uniform(-0.01, 0.01, (5, 4))
    st = M.static_equilibrium(p, a, lMT)
    assert st.FT_tilde.shape == (5, 4)
    assert np.max(np.abs(st.residual)) < 1e-9
    assert np.all(st.FT_tilde > 0)


def test_mx_graph_and_single_muscle_scalars():
    p = params(2)
    syms = [ca.MX.sym(s, 2) for s in ("a", "l", "v", "F", "dF")]
    st = M.hill_equilibrium(p, *syms)
    f = ca.Function("f", syms, [st.residual, st.FT, st.Fce, st.Fpass])
    vals = (np.array([0.3, 0.6]), p.ltslack * 1.01 + p.lopt, np.array([0.1, -0.1]), np.array([0.3, 0.5]),
            np.array([1.0, -1.0]))
    ref = M.hill_equilibrium(p, *vals)
    for out, r in zip(f(*vals), (ref.residual, ref.FT, ref.Fce, ref.Fpass)):
        assert np.allclose(np.asarray(out).ravel(), r)
    one = p.select(["m0"])
    s1 = M.hill_equilibrium(one, 0.3, float(vals[1][0]), 0.1, 0.3, 1.0)
    assert np.allclose(s1.residual, ref.residual[0])
