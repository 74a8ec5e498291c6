"""The predictive problem of an OpenSim-model scenario on any system, optionally as a symmetric
half gait cycle.

:func:`predictive_problem` takes the :class:`~predgait.problem.system.GaitSystem` that
:func:`~predgait.problem.systems.build_system` makes of a model description (e.g.
gait10dof18musc: its muscles as rigid-tendon De Groote 2016 muscles on polynomials fitted to
OpenSim's paths, declared contact spheres and coordinate actuators) and poses, through
:func:`~predgait.problem.gait.build_problem`, the drive its tendons call for: excitations and
their cost Σ|e|ᵖ per distance with rigid tendons, activation rates with compliant ones; the
reference's muscle, acceleration and passive-torque terms when weighted; imposed average speed,
free final time and either plain periodicity (full cycle) or the symmetric half cycle of
:mod:`predgait.problem.symmetry`.

Units: SI, angles in rad (the scenario reader converts degrees).
"""
from __future__ import annotations

from dataclasses import dataclass


from .gait import CostWeights, GaitProblem, ProblemSpec, SpasticitySpec, TrackingSpec, build_problem
from .pieces import JointBounds
from .settings import ProblemSettings, Weights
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
    the coordinate actuators' term (default: the excitation weight and exponent);
    ``passive_torque_weight``: the reference's passive-torque term
    (:class:`~predgait.problem.pieces_excitation.PassiveTorqueCost`); ``rates_weight`` and
    ``synergies``: a compliant-tendon model's rate terms and synergies per leg; ``spasticity``,
    ``kinematics_tracking`` (weight ``tracking_weight``): the impairment pieces' inputs.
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
    passive_torque_weight: float = 0.0         # the reference's passive-torque term (N·m², per distance)
    rates_weight: float = 0.0                  # compliant tendons: the activation and tendon-force rate terms
    synergies: int = 0                         # compliant tendons: synergies per leg (0: independent activations)
    spasticity: SpasticitySpec | None = None   # compliant tendons: spastic feedback
    kinematics_tracking: TrackingSpec | None = None
    tracking_weight: float = 0.0               # the kinematics-tracking term (not per distance)
    speed_end_offset: int = 0                  # the distance to mesh point N − offset (the reference's 1)


def as_problem_spec(spec: PredictiveSpec) -> ProblemSpec:
    """The :class:`~predgait.problem.gait.ProblemSpec` of ``spec`` (module docstring)."""
    w_act = spec.excitation_weight if spec.actuator_weight is None else spec.actuator_weight
    p_act = spec.excitation_exponent if spec.actuator_exponent is None else spec.actuator_exponent
    weights = CostWeights(acceleration=spec.acceleration_weight, metabolic=spec.metabolic_weight,
                          metabolic_exponent=spec.metabolic_exponent, activation=spec.activation_weight,
                          activation_exponent=spec.activation_exponent, excitation=spec.excitation_weight,
                          excitation_exponent=spec.excitation_exponent, actuator=w_act, actuator_exponent=p_act,
                          actuator_mean=spec.actuator_mean, passive_torque=spec.passive_torque_weight,
                          rates=spec.rates_weight, tracking=spec.tracking_weight)
    return ProblemSpec(spec.bounds, spec.mesh_intervals, spec.collocation_degree, tuple(spec.final_time), spec.speed,
                       speed_end_offset=spec.speed_end_offset, cycle="symmetric_half" if spec.symmetric else "full",
                       exclude=tuple(spec.exclude), antisymmetric=tuple(spec.antisymmetric), weights=weights,
                       synergies=spec.synergies, spasticity=spec.spasticity,
                       kinematics_tracking=spec.kinematics_tracking)


def predictive_problem(system: GaitSystem, spec: PredictiveSpec) -> GaitProblem:
    """The predictive problem of ``spec`` on ``system`` (module docstring), built by
    :func:`~predgait.problem.gait.build_problem`: skeleton (implicit: q̈ controls, zero residual
    forces on the floating base), the muscle drive of the system's tendons, actuators, average
    speed over the whole horizon; with ``spec.symmetric`` the symmetric half cycle of the states
    (q minus ``exclude``)."""
    settings = ProblemSettings(mesh_intervals=spec.mesh_intervals, collocation_degree=spec.collocation_degree,
                               speed=spec.speed, final_time=spec.final_time, synergies=spec.synergies,
                               spasticity=spec.spasticity is not None,
                               track_td=spec.kinematics_tracking is not None,
                               weights=Weights(tracking=spec.tracking_weight))
    gp = build_problem(system, as_problem_spec(spec), settings)
    gp.extras["predictive_spec"] = spec
    return gp
