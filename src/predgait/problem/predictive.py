"""The excitation-driven predictive problem on any rigid-tendon system, optionally as a symmetric
half gait cycle.

:func:`predictive_problem` takes the :class:`~predgait.problem.system.GaitSystem` that
:func:`~predgait.problem.systems.build_system` makes of a model description (e.g.
gait10dof18musc: its muscles as rigid-tendon De Groote 2016 muscles on polynomials fitted to
OpenSim's paths, declared contact spheres and coordinate actuators) and poses an
excitation-driven problem (Σ|e|ᵖ per distance), imposed average speed, free final time and
either plain periodicity (full cycle) or the symmetric half cycle of
:mod:`predgait.problem.symmetry`.

Units: SI, angles in rad (the scenario reader converts degrees).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from .gait import GaitProblem
from .ocp import FinalTime, OptimalControlProblem
from .pieces import AverageSpeed, JointBounds, Skeleton as SkeletonPiece
from .pieces_excitation import (activation_constants, CoordinateActuators, ExcitationActivations, JointEquilibrium,
                            MuscleEffort, RigidTendonMuscles)
from .settings import ProblemSettings
from .symmetry import SymmetricPeriodicity, WithoutPeriodicity
from .system import GaitSystem


@dataclass
class PredictiveSpec:
    """The predictive problem: mesh, speed (m/s), final time (lower, upper, guess; s), cost
    weights (excitations: weight·Σ|e|ᵖ divided by distance), symmetric half cycle or full cycle.

    ``bounds``: q/q̇/q̈ bounds in the system's coordinate order (rad, m, per s, per s²);
    ``exclude``: state labels left free at the ends (the forward translation);
    ``antisymmetric``: labels that change sign between the ends of a half cycle (3-D models);
    ``metabolic_weight``, ``activation_weight`` (and exponents): the reference's muscle terms
    (:class:`~predgait.problem.pieces_excitation.MuscleEffort`); ``actuator_weight``/``_exponent``:
    the coordinate actuators' term (default: the excitation weight and exponent).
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
    metabolic_weight: float = 0.0
    activation_weight: float = 0.0
    metabolic_exponent: float = 2.0
    activation_exponent: float = 10.0
    actuator_weight: float | None = None       # None: the excitation weight and exponent
    actuator_exponent: float | None = None
    actuator_mean: bool = False                # the actuator term over the mean, not the sum


def predictive_problem(system: GaitSystem, spec: PredictiveSpec) -> GaitProblem:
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
    muscles = [ExcitationActivations(system, spec.excitation_weight, spec.excitation_exponent,
                                     **activation_constants(system)),
               RigidTendonMuscles(system)] if system.muscles else []   # none in a torque-driven model
    if system.muscles and (spec.metabolic_weight or spec.activation_weight):
        muscles.append(MuscleEffort(system, spec.metabolic_weight, spec.activation_weight,
                                    spec.metabolic_exponent, spec.activation_exponent))
    w_act = spec.excitation_weight if spec.actuator_weight is None else spec.actuator_weight
    p_act = spec.excitation_exponent if spec.actuator_exponent is None else spec.actuator_exponent
    pieces = [skel, *muscles, CoordinateActuators(system, w_act, p_act, mean=spec.actuator_mean),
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
    gp.extras.update({"predictive_spec": spec, "symmetric": spec.symmetric})
    return gp
