"""Assemble the full-gait-cycle predictive problem from a system, settings and bounds.

:func:`build_gait_problem` picks the pieces the settings ask for: independent activations
or synergies, spasticity feedback, TD tracking. Everything else is shared.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .ocp import FinalTime, OptimalControlProblem
from .pieces import (AverageSpeed, JointBounds, KinematicsTracking, MuscleActivations, MuscleDrivenJoints,
                     Muscles, Separations, Skeleton, SpasticFeedback, SynergyActivations, TorqueActuators)
from .settings import ProblemSettings
from .system import GaitSystem


@dataclass
class SpasticitySpec:
    """Spastic muscles (names in the system) with their feedback gains and thresholds."""

    muscles: tuple[str, ...]
    g_force: np.ndarray
    theta_force: np.ndarray
    g_rate: np.ndarray


@dataclass
class TrackingSpec:
    """Reference trajectories (coordinates × N, physical units, time-normalized)."""

    coordinates: tuple[str, ...]
    q: np.ndarray


@dataclass
class GaitProblem:
    """The problem plus what post-processing needs to know about it."""

    ocp: OptimalControlProblem
    system: GaitSystem
    settings: ProblemSettings
    bounds: JointBounds
    extras: dict = field(default_factory=dict)


def build_gait_problem(system: GaitSystem, settings: ProblemSettings, bounds: JointBounds,
                       spasticity: SpasticitySpec | None = None,
                       tracking: TrackingSpec | None = None) -> GaitProblem:
    """The full-cycle predictive problem (docs/formulation.md) for ``system``."""
    w = settings.weights
    skeleton = Skeleton(system, bounds, w.acceleration, periodic_exclude=(system.forward_coordinate,))
    pieces = [skeleton]
    if settings.synergies > 0:
        pieces.append(SynergyActivations(system, settings.synergies, w.rates))
    else:
        pieces.append(MuscleActivations(system, w.rates))
    pieces += [Muscles(system, w), MuscleDrivenJoints(system, w.passive_torque), TorqueActuators(system, w.trunk_excitation)]
    if system.separations:
        pieces.append(Separations(system))
    speed = AverageSpeed(system, settings.speed)
    pieces.append(speed)
    data = {}
    if settings.spasticity:
        if spasticity is None:
            raise ValueError("spasticity is on but no spastic muscles/gains were given")
        pieces.append(SpasticFeedback(system, spasticity.muscles, spasticity.g_force, spasticity.theta_force,
                                      spasticity.g_rate))
    if settings.track_td:
        if tracking is None:
            raise ValueError("tracking is on but no reference was given")
        if tracking.q.shape != (len(tracking.coordinates), settings.mesh_intervals):
            raise ValueError(f"tracking reference must be {len(tracking.coordinates)} × {settings.mesh_intervals}")
        pieces.append(KinematicsTracking(system, tracking.coordinates, JointBounds.scale(bounds.q), w.tracking))
        data["q_reference"] = tracking.q
    lo, up, g = settings.final_time
    ocp = OptimalControlProblem(pieces, FinalTime(lo, up, g), distance=speed.distance, data=data)
    return GaitProblem(ocp=ocp, system=system, settings=settings, bounds=bounds)
