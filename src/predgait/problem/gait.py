"""One builder for every gait problem on any :class:`~predgait.problem.system.GaitSystem`.

:class:`ProblemSpec` declares a problem: the horizon, the periodicity (full cycle, symmetric
half cycle or none), the imposed speed, the cost weights, the impairments (synergies,
spasticity, kinematics tracking) and further goals. :func:`build_problem` checks the
combination in one place and composes the pieces (docs/formulation.md). The muscle drive
follows the system's tendon:

* **compliant** (the reference's): activations with Raasch dynamics and their rates as
  controls (or synergies), the Hill equilibrium on the normalized tendon force, muscle,
  passive and damping torques on the muscle-driven joints, first-order torque actuators;
* **rigid** (Moco's DeGrooteFregly2016 examples): excitation controls with De Groote 2016
  activation dynamics, muscle forces from activation and geometry, ideal coordinate actuators
  and joint equilibrium; a model without muscles is driven by its actuators alone.

The scenario readers turn their sections into a :class:`ProblemSpec`
(:mod:`predgait.problem.predictive` and :mod:`predgait.problem.tracking`).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from ..errors import ConfigError
from .ocp import FinalTime, OptimalControlProblem, Piece
from .pieces import (AverageSpeed, JointBounds, KinematicsTracking, MuscleActivations, MuscleDrivenJoints,
                     Muscles, PassiveJoints, Separations, Skeleton, SpasticFeedback, SynergyActivations,
                     TorqueActuators)
from .pieces_excitation import (CoordinateActuators, ExcitationActivations, JointEquilibrium, MuscleEffort,
                                PassiveTorqueCost, RigidTendonMuscles, activation_constants)
from .settings import ProblemSettings
from .symmetry import SymmetricPeriodicity, WithoutPeriodicity
from .system import GaitSystem

CYCLES = ("full", "symmetric_half", "none")


@dataclass
class SpasticitySpec:
    """Spastic muscles (names in the system) with their feedback gains and thresholds."""

    muscles: tuple[str, ...]
    g_force: np.ndarray
    theta_force: np.ndarray
    g_rate: np.ndarray


def spasticity_of(system: GaitSystem, gains) -> SpasticitySpec:
    """The spastic feedback of ``gains`` (docs/formulation.md, "Impairments"): a ``gains.json`` of
    ``predgait estimate spasticity`` or a folder of the reference's estimation outputs, applied to
    both legs in the order [left muscles, right muscles]."""
    from pathlib import Path

    from ..data.neuro import load_gains_json, load_spasticity_gains

    g = load_spasticity_gains(gains) if Path(gains).is_dir() else load_gains_json(gains)
    names, g_force, g_rate, theta_force = g.bilateral()
    missing = [m for m in names if m not in system.muscles]
    if missing:
        raise ConfigError("problem.spasticity", f"spastic muscles {missing} are not in the model")
    return SpasticitySpec(tuple(names), np.asarray(g_force), np.asarray(theta_force), np.asarray(g_rate))


@dataclass
class TrackingSpec:
    """Reference trajectories (coordinates × N, physical units, time-normalized)."""

    coordinates: tuple[str, ...]
    q: np.ndarray


@dataclass(frozen=True)
class CostWeights:
    """Weights (–) and exponents of the cost terms (docs/formulation.md, "Cost"); a term of
    weight 0 is left out where the piece allows it.

    Both drives: ``acceleration`` (mean((q̈/its bound)²)), ``metabolic`` (Σ Ėᵖ / (n·mass), W/kg),
    ``activation`` (Σ aᵠ / n), ``tracking`` (the kinematics tracking term, not per distance).
    Both drives: ``passive_torque`` (mean(τ_pass²), N·m²; a rigid-tendon model's over
    ``system.passive_cost_torques``). Compliant drive: ``rates`` (mean of the squared activation
    and tendon-force rates / 100), ``actuator`` (mean(e²) of the torque actuators).
    Rigid drive: ``excitation`` (Σ eᵖ), ``actuator`` (Σ |e|ᵖ, divided by the number of actuators
    with ``actuator_mean``; the compliant drive's is always the mean of e²); ``per_distance``:
    these two divided by the distance travelled.
    """

    acceleration: float = 0.0
    metabolic: float = 0.0
    metabolic_exponent: float = 2.0
    activation: float = 0.0
    activation_exponent: float = 10.0
    rates: float = 0.0
    passive_torque: float = 0.0
    excitation: float = 0.0
    excitation_exponent: float = 3.0
    actuator: float = 0.0
    actuator_exponent: float = 2.0
    actuator_mean: bool = False
    per_distance: bool = True
    tracking: float = 0.0


@dataclass
class ProblemSpec:
    """A gait problem (module docstring). Units: SI, angles in rad.

    ``bounds``: q/q̇/q̈ bounds in the system's coordinate order; ``final_time``: (lower, upper,
    guess) s, equal for a fixed duration; ``speed``: the imposed average forward speed (m/s;
    None: no speed constraint), the distance taken to mesh point N − ``speed_end_offset`` (the
    reference's 1, docs/reference-differences.md); ``cycle``: plain periodicity of the states
    (``exclude``: q labels left free at the ends), the symmetric half cycle (``antisymmetric``:
    labels that change sign) or none; ``synergies`` per leg (0: independent activations);
    ``spasticity``, ``kinematics_tracking``: the impairment pieces' inputs; ``goals``: further
    pieces appended as they are (e.g. a tracking problem's), with their reference ``data``.
    """

    bounds: JointBounds
    mesh_intervals: int = 150
    collocation_degree: int = 3
    final_time: tuple[float, float, float] = (0.1, 2.0, 1.0)
    speed: float | None = 1.0
    speed_end_offset: int = 1
    cycle: Literal["full", "symmetric_half", "none"] = "full"
    exclude: tuple[str, ...] = ()
    antisymmetric: tuple[str, ...] = ()
    weights: CostWeights = field(default_factory=CostWeights)
    synergies: int = 0
    spasticity: SpasticitySpec | None = None
    kinematics_tracking: TrackingSpec | None = None
    goals: tuple[Piece, ...] = ()
    data: dict = field(default_factory=dict)


@dataclass
class GaitProblem:
    """The problem plus what post-processing needs to know about it."""

    ocp: OptimalControlProblem
    system: GaitSystem
    settings: ProblemSettings
    bounds: JointBounds
    extras: dict = field(default_factory=dict)


def compliant_drive(system: GaitSystem) -> bool:
    """Whether ``system``'s muscles are compliant-tendon ones, driven by activation rates."""
    return bool(system.muscles) and system.tendon == "compliant"


def check_spec(system: GaitSystem, spec: ProblemSpec) -> None:
    """Every rule on combining the pieces, in one place: a ConfigError naming the field."""
    n = len(system.coordinates)
    for name, b in (("q", spec.bounds.q), ("qd", spec.bounds.qd), ("qdd", spec.bounds.qdd)):
        if np.shape(b[0]) != (n,) or np.shape(b[1]) != (n,):
            raise ConfigError(f"problem.bounds.{name}", f"need {n} lower and upper values")
    if spec.cycle not in CYCLES:
        raise ConfigError("cycle", f"periodicity must be one of {CYCLES}, got {spec.cycle!r}")
    compliant = compliant_drive(system)
    w = spec.weights
    if compliant:   # each joint has one equation: its muscles, its actuator or its passive torque
        for a, b in (("muscle_coordinates", "torque_actuators"), ("residual_coordinates", "torque_actuators"),
                     ("residual_coordinates", "muscle_coordinates")):
            both = sorted(set(getattr(system, a)) & set(getattr(system, b)))
            if both:
                raise ConfigError("model.actuators" if "torque_actuators" in (a, b) else "model.muscle_coordinates",
                                  f"{both} are both {a.split('_')[0]}- and {b.split('_')[0].replace('torque', 'actuator')}"
                                  "-driven: a compliant-tendon drive gives each joint one equation")
    if spec.synergies and not compliant:
        raise ConfigError("problem.synergies", "synergies drive activation rates: they need compliant-tendon muscles")
    if spec.synergies and not system.legs:
        raise ConfigError("problem.synergies", "synergies need the muscles grouped by leg")
    fewest = min((len(m) for m in system.legs.values()), default=0)
    if spec.synergies > fewest > 0:
        raise ConfigError("problem.synergies", f"{spec.synergies} synergies per leg, but a leg has {fewest} muscles")
    if spec.spasticity is not None and not compliant:
        raise ConfigError("problem.spasticity", "spastic feedback acts on tendon force and its rate: it needs "
                                                "compliant-tendon muscles")
    if compliant and w.excitation:
        raise ConfigError("problem.excitation_weight", "compliant-tendon muscles have activation rates, not "
                                                       "excitations, as controls")
    if compliant and not w.per_distance:
        raise ConfigError("per_distance", "the compliant drive's cost terms are all per distance travelled")
    if compliant and w.actuator_exponent != 2.0:
        raise ConfigError("problem.actuator_exponent", "with compliant-tendon muscles the torque actuators cost "
                                                       "mean(e²)")
    if compliant and not w.actuator_mean:
        raise ConfigError("problem.actuator_mean", "with compliant-tendon muscles the torque actuators cost "
                                                   "mean(e²)")
    if not compliant and w.rates:
        raise ConfigError("problem.rates_weight", "rate terms belong to compliant-tendon muscles")
    if not compliant and w.passive_torque and system.passive_cost_torques is None:
        raise ConfigError("problem.passive_torque_weight", "the model has no passive torques on its muscle-driven "
                                                           "coordinates and declares no passive.cost_only ones")
    if spec.kinematics_tracking is not None:
        tr = spec.kinematics_tracking
        if w.tracking <= 0:
            raise ConfigError("problem.kinematics_tracking.weight", "tracking is on but its weight is 0")
        if tr.q.shape != (len(tr.coordinates), spec.mesh_intervals):
            raise ConfigError("problem.kinematics_tracking", f"the tracking reference is {tr.q.shape[0]} × {tr.q.shape[1]}, "
                                                  f"need {len(tr.coordinates)} × {spec.mesh_intervals}")
    if spec.speed is None and (compliant or w.acceleration or w.metabolic or w.activation or w.passive_torque or
                               (w.per_distance and (w.excitation or w.actuator))):
        raise ConfigError("problem.speed", "cost terms per distance (all of the compliant drive's) need an "
                                           "imposed speed")


def _compliant_pieces(system: GaitSystem, spec: ProblemSpec) -> list[Piece]:
    w = spec.weights
    if spec.synergies > 0:
        act = SynergyActivations(system, spec.synergies, w.rates)
    else:
        act = MuscleActivations(system, w.rates)
    out = [act, Muscles(system, w), MuscleDrivenJoints(system, w.passive_torque), TorqueActuators(system, w.actuator)]
    free = PassiveJoints(system)
    return out + [free] if free.coords else out


def _rigid_pieces(system: GaitSystem, spec: ProblemSpec) -> list[Piece]:
    w = spec.weights
    out: list[Piece] = []
    if system.muscles:
        out += [ExcitationActivations(system, w.excitation, w.excitation_exponent, per_distance=w.per_distance,
                                      **activation_constants(system)), RigidTendonMuscles(system)]
        if w.metabolic or w.activation:
            out.append(MuscleEffort(system, w.metabolic, w.activation, w.metabolic_exponent, w.activation_exponent))
    if w.passive_torque:
        out.append(PassiveTorqueCost(system, w.passive_torque))
    return out + [CoordinateActuators(system, w.actuator, w.actuator_exponent, per_distance=w.per_distance,
                                      mean=w.actuator_mean), JointEquilibrium(system)]


def build_problem(system: GaitSystem, spec: ProblemSpec, settings: ProblemSettings | None = None) -> GaitProblem:
    """The problem of ``spec`` on ``system`` (module docstring): skeleton, the drive's muscle
    and actuator pieces, separations, periodicity, speed, impairments, goals, in that order.
    ``settings``: what post-processing reads of the problem (mesh, speed, final time, which
    impairments are on); left out, they are derived from ``spec``, with the default weights, and
    a problem without an imposed speed must give them."""
    check_spec(system, spec)
    if settings is None and spec.speed is None:
        raise ValueError("a problem without an imposed speed needs its settings")
    w = spec.weights
    pieces: list[Piece] = [Skeleton(system, spec.bounds, w.acceleration, periodic_exclude=spec.exclude)]
    compliant = compliant_drive(system)
    pieces += _compliant_pieces(system, spec) if compliant else _rigid_pieces(system, spec)
    if system.separations:
        pieces.append(Separations(system))
    if spec.cycle != "full":
        pieces = [WithoutPeriodicity(p) for p in pieces]
    if spec.cycle == "symmetric_half":
        states = [v for p in pieces for v in p.variables() if v.kind == "state"]
        pieces.append(SymmetricPeriodicity(states, exclude={"q": spec.exclude}, antisymmetric=spec.antisymmetric))
    speed = None
    if spec.speed is not None:
        speed = AverageSpeed(system, spec.speed, end_offset=spec.speed_end_offset)
        pieces.append(speed)
    data = dict(spec.data)
    if spec.spasticity is not None:
        s = spec.spasticity
        pieces.append(SpasticFeedback(system, s.muscles, s.g_force, s.theta_force, s.g_rate))
    if spec.kinematics_tracking is not None:
        pieces.append(KinematicsTracking(system, spec.kinematics_tracking.coordinates,
                                         JointBounds.scale(spec.bounds.q), w.tracking))
        data["q_reference"] = spec.kinematics_tracking.q
    pieces += list(spec.goals)
    lo, up, g = spec.final_time
    ocp = OptimalControlProblem(pieces, FinalTime(lo, up, g), distance=None if speed is None else speed.distance,
                                data=data)
    if settings is None:
        settings = ProblemSettings(mesh_intervals=spec.mesh_intervals, collocation_degree=spec.collocation_degree,
                                   speed=spec.speed, final_time=spec.final_time, synergies=spec.synergies,
                                   spasticity=spec.spasticity is not None,
                                   track_td=spec.kinematics_tracking is not None)
    gp = GaitProblem(ocp=ocp, system=system, settings=settings, bounds=spec.bounds)
    gp.extras["symmetric"] = spec.cycle == "symmetric_half"
    return gp
