"""Any OpenSim model as a predictive-gait problem: contact, actuators and muscle options declared
by the caller (a scenario), optionally as a symmetric half gait cycle.

Built for gait10dof18musc (10 coordinates, 18 muscles, no contact in the file), but nothing
here is specific to it:

* :func:`planar_system`: skeleton from the .osim file, smooth sphere contact on the declared
  bodies, the model's muscles as De Groote 2016 muscles with the given
  :class:`~predgait.physics.muscle.MuscleOptions` (rigid tendon only here), path geometry from
  polynomials fitted to OpenSim's paths (through the bridge, cached), ideal coordinate actuators;
* :func:`planar_problem`: excitation-driven problem (Σ|e|ᵖ per distance), imposed average speed,
  free final time and either plain periodicity (full cycle) or the symmetric half cycle of
  :mod:`predgait.problem.symmetry`.

Units: SI, angles in rad (the scenario reader converts degrees).
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable, Mapping, Sequence

import casadi as ca
import numpy as np

from ..errors import ConfigError
from ..osim.reader import read_osim
from ..physics.contact import ContactParameters
from ..physics.geometry_sampling import fit_polynomials
from ..physics.muscle import MuscleOptions, MuscleParameters, hill_equilibrium
from ..physics.polynomials import MusclePolynomials
from ..physics.skeleton import Skeleton
from .gait import GaitProblem
from .musculoskeletal import ContactSphere, skeleton_with_contact
from .ocp import FinalTime, OptimalControlProblem
from .pieces import AverageSpeed, JointBounds, Skeleton as SkeletonPiece
from .pieces_planar import CoordinateActuators, ExcitationActivations, JointEquilibrium, RigidTendonMuscles
from .settings import ProblemSettings
from .symmetry import SymmetricPeriodicity, WithoutPeriodicity, side_of
from .system import GaitSystem, MuscleOutputs


@dataclass(frozen=True)
class SphereSpec:
    """A contact sphere: ``name``, ``body``, ``center`` (m, body frame), ``radius`` (m)."""

    name: str
    body: str
    center: tuple[float, float, float]
    radius: float


@dataclass
class PlanarModelSpec:
    """What :func:`planar_system` needs besides the .osim file.

    ``contact``: shared :class:`ContactParameters` (its radius is replaced per sphere);
    ``actuators``: coordinate → optimal force (N·m or N); ``geometry_ranges``: coordinate →
    (lower, upper) rad sampled for the polynomial fit (default: the model's ranges);
    ``residual_coordinates``: unactuated coordinates (default: those of the joints to ground).
    """

    model: Path
    spheres: tuple[SphereSpec, ...]
    contact: ContactParameters = field(default_factory=ContactParameters)
    actuators: Mapping[str, float] = field(default_factory=dict)
    muscle_options: MuscleOptions = field(default_factory=lambda: MuscleOptions(tendon="rigid"))
    geometry_ranges: Mapping[str, tuple[float, float]] | None = None
    geometry_samples: int = 2000
    geometry_seed: int = 0
    forward_coordinate: str = "pelvis_tx"
    residual_coordinates: tuple[str, ...] | None = None


def muscle_parameters(model) -> MuscleParameters:
    """Hill parameters of the model's muscles (vmax = max_contraction_velocity·lopt, m/s)."""
    ms = model.muscles
    lopt = np.array([m.optimal_fiber_length for m in ms])
    return MuscleParameters(tuple(m.name for m in ms), np.array([m.max_isometric_force for m in ms]), lopt,
                            np.array([m.tendon_slack_length for m in ms]), np.array([m.pennation_angle for m in ms]),
                            np.array([m.max_contraction_velocity for m in ms]) * lopt)


def rigid_muscle_model(params: MuscleParameters, polys: MusclePolynomials, coordinates: Sequence[str],
                       options: MuscleOptions) -> Callable:
    """``(a, q, qd) -> MuscleOutputs`` for rigid-tendon De Groote muscles with polynomial geometry.

    ``a`` activation (muscles of ``params``), ``q`` rad|m and ``qd`` over ``coordinates``.
    ``moments`` (n_coordinates,) = MAᵀ·F_T in N·m; ``residual`` is empty (no equilibrium).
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
    fn = ca.Function("rigid_muscles", [a, q, qd], [hs.FT, moments] + [extra[k] for k in names], {"cse": True})

    def evaluate(av, qv, qdv) -> MuscleOutputs:
        r = fn(av, qv, qdv)
        return MuscleOutputs(residual=ca.SX(0, 1), tendon_force=r[0], moments=r[1], metabolic_rate=ca.SX(0, 1),
                             extra=dict(zip(names, r[2:])))

    evaluate.function = fn
    return evaluate


def ground_coordinates(model) -> tuple[str, ...]:
    """Coordinates of the joints whose parent is ground (the floating base)."""
    out = []
    for j in model.joints:
        if j.parent == "ground":
            out.extend(j.coordinates)
    return tuple(out)


def planar_system(spec: PlanarModelSpec, polynomials: MusclePolynomials | None = None) -> GaitSystem:
    """The :class:`GaitSystem` of ``spec`` (see module docstring); ``polynomials`` skips the fit."""
    model = read_osim(spec.model, opensim4_rounding=True)
    skel = Skeleton(model)
    coords = skel.coordinate_names
    for what, names in (("actuators", spec.actuators), ("forward_coordinate", [spec.forward_coordinate])):
        bad = [c for c in names if c not in coords]
        if bad:
            raise ConfigError(f"model.{what}", f"unknown coordinates {bad} (model has {list(coords)})")
    spheres = []
    for s in spec.spheres:
        if s.body not in skel.body_names:
            raise ConfigError("model.contact.spheres", f"sphere {s.name}: no body {s.body!r} in the model")
        side = side_of(s.body) or "c"
        params = replace(spec.contact, radius=float(s.radius))
        spheres.append(ContactSphere(s.name, s.body, tuple(float(x) for x in s.center), side, params))
    sk = skeleton_with_contact(skel, spheres, {})
    params = muscle_parameters(model)
    if polynomials is None:
        polynomials, _ = fit_polynomials(spec.model, samples=spec.geometry_samples, seed=spec.geometry_seed,
                                         muscles=list(params.names), ranges=spec.geometry_ranges)
    muscles = rigid_muscle_model(params, polynomials, coords, spec.muscle_options)
    residual = spec.residual_coordinates or ground_coordinates(model)
    legs: dict[str, list[int]] = {}
    for i, m in enumerate(params.names):
        s = side_of(m)
        if s:
            legs.setdefault(s, []).append(i)
    system = GaitSystem(
        name=Path(spec.model).stem, coordinates=coords, muscles=params.names, mass=skel.total_mass(),
        skeleton=sk, muscle_model=muscles, passive_torques=lambda q, qd: ca.SX(0, 1), passive_coordinates=(),
        residual_coordinates=tuple(residual), muscle_coordinates=tuple(polynomials.coordinates),
        torque_actuators={c: float(f) for c, f in spec.actuators.items()}, forward_coordinate=spec.forward_coordinate,
        legs={s: tuple(v) for s, v in legs.items()}, joint_damping=0.0)
    system.extras = {"skeleton": skel, "model": model, "polynomials": polynomials, "muscle_parameters": params,
                     "spheres": tuple(spheres)}
    return system


@dataclass
class PlanarProblemSpec:
    """The predictive problem: mesh, speed (m/s), final time (lower, upper, guess; s), cost
    weights (excitations: weight·Σ|e|ᵖ divided by distance), symmetric half cycle or full cycle.

    ``bounds``: q/q̇/q̈ bounds in the system's coordinate order (rad, m, per s, per s²);
    ``exclude``: state labels left free at the ends (the forward translation);
    ``antisymmetric``: labels that change sign between the ends of a half cycle (3-D models).
    """

    bounds: JointBounds
    mesh_intervals: int = 50
    speed: float = 1.2
    final_time: tuple[float, float, float] = (0.4, 0.8, 0.6)
    symmetric: bool = True
    excitation_weight: float = 10.0
    excitation_exponent: float = 3.0
    acceleration_weight: float = 0.0
    exclude: tuple[str, ...] = ("pelvis_tx",)
    antisymmetric: tuple[str, ...] = ()
    collocation_degree: int = 3


def planar_problem(system: GaitSystem, spec: PlanarProblemSpec) -> GaitProblem:
    """The excitation-driven predictive problem of ``spec`` on ``system`` (module docstring).

    Pieces: skeleton (implicit: q̈ controls, zero residual forces on the floating base),
    excitation-driven activations, rigid-tendon muscles, coordinate actuators, joint
    equilibrium, average speed over the whole horizon; with ``spec.symmetric`` the plain
    periodicity is replaced by :class:`SymmetricPeriodicity` of q (minus ``exclude``), q̇ and a.
    """
    n = len(system.coordinates)
    for name, b in (("q", spec.bounds.q), ("qd", spec.bounds.qd), ("qdd", spec.bounds.qdd)):
        if np.shape(b[0]) != (n,) or np.shape(b[1]) != (n,):
            raise ConfigError(f"problem.bounds.{name}", f"need {n} lower and upper values")
    ex = spec.exclude
    skel = SkeletonPiece(system, spec.bounds, spec.acceleration_weight, periodic_exclude=ex)
    pieces = [skel, ExcitationActivations(system, spec.excitation_weight, spec.excitation_exponent),
              RigidTendonMuscles(system), CoordinateActuators(system, spec.excitation_weight, spec.excitation_exponent),
              JointEquilibrium(system)]
    if spec.symmetric:
        pieces = [WithoutPeriodicity(p) for p in pieces]
        states = [v for p in pieces for v in p.variables() if v.kind == "state"]
        pieces.append(SymmetricPeriodicity(states, exclude={"q": ex}, antisymmetric=spec.antisymmetric))
    speed = AverageSpeed(system, spec.speed, end_offset=0)
    pieces.append(speed)
    lo, up, g = spec.final_time
    ocp = OptimalControlProblem(pieces, FinalTime(lo, up, g), distance=speed.distance)
    settings = ProblemSettings(mesh_intervals=spec.mesh_intervals, collocation_degree=spec.collocation_degree,
                               speed=spec.speed, final_time=spec.final_time)
    gp = GaitProblem(ocp=ocp, system=system, settings=settings, bounds=spec.bounds)
    gp.extras.update({"planar_spec": spec, "symmetric": spec.symmetric})
    return gp
