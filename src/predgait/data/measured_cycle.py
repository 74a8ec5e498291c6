"""One measured gait cycle as the experimental reference of a results folder (docs/moco-walk3d.md,
"The measured gait").

The source is a coordinates file (.sto/.mot) and an OpenSim ExternalLoads file (.xml and its data)
over one gait cycle, the window ``start``–``end`` (s), taken as periodic: Moco's example tracks
such a window. For each leg the window is re-ordered to start at that leg's heel strike (its
vertical GRF rising through the threshold), as a predicted cycle is (docs/formulation.md, "Gait
measures"), and resampled to 100 samples from that heel strike to the next. The forward
coordinate is made continuous across the wrap by the cycle's displacement and re-zeroed at heel
strike. One cycle per leg: the mean is the cycle, the standard deviation 0. A window without
forward progression (a treadmill trial) gives no forward coordinate and no stride length.

Units as the child's measured data (:class:`~predgait.data.predictcpgait.ExperimentalData`):
rotations deg, deg/s, deg/s²; translations m, m/s, m/s²; forces N (ground frame, on the foot).
"""
from __future__ import annotations

import os
from typing import Iterable

import numpy as np
from scipy.interpolate import CubicSpline

from ..errors import DataError
from .grf import read_external_forces
from .motion import read_motion
from .predictcpgait import ExperimentalData, ScalarStats, TrialStats

__all__ = ["measured_cycles", "SAMPLES", "WINDOW_SAMPLES"]

#: samples of each leg's cycle, heel strike to heel strike (both included), as the child's data
SAMPLES = 100
#: samples of the uniform grid over the window on which the heel strikes are sought
WINDOW_SAMPLES = 1000
#: how far a coordinate (deg; m) or a vertical GRF (N) may differ between the window's ends for the
#: window to count as one periodic cycle (Moco's tracked window: 4.7°, 0.01 m, 7 N)
SEAM_TOLERANCE = {"deg": 10.0, "m": 0.05, "N": 100.0}
#: m: the least forward displacement over the window that is a stride (less: a treadmill trial,
#: whose coordinates hold no progression; the forward coordinate and stride length are left out)
MIN_PROGRESSION_M = 0.1
#: the GRF components and their column stems (ground frame x, y, z)
GRF_STEMS = ("Fore-aft", "Vertical", "Lateral")
SIDES = ("r", "l")


def _stats(values: np.ndarray, names, units) -> TrialStats:
    """One cycle (S, C) as TrialStats: SD 0, one trial."""
    return TrialStats(values, np.zeros_like(values), values[:, :, None], tuple(names), tuple(units),
                      note="one measured cycle: SD 0")


def _side_forces(path, grid: np.ndarray, feet: dict[str, str]) -> dict[str, np.ndarray]:
    """Side → (T, 3) N: the ExternalForces applied to that side's foot body (``feet``: side →
    body), summed, on ``grid``. DataError naming the file when a foot has none."""
    out: dict[str, np.ndarray] = {}
    for name, (body, time, force) in read_external_forces(path).items():
        side = next((s for s, b in feet.items() if b == body), None)
        if side is None:
            continue
        if grid[0] < time[0] or grid[-1] > time[-1]:
            raise DataError(path, f"force {name!r} covers {time[0]:.3f}-{time[-1]:.3f} s, not analysis.measured's "
                                  f"window {grid[0]:.3f}-{grid[-1]:.3f} s", field=name)
        f = np.column_stack([np.interp(grid, time, force[:, j]) for j in range(3)])
        out[side] = out[side] + f if side in out else f
    missing = [f"{feet[s]}" for s in SIDES if s not in out]
    if missing:
        raise DataError(path, f"no ExternalForce applied to {missing} (the feet bearing the contact spheres)",
                        field="applied_to_body")
    return out


def _heel_strike(vertical: np.ndarray, threshold: float, where, side: str) -> int:
    """Index of the one sample of the periodic window whose vertical force reaches ``threshold`` (N)
    after one below it; DataError naming ``where`` when the window holds none or several."""
    on = vertical >= threshold
    rise = np.flatnonzero(on & ~np.roll(on, 1))
    if rise.size != 1:
        raise DataError(where, f"the {'right' if side == 'r' else 'left'} foot strikes the ground {rise.size} times "
                               f"in analysis.measured's window; one gait cycle holds one heel strike per foot",
                        field="applied_to_body")
    return int(rise[0])


def _check_seam(start_end: dict[str, tuple[float, float, str]], where) -> None:
    """DataError naming ``where`` when a quantity (name → (value at the start, at the end, unit))
    differs between the window's ends by more than :data:`SEAM_TOLERANCE`: not one periodic cycle."""
    for name, (a, b, unit) in start_end.items():
        if abs(b - a) > SEAM_TOLERANCE[unit]:
            raise DataError(where, f"{name} is {a:.3g} {unit} at analysis.measured.start_time and {b:.3g} {unit} at "
                                   f"end_time (tolerance {SEAM_TOLERANCE[unit]:g}): the window is not one periodic "
                                   f"gait cycle", field="time")


