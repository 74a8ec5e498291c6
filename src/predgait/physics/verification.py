"""Verification of the CasADi skeleton against OpenSim (inverse dynamics over random states).

The model is read with :func:`~predgait.osim.edit.opensim4_rounding` applied, so it is exactly
what OpenSim 4 simulates (OpenSim rounds OpenSim-3 inertias and joint frames to 6 digits on
load). For models with coordinate couplers (the child's patellae), OpenSim gets the full
coordinate state with consistent dependent coordinates, and its full-coordinate generalized
forces are projected onto the independent coordinates: τ_ind = Jᵀ τ_full, J = ∂q_full/∂q_ind.
More generally OpenSim gets its own speeds U (Euler-angle rates, except the angular velocity
of Ball/Free joints, see ``Skeleton.opensim_speeds``) and J = ∂U/∂q̇_ind. The skeleton uses
``bias="simbody"`` (OpenSim's CustomJoint bias acceleration; the same as the exact one unless
a CustomJoint's rotations share a coordinate, as in the walker knee).

OpenSim is reached only through :mod:`predgait.bridge` (a subprocess).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from ..osim.edit import opensim4_rounding
from ..osim.reader import read_osim
from .skeleton import Skeleton

__all__ = ["RandomStates", "random_states", "inverse_dynamics_error", "force_set_errors"]

#: Random-state ranges: translations are clipped to [-1, 1.5] m; speeds and accelerations
#: are uniform in ±(1 m/s, 3 m/s²) for translations and ±(3 rad/s, 10 rad/s²) for rotations.
TRANSLATION_RANGE_M = (-1.0, 1.5)
TRANSLATION_VA = (1.0, 3.0)
ROTATION_VA = (3.0, 10.0)


@dataclass
class RandomStates:
    """Random states of a model's independent coordinates and their full-coordinate images.

    ``q, qd, qdd``: S × n (independent coordinates, rad or m, /s, /s²); ``Q, QD, QDD``: S × n_full
    (every coordinate, dependent ones consistent); ``J``: S × n_full × n (∂q_full/∂q_ind).
    """

    path: Path
    skeleton: Skeleton
    full_names: tuple[str, ...]
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    Q: np.ndarray
    QD: np.ndarray
    QDD: np.ndarray
    J: np.ndarray


def random_states(path, n_states: int = 60, seed: int = 0, bias: str = "simbody") -> RandomStates:
    """``n_states`` states uniform within the coordinates' ranges (translations clipped, see
    module constants), with their full-coordinate images for OpenSim. ``bias`` of the
    skeleton (see :class:`~predgait.physics.skeleton.Skeleton`)."""
    path = Path(path)
    model = opensim4_rounding(read_osim(path))
    sk = Skeleton(model, bias=bias)
    names, qfull = sk.full_coordinates()
    _, u_full = sk.opensim_full_speeds()
    J = ca.jacobian(u_full, sk.qd)
    udot_full = ca.jtimes(u_full, sk.q, sk.qd) + ca.jtimes(u_full, sk.qd, sk.qdd)
    full = ca.Function("full", [sk.q, sk.qd, sk.qdd], [qfull, u_full, udot_full, J])
    rng = np.random.default_rng(seed)
    q, qd, qdd = (np.empty((n_states, sk.n)) for _ in range(3))
    for i, c in enumerate(sk.coordinate_names):
        coord = model.coordinates[c]
        lo, hi = coord.range
        if coord.motion_type == "translational":
            lo, hi = max(lo, TRANSLATION_RANGE_M[0]), min(hi, TRANSLATION_RANGE_M[1])
            vmax, amax = TRANSLATION_VA
        else:
            vmax, amax = ROTATION_VA
        q[:, i] = rng.uniform(lo, hi, n_states)
        qd[:, i] = rng.uniform(-vmax, vmax, n_states)
        qdd[:, i] = rng.uniform(-amax, amax, n_states)
    outs = [full(q[s], qd[s], qdd[s]) for s in range(n_states)]
    Q, QD, QDD = (np.array([np.array(o[k]).ravel() for o in outs]) for k in range(3))
    Jn = np.array([np.array(o[3]) for o in outs])
    return RandomStates(path, sk, tuple(names), q, qd, qdd, Q, QD, QDD, Jn)


def inverse_dynamics_error(path, n_states: int = 60, seed: int = 0, states: RandomStates | None = None) -> dict:
    """Max |τ − τ_OpenSim| over random states (N·m for rotations, N for translations).

    Returns ``id_max_abs_error``, ``id_worst_state``, ``id_worst_coordinate``,
    ``id_tau_max_abs`` (largest |τ_OpenSim|, to show the comparison is not between zeros),
    ``id_n_states``, ``id_seed``, ``id_bias``. Needs OpenSim through the bridge (raises BridgeError otherwise).
    """
    from .. import bridge

    st = states or random_states(path, n_states, seed)
    out = bridge.call("inverse_dynamics", model=st.path, coordinates=list(st.full_names),
                      q=st.Q, qd=st.QD, qdd=st.QDD)
    tau_os = np.einsum("sf,sfi->si", np.asarray(out["tau"]), st.J)
    fid = st.skeleton.id_function()
    tau = np.array([np.array(fid(st.q[s], st.qd[s], st.qdd[s])).ravel() for s in range(st.q.shape[0])])
    err = np.abs(tau - tau_os)
    s, i = np.unravel_index(int(np.argmax(err)), err.shape)
    return {"id_max_abs_error": float(err.max()), "id_worst_state": int(s),
            "id_worst_coordinate": st.skeleton.coordinate_names[i], "id_tau_max_abs": float(np.abs(tau_os).max()),
            "id_n_states": int(st.q.shape[0]), "id_seed": int(seed), "id_bias": st.skeleton.bias}


def _gait_states(model, skel: Skeleton, contacts, n_states: int, seed: int):
    """States for a model with forces: each rotation uniform over its gait-envelope range
    (docs/geometry.md), pelvis translations at the default, speeds ±3 rad/s | ±1 m/s,
    accelerations ±10 rad/s² | ±3 m/s²; the pelvis lowered so that the lowest sphere is 2–8 mm
    into the floor (the contact forces are exercised)."""
    from .contact import contact_loads
    from .geometry_envelope import fit_range

    rng = np.random.default_rng(seed)
    S, n = n_states, skel.n
    q, qd, qdd = np.empty((S, n)), np.empty((S, n)), np.empty((S, n))
    for i, c in enumerate(skel.coordinate_names):
        coord = model.coordinates[c]
        if coord.motion_type == "translational":
            q[:, i] = coord.default_value + rng.uniform(-0.02, 0.02, S)
            vmax, amax = TRANSLATION_VA
        else:
            r = fit_range(c, tuple(coord.range))
            q[:, i] = rng.uniform(r.lo, r.hi, S)
            vmax, amax = ROTATION_VA
        qd[:, i] = rng.uniform(-vmax, vmax, S)
        qdd[:, i] = rng.uniform(-amax, amax, S)
    iy = [i for i, c in enumerate(skel.coordinate_names)
          if model.coordinates[c].motion_type == "translational" and c.endswith("ty")]
    if contacts and iy:
        low = ca.Function("low", [skel.q], [ca.vertcat(*[skel.point_position(c.body, c.centre)[1] - c.params.radius
                                                        for c in contacts])])
        for s in range(S):
            q[s, iy[0]] -= float(np.min(np.array(low(q[s])))) + rng.uniform(0.002, 0.008)
    return q, qd, qdd, contact_loads(skel, contacts)


def force_set_errors(path, n_states: int = 8, seed: int = 7) -> dict:
    """The model ``path`` (OpenSim's combination of a model and its extra sets) with its forces,
    against OpenSim at gait states (:func:`_gait_states`):

    * ``forces_id_max_abs_error`` (N·m | N): inverse dynamics with the contact and
      expression-based coordinate forces, τ = ID(q, q̇, q̈, contact) − τ_expression;
    * ``path_length_max_abs_error_m`` and ``path_moment_arm_max_abs_error_m`` (m) of the
      FunctionBasedPaths over the leg coordinates;
    * ``contact_force_max_abs_error`` (N | N·m) of every SmoothSphereHalfSpaceForce's record
      (force and moment on the sphere's body), ``contact_force_max_abs`` (its scale), and
      ``expression_force_max_abs_error`` (N·m | N);
    * ``forces_n_states``, ``forces_seed``. A key is None when the model has none of those forces.
    """
    from .. import bridge
    from .contact import model_sphere_contacts

    path = Path(path)
    model = opensim4_rounding(read_osim(path))
    sk = Skeleton(model, bias="simbody")
    contacts = model_sphere_contacts(model)
    q, qd, qdd, loads = _gait_states(model, sk, contacts, n_states, seed)
    names, qfull = sk.full_coordinates()
    J = ca.jacobian(qfull, sk.q)
    qd_full = ca.mtimes(J, sk.qd)
    full = ca.Function("full", [sk.q, sk.qd, sk.qdd],
                       [qfull, qd_full, ca.mtimes(J, sk.qdd) + ca.jtimes(qd_full, sk.q, sk.qd), J])
    outs = [full(q[s], qd[s], qdd[s]) for s in range(n_states)]
    Q, QD, QDD = (np.array([np.array(o[k]).ravel() for o in outs]) for k in range(3))
    Jn = np.array([np.array(o[3]) for o in outs])
    rep = {"forces_n_states": n_states, "forces_seed": seed}
    out = bridge.call("inverse_dynamics", model=path, coordinates=list(names), q=Q, qd=QD, qdd=QDD)
    tau_os = np.einsum("sf,sfi->si", np.asarray(out["tau"]), Jn)
    tau = sk.inverse_dynamics(sk.q, sk.qd, sk.qdd, loads, points_in="ground") - sk.coordinate_forces()
    f = ca.Function("tau", [sk.q, sk.qd, sk.qdd], [tau])
    mine = np.array([np.array(f(q[s], qd[s], qdd[s])).ravel() for s in range(n_states)])
    rep["forces_id_max_abs_error"] = float(np.abs(mine - tau_os).max())
    muscles = [m for m in model.muscles if m.path_function is not None]
    rep["path_length_max_abs_error_m"] = rep["path_moment_arm_max_abs_error_m"] = None
    if muscles:
        arm_coords = [c for c in sk.coordinate_names if c.startswith(("hip_", "knee_angle", "ankle_angle"))]
        g = bridge.call("path_geometry", model=path, coordinates=list(names), q=Q, moment_arm_coordinates=arm_coords)
        cols = [sk.coordinate_names.index(c) for c in arm_coords]
        by = {m.name: m for m in muscles}
        geo = ca.Function("geom", [sk.q], [ca.vertcat(*[sk.path_length(by[m]) for m in g["muscles"]]),
                                           ca.horzcat(*[sk.path_moment_arms(by[m]) for m in g["muscles"]])])
        el = er = 0.0
        for s in range(n_states):
            L, R = geo(q[s])
            el = max(el, float(np.abs(np.array(L).ravel() - np.asarray(g["length"][s])).max()))
            er = max(er, float(np.abs(np.array(R)[cols].T - np.asarray(g["moment_arm"][s])).max()))
        rep["path_length_max_abs_error_m"], rep["path_moment_arm_max_abs_error_m"] = el, er
    forces = [c.name for c in contacts] + [f.name for f in model.coordinate_forces]
    rep.update({"contact_force_max_abs_error": None, "contact_force_max_abs": None,
                "expression_force_max_abs_error": None})
    if forces:
        rec = bridge.call("force_records", model=path, coordinates=list(names), q=Q, qd=QD, forces=forces)
        wrench = ca.Function("w", [sk.q, sk.qd], [ca.horzcat(*[ca.vertcat(F, ca.cross(p - sk.body_origin(b), F))
                                                               for b, p, F in loads]) if loads else ca.DM(6, 0)])
        gen = ca.Function("g", [sk.q, sk.qd], [ca.vertcat(*[
            fc.value(sk.coordinate_expression(fc.coordinate), sk.coordinate_speed(fc.coordinate))
            for fc in model.coordinate_forces]) if model.coordinate_forces else ca.DM(0, 1)])
        ec = ee = scale = 0.0
        for s in range(n_states):
            if contacts:
                theirs = np.array([rec["values"][c.name][s][:6] for c in contacts]).T
                ec = max(ec, float(np.abs(np.array(wrench(q[s], qd[s])) - theirs).max()))
                scale = max(scale, float(np.abs(theirs).max()))
            if model.coordinate_forces:
                g_os = np.array([rec["magnitude"][fc.name][s] for fc in model.coordinate_forces])
                ee = max(ee, float(np.abs(np.array(gen(q[s], qd[s])).ravel() - g_os).max()))
        if contacts:
            rep["contact_force_max_abs_error"], rep["contact_force_max_abs"] = ec, scale
        if model.coordinate_forces:
            rep["expression_force_max_abs_error"] = ee
    return rep
