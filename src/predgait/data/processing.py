"""Trajectory preprocessing of the reference, in numpy/scipy (docs/formulation.md,
"Bounds", "Initial guesses" and "Gait measures").

All functions are pure. Arrays are time-major: shape (T,) or (T, C). Units are whatever the
caller passes, except where a docstring says otherwise (e.g. ``fs`` in Hz, ``cutoff`` in Hz).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.signal import butter, filtfilt

from .names import side_pair_key

__all__ = [
    "lowpass", "resample_linear", "spline_derivatives", "Kinematics", "preprocess_kinematics",
    "GaitBounds", "gait_bounds", "widened_ranges", "bound_scale", "DEFAULT_BOUND_OVERRIDES",
    "interp_to_grid", "rmse", "heel_strike_index", "rotate_cycle",
]


def lowpass(x, fs: float, cutoff: float, order: int = 2, axis: int = 0) -> np.ndarray:
    """Zero-phase Butterworth low-pass filter, as MATLAB ``filtfilt(butter(order, cutoff/(fs/2)))``.

    The ``order``-th order design is run forward and backward (effective order 2·order). The
    signal is padded by odd reflection of length 3·(max(len(a), len(b)) − 1), MATLAB's choice.

    Args:
        x: (T,) or (T, C) samples (any units), filtered along ``axis``.
        fs: sampling frequency, Hz. cutoff: −3 dB frequency of the design, Hz (< fs/2).
    """
    if not 0 < cutoff < fs / 2:
        raise ValueError(f"cutoff {cutoff} Hz must lie in (0, fs/2 = {fs / 2}) Hz")
    b, a = butter(order, cutoff / (fs / 2.0), btype="low")
    padlen = 3 * (max(len(a), len(b)) - 1)
    return filtfilt(b, a, np.asarray(x, dtype=float), axis=axis, padtype="odd", padlen=padlen)


def resample_linear(time, x, n: int, t0: float | None = None, t1: float | None = None):
    """Linear interpolation of ``x`` (T,) or (T, C) onto ``n`` equally spaced times in [t0, t1].

    Returns (new_time (n,), new_x (n,) or (n, C)); times in the units of ``time`` (s).
    """
    t = np.asarray(time, dtype=float)
    x = np.asarray(x, dtype=float)
    grid = np.linspace(t[0] if t0 is None else t0, t[-1] if t1 is None else t1, n)
    if x.ndim == 1:
        return grid, np.interp(grid, t, x)
    return grid, np.column_stack([np.interp(grid, t, x[:, j]) for j in range(x.shape[1])])


def spline_derivatives(time, x):
    """Not-a-knot cubic spline per column, evaluated at its knots.

    Returns (q, q̇, q̈) with the shape of ``x``; q̇ in units of x per unit of time, q̈ per time².
    """
    cs = CubicSpline(np.asarray(time, dtype=float), np.asarray(x, dtype=float), axis=0, bc_type="not-a-knot")
    t = np.asarray(time, dtype=float)
    return cs(t), cs(t, 1), cs(t, 2)


@dataclass(frozen=True)
class Kinematics:
    """A resampled joint trajectory with spline derivatives.

    Attributes:
        time: (N,) s. names: (C,) coordinate names.
        q: (N, C) rad (m for translations). qdot: rad/s (m/s). qddot: rad/s² (m/s²).
    """

    time: np.ndarray
    names: tuple[str, ...]
    q: np.ndarray
    qdot: np.ndarray
    qddot: np.ndarray


def _lowpass_below_nyquist(x, fs: float, cutoff: float, order: int) -> np.ndarray:
    """:func:`lowpass`, or ``x`` unchanged when ``cutoff`` (Hz) is at or above the Nyquist
    frequency fs/2: such a filter passes every frequency the samples can hold (coarse meshes)."""
    return lowpass(x, fs, cutoff, order) if cutoff < fs / 2 else np.asarray(x, dtype=float)


def preprocess_kinematics(time, q, names: Sequence[str], cutoff: float, n_points: int = 150,
                          qddot_cutoff: float = 10.0, order: int = 2) -> Kinematics:
    """The preprocessing of docs/formulation.md ("Bounds", "Initial guesses"): filter q, resample,
    spline q̇ and q̈, filter q̈.

    1. ``lowpass`` each column at ``cutoff`` Hz with fs from the mean sample interval of ``time``
       (no filtering where ``cutoff`` is at or above fs/2);
    2. linear resampling to ``n_points`` equally spaced times between the first and last sample;
    3. not-a-knot spline q, q̇, q̈ on that grid;
    4. ``lowpass`` q̈ at ``qddot_cutoff`` Hz with fs of the resampled grid.

    Args:
        time: (T,) s. q: (T, C) in rad / m (convert degrees first).
    """
    t = np.asarray(time, dtype=float)
    q = np.asarray(q, dtype=float)
    if q.ndim != 2 or q.shape != (t.size, len(names)):
        raise ValueError(f"q has shape {q.shape}, expected ({t.size}, {len(names)})")
    qf = _lowpass_below_nyquist(q, 1.0 / np.mean(np.diff(t)), cutoff, order)
    grid, qi = resample_linear(t, qf, n_points)
    qs, qd, qdd = spline_derivatives(grid, qi)
    qdd = _lowpass_below_nyquist(qdd, 1.0 / np.mean(np.diff(grid)), qddot_cutoff, order)
    return Kinematics(time=grid, names=tuple(names), q=qs, qdot=qd, qddot=qdd)


#: Fixed bounds (docs/formulation.md, "Bounds"), (lower, upper) per coordinate, physical units
#: (m, rad, rad/s, rad/s²).
DEFAULT_BOUND_OVERRIDES: dict[str, dict[str, tuple[float, float]]] = {
    "q": {
        "lower_torso_TX": (-2.0, 2.0), "lower_torso_TY": (0.55, 1.1), "lower_torso_TZ": (-5.0, 5.0),
        "lumbar_pitch": (-math.radians(45), math.radians(45)),
        "lumbar_roll": (-math.radians(45), math.radians(45)),
        "lumbar_yaw": (-math.radians(60), math.radians(60)),
    },
    "qdot": {n: (-1.0, 1.0) for n in ("lumbar_pitch", "lumbar_roll", "lumbar_yaw")},
    "qddot": {n: (-10.0, 10.0) for n in ("lumbar_pitch", "lumbar_roll", "lumbar_yaw")},
}


def bound_scale(lower, upper) -> np.ndarray:
    """The scale factor (docs/formulation.md, "Bounds"): max(|lower|, |upper|) elementwise."""
    return np.maximum(np.abs(np.asarray(lower, dtype=float)), np.abs(np.asarray(upper, dtype=float)))


@dataclass(frozen=True)
class GaitBounds:
    """Joint bounds per coordinate (physical units: rad, rad/s, rad/s²; m, m/s, m/s² for translations).

    ``data_min``/``data_max`` are the pooled extremes of q before widening (NaN where a DOF was
    fully overridden and not present in the data). All arrays have shape (C,).
    """

    names: tuple[str, ...]
    data_min: np.ndarray
    data_max: np.ndarray
    q_lower: np.ndarray
    q_upper: np.ndarray
    qdot_lower: np.ndarray
    qdot_upper: np.ndarray
    qddot_lower: np.ndarray
    qddot_upper: np.ndarray
    widening: dict = field(default_factory=dict)

    @property
    def q_scale(self) -> np.ndarray:
        return bound_scale(self.q_lower, self.q_upper)

    @property
    def qdot_scale(self) -> np.ndarray:
        return bound_scale(self.qdot_lower, self.qdot_upper)

    @property
    def qddot_scale(self) -> np.ndarray:
        return bound_scale(self.qddot_lower, self.qddot_upper)

    def index(self, name: str) -> int:
        return self.names.index(name)


def _pooled_extremes(trajs: Sequence[Kinematics], attr: str, names: Sequence[str], pool_sides: bool):
    """Min and max per name over all trajectories, pooling ``x_l`` with ``x_r`` when both exist."""
    stacks: dict[str, list[np.ndarray]] = {}
    for tr in trajs:
        arr = getattr(tr, attr)
        for j, n in enumerate(tr.names):
            stacks.setdefault(n, []).append(arr[:, j])
    lo = np.full(len(names), np.nan)
    hi = np.full(len(names), np.nan)
    for i, n in enumerate(names):
        group = [n]
        key = side_pair_key(n) if pool_sides else None
        if key is not None:
            group = [m for m in (key + "_l", key + "_r") if m in stacks] or [n]
        vals = [v for m in group for v in stacks.get(m, [])]
        if vals:
            allv = np.concatenate(vals)
            lo[i], hi[i] = allv.min(), allv.max()
    return lo, hi


def widened_ranges(trajs: Sequence[Kinematics], names: Sequence[str], widen=(3.0, 3.0, 1.0),
                   pool_sides: bool = True) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """The bound rule (docs/formulation.md, "Bounds") before its fixed values: for each of q, q̇
    and q̈ (keys ``"q"``, ``"qdot"``, ``"qddot"``), the minimum and maximum per name over all
    trajectories (``_l``/``_r`` pooled when ``pool_sides``), and that range widened on each side
    by ``widen`` (q, q̇, q̈) times its width. Returns attr → (data_min, data_max, lower, upper),
    NaN where no trajectory holds the name."""
    out = {}
    for attr, w in zip(("q", "qdot", "qddot"), widen):
        lo, hi = _pooled_extremes(trajs, attr, names, pool_sides)
        rng = hi - lo
        out[attr] = (lo, hi, lo - w * rng, hi + w * rng)
    return out


def gait_bounds(td_q: Kinematics, cp_q: Kinematics, names: Sequence[str] | None = None,
                widen_q: float = 3.0, widen_qdot: float = 3.0, widen_qddot: float = 1.0,
                overrides: Mapping[str, Mapping[str, tuple[float, float]]] | None = None,
                pool_sides: bool = True) -> GaitBounds:
    """The bound rule (docs/formulation.md, "Bounds") from two preprocessed trajectories (TD
    reference and CP IK).

    For each coordinate: take min/max over both trajectories (pooling left and right of a leg DOF,
    paired by the ``_l``/``_r`` suffix, so both sides get identical bounds), widen by ``widen_*``
    times the range on each side (3×, 3×, 1× for q, q̇, q̈), then apply ``overrides``
    (default :data:`DEFAULT_BOUND_OVERRIDES`; keys ``"q"``, ``"qdot"``, ``"qddot"``).

    Args:
        td_q, cp_q: :class:`Kinematics` (rad, m). names: output order (default ``td_q.names``).
    """
    names = tuple(names or td_q.names)
    ov = DEFAULT_BOUND_OVERRIDES if overrides is None else overrides
    ranges = widened_ranges((td_q, cp_q), names, (widen_q, widen_qdot, widen_qddot), pool_sides)
    out = {}
    for attr, (_, _, lower, upper) in ranges.items():
        for n, (a, b) in ov.get(attr, {}).items():
            if n in names:
                lower[names.index(n)], upper[names.index(n)] = a, b
        missing = [n for n, a, b in zip(names, lower, upper) if not (np.isfinite(a) and np.isfinite(b))]
        if missing:
            raise ValueError(f"no data and no override for {attr} of {missing}")
        out[attr] = (lower, upper)
    return GaitBounds(names=names, data_min=ranges["q"][0], data_max=ranges["q"][1],
                      q_lower=out["q"][0], q_upper=out["q"][1],
                      qdot_lower=out["qdot"][0], qdot_upper=out["qdot"][1],
                      qddot_lower=out["qddot"][0], qddot_upper=out["qddot"][1],
                      widening={"q": widen_q, "qdot": widen_qdot, "qddot": widen_qddot})


def interp_to_grid(values, n_grid: int = 150) -> np.ndarray:
    """Linear interpolation of M samples onto an ``n_grid``-sample index grid
    (docs/formulation.md, "Gait measures").

    The M knots sit at 1 : (n_grid−1)/(M−1) : n_grid (MATLAB indexing) and the result is evaluated
    at 1..n_grid, i.e. both ends coincide. ``values``: (M,) or (M, C); returns (n_grid,) or (n_grid, C).
    """
    v = np.asarray(values, dtype=float)
    knots = np.linspace(1.0, float(n_grid), v.shape[0])
    at = np.arange(1, n_grid + 1, dtype=float)
    if v.ndim == 1:
        return np.interp(at, knots, v)
    return np.column_stack([np.interp(at, knots, v[:, j]) for j in range(v.shape[1])])


def rmse(a, b) -> float:
    """Root-mean-square difference of two equal-shape arrays (their units)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape:
        raise ValueError(f"shapes differ: {a.shape} vs {b.shape}")
    return float(np.sqrt(np.mean((a - b) ** 2)))