def _cycle(block: np.ndarray, start: int, forward: int | None, displacement: float, samples: int) -> np.ndarray:
    """``block`` (K, C) over one periodic window re-ordered to start at ``start`` and closed by its
    first sample one period later, resampled to ``samples`` rows; column ``forward`` made
    continuous by ``displacement`` and zero at the start."""
    k = block.shape[0]
    rolled = np.roll(block, -start, axis=0)
    closed = np.vstack([rolled, rolled[:1]])
    if forward is not None:
        closed[k - start:, forward] += displacement
        closed[:, forward] -= closed[0, forward]
    x = np.linspace(0.0, k, samples)
    return np.column_stack([np.interp(x, np.arange(k + 1), closed[:, j]) for j in range(block.shape[1])])


def measured_cycles(coordinates: str | os.PathLike, external_loads: str | os.PathLike, names: Iterable[str],
                    rotational: Iterable[str], forward: str, start: float, end: float, feet: dict[str, str],
                    threshold: float = 30.0, samples: int = SAMPLES) -> dict[str, ExperimentalData]:
    """Side ('r'/'l') → the measured cycle of that leg (module docstring) from the ``coordinates``
    file's columns ``names`` (the model's coordinates it holds; ``rotational`` ones in rad or deg as
    its header says) and the ``external_loads`` on the ``feet`` (side → body), over ``start``–``end``
    (s); ``forward``: the coordinate of forward progression (m). DataError naming the file when the
    window is not in it, or is not one periodic cycle with one heel strike per foot."""
    mot = read_motion(coordinates).with_coordinate_labels()
    names = [c for c in names if c in mot.labels]
    rot = set(rotational)
    if not names:
        raise DataError(coordinates, "holds none of the model's coordinates", field="labels")
    if start < mot.time[0] - 1e-9 or end > mot.time[-1] + 1e-9 or not end > start:
        raise DataError(coordinates, f"covers {mot.time[0]:.3f}-{mot.time[-1]:.3f} s, not analysis.measured's "
                                     f"window {start:.3f}-{end:.3f} s", field="time")
    mot = mot.to_degrees([c for c in names if c in rot])
    grid = np.linspace(start, end, WINDOW_SAMPLES + 1)[:-1]   # one period: the end is the start again
    spline = CubicSpline(mot.time, mot.columns(names), axis=0)
    q, qd, qdd = spline(grid), spline(grid, 1), spline(grid, 2)
    forces = _side_forces(external_loads, np.append(grid, end), feet)
    fwd = names.index(forward) if forward in names else None
    disp = float(spline(end)[fwd] - spline(start)[fwd]) if fwd is not None else float("nan")
    ends = spline([start, end])
    if fwd is not None and not abs(disp) >= MIN_PROGRESSION_M:   # a treadmill: no stride in the coordinates
        q, qd, qdd, ends = (np.delete(x, fwd, axis=1) for x in (q, qd, qdd, ends))
        names = names[:fwd] + names[fwd + 1:]
        fwd, disp = None, float("nan")
    units = [("deg" if c in rot else "m") for c in names]
    _check_seam({c: (ends[0, j], ends[1, j], u) for j, (c, u) in enumerate(zip(names, units)) if j != fwd}, coordinates)
    _check_seam({f"the {feet[s]} vertical GRF": (forces[s][0, 1], forces[s][-1, 1], "N") for s in SIDES}, external_loads)
    forces = {s: f[:-1] for s, f in forces.items()}
    grf = np.hstack([forces[s] for s in SIDES])
    grf_names = [f"{stem}-{s}" for s in SIDES for stem in GRF_STEMS]
    out = {}
    for s in SIDES:
        hs = _heel_strike(forces[s][:, 1], threshold, external_loads, s)

        def cyc(block, f=None):
            return _cycle(block, hs, f, disp, samples)
        empty = np.zeros((samples, 0))
        out[s] = ExperimentalData(
            side=s, n_trials=1,
            Q=_stats(cyc(q, fwd), names, units),
            Qdot=_stats(cyc(qd), names, [u + "/s" for u in units]),
            Qddot=_stats(cyc(qdd), names, [u + "/s^2" for u in units]),
            GRF=_stats(cyc(grf), grf_names, ["N"] * len(grf_names)),
            torques=_stats(empty, (), ()), EMG=_stats(empty, (), ()),
            step_width=ScalarStats(np.array([]), float("nan"), float("nan"), "m"),
            stride_length=ScalarStats(np.array([disp]) if np.isfinite(disp) else np.array([]), disp, 0.0, "m"),
            source=str(coordinates))
    return out
