"""OpenSim ``Function`` types as small dataclasses usable numerically and symbolically.

Each function is called as ``f(x)`` (``Constant`` also as ``f()``) with

* a Python/numpy float or a numpy array (evaluated elementwise, returns numpy), or
* a CasADi ``SX``/``MX``/``DM`` expression (returns a CasADi expression).

CasADi is imported lazily, only when a CasADi argument is passed, so this module can be
imported in the OpenSim bridge process (where casadi must not be loaded).

Piecewise functions are built with nested ``casadi.if_else`` (one branch per knot interval
plus the two extrapolation branches), so CasADi derivatives are exactly the derivatives of
the active polynomial piece.

Semantics follow OpenSim 4 (opensim-core ``OpenSim/Common``), re-derived from the math:

* ``SimmSpline`` and ``NaturalCubicSpline``: OpenSim implements both with the *same*
  algorithm (despite its name, OpenSim's NaturalCubicSpline is **not** a natural spline):
  the Forsythe–Malcolm–Moler interpolating cubic spline whose end conditions match the
  third derivative at each end to that of the cubic through the first (last) four knots
  (for 3 knots: zero third derivative at the ends; for 2 knots: the straight line). Outside
  ``[x[0], x[-1]]`` the function continues linearly with the end slope (C¹ there, the second
  derivative jumps to 0). See :func:`cubic_spline_coefficients`.
* ``PiecewiseLinearFunction``: linear interpolation, linear extrapolation with the first /
  last segment's slope.
* ``PolynomialFunction``: ``coefficients`` in order of *decreasing* power (SimTK convention).
* ``LinearFunction``: ``coefficients = (slope, intercept)``.
* ``MultiplierFunction``: ``scale * function(x)``.
* ``MultivariatePolynomialFunction``: ``sum_k c_k prod_j x_j^(e_kj)`` over all exponent tuples
  with ``sum_j e_kj <= order``, enumerated lexicographically with the *last* argument's
  exponent varying fastest: (0,..,0,0), (0,..,0,1), .., (0,..,0,order), (0,..,1,0), ..
  (OpenSim's "ascending powers starting from the last independent component").
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np


def _is_casadi(x) -> bool:
    return type(x).__module__.split(".")[0] == "casadi"


def _ca():
    import casadi  # noqa: PLC0415 -- lazy on purpose (see module docstring)

    return casadi


class Function:
    """Base class. ``n_args`` is the number of arguments the function takes."""

    n_args: int = 1

    def __call__(self, *x):  # pragma: no cover - abstract
        raise NotImplementedError

    def derivative(self, x, order: int = 1):
        """Numeric derivative d^order f/dx^order (order 1 or 2) at numpy ``x``."""
        raise NotImplementedError(type(self).__name__)


def _one(args, name):
    if len(args) != 1:
        raise TypeError(f"{name} takes exactly one argument ({len(args)} given)")
    return args[0]


@dataclass(frozen=True)
class Constant(Function):
    """``f(*x) = value`` for any number of arguments."""

    value: float
    n_args: int = 0

    def __call__(self, *x):
        if x and _is_casadi(x[0]):
            return _ca().DM(self.value) + 0 * x[0]
        if x and np.ndim(x[0]) > 0:
            return np.full(np.shape(x[0]), float(self.value))
        return float(self.value)

    def derivative(self, x, order: int = 1):
        return np.zeros_like(np.asarray(x, dtype=float))


@dataclass(frozen=True)
class LinearFunction(Function):
    """``f(x) = slope * x + intercept``."""

    slope: float = 1.0
    intercept: float = 0.0

    def __call__(self, *x):
        x = _one(x, "LinearFunction")
        if not _is_casadi(x):
            x = np.asarray(x, dtype=float) if np.ndim(x) else float(x)
        return self.slope * x + self.intercept

    def derivative(self, x, order: int = 1):
        x = np.asarray(x, dtype=float)
        return np.full(x.shape, self.slope if order == 1 else 0.0)


@dataclass(frozen=True)
class PolynomialFunction(Function):
    """``f(x) = c[0] x^(n-1) + c[1] x^(n-2) + ... + c[n-1]`` (decreasing powers)."""

    coefficients: tuple[float, ...]

    def __post_init__(self):
        object.__setattr__(self, "coefficients", tuple(float(c) for c in self.coefficients))
        if not self.coefficients:
            raise ValueError("PolynomialFunction needs at least one coefficient")

    def __call__(self, *x):
        x = _one(x, "PolynomialFunction")
        if not _is_casadi(x):
            x = np.asarray(x, dtype=float) if np.ndim(x) else float(x)
        out = 0.0 * x + self.coefficients[0]
        for c in self.coefficients[1:]:
            out = out * x + c
        return out

    def derivative(self, x, order: int = 1):
        p = np.polyder(np.array(self.coefficients), order)
        return np.polyval(p, np.asarray(x, dtype=float))


@dataclass(frozen=True)
class MultiplierFunction(Function):
    """``f(*x) = scale * function(*x)``."""

    function: Function
    scale: float = 1.0

    @property
    def n_args(self) -> int:  # type: ignore[override]
        return self.function.n_args

    def __call__(self, *x):
        return self.scale * self.function(*x)

    def derivative(self, x, order: int = 1):
        return self.scale * self.function.derivative(x, order)


def _knots(x, y, name):
    x = np.array(x, dtype=float).reshape(-1)
    y = np.array(y, dtype=float).reshape(-1)
    if x.size != y.size:
        raise ValueError(f"{name}: {x.size} x values but {y.size} y values")
    if x.size < 2:
        raise ValueError(f"{name}: needs at least 2 knots, got {x.size}")
    if not np.all(np.isfinite(x)) or not np.all(np.isfinite(y)):
        raise ValueError(f"{name}: knots must be finite")
    if np.any(np.diff(x) <= 0):
        raise ValueError(f"{name}: x values must be strictly increasing")
    x.setflags(write=False)
    y.setflags(write=False)
    return x, y


def cubic_spline_coefficients(x: np.ndarray, y: np.ndarray):
    """Coefficients (b, c, d), each (n,), of OpenSim's SimmSpline / NaturalCubicSpline.

    On ``[x[i], x[i+1]]``: ``S(t) = y[i] + b[i] dt + c[i] dt² + d[i] dt³`` with ``dt = t - x[i]``;
    ``b[-1]`` is the slope at ``x[-1]`` (used for extrapolation), ``c[-1]`` its half second
    derivative. With ``h_i = x[i+1]-x[i]``, ``D_i = (y[i+1]-y[i])/h_i`` and unknowns
    ``s_i = S''(x_i)/6`` the interior rows are
    ``h_{i-1} s_{i-1} + 2(h_{i-1}+h_i) s_i + h_i s_{i+1} = D_i - D_{i-1}``; the end rows are
    ``h_0 (s_1 - s_0) = h_0² Δ³_0`` and ``h_{n-2}(s_{n-2} - s_{n-1}) = -h_{n-2}² Δ³_{n-4}`` where
    ``Δ³`` is the third divided difference of the first (last) four knots (zero for n = 3).
    Then ``c_i = 3 s_i``, ``d_i = (s_{i+1}-s_i)/h_i``, ``b_i = D_i - h_i (s_{i+1} + 2 s_i)``.
    """
    n = x.size
    if n == 2:
        slope = (y[1] - y[0]) / (x[1] - x[0])
        return np.full(2, slope), np.zeros(2), np.zeros(2)
    h = np.diff(x)
    D = np.diff(y) / h
    A = np.zeros((n, n))
    r = np.zeros(n)
    for i in range(1, n - 1):
        A[i, i - 1], A[i, i], A[i, i + 1] = h[i - 1], 2.0 * (h[i - 1] + h[i]), h[i]
        r[i] = D[i] - D[i - 1]
    A[0, 0], A[0, 1] = -h[0], h[0]
    A[n - 1, n - 2], A[n - 1, n - 1] = h[n - 2], -h[n - 2]
    if n > 3:
        third0 = ((D[2] - D[1]) / (x[3] - x[1]) - (D[1] - D[0]) / (x[2] - x[0])) / (x[3] - x[0])
        thirdn = ((D[n - 2] - D[n - 3]) / (x[n - 1] - x[n - 3])
                  - (D[n - 3] - D[n - 4]) / (x[n - 2] - x[n - 4])) / (x[n - 1] - x[n - 4])
        r[0] = h[0] ** 2 * third0
        r[n - 1] = -h[n - 2] ** 2 * thirdn
    s = _solve_tridiagonal(A, r)
    b = np.empty(n)
    c = 3.0 * s
    d = np.empty(n)
    b[:-1] = D - h * (s[1:] + 2.0 * s[:-1])
    d[:-1] = (s[1:] - s[:-1]) / h
    b[-1] = D[-1] + h[-1] * (s[-2] + 2.0 * s[-1])
    d[-1] = d[-2]
    return b, c, d


def _solve_tridiagonal(A: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Gaussian elimination without pivoting on the tridiagonal ``A`` (as OpenSim does)."""
    n = r.size
    diag = np.diag(A).copy()
    up = np.diag(A, 1).copy()
    lo = np.diag(A, -1).copy()
    rhs = r.copy()
    for i in range(1, n):
        m = lo[i - 1] / diag[i - 1]
        diag[i] -= m * up[i - 1]
        rhs[i] -= m * rhs[i - 1]
    s = np.empty(n)
    s[-1] = rhs[-1] / diag[-1]
    for i in range(n - 2, -1, -1):
        s[i] = (rhs[i] - up[i] * s[i + 1]) / diag[i]
    return s


