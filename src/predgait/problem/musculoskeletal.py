"""Build :class:`~predgait.problem.system.GaitSystem` callables from the physics layer.

* :func:`skeleton_with_contact`: inverse dynamics of a :class:`~predgait.physics.skeleton.Skeleton`
  with smooth sphere–ground contact forces applied, plus GRFs, GRMs and named points;
* :func:`polynomial_muscle_model`: polynomial geometry → De Groote Hill equilibrium →
  Bhargava metabolics, vectorized over all muscles.

Each returns a callable on SX expressions backed by one ``casadi.Function`` built once, so
the problem's node functions embed a call rather than a copy of the graph.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import casadi as ca
import numpy as np

from ..physics import contact as contact_law
from ..physics.metabolics import bhargava2004_smooth, slow_twitch_fractions, specific_tensions
from ..errors import ConfigError
from ..physics.muscle import MuscleOptions, MuscleParameters, hill_equilibrium
from ..physics.polynomials import MusclePolynomials
from ..physics.skeleton import Skeleton
from .system import MuscleOutputs, SkeletonOutputs


@dataclass(frozen=True)
class ContactSphere:
    """A contact sphere fixed to ``body`` at ``center`` (m, body frame), on the side ``side``."""

    name: str
    body: str
    center: tuple[float, float, float]
    side: str
    params: contact_law.ContactParameters  # radius, stiffness, ... (see ContactParameters)


def skeleton_with_contact(skel: Skeleton, spheres: Sequence[ContactSphere],
                          points: dict[str, tuple[str, Sequence[float]]]) -> Callable:
    """A callable ``(q, qd, qdd) -> SkeletonOutputs`` with contact forces in the dynamics.

    ``points``: name → (body, point in body frame (m)) whose ground positions are reported.
    """
    q, qd, qdd = skel.q, skel.qd, skel.qdd
    loads = []
    grf: dict[str, ca.SX] = {}
    grm: dict[str, ca.SX] = {}
    for s in spheres:
        center = skel.point_position(s.body, s.center)
        origin = skel.body_origin(s.body)
        v_origin = skel.point_velocity(s.body, (0.0, 0.0, 0.0))
        omega = skel.body_angular_velocity(s.body)
        force, p_contact = contact_law.contact_force(
            center, lambda p: v_origin + ca.cross(omega, p - origin), s.params)
        R = skel.body_rotation(s.body)
        r_body = ca.mtimes(R.T, p_contact - origin)
        loads.append((s.body, r_body, force))
        grf[s.side] = grf.get(s.side, 0) + force
        grm[s.side] = grm.get(s.side, 0) + ca.cross(p_contact, force)
    tau = skel.inverse_dynamics(q, qd, qdd, loads)
    sides = sorted(grf)
    pts = {n: skel.point_position(b, p) for n, (b, p) in points.items()}
    pnames = list(pts)
    outs = [tau] + [grf[s] for s in sides] + [grm[s] for s in sides] + [pts[n] for n in pnames]
    fn = ca.Function("skeleton_contact", [q, qd, qdd], outs, {"cse": True})

    def evaluate(qv, qdv, qddv) -> SkeletonOutputs:
        res = fn(qv, qdv, qddv)
        ns = len(sides)
        return SkeletonOutputs(tau=res[0], grf=dict(zip(sides, res[1:1 + ns])),
                               grm=dict(zip(sides, res[1 + ns:1 + 2 * ns])),
                               points=dict(zip(pnames, res[1 + 2 * ns:])))

    evaluate.function = fn
    return evaluate


@dataclass(frozen=True)
class GeometryBlock:
    """Polynomials of a group of muscles (e.g. one leg) over some of the skeleton's coordinates."""

    polynomials: MusclePolynomials
    muscle_indices: tuple[int, ...]  # rows in the system's muscle order
    coordinate_indices: tuple[int, ...]  # the polynomial's coordinates in the skeleton's q


