"""Typed settings of the predictive gait problem, validated on construction.

Defaults are the reference's (docs/formulation.md, "Transcription", "Cost" and "Bounds"):
N = 150, 1 m/s, weights metabolic 0.25, activation 2500 (exponent 10), acceleration 50,
passive torque 1000, trunk excitation 0.1, rates 0.001, TD tracking 0 (100 when tracking).
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields

from ..errors import ConfigError


def _check_nonneg(obj, prefix: str) -> None:
    for f in fields(obj):
        v = getattr(obj, f.name)
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            if v != v or v < 0:
                raise ConfigError(f"{prefix}.{f.name}", f"must be a non-negative number, got {v}")


@dataclass
class Weights:
    """Cost weights (dimensionless multipliers of the terms of docs/formulation.md, "Cost")."""

    metabolic: float = 0.25
    activation: float = 2500.0
    acceleration: float = 50.0
    passive_torque: float = 1000.0
    trunk_excitation: float = 0.1
    rates: float = 0.001
    tracking: float = 0.0
    metabolic_exponent: float = 2.0
    activation_exponent: float = 10.0

    def __post_init__(self):
        _check_nonneg(self, "weights")


@dataclass
class ProblemSettings:
    """Horizon, speed and which impairment pieces are on.

    * ``synergies``: synergies per leg (0 = independent muscle activations);
    * ``spasticity``: force and force-rate feedback on the spastic muscles;
    * ``track_td``: add the TD-kinematics tracking term (weight ``weights.tracking``).
    """

    mesh_intervals: int = 150
    collocation_degree: int = 3
    speed: float = 1.0  # m/s
    final_time: tuple[float, float, float] = (0.1, 2.0, 1.0)  # lower, upper, guess (s)
    synergies: int = 0
    spasticity: bool = False
    track_td: bool = False
    min_separation_calcn: float = 0.09  # m
    min_separation_tibia: float = 0.11  # m
    weights: Weights = field(default_factory=Weights)

    def __post_init__(self):
        if not isinstance(self.mesh_intervals, int) or self.mesh_intervals < 2:
            raise ConfigError("problem.mesh_intervals", f"must be an integer >= 2, got {self.mesh_intervals!r}")
        if self.collocation_degree not in (1, 2, 3, 4, 5):
            raise ConfigError("problem.collocation_degree", "must be 1..5")
        if not (self.speed > 0):
            raise ConfigError("problem.speed", f"must be positive (m/s), got {self.speed}")
        lo, up, g = self.final_time
        if not (0 < lo <= g <= up):
            raise ConfigError("problem.final_time", f"need 0 < lower <= guess <= upper (s), got {self.final_time}")
        if not isinstance(self.synergies, int) or self.synergies < 0:
            raise ConfigError("problem.synergies", f"must be a non-negative integer, got {self.synergies!r}")
        for name in ("min_separation_calcn", "min_separation_tibia"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and 0 <= v < 2.0):
                raise ConfigError(f"problem.{name}", f"must be a distance in [0, 2) m, got {v!r}")
        if self.track_td and self.weights.tracking <= 0:
            raise ConfigError("weights.tracking", "tracking is on but its weight is 0")
