"""Passive joint torques (docs/formulation.md, "Model constants"; ``PassiveTorquesData.m`` /
``f_PassiveTorques``).

``τ_pass(q, q̇) = k1·exp(k2·(q - θ2)) + k3·exp(k4·(q - θ1)) - 0.001·q̇``  (N·m), q in rad,
q̇ in rad/s. θ1 is the lower and θ2 the upper limit: the parameter vector is ``[θ1 θ2]`` but
the first exponential uses θ2 ("inverted on purpose"), so the k1 term (k1 < 0) resists motion
beyond the upper limit and the k3 term (k3 > 0) below the lower limit.

Parameters are tabulated per *joint type* (:data:`PASSIVE_TORQUE_TABLE`) and applied to named
coordinates through a mapping coordinate name -> joint type
(:data:`SUBJECT1_COORDINATE_JOINT_TYPES` for ``subject1_MRI.osim``), never per side.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, Sequence

import casadi as ca
import numpy as np

from .activation import xp

__all__ = ["PassiveJointParameters", "PASSIVE_TORQUE_TABLE", "SUBJECT1_COORDINATE_JOINT_TYPES",
           "PASSIVE_DAMPING", "passive_torque", "passive_torques"]

PASSIVE_DAMPING = 0.001  #: linear damping inside τ_pass (N·m·s/rad)


@dataclass(frozen=True)
class PassiveJointParameters:
    """``k1`` (N·m), ``k2`` (1/rad), ``k3`` (N·m), ``k4`` (1/rad), ``theta1`` lower and ``theta2``
    upper limit (rad)."""

    k1: float
    k2: float
    k3: float
    k4: float
    theta1: float
    theta2: float


def _p(k1, k2, k3, k4, t1, t2):
    return PassiveJointParameters(k1, k2, k3, k4, t1, t2)


#: The table of docs/formulation.md, "Model constants", keyed by joint type (same parameters for
#: left and right).
PASSIVE_TORQUE_TABLE: dict[str, PassiveJointParameters] = {
    "hip_flexion": _p(-2.44, 5.05, 1.51, -21.88, -0.6981, 1.81),
    "hip_adduction": _p(-0.03, 14.94, 0.03, -14.94, -0.5, 0.5),
    "hip_rotation": _p(-0.03, 14.94, 0.03, -14.94, -0.92, 0.92),
    "knee": _p(-11.03, 11.33, 6.09, -33.94, -0.13, 2.4),
    "ankle": _p(-2.03, 38.11, 0.18, -12.12, -0.74, 0.52),
    "subtalar": _p(-60.21, 16.32, 60.21, -16.32, -0.65, 0.65),
    "mtp": _p(-0.9, 14.87, 0.18, -70.08, 0.0, math.radians(65.0)),
    "trunk_extension": _p(-0.35, 30.72, 0.25, -20.36, -0.5235987756, 0.17),
    "trunk_bending": _p(-0.25, 20.36, 0.25, -20.36, -0.3490658504, 0.3490658504),
    "trunk_rotation": _p(-0.25, 20.36, 0.25, -20.36, -0.3490658504, 0.3490658504),
}

#: Coordinate names of ``subject1_MRI.osim`` -> joint type of :data:`PASSIVE_TORQUE_TABLE`.
SUBJECT1_COORDINATE_JOINT_TYPES: dict[str, str] = {
    **{f"{stem}_{side}": jt for side in ("l", "r") for stem, jt in (
        ("hip_flex", "hip_flexion"), ("hip_add", "hip_adduction"), ("hip_rot", "hip_rotation"),
        ("knee_flex", "knee"), ("ankle_flex", "ankle"), ("subt_angle", "subtalar"), ("toe_angle", "mtp"))},
    "lumbar_pitch": "trunk_extension", "lumbar_roll": "trunk_bending", "lumbar_yaw": "trunk_rotation",
}


def passive_torque(q, qd, p: PassiveJointParameters, damping: float = PASSIVE_DAMPING):
    """τ_pass (N·m) of one joint type for angle ``q`` (rad) and velocity ``qd`` (rad/s)."""
    m = xp(q, qd)
    return p.k1 * m.exp(p.k2 * (q - p.theta2)) + p.k3 * m.exp(p.k4 * (q - p.theta1)) - damping * qd


def passive_torques(q, qd, coordinates: Sequence[str],
                    mapping: Mapping[str, str] = SUBJECT1_COORDINATE_JOINT_TYPES,
                    table: Mapping[str, PassiveJointParameters] = PASSIVE_TORQUE_TABLE,
                    damping: float = PASSIVE_DAMPING):
    """Vector of τ_pass (N·m) for the named ``coordinates``.

    ``q`` (rad), ``qd`` (rad/s): vectors in the order of ``coordinates`` (casadi columns, or
    numpy arrays of shape (n,) or (n, S)). Each name is mapped to a joint type by ``mapping``
    and to its parameters by ``table``; an unmapped name raises ``KeyError`` naming it.
    """
    unknown = [c for c in coordinates if c not in mapping or mapping[c] not in table]
    if unknown:
        raise KeyError(f"no passive-torque parameters for coordinates {unknown}; "
                       f"mapping knows {sorted(mapping)}, table knows {sorted(table)}")
    rows = np.array([[getattr(table[mapping[c]], f) for f in ("k1", "k2", "k3", "k4", "theta1", "theta2")]
                     for c in coordinates], dtype=float)
    m = xp(q, qd)
    if m is ca:
        cols = [ca.DM(rows[:, i]) for i in range(6)]
    else:
        nd = max(np.ndim(q), np.ndim(qd), 1)
        cols = [rows[:, i].reshape((-1,) + (1,) * (nd - 1)) for i in range(6)]
    k1, k2, k3, k4, t1, t2 = cols
    return k1 * m.exp(k2 * (q - t2)) + k3 * m.exp(k4 * (q - t1)) - damping * qd
