"""Plausibility checks of a predicted gait: what makes a converged solution not yet a walk.

:func:`plausibility_warnings` returns one sentence per finding (``summary.json`` →
``warnings``); an empty list means none was found. The checks and their limits
(:data:`LIMITS`):

* a vertical GRF peak above 3 body weights;
* more than one stance phase of a foot in the cycle (vertical GRF ≥ 30 N, counted around the
  periodic cycle);
* a flight phase: both feet off the ground (each below 30 N) at some sample, which makes the
  gait a run or a hop, not a walk;
* a foot that slides: its calcaneus never slower than 0.1 m/s horizontally during a stance phase;
* the cycle duration at a bound of its range;
* the largest constraint violation above 1e-3 (the residuals' own units: N, N·m, m, –);
* guesses whose converged optima differ by more than 2 % in objective.
"""
from __future__ import annotations

import numpy as np

__all__ = ["plausibility_warnings", "stance_phases", "LIMITS"]

G = 9.81  # m/s²
LIMITS = {"grf_body_weights": 3.0, "stance_threshold_n": 30.0, "sliding_speed_m_per_s": 0.1,
          "bound_rel": 1e-6, "constraint_violation": 1e-3, "guess_objective_rel": 0.02}


def stance_phases(vgrf, threshold: float = LIMITS["stance_threshold_n"]) -> list[np.ndarray]:
    """The stance phases of a periodic cycle: index arrays of contiguous samples (wrapping
    around the cycle's end) where the vertical GRF (N) is ≥ ``threshold``."""
    on = np.asarray(vgrf, dtype=float).reshape(-1) >= threshold
    n = on.size
    if on.all():
        return [np.arange(n)]
    if not on.any():
        return []
    start = int(np.argmin(on))   # a swing sample: phases never wrap past it
    idx = (np.arange(n) + start) % n
    phases, cur = [], []
    for i in idx:
        if on[i]:
            cur.append(i)
        elif cur:
            phases.append(np.array(cur))
            cur = []
    if cur:
        phases.append(np.array(cur))
    return phases


def _sides(traj) -> list[str]:
    return [s for s in ("r", "l") if f"grf_{s}" in traj.quantities]


def _grf_warnings(traj) -> list[str]:
    out = []
    bw = traj.mass * G
    for s in _sides(traj):
        v = traj[f"grf_{s}"][:, 1]
        peak = float(np.max(v)) / bw
        if peak > LIMITS["grf_body_weights"]:
            out.append(f"vertical GRF of the {'right' if s == 'r' else 'left'} foot peaks at {peak:.1f} body weights "
                       f"(above {LIMITS['grf_body_weights']:g})")
        k = len(stance_phases(v))
        if k > 1:
            out.append(f"{k} stance phases of the {'right' if s == 'r' else 'left'} foot in one cycle")
    if len(_sides(traj)) == 2:
        off = np.all([np.asarray(traj[f"grf_{s}"][:, 1]) < LIMITS["stance_threshold_n"] for s in _sides(traj)], axis=0)
        if off.any():
            out.append(f"both feet off the ground in {100.0 * off.mean():.0f} % of the cycle (a flight phase)")
    return out


def _sliding_warnings(traj) -> list[str]:
    out = []
    for s in _sides(traj):
        name = f"point_calcn_{s}"
        if name not in traj.quantities:
            continue
        p = np.asarray(traj[name], dtype=float)
        end = traj.quantities[name].end
        pts = np.vstack([p, np.asarray(end, dtype=float).reshape(1, -1)]) if end is not None else p
        dt = traj.tf / p.shape[0]
        speed = np.hypot(np.diff(pts[:, 0]), np.diff(pts[:, 2])) / dt   # m/s, horizontal (x, z)
        phases = stance_phases(traj[f"grf_{s}"][:, 1])
        for k, ph in enumerate(phases):
            ph = ph[ph < speed.size]
            if ph.size and float(np.min(speed[ph])) > LIMITS["sliding_speed_m_per_s"]:
                which = f" (stance phase {k + 1} of {len(phases)}, from {100.0 * ph[0] / p.shape[0]:.0f} % of the cycle)" \
                    if len(phases) > 1 else ""
                out.append(f"the {'right' if s == 'r' else 'left'} calcaneus slides in stance{which}, never slower "
                           f"than {np.min(speed[ph]):.2f} m/s")
    return out


def plausibility_warnings(traj, summary: dict, final_time_bounds=None, final_time: float | None = None) -> list[str]:
    """Sentences on what is implausible in the gait ``traj`` (a full-cycle GaitTrajectory) with
    its ``summary`` (guesses, max constraint violation); ``final_time_bounds``: (lower, upper) s
    of the problem's final time ``final_time`` (s; default the trajectory's, which differs for a
    symmetric half cycle)."""
    out = _grf_warnings(traj) + _sliding_warnings(traj)
    tf = traj.tf if final_time is None else float(final_time)
    if final_time_bounds is not None and final_time_bounds[0] < final_time_bounds[1]:   # a free final time
        lo, hi = final_time_bounds
        for b, name in ((lo, "lower"), (hi, "upper")):
            if abs(tf - b) <= LIMITS["bound_rel"] * max(abs(b), 1.0):
                out.append(f"the final time {tf:.4g} s is at its {name} bound")
    viol = summary.get("max_constraint_violation")
    if isinstance(viol, (int, float)) and viol > LIMITS["constraint_violation"]:
        out.append(f"largest constraint violation {viol:.2g} (above {LIMITS['constraint_violation']:g})")
    conv = [g for g in summary.get("guesses", []) if g.get("success")]
    if len(conv) > 1:
        objs = [g["objective"] for g in conv]
        lo = min(objs)
        spread = (max(objs) - lo) / abs(lo) if lo else 0.0
        if spread > LIMITS["guess_objective_rel"]:
            each = ", ".join(f"{g['guess']}: {g['objective']:#.5g}" for g in conv)
            out.append(f"the converged guesses' optima differ by {100 * spread:.1f} % in objective ({each})")
    return out
