"""OpenSim Function types of predgait.osim.functions: knots, smoothness, CasADi == numpy, OpenSim."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from predgait import bridge
from predgait.osim import functions as fn

# right knee translation splines of subject1_MRI.osim (x: knee_flex_r, rad; y: m)
KNEE_X = [0, 0.174533, 0.349066, 0.698132, 1.0472, 1.39626, 1.74533, 2.0944]
KNEE_TX = [1e-07, 0.0006236, 0.0012326, 0.0021374, 0.0027116, 0.0027145, 0.0020417, 0.0005946]
KNEE_TY = [-0.394719, -0.395061, -0.395631, -0.397383, -0.399928, -0.403769, -0.407923, -0.409881]
# non-uniform knots (gait10dof18musc knee_r translation1)
G_X = [-2.0944, -1.74533, -1.39626, -1.0472, -0.698132, -0.349066, -0.174533, 0.197344, 0.337395,
       0.490178, 1.52146, 2.0944]
G_Y = [-0.0032, 0.00179, 0.00411, 0.0041, 0.00212, -0.001, -0.0031, -0.005227, -0.005435, -0.005574,
       -0.005435, -0.00525]
SPLINES = [(KNEE_X, KNEE_TX), (KNEE_X, KNEE_TY), (G_X, G_Y), ([0, 1, 3], [1, -1, 2]), ([0, 2], [1, 3]),
           ([0, 1, 2, 4], [0, 1, 0.5, 2])]


def _probe_points(x):
    x = np.asarray(x)
    inner = np.linspace(x[0], x[-1], 157)
    return np.concatenate([x[0] - np.array([0.5, 0.1]), inner, x[-1] + np.array([0.1, 0.5]), x])


@pytest.mark.parametrize("x,y", SPLINES)
@pytest.mark.parametrize("cls", [fn.SimmSpline, fn.NaturalCubicSpline])
def test_spline_interpolates_knots(cls, x, y):
    f = cls(x, y)
    assert np.max(np.abs(f(np.array(x)) - np.array(y))) <= 1e-15
    assert f(x[0]) == y[0] and f(x[-1]) == y[-1]
    assert isinstance(f(0.3), float)


@pytest.mark.parametrize("x,y", SPLINES)
def test_spline_c2_at_interior_knots_and_c1_at_ends(x, y):
    """The piece left of each knot meets the piece right of it (or the end values) in y, y', y''."""
    f = fn.SimmSpline(x, y)
    b, c, d = f.coefficients
    for k in range(1, len(x)):
        h = x[k] - x[k - 1]
        val = y[k - 1] + h * (b[k - 1] + h * (c[k - 1] + h * d[k - 1]))
        slope = b[k - 1] + h * (2 * c[k - 1] + 3 * h * d[k - 1])
        curv = 2 * c[k - 1] + 6 * h * d[k - 1]
        assert val == pytest.approx(y[k], abs=1e-14)
        assert slope == pytest.approx(b[k], abs=1e-12)  # b[-1] is the extrapolation slope
        assert curv == pytest.approx(2 * c[k], abs=1e-10)
    eps = 1e-6  # and numerically across every knot
    for xk in x:
        assert abs(f.derivative(xk + eps) - f.derivative(xk - eps)) < 1e-4


@pytest.mark.parametrize("x,y", SPLINES)
def test_spline_extrapolates_linearly_with_end_slope(x, y):
    f = fn.SimmSpline(x, y)
    b, _, _ = f.coefficients
    for t in (x[0] - 0.3, x[0] - 2.0):
        assert f(t) == pytest.approx(y[0] + (t - x[0]) * b[0], abs=1e-15)
    for t in (x[-1] + 0.3, x[-1] + 2.0):
        assert f(t) == pytest.approx(y[-1] + (t - x[-1]) * b[-1], abs=1e-15)
    # the end slopes equal the cubic pieces' slopes at the ends
    assert f.derivative(x[0] + 1e-9) == pytest.approx(b[0], abs=1e-7)
    assert f.derivative(x[-1] - 1e-9) == pytest.approx(b[-1], abs=1e-7)


def test_spline_end_condition_matches_cubic_through_four_knots():
    # data from a cubic: the FMM end conditions reproduce it exactly (a natural spline would not)
    x = np.array([0.0, 0.4, 1.1, 1.5, 2.3, 3.0])
    p = np.poly1d([0.7, -1.2, 0.3, 2.0])
    f = fn.SimmSpline(x, p(x))
    t = np.linspace(0, 3, 41)
    assert np.max(np.abs(f(t) - p(t))) < 1e-12
    assert np.max(np.abs(f.derivative(t, 2) - p.deriv(2)(t))) < 1e-10


