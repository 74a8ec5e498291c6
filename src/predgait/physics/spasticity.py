"""Muscle-spindle feedback dynamics of the spasticity variant (docs/formulation.md, "Impairments";
``spindleDynamics.m``).

``da/dt = (-a + g·s·σ(s))/τ`` with ``σ(s) = ½·tanh(b·(s - θ)) + ½``, ``b = 100``, ``τ = 0.03 s``.
For force feedback ``s = F̃T`` (–) with gain gFf and threshold θFf; for force-rate feedback
``s = dF̃T`` (1/s) with gain gdFf and threshold 0. Activations ``a`` are dimensionless; rates 1/s.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import casadi as ca
import numpy as np

from ..errors import ConfigError
from .activation import xp

__all__ = ["SpasticityParameters", "SUBJECT1_SPASTICITY", "feedback_dynamics", "force_feedback_dynamics",
           "force_rate_feedback_dynamics", "total_activation"]


@dataclass(frozen=True)
class SpasticityParameters:
    """Feedback parameters of ``n`` spastic muscles (1-D arrays of length n).

    ``g_force`` gFf (–), ``g_force_rate`` gdFf (s), ``theta_force`` θFf (–),
    ``theta_force_rate`` (1/s, 0 in the reference), ``tau`` (s), ``b`` steepness of σ (per unit of s).
    """

    muscles: tuple[str, ...]
    g_force: np.ndarray
    g_force_rate: np.ndarray
    theta_force: np.ndarray
    theta_force_rate: np.ndarray | None = None
    tau: float = 0.03
    b: float = 100.0

    def __post_init__(self):
        object.__setattr__(self, "muscles", tuple(self.muscles))
        n = len(self.muscles)
        if self.theta_force_rate is None:
            object.__setattr__(self, "theta_force_rate", np.zeros(n))
        for name in ("g_force", "g_force_rate", "theta_force", "theta_force_rate"):
            arr = np.atleast_1d(np.asarray(getattr(self, name), dtype=float))
            if arr.shape != (n,) or not np.all(np.isfinite(arr)):
                raise ConfigError(f"SpasticityParameters.{name}", f"needs {n} finite values, got {arr!r}")
            object.__setattr__(self, name, arr)
        for name in ("tau", "b"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ConfigError(f"SpasticityParameters.{name}", f"must be finite and > 0, got {v!r}")

    def mirrored(self, sides: Sequence[str] = ("l", "r")) -> "SpasticityParameters":
        """Same parameters for every side: muscles ``m_<side>`` for each side in order (the reference: L then R)."""
        k = len(sides)
        return SpasticityParameters(tuple(f"{m}_{s}" for s in sides for m in self.muscles),
                                    np.tile(self.g_force, k), np.tile(self.g_force_rate, k),
                                    np.tile(self.theta_force, k), np.tile(self.theta_force_rate, k),
                                    self.tau, self.b)


#: The table of docs/formulation.md, "Model constants" (subject1, bilateral): gains and gait
#: thresholds (minimum over 3 trials).
SUBJECT1_SPASTICITY = SpasticityParameters(
    muscles=("bi_fem_lh", "semimem", "semiten", "gas_med", "gas_lat"),
    g_force=np.array([0.3335317015, 0.3122133173, 0.0539109947, 0.2264930820, 0.1317475831]),
    g_force_rate=np.array([0.0951384585, 0.1038496237, 0.0253261273, 0.0478162006, 0.0318570276]),
    theta_force=np.array([0.0767260586, 0.1004675035, 0.0668228768, 0.0292421025, 0.0327935037]),
)


def _shape(p, m, *like):
    if m is ca:
        return ca.DM(np.asarray(p, float).reshape(-1, 1))
    nd = max([np.ndim(x) for x in like] + [1])
    return np.asarray(p, float).reshape((-1,) + (1,) * (nd - 1))


def feedback_dynamics(a, s, gain, threshold, tau: float = 0.03, b: float = 100.0):
    """``da/dt = (-a + gain·s·(½ tanh(b(s - threshold)) + ½))/tau`` (1/s); vectors over muscles."""
    m = xp(a, s)
    g, th = _shape(gain, m, a, s), _shape(threshold, m, a, s)
    return (-a + g * s * (0.5 * m.tanh(b * (s - th)) + 0.5)) / tau


def force_feedback_dynamics(a_Ff, FT_tilde, p: SpasticityParameters):
    """d(a_Ff)/dt (1/s) driven by the normalized tendon force F̃T (–)."""
    return feedback_dynamics(a_Ff, FT_tilde, p.g_force, p.theta_force, p.tau, p.b)


def force_rate_feedback_dynamics(a_dFf, dFT_tilde, p: SpasticityParameters):
    """d(a_dFf)/dt (1/s) driven by the normalized tendon force rate dF̃T (1/s)."""
    return feedback_dynamics(a_dFf, dFT_tilde, p.g_force_rate, p.theta_force_rate, p.tau, p.b)


def total_activation(a_ff, a_Ff, a_dFf):
    """Total activation of a spastic muscle: feedforward + force + force-rate feedback (–)."""
    return a_ff + a_Ff + a_dFf
