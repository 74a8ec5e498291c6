"""Muscle activation dynamics and trunk actuator dynamics (docs/formulation.md,
"Model", "Transcription" and "Model constants").

Every function takes casadi ``SX``/``MX``/``DM`` or numpy inputs (column vectors over muscles
for casadi; any broadcastable arrays for numpy) and returns the same kind.

Units: activation ``a`` and excitation ``e`` are dimensionless in [0, 1]; activation rate
``vA = da/dt`` in 1/s; time constants in s.
"""
from __future__ import annotations

import types

import casadi as ca
import numpy as np

__all__ = [
    "TAU_ACTIVATION", "TAU_DEACTIVATION", "TAU_TRUNK", "xp", "raasch_activation_bounds",
    "activation_rate_bounds", "excitation_from_activation_rate", "activation_dynamics_degroote2016",
    "trunk_activation_dynamics",
]

TAU_ACTIVATION = 0.015  #: activation time constant τa (s), docs/formulation.md, "Model constants"
TAU_DEACTIVATION = 0.060  #: deactivation time constant τd (s), docs/formulation.md, "Model constants"
TAU_TRUNK = 0.035  #: trunk actuator time constant (s), docs/formulation.md, "Model constants"

_CASADI_TYPES = (ca.SX, ca.MX, ca.DM)


def xp(*args) -> types.ModuleType:
    """The array namespace for ``args``: :mod:`casadi` if any is a casadi type, else :mod:`numpy`.

    Both namespaces provide ``exp, log, sqrt, tanh, sin, cos, fmin, fmax`` with the same
    meaning, which is all the physics modules use.
    """
    return ca if any(isinstance(a, _CASADI_TYPES) for a in args) else np


def raasch_activation_bounds(a, vA, tau_a: float = TAU_ACTIVATION, tau_d: float = TAU_DEACTIVATION):
    """Implicit activation-rate bounds of De Groote et al. 2009
    (docs/formulation.md, "Transcription", constraint 4).

    Returns ``(lower, upper)`` with the constraints ``lower >= 0`` and ``upper <= 1/tau_a``:
    ``lower = vA + a/tau_d`` (1/s) and ``upper = vA + a/tau_a`` (1/s). They are the activation
    rates of the Raasch model at excitation 0 and 1, so they keep the recovered excitation
    (:func:`excitation_from_activation_rate`) in [0, 1].
    """
    return vA + a / tau_d, vA + a / tau_a


def activation_rate_bounds(a, tau_a: float = TAU_ACTIVATION, tau_d: float = TAU_DEACTIVATION):
    """Explicit form of the Raasch bounds: ``(vA_min, vA_max) = (-a/tau_d, (1 - a)/tau_a)`` in 1/s."""
    return -a / tau_d, (1 - a) / tau_a


def excitation_from_activation_rate(a, vA, tau_a: float = TAU_ACTIVATION, tau_d: float = TAU_DEACTIVATION):
    """Excitation recovered from activation and its rate by the Raasch inversion
    (docs/formulation.md, "Transcription", constraint 4).

    ``vA <= 0``: ``e = tau_d*vA + a``; otherwise, with ``c1 = 1/tau_a - 1/tau_d`` and
    ``c2 = 1/tau_d``: ``e = (a*c1 - c2 + sqrt((c2 + c1*a)^2 + 4*c1*vA)) / (2*c1)``.

    This inverts ``vA = (e - a)*(e*c1 + c2)`` (De Groote 2009). The switch at ``vA = 0`` is
    continuous (both branches give ``e = a``); the square root is evaluated on ``max(vA, 0)``
    so it stays real on the other branch. Dimensionless result; ``vA`` in 1/s.
    """
    m = xp(a, vA)
    c1 = 1.0 / tau_a - 1.0 / tau_d
    c2 = 1.0 / tau_d
    vpos = m.fmax(vA, 0.0)
    e_up = (a * c1 - c2 + m.sqrt((c2 + c1 * a) ** 2 + 4 * c1 * vpos)) / (2 * c1)
    e_down = tau_d * vA + a
    if m is ca:
        return ca.if_else(vA <= 0, e_down, e_up)
    return np.where(np.asarray(vA) <= 0, e_down, e_up)


def activation_dynamics_degroote2016(e, a, tau_a: float = TAU_ACTIVATION, tau_d: float = TAU_DEACTIVATION,
                                     b: float = 0.1):
    """Smooth explicit activation dynamics of De Groote et al. 2016, da/dt in 1/s
    (docs/formulation.md, "Model constants").

    ``da/dt = [(f + 1/2)/(tau_a*(0.5 + 1.5a)) + (0.5 + 1.5a)*(1/2 - f)/tau_d]*(e - a)`` with
    ``f = tanh(b*(e - a))/2`` and ``b = 0.1`` (the reference's value, also OpenSim's
    DeGrooteFregly2016Muscle ``tanhSteepness``).
    """
    m = xp(e, a)
    f = 0.5 * m.tanh(b * (e - a))
    z = 0.5 + 1.5 * a
    return ((f + 0.5) / (tau_a * z) + z * (0.5 - f) / tau_d) * (e - a)


def trunk_activation_dynamics(e_b, a_b, tau: float = TAU_TRUNK):
    """First-order trunk actuator dynamics (docs/formulation.md, "Model"):
    ``da_b/dt = (e_b - a_b)/tau`` in 1/s.

    ``e_b, a_b`` are in [-1, 1]; the torque is ``150*a_b`` N·m (applied by the caller).
    """
    return (e_b - a_b) / tau