@dataclass(frozen=True)
class _Piecewise(Function):
    """Piecewise cubic on knots ``x`` with linear extrapolation (shared by the splines)."""

    x: np.ndarray
    y: np.ndarray
    _b: np.ndarray = field(init=False, repr=False, compare=False)
    _c: np.ndarray = field(init=False, repr=False, compare=False)
    _d: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        x, y = _knots(self.x, self.y, type(self).__name__)
        object.__setattr__(self, "x", x)
        object.__setattr__(self, "y", y)
        b, c, d = self._coefficients(x, y)
        for k, v in (("_b", b), ("_c", c), ("_d", d)):
            v = np.asarray(v, dtype=float)
            v.setflags(write=False)
            object.__setattr__(self, k, v)

    def __eq__(self, other):
        return (type(self) is type(other) and np.array_equal(self.x, other.x)
                and np.array_equal(self.y, other.y))

    def __hash__(self):
        return hash((type(self).__name__, self.x.tobytes(), self.y.tobytes()))

    @staticmethod
    def _coefficients(x, y):  # pragma: no cover - abstract
        raise NotImplementedError

    @property
    def coefficients(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(b, c, d) per knot; see :func:`cubic_spline_coefficients`."""
        return self._b, self._c, self._d

    def _piece(self, k: int, t):
        dt = t - self.x[k]
        return self.y[k] + dt * (self._b[k] + dt * (self._c[k] + dt * self._d[k]))

    def _numeric(self, t):
        t = np.asarray(t, dtype=float)
        x, n = self.x, self.x.size
        k = np.clip(np.searchsorted(x, t, side="right") - 1, 0, n - 2)
        dt = t - x[k]
        val = self.y[k] + dt * (self._b[k] + dt * (self._c[k] + dt * self._d[k]))
        val = np.where(t < x[0], self.y[0] + (t - x[0]) * self._b[0], val)
        val = np.where(t > x[-1], self.y[-1] + (t - x[-1]) * self._b[-1], val)
        val = np.where(t == x[-1], self.y[-1], val)
        return val if val.ndim else float(val)

    def _symbolic(self, t):
        ca = _ca()
        x, n = self.x, self.x.size
        out = self.y[-1] + (t - x[-1]) * self._b[-1]
        for k in range(n - 2, -1, -1):
            out = ca.if_else(t <= x[k + 1], self._piece(k, t), out)
        return ca.if_else(t < x[0], self.y[0] + (t - x[0]) * self._b[0], out)

    def __call__(self, *t):
        t = _one(t, type(self).__name__)
        return self._symbolic(t) if _is_casadi(t) else self._numeric(t)

    def derivative(self, t, order: int = 1):
        t = np.asarray(t, dtype=float)
        x, n = self.x, self.x.size
        k = np.clip(np.searchsorted(x, t, side="right") - 1, 0, n - 2)
        dt = t - x[k]
        if order == 1:
            val = self._b[k] + dt * (2.0 * self._c[k] + 3.0 * dt * self._d[k])
            val = np.where(t < x[0], self._b[0], val)
            val = np.where(t >= x[-1], self._b[-1], val)
        elif order == 2:
            val = 2.0 * self._c[k] + 6.0 * dt * self._d[k]
            val = np.where(t == x[-1], 2.0 * self._c[-1], val)
            val = np.where((t < x[0]) | (t > x[-1]), 0.0, val)
        else:
            raise ValueError("order must be 1 or 2")
        return val if val.ndim else float(val)


@dataclass(frozen=True, eq=False)
class SimmSpline(_Piecewise):
    """OpenSim SimmSpline through knots (``x`` strictly increasing, ``y``); see module doc."""

    @staticmethod
    def _coefficients(x, y):
        return cubic_spline_coefficients(x, y)


@dataclass(frozen=True, eq=False)
class NaturalCubicSpline(_Piecewise):
    """OpenSim NaturalCubicSpline: identical algorithm to :class:`SimmSpline` in OpenSim."""

    @staticmethod
    def _coefficients(x, y):
        return cubic_spline_coefficients(x, y)


@dataclass(frozen=True, eq=False)
class PiecewiseLinearFunction(_Piecewise):
    """OpenSim PiecewiseLinearFunction: linear between knots, linear extrapolation."""

    @staticmethod
    def _coefficients(x, y):
        b = np.empty(x.size)
        b[:-1] = np.diff(y) / np.diff(x)
        b[-1] = b[-2]
        z = np.zeros(x.size)
        return b, z, z.copy()


def polynomial_exponents(dimension: int, order: int) -> np.ndarray:
    """Exponent tuples (n_terms, dimension) of a MultivariatePolynomialFunction, in coefficient order.

    All tuples of non-negative integers with sum <= ``order``, lexicographic (last column
    fastest); ``n_terms = C(order + dimension, dimension)``.
    """
    if dimension < 1 or order < 0:
        raise ValueError(f"dimension must be >= 1 and order >= 0, got {dimension}, {order}")
    rows = [e for e in itertools.product(range(order + 1), repeat=dimension) if sum(e) <= order]
    return np.array(rows, dtype=int).reshape(-1, dimension)


@dataclass(frozen=True, eq=False)
class MultivariatePolynomialFunction(Function):
    """OpenSim MultivariatePolynomialFunction of ``dimension`` arguments (see module doc).

    ``coefficients`` must hold ``C(order + dimension, dimension)`` numbers. Called as
    ``f(x1, .., xn)`` with numbers, numpy arrays (broadcast elementwise) or CasADi expressions.
    """

    coefficients: tuple[float, ...]
    dimension: int
    order: int
    _exponents: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        c = tuple(float(v) for v in np.asarray(self.coefficients, dtype=float).reshape(-1))
        object.__setattr__(self, "coefficients", c)
        object.__setattr__(self, "dimension", int(self.dimension))
        object.__setattr__(self, "order", int(self.order))
        e = polynomial_exponents(self.dimension, self.order)
        if len(c) != e.shape[0]:
            raise ValueError(f"{self.dimension}-dimensional polynomial of order {self.order} needs "
                             f"{e.shape[0]} coefficients, got {len(c)}")
        if not all(math.isfinite(v) for v in c):
            raise ValueError("coefficients must be finite")
        e.setflags(write=False)
        object.__setattr__(self, "_exponents", e)

    def __eq__(self, other):
        return (type(self) is type(other) and self.coefficients == other.coefficients
                and (self.dimension, self.order) == (other.dimension, other.order))

    def __hash__(self):
        return hash((type(self).__name__, self.coefficients, self.dimension, self.order))

    @property
    def n_args(self) -> int:  # type: ignore[override]
        return self.dimension

    @property
    def exponents(self) -> np.ndarray:
        """(n_terms, dimension) exponents of the terms, in coefficient order."""
        return self._exponents

    def _powers(self, x, symbolic: bool):
        """Per argument j: list of x_j^0 .. x_j^order (built by repeated products)."""
        out = []
        for xj in x:
            p = [1.0 if not symbolic else 0 * xj + 1.0, xj]
            for _ in range(2, self.order + 1):
                p.append(p[-1] * xj)
            out.append(p)
        return out

    def _sum(self, x, coefficients, exponents, symbolic: bool):
        pw = self._powers(x, symbolic)
        total = 0.0 * x[0]
        for c, e in zip(coefficients, exponents):
            if c == 0.0:
                continue
            term = c
            for j, k in enumerate(e):
                if k:
                    term = term * pw[j][k]
            total = total + term
        return total

    def __call__(self, *x):
        if len(x) != self.dimension:
            raise TypeError(f"MultivariatePolynomialFunction takes {self.dimension} arguments ({len(x)} given)")
        symbolic = any(_is_casadi(v) for v in x)
        if not symbolic:
            x = tuple(np.asarray(v, dtype=float) if np.ndim(v) else float(v) for v in x)
            out = self._sum(x, self.coefficients, self._exponents, False)
            return out if np.ndim(out) else float(out)
        return self._sum(x, self.coefficients, self._exponents, True)

    def partial(self, j: int, *x):
        """Numeric first partial derivative d f / d x_j (0-based ``j``) at numbers/arrays ``x``."""
        if not 0 <= j < self.dimension:
            raise ValueError(f"argument index {j} out of range for dimension {self.dimension}")
        x = tuple(np.asarray(v, dtype=float) if np.ndim(v) else float(v) for v in x)
        keep = self._exponents[:, j] > 0
        coef = [c * e for c, e in zip(np.array(self.coefficients)[keep], self._exponents[keep, j])]
        ex = self._exponents[keep].copy()
        ex[:, j] -= 1
        out = self._sum(x, coef, ex, False) + 0.0 * x[0]
        return out if np.ndim(out) else float(out)

    def derivative(self, x, order: int = 1):
        if self.dimension != 1 or order != 1:
            raise NotImplementedError("derivative() is for 1-D polynomials, order 1; use partial()")
        return self.partial(0, x)


FUNCTION_TYPES: dict[str, type] = {
    "Constant": Constant,
    "LinearFunction": LinearFunction,
    "PolynomialFunction": PolynomialFunction,
    "MultiplierFunction": MultiplierFunction,
    "SimmSpline": SimmSpline,
    "NaturalCubicSpline": NaturalCubicSpline,
    "PiecewiseLinearFunction": PiecewiseLinearFunction,
    "MultivariatePolynomialFunction": MultivariatePolynomialFunction,
}


def knots_of(f: Function) -> tuple[Sequence[float], Sequence[float]] | None:
    """(x, y) knots of a spline/piecewise function (looking through MultiplierFunction), else None."""
    while isinstance(f, MultiplierFunction):
        f = f.function
    if isinstance(f, _Piecewise):
        return f.x, f.y
    return None
