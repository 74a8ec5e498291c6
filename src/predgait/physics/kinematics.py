"""Forward kinematics of an osim joint tree as CasADi SX expressions (ground frame).

One recursive pass over the joints (parent before child) gives, for every body b, its pose
``R_b`` (ground <- body), origin ``p_b`` [m], angular velocity ``w_b`` [rad/s], origin velocity
``v_b`` [m/s], angular acceleration ``dw_b`` [rad/s²] and origin acceleration ``a_b`` [m/s²],
all in ground components, as functions of the generalized coordinate symbols ``q``, ``qd``,
``qdd`` (used for point kinematics and for placing external loads; inverse dynamics itself
runs in joint frames, :mod:`predgait.physics.rnea`).

Joint semantics are those of OpenSim / Simbody, as documented in :mod:`predgait.osim.model`::

    X_GB = X_GP * X_PF * X_FM(q) * inverse(X_BM)
    R_FM = Rot(a1, t1) Rot(a2, t2) Rot(a3, t3),     p_FM = s1 b1 + s2 b2 + s3 b3  (in F)

With ``R_{<i}`` the product of the rotations before axis i, the relative angular velocity of M
in F is ``sum_i u_i dt_i/dt`` with ``u_i = R_{<i} a_i`` (in F) and ``du_i/dt = w_{<i} x u_i``;
the relative velocity of M's origin is ``sum_i b_i ds_i/dt``. Time derivatives of the axis
functions ``t_i(q)``, ``s_i(q)`` are taken by forward-mode AD (``casadi.jtimes``), so spline
and coupled-coordinate functions need no special treatment.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .spatial import cross, euler_xyz, fold_constant as _folded, is_zero, rot_axis, sx, vec3

__all__ = ["BodyState", "forward_pass"]


@dataclass
class BodyState:
    """Kinematic state of one body, ground components (see module docstring for units)."""

    R: ca.SX
    p: ca.SX
    w: ca.SX
    v: ca.SX
    dw: ca.SX
    a: ca.SX


def _ground_state() -> BodyState:
    z = ca.SX.zeros(3, 1)
    return BodyState(sx(np.eye(3)), z, z, z, z, z)


def _mat(R) -> ca.SX:
    return sx(R)


def forward_pass(joints, coord_expr: dict, q: ca.SX, qd: ca.SX, qdd: ca.SX):
    """Kinematics of every body of the tree ``joints`` (ordered parent before child).

    ``coord_expr`` maps every coordinate name used by the joints to its SX expression in the
    independent symbols ``q`` (a dependent coordinate is a coupler function of ``q``).
    Returns a dict body name -> :class:`BodyState` (incl. 'ground').
    """

    def d1(e):
        return ca.jtimes(e, q, qd)

    def d2(e, e_dot):
        return ca.jtimes(e, q, qdd) + ca.jtimes(e_dot, q, qd)

    states: dict[str, BodyState] = {"ground": _ground_state()}
    for j in joints:
        P = states[j.parent]
        R_PF = euler_xyz(j.parent_offset.orientation)
        R_BM = euler_xyz(j.child_offset.orientation)
        R_F = P.R if np.allclose(R_PF, np.eye(3), atol=0, rtol=0) else ca.mtimes(P.R, _mat(R_PF))
        o_F = P.p + ca.mtimes(P.R, vec3(j.parent_offset.translation))

        # --- rotations: body-fixed sequence about a1, a2, a3
        R_J = sx(np.eye(3))
        w_rel = ca.SX.zeros(3, 1)   # angular velocity of the partial product, in F
        dw_rel = ca.SX.zeros(3, 1)  # its derivative (in F)
        for ta in j.rotations:
            args = [coord_expr[c] for c in ta.coordinates]
            t = _folded(ta.value(*args))
            if is_zero(t):
                continue
            u = ca.mtimes(R_J, vec3(ta.axis))     # axis in F
            if isinstance(t, ca.SX) and ca.depends_on(t, q):
                t_d = d1(t)
                t_dd = d2(t, t_d)
                dw_rel = dw_rel + u * t_dd + cross(w_rel, u) * t_d
                w_rel = w_rel + u * t_d
            R_J = ca.mtimes(R_J, rot_axis(ta.axis, t))

        # --- translations along b1, b2, b3 (in F)
        p_J = ca.SX.zeros(3, 1)
        v_rel = ca.SX.zeros(3, 1)
        a_rel = ca.SX.zeros(3, 1)
        for ta in j.translations:
            args = [coord_expr[c] for c in ta.coordinates]
            s = _folded(ta.value(*args))
            if is_zero(s):
                continue
            b = vec3(ta.axis)
            p_J = p_J + b * s
            if isinstance(s, ca.SX) and ca.depends_on(s, q):
                s_d = d1(s)
                s_dd = d2(s, s_d)
                v_rel = v_rel + b * s_d
                a_rel = a_rel + b * s_dd

        # --- compose: M frame, then the child body
        R_M = ca.mtimes(R_F, R_J)
        o_M = o_F + ca.mtimes(R_F, p_J)
        R_B = R_M if np.allclose(R_BM, np.eye(3), atol=0, rtol=0) else ca.mtimes(R_M, _mat(R_BM.T))
        e = -ca.mtimes(R_B, vec3(j.child_offset.translation))   # from o_M to the body origin
        p_B = o_M + e

        w_relG = ca.mtimes(R_F, w_rel)
        v_relG = ca.mtimes(R_F, v_rel)
        w_B = P.w + w_relG
        dw_B = P.dw + ca.mtimes(R_F, dw_rel) + cross(P.w, w_relG)
        d = o_M - P.p
        wxd = cross(P.w, d)
        v_oM = P.v + wxd + v_relG
        a_oM = (P.a + cross(P.dw, d) + cross(P.w, wxd) + 2 * cross(P.w, v_relG)
                + ca.mtimes(R_F, a_rel))
        if is_zero(j.child_offset.translation):
            v_B, a_B = v_oM, a_oM
        else:
            wxe = cross(w_B, e)
            v_B = v_oM + wxe
            a_B = a_oM + cross(dw_B, e) + cross(w_B, wxe)
        states[j.child] = BodyState(R_B, p_B, w_B, v_B, dw_B, a_B)
    return states
