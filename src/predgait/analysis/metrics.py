"""Gait metrics of a predicted cycle (docs/formulation.md, "Gait measures"), as pure functions on numpy arrays.

Conventions: arrays are **time-major**, one row per mesh point k = 0 … N−1 (the points where
the NLP evaluates its outputs; t_k = k·h, h = tf/N), shape (N,) or (N, C). Where the end
point k = N is needed (cycle displacement) the caller passes N+1 samples and the docstring
says so. The reference's MATLAB indices 1 … N map to 0 … N−1 here: its "mesh point N" is
row N−1, its "N+1" is the end point (row N).

Units: positions m, forces N, metabolic rates W, mass kg, time s, angles as the docstring says
(the knee metrics take degrees).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..data.processing import heel_strike_index, interp_to_grid, rmse

__all__ = [
    "BASAL_W_PER_KG", "HEEL_STRIKE_THRESHOLD_N", "forward_distance", "cost_of_transport", "stride_length",
    "step_width", "gait_cycle_duration", "average_speed", "CycleReconstruction", "reconstruct_cycle",
    "knee_rmse_deg", "stance_mask", "stance_knee_flexion",
]

#: Basal metabolic rate added to the muscles' rate in the COT (W/kg; docs/formulation.md, "Gait measures").
BASAL_W_PER_KG = 1.2
#: Vertical-GRF threshold (N) separating stance from swing for heel strike (docs/formulation.md, "Gait measures").
HEEL_STRIKE_THRESHOLD_N = 30.0


def _vec(x, what: str) -> np.ndarray:
    a = np.asarray(x, dtype=float).reshape(-1)
    if a.size == 0:
        raise ValueError(f"{what} is empty")
    return a


def _points(p, what: str) -> np.ndarray:
    a = np.asarray(p, dtype=float)
    if a.ndim != 2 or a.shape[1] != 3 or a.shape[0] < 2:
        raise ValueError(f"{what} must be (N, 3) with N >= 2 (m, ground frame), got {a.shape}")
    return a


def forward_distance(forward_position, n: int | None = None) -> float:
    """The reference's distance D = x[n−1] − x[0] (m), MATLAB's q_tx(N) − q_tx(1).

    ``forward_position``: pelvis forward translation (m) at mesh points 0 …; ``n`` is the number
    of mesh intervals N (default: the length of the array, i.e. pass the N mesh points 0 … N−1).
    D spans (N−1)/N of the cycle, like the speed constraint (docs/formulation.md, "Transcription").
    """
    x = _vec(forward_position, "forward_position")
    n = x.size if n is None else int(n)
    if not 2 <= n <= x.size:
        raise ValueError(f"need 2 <= n <= {x.size}, got {n}")
    return float(x[n - 1] - x[0])


def cost_of_transport(metabolic_rate, mass: float, time, forward_position,
                      basal_w_per_kg: float = BASAL_W_PER_KG) -> float:
    """Metabolic cost of transport (J kg⁻¹ m⁻¹, basal rate **included**; docs/formulation.md, "Gait measures").

    Ė_tot,k = basal·m + Σ_muscles Ė_k (W) is integrated with the trapezoid rule over the N mesh
    times t = 0, h, …, (N−1)h, then divided by the mass m and by D = x[N−1] − x[0].

    Args:
        metabolic_rate: (N, M) W per muscle, or (N,) W summed over muscles, at mesh points 0 … N−1.
        mass: body mass, kg. time: (N,) mesh times, s.
        forward_position: (≥ N,) pelvis forward translation, m (rows 0 … N−1 are used).
        basal_w_per_kg: basal rate, W/kg (1.2 in the reference).
    """
    e = np.asarray(metabolic_rate, dtype=float)
    e = e.sum(axis=1) if e.ndim == 2 else e.reshape(-1)
    t = _vec(time, "time")
    if e.shape != t.shape:
        raise ValueError(f"metabolic_rate has {e.shape[0]} rows, time {t.size}")
    if not mass > 0:
        raise ValueError(f"mass must be positive (kg), got {mass}")
    d = forward_distance(forward_position, t.size)
    if d == 0:
        raise ValueError("forward distance D is zero; COT undefined")
    rate = basal_w_per_kg * mass + e  # W
    energy = float(np.sum(0.5 * (rate[1:] + rate[:-1]) * np.diff(t)))  # J, trapezoid rule
    return float(energy / mass / d)


def stride_length(calcn_r) -> float:
    """Stride length (m): ‖(x, z) of the right calcaneus origin at row N−1 minus row 0‖
    (docs/formulation.md, "Gait measures").

    ``calcn_r``: (N, 3) positions (m, ground frame, y up) at mesh points 0 … N−1. Like D it spans
    (N−1)/N of the cycle (the reference's "mesh point N minus mesh point 1").
    """
    p = _points(calcn_r, "calcn_r")
    d = p[-1] - p[0]
    return float(np.hypot(d[0], d[2]))


def step_width(calcn_r, calcn_l, ddof: int = 1) -> tuple[float, float]:
    """Mean and standard deviation (m) of |z_calcn,r − z_calcn,l| over the N mesh points
    (docs/formulation.md, "Gait measures").

    ``calcn_r``, ``calcn_l``: (N, 3) positions, m, ground frame (z lateral). ``ddof=1`` is MATLAB's
    ``std`` (normalized by N−1).
    """
    r, l = _points(calcn_r, "calcn_r"), _points(calcn_l, "calcn_l")
    if r.shape != l.shape:
        raise ValueError(f"calcn_r {r.shape} and calcn_l {l.shape} differ")
    w = np.abs(r[:, 2] - l[:, 2])
    return float(w.mean()), float(w.std(ddof=ddof))


def gait_cycle_duration(time) -> float:
    """Gait-cycle duration tf = N·h (s) from the N mesh times t_k = k·h (docs/formulation.md, "Gait measures";
    the reference's N·tgrid(2))."""
    t = _vec(time, "time")
    if t.size < 2:
        raise ValueError("need at least two mesh times")
    h = t[1] - t[0]
    if not h > 0 or not np.allclose(np.diff(t), h, rtol=1e-9, atol=1e-12):
        raise ValueError("mesh times must be uniform and increasing")
    return float(t.size * h)


def average_speed(forward_position, tf: float, full_cycle: bool = True) -> float:
    """Average forward speed (m/s).

    ``full_cycle=True``: (x[N] − x[0]) / tf with ``forward_position`` holding the N+1 mesh points
    0 … N (the true speed over the cycle). ``full_cycle=False``: the constrained quantity
    (docs/formulation.md, "Transcription"), D / tf with D = x[N−1] − x[0] (also from the N+1 points).
    """
    x = _vec(forward_position, "forward_position")
    if not tf > 0:
        raise ValueError(f"tf must be positive (s), got {tf}")
    if x.size < 3:
        raise ValueError("need the N+1 mesh points (N >= 2)")
    d = x[-1] - x[0] if full_cycle else x[-2] - x[0]
    return float(d / tf)


@dataclass(frozen=True)
class CycleReconstruction:
    """How to re-order a periodic cycle of N mesh points to start at a heel strike
    (docs/formulation.md, "Gait measures").

    ``start``: mesh index of heel strike (0 when ``found`` is False); ``side``: 'r'/'l';
    ``offsets``: (N,) forward shift (m) that makes a forward position continuous and zero at
    heel strike after rotation (the wrapped part gets the cycle displacement x[N] − x[0]);
    ``threshold``: the vertical-GRF threshold used, N.
    """

    start: int
    side: str
    found: bool
    threshold: float
    offsets: np.ndarray

    @property
    def n(self) -> int:
        return int(self.offsets.size)

    @property
    def order(self) -> np.ndarray:
        """Original mesh index of each rotated row."""
        return (np.arange(self.n) + self.start) % self.n

    @property
    def percent(self) -> np.ndarray:
        """(N,) % of the gait cycle of each rotated row: 100·k/N."""
        return 100.0 * np.arange(self.n) / self.n

    def rotate(self, array) -> np.ndarray:
        """Rows of a (N,) or (N, C) array re-ordered to start at heel strike (units kept)."""
        a = np.asarray(array, dtype=float)
        if a.shape[0] != self.n:
            raise ValueError(f"array has {a.shape[0]} rows, the cycle {self.n}")
        return a[self.order]

    def rotate_forward(self, positions) -> np.ndarray:
        """Rotate forward positions (m; (N,) or the x column of (N, 3)) and apply ``offsets``."""
        a = self.rotate(positions)
        if a.ndim == 1:
            return a + self.offsets
        out = a.copy()
        out[:, 0] += self.offsets
        return out


def reconstruct_cycle(vgrf, forward_position, side: str = "r",
                      threshold: float = HEEL_STRIKE_THRESHOLD_N) -> CycleReconstruction:
    """Cycle from heel strike of ``side``: first sample after the last one with vertical GRF
    below ``threshold`` (N), with wrap-around (docs/formulation.md, "Gait measures";
    :func:`~predgait.data.processing.heel_strike_index`).

    Args:
        vgrf: (N,) vertical GRF of that foot, N, at mesh points 0 … N−1.
        forward_position: (N+1,) pelvis forward translation, m, at mesh points 0 … N.
    If the foot never leaves or never touches the ground (e.g. an unconverged iterate) the
    cycle starts at mesh point 0 with ``found=False``.
    """
    v = _vec(vgrf, "vgrf")
    x = _vec(forward_position, "forward_position")
    n = v.size
    if x.size != n + 1:
        raise ValueError(f"forward_position needs the N+1 = {n + 1} mesh points, got {x.size}")
    try:
        start, found = heel_strike_index(v, threshold), True
    except ValueError:
        start, found = 0, False
    idx = (np.arange(n) + start) % n
    offsets = np.where(idx < start, x[n] - x[0], 0.0) - x[start]
    return CycleReconstruction(start=int(start), side=side, found=found, threshold=float(threshold),
                               offsets=offsets)


def knee_rmse_deg(knee_deg, experimental_mean_deg) -> float:
    """RMSE (deg) of a simulated knee angle against the experimental mean cycle
    (docs/formulation.md, "Gait measures").

    ``knee_deg``: (N,) simulated knee flexion in deg, rotated to start at heel strike of the
    same leg. ``experimental_mean_deg``: (M,) mean cycle (heel strike to heel strike, M = 100
    in ExperimentalData), interpolated on the N-sample index grid with both ends coinciding.
    """
    k = _vec(knee_deg, "knee_deg")
    ref = interp_to_grid(_vec(experimental_mean_deg, "experimental_mean_deg"), k.size)
    return rmse(ref, k)


def stance_mask(vgrf, threshold: float = HEEL_STRIKE_THRESHOLD_N) -> np.ndarray:
    """(N,) bool: True where the vertical GRF (N) of a foot is at or above ``threshold`` (N)."""
    return _vec(vgrf, "vgrf") >= threshold


def stance_knee_flexion(knee_deg, vgrf, threshold: float = HEEL_STRIKE_THRESHOLD_N,
                        statistic: str = "mean") -> float:
    """Knee flexion during stance (deg): ``statistic`` ('mean', 'min' or 'max') of ``knee_deg``
    over the samples where that leg's vertical GRF ≥ ``threshold`` (N). NaN without stance.

    A crouch gait shows as large stance knee flexion (typically a minimum above ~20–30°).
    ``knee_deg`` (N,) and ``vgrf`` (N,) must be sampled at the same instants (any rotation).
    """
    k = _vec(knee_deg, "knee_deg")
    m = stance_mask(vgrf, threshold)
    if m.shape != k.shape:
        raise ValueError(f"knee_deg has {k.size} samples, vgrf {m.size}")
    if not m.any():
        return float("nan")
    fn = {"mean": np.mean, "min": np.min, "max": np.max}.get(statistic)
    if fn is None:
        raise ValueError(f"statistic must be 'mean', 'min' or 'max', not {statistic!r}")
    return float(fn(k[m]))
