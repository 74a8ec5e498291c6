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

``bias="simbody"`` reproduces OpenSim's CustomJoint (Simbody ``MobilizedBody::FunctionBased``)
instead of the exact derivative: Simbody builds the derivative of the rotation-axis columns
W_i = R_{<i} a_i as ``V_i x W_i`` with V_1 the angular velocity due to the joint's first
mobility only and V_2 that of all mobilities but the third (all of them when the joint has
fewer than three), not the angular velocity ``w_{<i}`` of the preceding rotations. The two
agree when rotation i is driven by mobility i alone (e.g. a hip with one coordinate per axis)
and differ for joints such as the walker knee, whose three rotations are functions of one
coordinate (see :func:`simbody_rotation_rates`). Velocities and poses are the same.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .spatial import cross, euler_xyz, fold_constant as _folded, is_zero, rot_axis, sx, vec3

__all__ = ["BodyState", "forward_pass", "simbody_rotation_rates", "BIASES"]

#: bias-acceleration conventions: "exact" (time derivative of the joint velocity) and
#: "simbody" (OpenSim's CustomJoint, see the module docstring)
BIASES = ("exact", "simbody")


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


def simbody_rotation_rates(joint, coord_expr: dict, q: ca.SX, qd: ca.SX) -> dict | None:
    """Rates Simbody uses for the axis-column derivatives of a CustomJoint, or None.

    Returns ``{1: r1, 2: r2}``, ``r_i`` a list over the joint's three rotation rows k of
    ``sum_{m in S_i} d t_k / d c_m * dc_m/dt`` (SX in ``q, qd``; 0.0 for constant rows) where
    ``c_m`` are the joint's coordinates (its mobilities, in order), ``S_1 = {0}`` and
    ``S_2`` = all but mobility 2 (all when the joint has fewer than 3). Simbody's
    ``V_i = sum_k W_k r_i[k]``. None for joints other than CustomJoint (Simbody's native
    mobilizers have the exact bias).
    """
    if joint.type != "CustomJoint" or not joint.coordinates:
        return None
    cs = ca.SX.sym("c", len(joint.coordinates))
    local = {c: cs[m] for m, c in enumerate(joint.coordinates)}
    rates = [ca.jtimes(coord_expr[c], q, qd) for c in joint.coordinates]
    N = len(joint.coordinates)
    subsets = {1: [0], 2: [m for m in range(N) if m != 2] if N > 2 else list(range(N))}
    out = {1: [], 2: []}
    for ta in joint.rotations:
        t = ta.value(*[local[c] for c in ta.coordinates])
        if not isinstance(t, ca.SX) or not ca.depends_on(t, cs):
            out[1].append(0.0)
            out[2].append(0.0)
            continue
        grad = ca.substitute(ca.jacobian(t, cs), cs, ca.vertcat(*[coord_expr[c] for c in joint.coordinates]))
        for i, sub in subsets.items():
            out[i].append(sum((grad[m] * rates[m] for m in sub), ca.SX(0)))
    return out


def forward_pass(joints, coord_expr: dict, q: ca.SX, qd: ca.SX, qdd: ca.SX, bias: str = "exact"):
    """Kinematics of every body of the tree ``joints`` (ordered parent before child).

    ``coord_expr`` maps every coordinate name used by the joints to its SX expression in the
    independent symbols ``q`` (a dependent coordinate is a coupler function of ``q``).
    ``bias``: 'exact' or 'simbody' (see module docstring). Returns a dict body name ->
    :class:`BodyState` (incl. 'ground').
    """
    if bias not in BIASES:
        raise ValueError(f"bias must be one of {BIASES}, got {bias!r}")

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
        sim = simbody_rotation_rates(j, coord_expr, q, qd) if bias == "simbody" else None
        cols, terms = [], []        # W_k (in F) of every row; (i, W_i t_i') of moving rows
        for i, ta in enumerate(j.rotations):
            args = [coord_expr[c] for c in ta.coordinates]
            t = _folded(ta.value(*args))
            u = ca.mtimes(R_J, vec3(ta.axis))     # axis in F
            cols.append(u)
            if is_zero(t):
                continue
            if isinstance(t, ca.SX) and ca.depends_on(t, q):
                t_d = d1(t)
                t_dd = d2(t, t_d)
                dw_rel = dw_rel + u * t_dd
                if sim is None:
                    dw_rel = dw_rel + cross(w_rel, u) * t_d
                else:
                    terms.append((i, u * t_d))
                w_rel = w_rel + u * t_d
            R_J = ca.mtimes(R_J, rot_axis(ta.axis, t))
        for i, ut in terms:   # Simbody: d W_i/dt = V_i x W_i (V_0 unused: W_0 is fixed in F)
            if i > 0:
                V = sum((cols[k] * sim[i][k] for k in range(3) if not is_zero(sim[i][k])), ca.SX.zeros(3, 1))
                dw_rel = dw_rel + cross(V, ut)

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