def heel_strike_index(vgrf, threshold: float = 30.0) -> int:
    """Index (0-based) of heel strike in a periodic vertical-GRF series
    (docs/formulation.md, "Gait measures").

    Heel strike is the first sample after the last sample with ``vgrf < threshold`` (N). If that
    last sample is the final one (the series ends in swing), the contact wraps around and heel
    strike is the first sample at or above the threshold.

    Raises ValueError when the foot never leaves the ground or never touches it.
    """
    v = np.asarray(vgrf, dtype=float).reshape(-1)
    below = np.nonzero(v < threshold)[0]
    above = np.nonzero(v >= threshold)[0]
    if below.size == 0 or above.size == 0:
        raise ValueError(f"vertical GRF never {'drops below' if below.size == 0 else 'reaches'} "
                         f"{threshold} N; no heel strike")
    last = int(below[-1])
    if last < v.size - 1:
        return last + 1
    return int(above[0])


def rotate_cycle(array, start: int, translation_columns: Sequence[int] = (), final_row=None,
                 rezero: bool = True) -> np.ndarray:
    """Rotate a periodic cycle of N samples so it starts at ``start``
    (docs/formulation.md, "Gait measures").

    Args:
        array: (N,) or (N, C), one sample per mesh point 0..N−1.
        start: first sample of the rotated cycle (e.g. :func:`heel_strike_index`).
        translation_columns: columns that progress over the cycle (pelvis_tx). The wrapped part
            (original samples 0..start−1) gets the cycle displacement ``final_row[c] − array[0, c]``
            added, where ``final_row`` holds the values at the cycle's end point (mesh point N).
        final_row: (C,) values at the end point; required with ``translation_columns``.
        rezero: subtract the first value of each translation column after rotating.
    Returns:
        array of the same shape.
    """
    a = np.array(array, dtype=float)
    one_d = a.ndim == 1
    if one_d:
        a = a.reshape(-1, 1)
    n = a.shape[0]
    if not 0 <= start < n:
        raise ValueError(f"start {start} outside 0..{n - 1}")
    out = np.concatenate([a[start:], a[:start]], axis=0)
    cols = list(translation_columns)
    if cols:
        if final_row is None:
            raise ValueError("final_row (end-point values) is needed to shift translation columns")
        f = np.asarray(final_row, dtype=float).reshape(-1)
        for c in cols:
            out[n - start:, c] += f[c] - a[0, c]
            if rezero:
                out[:, c] -= out[0, c]
    return out[:, 0] if one_d else out
