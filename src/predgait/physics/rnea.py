"""Recursive Newton-Euler inverse dynamics in joint (M) frames, as CasADi SX.

Chosen for graph size: each body is handled in the frame M of the joint that carries it, so
its inertia and COM are numeric constants there, gravity enters as a base acceleration
``-g`` (no absolute orientations are needed) and a joint costs a handful of 3×3 products.
For the 21-DOF reference skeleton this is ~40 % fewer SX instructions than a ground-frame
formulation (see :mod:`predgait.physics.skeleton`).

Per joint, with the constant pose (R_c, p_c) of F in the parent's M frame (ground: its own
frame), the mobilizer X_FM(q) = (R_J, p_J) and R = R_c R_J, p = p_c + R_c p_J (child M -> parent M)::

    w   = R^T w_p + sum_i e_i t_i'                              e_i: rotation axis i in M
    dw  = R^T dw_p + sum_i [e_i t_i'' + (sum_{l<i} e_l t_l') x e_i t_i'] + (R^T w_p) x w_rel
    a   = R^T [a_p + dw_p x p + w_p x (w_p x p) + 2 w_p x (R_c p_J') + R_c p_J'']
    F   = m (a + dw x c + w x (w x c)) + sum_children R_k F_k - F_ext
    N_o = I_c dw + w x I_c w + c x F_body + sum_children (R_k N_k + p_k x R_k F_k) - N_ext
    tau += (e_i . N_o) dt_i/dq + ((R_J^T b_i) . F) ds_i/dq

(all in child M components; ``a_ground = -g``; ``N_o`` about M's origin). Units: SI.
``bias="simbody"`` replaces ``sum_{l<i} e_l t_l'`` in the dw line by Simbody's V_i of
CustomJoints (see :mod:`predgait.physics.kinematics`), to reproduce OpenSim exactly.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from ..osim.model import Model
from .kinematics import simbody_rotation_rates
from .spatial import cross, dot, euler_xyz, fold_constant as _folded, is_zero, rot_axis, sx, vec3

__all__ = ["inverse_dynamics"]


def _pose(off):
    return euler_xyz(off.orientation), np.asarray(off.translation, float)


def _joint_motion(j, coord_expr, q, qd, qdd, bias="exact"):
    """R_J, p_J and (in M components) w_rel, dw_rel, plus F-frame p_J', p_J'' and the axes."""
    d1 = lambda e: ca.jtimes(e, q, qd)                                   # noqa: E731
    d2 = lambda e, ed: ca.jtimes(e, q, qdd) + ca.jtimes(ed, q, qd)       # noqa: E731
    rots = []  # (row, axis a_i, angle, rate, accel) with rate None if constant
    for row, ta in enumerate(j.rotations):
        t = _folded(ta.value(*[coord_expr[c] for c in ta.coordinates]))
        if is_zero(t):
            continue
        if isinstance(t, ca.SX) and ca.depends_on(t, q):
            td = d1(t)
            rots.append((row, ta.axis, t, td, d2(t, td)))
        else:
            rots.append((row, ta.axis, t, None, None))
    Rs = [rot_axis(a, t) for _, a, t, _, _ in rots]
    R_J = sx(np.eye(3))
    for Ri in Rs:
        R_J = ca.mtimes(R_J, Ri)
    sim = simbody_rotation_rates(j, coord_expr, q, qd) if bias == "simbody" else None
    # e_i = R_J^T R_{<i} a_i = (R_i ... R_last)^T a_i = R_{>i}^T a_i
    es = []
    for i, (_, a, _, _, _) in enumerate(rots):
        R_after = sx(np.eye(3))
        for Rk in Rs[i + 1:]:
            R_after = ca.mtimes(R_after, Rk)
        es.append(ca.mtimes(R_after.T, vec3(a)))
    w_rel, dw_rel, axes = ca.SX.zeros(3, 1), ca.SX.zeros(3, 1), []
    for i, (row, a, t, td, tdd) in enumerate(rots):
        if td is None:
            continue
        e = es[i]
        axes.append(("rotation", e, t))
        if sim is None:
            partial = w_rel
        else:   # Simbody's V_row in M components (rows with zero angle have no moving column)
            partial = sum((es[k] * sim[row][r] for k, (r, *_rest) in enumerate(rots)
                           if row > 0 and not is_zero(sim[row][r])), ca.SX.zeros(3, 1))
        dw_rel = dw_rel + e * tdd + cross(partial, e) * td
        w_rel = w_rel + e * td
    p_J, v_J, a_J = ca.SX.zeros(3, 1), ca.SX.zeros(3, 1), ca.SX.zeros(3, 1)
    for ta in j.translations:
        s = _folded(ta.value(*[coord_expr[c] for c in ta.coordinates]))
        if is_zero(s):
            continue
        b = vec3(ta.axis)
        p_J = p_J + b * s
        if isinstance(s, ca.SX) and ca.depends_on(s, q):
            sd = d1(s)
            v_J, a_J = v_J + b * sd, a_J + b * d2(s, sd)
            axes.append(("translation", ca.mtimes(R_J.T, b), s))
    return R_J, p_J, w_rel, dw_rel, v_J, a_J, axes