def polynomial_muscle_model(params: MuscleParameters, geometry: Sequence[GeometryBlock], n_coordinates: int,
                            options: MuscleOptions = MuscleOptions(), metabolic_smoothing: float = 10.0,
                            metabolics: tuple[np.ndarray, np.ndarray] | None = None) -> Callable:
    """A callable ``(a, ft, dft, q, qd) -> MuscleOutputs`` over all muscles of ``params``.

    ``a`` total activation, ``ft`` normalized tendon force, ``dft`` (1/s), ``q`` rad, ``qd`` rad/s.
    Metabolics: smooth Bhargava 2004 with the activation as excitation (as the reference), with
    ``metabolics`` = (slow-twitch fractions (–), specific tensions (MPa)) per muscle, or the
    predictcpgait child's tables by muscle name when None.
    """
    M = len(params)
    a, ft, dft = ca.SX.sym("a", M), ca.SX.sym("ft", M), ca.SX.sym("dft", M)
    q, qd = ca.SX.sym("q", n_coordinates), ca.SX.sym("qd", n_coordinates)
    lmt = [None] * M
    vmt = [None] * M
    moment_arms = ca.SX(M, n_coordinates)
    for blk in geometry:
        fn = blk.polynomials.casadi_function()
        ci = list(blk.coordinate_indices)
        l_, v_, ma = fn(q[ci], qd[ci])
        for j, i in enumerate(blk.muscle_indices):
            lmt[i], vmt[i] = l_[j], v_[j]
            for k, c in enumerate(ci):
                moment_arms[i, c] = ma[j, k]
    missing = [params.names[i] for i in range(M) if lmt[i] is None]
    if missing:
        raise ValueError(f"no muscle geometry for {missing}")
    lmt, vmt = ca.vertcat(*lmt), ca.vertcat(*vmt)
    hs = hill_equilibrium(params, a, lmt, vmt, ft, dft, options)
    fst, sigma = (slow_twitch_fractions(params.names), specific_tensions(params.names)) if metabolics is None \
        else metabolics
    met = bhargava2004_smooth(a, a, hs.lM_tilde, hs.vM, hs.Fce, hs.Fpass, hs.f_L, params.fmax, params.mass(sigma),
                              fst, b=metabolic_smoothing)
    moments = ca.mtimes(moment_arms.T, hs.FT)
    extra = {"lMT": lmt, "vMT": vmt, "lM_tilde": hs.lM_tilde, "vM": hs.vM, "Fpass": hs.Fpass}
    names = list(extra)
    fn = ca.Function("muscles", [a, ft, dft, q, qd],
                     [hs.residual, hs.FT, moments, met.total] + [extra[n] for n in names], {"cse": True})

    def evaluate(av, ftv, dftv, qv, qdv) -> MuscleOutputs:
        r = fn(av, ftv, dftv, qv, qdv)
        return MuscleOutputs(residual=r[0], tendon_force=r[1], moments=r[2], metabolic_rate=r[3],
                             extra=dict(zip(names, r[4:])))

    evaluate.function = fn
    return evaluate


def rigid_muscle_model(params: MuscleParameters, polys: MusclePolynomials, coordinates: Sequence[str],
                       options: MuscleOptions, metabolics: tuple[np.ndarray, np.ndarray] | None = None,
                       metabolic_smoothing: float = 10.0) -> Callable:
    """``(a, q, qd) -> MuscleOutputs`` for rigid-tendon De Groote muscles with polynomial geometry.

    ``a`` activation (muscles of ``params``), ``q`` rad|m and ``qd`` over ``coordinates``.
    ``moments`` (n_coordinates,) = MAᵀ·F_T in N·m; ``residual`` is empty (no equilibrium).
    ``metabolics``: (slow-twitch fractions (–), specific tensions (MPa)) per muscle; then
    ``metabolic_rate`` is the smooth Bhargava 2004 rate (W) with the activation as excitation,
    as for compliant tendons (docs/formulation.md); None = no metabolic rate.
    """
    if options.tendon != "rigid":
        raise ConfigError("muscles.tendon", "this builder has no tendon state: use tendon = 'rigid'")
    M, n = len(params), len(coordinates)
    order = [polys.muscle_names.index(m) for m in params.names]
    a, q, qd = ca.SX.sym("a", M), ca.SX.sym("q", n), ca.SX.sym("qd", n)
    ci = [list(coordinates).index(c) for c in polys.coordinates]
    lmt, vmt, ma = polys.casadi_function()(q[ci], qd[ci])
    lmt, vmt, ma = lmt[order], vmt[order], ma[order, :]
    hs = hill_equilibrium(params, a, lmt, vmt, options=options)
    moments = ca.SX(n, 1)
    mom = ca.mtimes(ma.T, hs.FT)
    for k, c in enumerate(ci):
        moments[c] = mom[k]
    extra = {"lMT": lmt, "vMT": vmt, "lM_tilde": hs.lM_tilde, "vM_tilde": hs.vM_tilde, "f_L": hs.f_L}
    names = list(extra)
    met = ca.SX(0, 1)
    if metabolics is not None:
        fst, sigma = metabolics
        met = bhargava2004_smooth(a, a, hs.lM_tilde, hs.vM, hs.Fce, hs.Fpass, hs.f_L, params.fmax,
                                  params.mass(sigma), fst, b=metabolic_smoothing).total
    fn = ca.Function("rigid_muscles", [a, q, qd], [hs.FT, moments, met] + [extra[k] for k in names], {"cse": True})

    def evaluate(av, qv, qdv) -> MuscleOutputs:
        r = fn(av, qv, qdv)
        return MuscleOutputs(residual=ca.SX(0, 1), tendon_force=r[0], moments=r[1], metabolic_rate=r[2],
                             extra=dict(zip(names, r[3:])))

    evaluate.function = fn
    return evaluate


def passive_torque_model(table: dict[str, object], coordinates: Sequence[str], all_coordinates: Sequence[str],
                         law: Callable) -> Callable:
    """``(q, qd) -> SX`` passive torques (N·m) of ``coordinates`` with per-coordinate parameters
    ``table[name]`` and ``law(q_i, qd_i, params)``; ``q``/``qd`` are over ``all_coordinates``."""
    idx = [list(all_coordinates).index(c) for c in coordinates]

    def evaluate(qv, qdv):
        return ca.vertcat(*[law(qv[i], qdv[i], table[c]) for i, c in zip(idx, coordinates)])

    return evaluate


def as_array(x) -> np.ndarray:
    return np.asarray(ca.DM(x)).reshape(-1)