@pytest.mark.parametrize("sym", [ca.SX, ca.MX])
@pytest.mark.parametrize("make", [lambda: fn.SimmSpline(G_X, G_Y), lambda: fn.NaturalCubicSpline(KNEE_X, KNEE_TY),
                                  lambda: fn.PiecewiseLinearFunction([0, 1, 2.5], [0, 2, -1]),
                                  lambda: fn.MultiplierFunction(fn.SimmSpline(KNEE_X, KNEE_TX), 2.5),
                                  lambda: fn.PolynomialFunction([0.5, -1.0, 2.0, 0.1]),
                                  lambda: fn.LinearFunction(-1.0, 0.25)])
def test_casadi_equals_numpy_values_and_derivatives(sym, make):
    f = make()
    t = sym.sym("t")
    e = f(t)
    F = ca.Function("F", [t], [e, ca.jacobian(e, t)])
    pts = _probe_points(getattr(f, "x", getattr(getattr(f, "function", None), "x", [-1.0, 2.0])))
    vals, ders = (np.array(v).ravel() for v in F.map(pts.size)(pts[None, :]))
    assert np.max(np.abs(vals - f(pts))) < 1e-15
    d_ref = f.derivative(pts)
    # at knots CasADi picks one side; only the piecewise linear function has a slope jump there
    off_knot = ~np.isin(pts, getattr(f, "x", np.array([])))
    assert np.max(np.abs(ders - d_ref)[off_knot]) < 1e-14


def test_numpy_array_and_scalar_agree():
    f = fn.SimmSpline(G_X, G_Y)
    pts = _probe_points(G_X)
    assert np.array_equal(f(pts), np.array([f(float(p)) for p in pts]))


def test_constant_linear_polynomial_multiplier():
    assert fn.Constant(2.5)() == 2.5
    assert np.array_equal(fn.Constant(2.5)(np.zeros(3)), np.full(3, 2.5))
    assert fn.LinearFunction(2.0, 1.0)(3.0) == 7.0
    assert fn.PolynomialFunction([1.0, 2.0, 3.0])(2.0) == 11.0  # decreasing powers
    assert fn.MultiplierFunction(fn.LinearFunction(1.0, 1.0), -2.0)(1.0) == -4.0
    q = ca.SX.sym("q")
    assert float(ca.Function("c", [q], [fn.Constant(2.5)(q)])(7.0)) == 2.5


def test_invalid_knots_raise():
    with pytest.raises(ValueError, match="strictly increasing"):
        fn.SimmSpline([0, 1, 1], [0, 1, 2])
    with pytest.raises(ValueError, match="x values but"):
        fn.SimmSpline([0, 1, 2], [0, 1])
    with pytest.raises(ValueError, match="at least 2"):
        fn.PiecewiseLinearFunction([0], [1])


@pytest.mark.opensim
@pytest.mark.skipif(not bridge.available(), reason="opensim not importable by the bridge python")
def test_against_opensim():
    """Value, slope and curvature of OpenSim's own functions (incl. extrapolation) to 1e-12."""
    cases = [("SimmSpline", fn.SimmSpline(x, y), dict(x=x, y=y)) for x, y in SPLINES]
    cases.append(("PiecewiseLinearFunction", fn.PiecewiseLinearFunction(G_X, G_Y), dict(x=G_X, y=G_Y)))
    cases.append(("PolynomialFunction", fn.PolynomialFunction([0.5, -1.0, 2.0, 0.1]),
                  dict(coefficients=[0.5, -1.0, 2.0, 0.1])))
    calls, pts_all = [], []
    for kind, f, kw in cases:
        pts = _probe_points(kw.get("x", [-1.0, 2.0]))
        pts = pts[~np.isin(pts, kw.get("x", []))] if kind == "PiecewiseLinearFunction" else pts
        pts_all.append(pts)
        calls.append({"method": "osim_function_eval", "params": dict(function_type=kind, points=pts, **kw)})
    worst = 0.0
    for (kind, f, kw), pts, ref in zip(cases, pts_all, bridge.call_many(calls)):
        err = [np.max(np.abs(f(pts) - ref["value"])), np.max(np.abs(f.derivative(pts) - ref["d1"]))]
        if kind != "PiecewiseLinearFunction":
            err.append(np.max(np.abs(f.derivative(pts, 2) - ref["d2"])))
        assert max(err) < 1e-12, (kind, kw, err)
        worst = max(worst, *err)
    print(f"max |predgait - OpenSim| over {len(cases)} functions: {worst:.2e}")