def inverse_dynamics(model: Model, coord_expr: dict, q, qd, qdd, gravity, loads_M=None,
                     bias: str = "exact") -> ca.SX:
    """tau (n, 1) [N·m | N] over the symbols ``q``.

    ``bias``: 'exact' (default) or 'simbody' (OpenSim's CustomJoint bias acceleration).
    ``coord_expr``: coordinate name -> SX in ``q``; ``gravity`` (3,) [m/s²] in ground;
    ``loads_M``: optional dict body -> list of (F (3,), N_o (3,)) external force [N] and moment
    about the body's joint-M origin [N·m], both in M components, applied *to* the body.
    """
    n = q.numel()
    tau = ca.SX.zeros(n, 1)
    # kinematic state per body, in its M frame: (w, dw, a); ground has M = ground frame
    state = {"ground": (ca.SX.zeros(3, 1), ca.SX.zeros(3, 1), -vec3(gravity))}
    M_of = {"ground": (np.eye(3), np.zeros(3))}    # pose of each body's M frame in its body frame
    record = []
    for j in model.joints:
        R_BM, p_BM = _pose(j.child_offset)
        M_of[j.child] = (R_BM, p_BM)
        # constant pose of F in the parent's M frame
        R_pM, p_pM = M_of[j.parent]
        R_PF, p_PF = _pose(j.parent_offset)
        R_c, p_c = R_pM.T @ R_PF, R_pM.T @ (p_PF - p_pM)
        R_J, p_J, w_rel, dw_rel, v_J, a_J, axes = _joint_motion(j, coord_expr, q, qd, qdd, bias)
        R = ca.mtimes(sx(R_c), R_J)
        p = vec3(p_c) + ca.mtimes(sx(R_c), p_J)
        w_p, dw_p, a_p = state[j.parent]
        wp_c = ca.mtimes(R.T, w_p)
        w = wp_c + w_rel
        dw = ca.mtimes(R.T, dw_p) + dw_rel + cross(wp_c, w_rel)
        a_o = a_p + cross(dw_p, p) + cross(w_p, cross(w_p, p))
        if not (is_zero(v_J) and is_zero(a_J)):
            a_o = a_o + ca.mtimes(sx(R_c), a_J) + 2 * cross(w_p, ca.mtimes(sx(R_c), v_J))
        a = ca.mtimes(R.T, a_o)
        state[j.child] = (w, dw, a)
        record.append((j, R, p, axes))

    force: dict[str, ca.SX] = {}
    moment: dict[str, ca.SX] = {}
    for j, R, p, axes in reversed(record):
        body = model.bodies[j.child]
        w, dw, a = state[j.child]
        F, N = force.pop(j.child, ca.SX.zeros(3, 1)), moment.pop(j.child, ca.SX.zeros(3, 1))
        if body.mass != 0.0 or np.any(body.inertia):
            R_BM, p_BM = M_of[j.child]
            c = R_BM.T @ (body.com - p_BM)                      # COM in M [m]
            I = R_BM.T @ body.inertia_matrix() @ R_BM            # about COM, M axes [kg·m²]
            Fb = body.mass * (a + cross(dw, c) + cross(w, cross(w, c)))
            Iw = ca.mtimes(sx(I), w)
            F = F + Fb
            N = N + ca.mtimes(sx(I), dw) + cross(w, Iw) + cross(vec3(c), Fb)
        for f_ext, n_ext in (loads_M or {}).get(j.child, ()):
            F, N = F - f_ext, N - n_ext
        for kind, e, val in axes:
            g = dot(e, N) if kind == "rotation" else dot(e, F)
            tau = tau + g * ca.jacobian(val, q).T
        # hand the wrench to the parent (in the parent's M frame, about its origin)
        RF, RN = ca.mtimes(R, F), ca.mtimes(R, N)
        force[j.parent] = force.get(j.parent, ca.SX.zeros(3, 1)) + RF
        moment[j.parent] = moment.get(j.parent, ca.SX.zeros(3, 1)) + RN + cross(p, RF)
    return tau
