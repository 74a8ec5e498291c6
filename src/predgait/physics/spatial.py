"""Small 3-D rotation / vector helpers on CasADi SX (and numbers).

All functions accept numpy arrays, floats or ``casadi.SX`` and return ``casadi.SX`` (3,) column
vectors or 3×3 matrices, except :func:`euler_xyz`, which is numeric. Numeric zeros and ones are
kept as SX constants so CasADi's construction-time simplification (``x*0 -> 0``, ``x*1 -> x``,
``x+0 -> x``) removes them from the graph: a rotation about a coordinate axis costs one sine and
one cosine, an identity offset costs nothing.

Conventions: a rotation matrix ``R_AB`` maps components in frame B to frame A
(``v_A = R_AB @ v_B``); angles in radians; lengths in metres.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

__all__ = ["sx", "vec3", "skew", "cross", "dot", "rot_axis", "euler_xyz", "is_zero", "fold_constant"]


def sx(x) -> ca.SX:
    """``x`` as a dense ``casadi.SX`` (numbers become constants)."""
    if isinstance(x, ca.SX):
        return x
    return ca.SX(ca.DM(np.asarray(x, dtype=float)))


def vec3(x) -> ca.SX:
    """``x`` as an SX (3, 1) column."""
    v = sx(x) if not isinstance(x, (list, tuple)) else ca.vertcat(*[sx(e) for e in x])
    return ca.reshape(v, 3, 1)


def is_zero(x) -> bool:
    """True if ``x`` is structurally or numerically zero (all entries)."""
    if isinstance(x, (int, float, np.floating)):
        return float(x) == 0.0
    if isinstance(x, np.ndarray):
        return not np.any(x)
    x = sx(x)
    return all(x[i].is_zero() for i in range(x.numel()))


def skew(v) -> ca.SX:
    """3×3 skew matrix ``[v]×`` with ``skew(v) @ w == cross(v, w)``."""
    v = vec3(v)
    z = ca.SX(0)
    return ca.vertcat(ca.horzcat(z, -v[2], v[1]),
                      ca.horzcat(v[2], z, -v[0]),
                      ca.horzcat(-v[1], v[0], z))


def cross(a, b) -> ca.SX:
    """Cross product of two 3-vectors (written out, so zero entries simplify away)."""
    a, b = vec3(a), vec3(b)
    return ca.vertcat(a[1] * b[2] - a[2] * b[1],
                      a[2] * b[0] - a[0] * b[2],
                      a[0] * b[1] - a[1] * b[0])


def dot(a, b) -> ca.SX:
    """Dot product of two 3-vectors."""
    a, b = vec3(a), vec3(b)
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def rot_axis(axis, angle) -> ca.SX:
    """Right-handed rotation by ``angle`` [rad] about the unit vector ``axis`` (Rodrigues).

    ``R = I + sin(angle) [a]× + (1 - cos(angle)) [a]×²``, written per entry so that a
    coordinate axis yields the familiar sparse matrix. ``axis`` must be numeric (it is
    normalized here).
    """
    a = np.asarray(axis, dtype=float).reshape(3)
    n = np.linalg.norm(a)
    if n == 0.0:
        raise ValueError("rotation axis of zero length")
    a = a / n
    if isinstance(angle, (int, float, np.floating)) and float(angle) == 0.0:
        return sx(np.eye(3))
    th = sx(angle)
    c, s = ca.cos(th), ca.sin(th)
    C = 1 - c
    x, y, z = (float(e) for e in a)

    def t(coef, expr):  # coef*expr with exact zeros and ones dropped
        if coef == 0.0:
            return ca.SX(0)
        if coef == 1.0:
            return expr
        if coef == -1.0:
            return -expr
        return coef * expr

    def diag(k):
        # c + k^2 (1 - c) = k^2 + (1 - k^2) c
        if k * k == 1.0:
            return ca.SX(1)
        return t(1.0 - k * k, c) + k * k if k != 0.0 else c

    R = [[diag(x), t(x * y, C) - t(z, s), t(x * z, C) + t(y, s)],
         [t(x * y, C) + t(z, s), diag(y), t(y * z, C) - t(x, s)],
         [t(x * z, C) - t(y, s), t(y * z, C) + t(x, s), diag(z)]]
    return ca.vertcat(*[ca.horzcat(*row) for row in R])


def euler_xyz(angles) -> np.ndarray:
    """Numeric ``Rx(a) @ Ry(b) @ Rz(c)`` for body-fixed X-Y-Z Euler angles ``(a, b, c)`` [rad]."""
    a, b, c = (float(v) for v in np.asarray(angles, dtype=float).reshape(3))
    ca_, sa = np.cos(a), np.sin(a)
    cb, sb = np.cos(b), np.sin(b)
    cc, sc = np.cos(c), np.sin(c)
    rx = np.array([[1, 0, 0], [0, ca_, -sa], [0, sa, ca_]])
    ry = np.array([[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]])
    rz = np.array([[cc, -sc, 0], [sc, cc, 0], [0, 0, 1]])
    return rx @ ry @ rz


def fold_constant(x):
    """A joint-function value as a float when it is constant, else as SX (MX is refused)."""
    if isinstance(x, (ca.SX, ca.DM)):
        x = ca.SX(x)
        if x.is_constant():
            return float(ca.DM(x))
        return x
    if isinstance(x, ca.MX):
        raise TypeError("joint functions must be evaluated on SX, got MX")
    return float(x)
