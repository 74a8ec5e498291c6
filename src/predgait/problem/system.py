"""What the gait problem needs to know about a musculoskeletal model.

:class:`GaitSystem` is the seam between the physics layer and the problem pieces: a few
symbolic callables (skeleton with contact, muscle geometry, Hill equilibrium, metabolics,
passive torques) plus the names that say which coordinate is driven by what. Builders in
:mod:`predgait.problem.systems` make one from an .osim model and parameter files; the pieces
in :mod:`predgait.problem.pieces` only use this interface.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import casadi as ca


@dataclass
class SkeletonOutputs:
    """Skeleton + contact at one node.

    ``tau``: generalized forces (n,) the actuators must supply, τ = M q̈ + c − g − Jᵀ F_contact
    (N·m or N) in :attr:`GaitSystem.coordinates` order; ``grf``/``grm``: side → (3,) ground
    reaction force (N) and moment about the ground origin (N·m) in ground; ``points``: name →
    (3,) ground position (m) of named body-fixed points (for separation constraints).
    """

    tau: ca.SX
    grf: dict[str, ca.SX]
    grm: dict[str, ca.SX]
    points: dict[str, ca.SX]
    cop: dict[str, ca.SX] = field(default_factory=dict)


@dataclass
class MuscleOutputs:
    """Muscle quantities at one node (vectors over :attr:`GaitSystem.muscles`)."""

    residual: ca.SX  # Hill equilibrium residual (dimensionless), = 0
    tendon_force: ca.SX  # N
    moments: ca.SX  # (n_coordinates,) Σ MA·F^T per coordinate, N·m
    metabolic_rate: ca.SX  # W per muscle (smooth Bhargava 2004)
    extra: dict[str, ca.SX] = field(default_factory=dict)  # lMtilde, vM, Fpass, lMT, vMT, ...


@dataclass
class Separation:
    """Keep two body points apart in the ground's transverse (x–z) plane: ‖Δ‖² ∈ [min², max²]."""

    point_a: str
    point_b: str
    min_distance: float  # m
    max_distance: float = 2.0  # m


@dataclass
class GaitSystem:
    """A musculoskeletal model reduced to what the optimal control problem uses.

    Callables take and return CasADi SX expressions in physical units:

    * ``skeleton(q, qd, qdd) -> SkeletonOutputs``;
    * ``muscles(a, ft, dft, q, qd) -> MuscleOutputs`` with ``a`` the total activation,
      ``ft`` normalized tendon force, ``dft`` its time derivative (1/s);
    * ``passive_torques(q, qd) -> SX`` over :attr:`passive_coordinates` (N·m);
    * ``passive_cost_torques(q, qd) -> SX`` over :attr:`passive_cost_coordinates` (N·m): what
      the passive-torque cost term squares (docs/formulation.md, "Cost").
    """

    name: str
    coordinates: tuple[str, ...]
    muscles: tuple[str, ...]
    mass: float  # kg
    skeleton: Callable[[ca.SX, ca.SX, ca.SX], SkeletonOutputs]
    muscle_model: Callable[..., MuscleOutputs]
    passive_torques: Callable[[ca.SX, ca.SX], ca.SX]
    passive_coordinates: tuple[str, ...]
    residual_coordinates: tuple[str, ...]  # must have zero generalized force (e.g. pelvis)
    muscle_coordinates: tuple[str, ...]  # driven by muscles + passive torque + damping
    torque_actuators: dict[str, float]  # coordinate -> optimal torque (N·m)
    forward_coordinate: str  # the translation along the walking direction (m)
    legs: dict[str, tuple[int, ...]] = field(default_factory=dict)  # side -> muscle indices
    separations: tuple[Separation, ...] = ()
    joint_damping: float = 0.1  # N·m·s/rad on muscle-driven coordinates
    tendon_stiffness: float = 35.0
    tendon: str = "compliant"  # "compliant" (muscle_model(a, ft, dft, q, qd)) or "rigid" (muscle_model(a, q, qd))
    passive_cost_torques: Callable[[ca.SX, ca.SX], ca.SX] | None = None
    passive_cost_coordinates: tuple[str, ...] = ()
    # not muscle-driven coordinates whose passive torques act in a compliant drive's dynamics (the
    # model's own forces; the reference's trunk torques act nowhere)
    passive_acting: tuple[str, ...] = ()

    def index(self, names) -> list[int]:
        return [self.coordinates.index(n) for n in names]

    def muscle_index(self, names) -> list[int]:
        return [self.muscles.index(n) for n in names]
