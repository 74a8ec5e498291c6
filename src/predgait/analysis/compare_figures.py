"""Figures that set several predicted gaits side by side (``predgait compare --figures``, study reports).

For each results folder (``trajectories.nc`` + ``summary.json``):

- ``comparison_kinematics.png``: joint angles (deg) of the right leg over the cycle from right
  heel strike and of the left leg from left heel strike, one line per result, over the measured
  mean ± 2 SD when the experimental data are given;
- ``comparison_grf.png``: vertical ground reaction force (N) per foot, likewise;
- ``comparison_cost_terms.png``: the contribution of each cost term to the optimal objective
  (–), stacked per result;
- ``comparison_metrics.png``: cost of transport (J/kg/m), knee RMSE against the measured mean
  (deg) and mean stance knee flexion (deg) per leg, with the measured value where there is one.

Symmetric half cycles (the planar model) are unfolded into the full stride first.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from ..data.names import is_translation
from .figures import _SIDE, _label_axis, _rband, plt, save_figure
from .halfcycle import unfold_half_cycle
from .spec import CP_JOINTS, side_stems
from .trajectory import GaitTrajectory, read_netcdf

__all__ = ["load_result", "plot_comparison"]

_FLEXION_FIRST = ("hip_flex", "knee", "ankle")   # preferred panels when the model has many joints


def load_result(folder: str | os.PathLike) -> tuple[GaitTrajectory, dict]:
    """(trajectory over the full cycle, summary dict) of a results folder; a symmetric half
    cycle (``summary.half_cycle_unfolded``) is unfolded."""
    from .compare import load_summary

    p = Path(folder)
    summary = load_summary(p)
    traj = read_netcdf(p / "trajectories.nc")
    if summary.get("half_cycle_unfolded"):
        traj = unfold_half_cycle(traj)
    return traj, summary


def _default_joints(trajs: Sequence[GaitTrajectory]) -> tuple[tuple[str, str], ...]:
    common = set.intersection(*(set(side_stems(t.coordinates)) for t in trajs))
    rot = [s for s in side_stems(trajs[0].coordinates) if s in common and not is_translation(f"{s}_r")]
    chosen = [s for pref in _FLEXION_FIRST for s in rot if s.startswith(pref)]
    chosen = list(dict.fromkeys(chosen)) or rot
    titles = dict(CP_JOINTS)
    return tuple((s, titles.get(s, s.replace("_", " "))) for s in chosen[:4])


def _kinematics(items, exp, joints):
    fig, axes = plt.subplots(2, len(joints), figsize=(3.0 * len(joints), 6.2), squeeze=False, layout="constrained")
    for row, s in enumerate(("r", "l")):
        e = exp[s].Q if exp.get(s) is not None else None
        for col, (stem, name) in enumerate(joints):
            ax = axes[row, col]
            coord = f"{stem}_{s}"
            if e is not None and coord in e.colheaders:
                _rband(ax, e.mean[:, e.index(coord)], e.std[:, e.index(coord)])
            for k, (label, traj, _) in enumerate(items):
                cyc = traj.cycle(s)
                ax.plot(cyc.percent, np.degrees(cyc.rotate(traj.column("q", coord))), color=f"C{k}", lw=1.4,
                        label=label)
            _label_axis(ax, f"{name} {_SIDE[s]}", f"{_SIDE[s]}: angle (deg)" if col == 0 else None)
    axes[0, -1].legend(fontsize=7, loc="best")
    fig.suptitle("Joint angles (right from right heel strike, left from left heel strike)", fontsize=10)
    return fig


def _grf(items, exp):
    fig, axes = plt.subplots(1, 2, figsize=(8.0, 3.4), squeeze=False, layout="constrained")
    for col, s in enumerate(("r", "l")):
        ax = axes[0, col]
        g = exp[s].GRF if exp.get(s) is not None else None
        if g is not None and f"Vertical-{s}" in g.colheaders:
            j = g.index(f"Vertical-{s}")
            _rband(ax, g.mean[:, j], g.std[:, j])
        for k, (label, traj, _) in enumerate(items):
            cyc = traj.cycle(s)
            ax.plot(cyc.percent, cyc.rotate(traj[f"grf_{s}"])[:, 1], color=f"C{k}", lw=1.4, label=label)
        _label_axis(ax, f"vertical GRF, {_SIDE[s]} foot", "force (N)")
    axes[0, -1].legend(fontsize=7, loc="best")
    return fig


def _cost_terms(items):
    labels = [lab for lab, _, _ in items]
    terms = list(dict.fromkeys(t for _, _, s in items for t in (s.get("cost_terms") or {})))
    fig, ax = plt.subplots(figsize=(7.0, 0.6 * len(items) + 1.8), layout="constrained")
    left = np.zeros(len(items))
    for k, term in enumerate(terms):
        v = np.array([float((s.get("cost_terms") or {}).get(term, 0.0)) for _, _, s in items])
        ax.barh(labels, v, left=left, color=f"C{k}", label=term.replace("_", " "))
        left += v
    ax.set_xlabel("contribution to the objective (–)", fontsize=8)
    ax.set_title("Cost terms of the optimal solutions", fontsize=9)
    ax.invert_yaxis()
    ax.legend(fontsize=7, loc="lower right")
    return fig


def _metrics(items):
    def get(s, *keys):
        for k in keys:
            s = s.get(k) if isinstance(s, dict) else None
        return np.nan if s is None else float(s)

    labels = [lab for lab, _, _ in items]
    x = np.arange(len(items))
    fig, axes = plt.subplots(1, 3, figsize=(12.0, 3.6), layout="constrained")
    axes[0].bar(x, [get(s, "cot_j_per_kg_m") for _, _, s in items], color="C0")
    axes[0].set_ylabel("cost of transport (J/kg/m)", fontsize=8)
    for ax, key, unit in ((axes[1], "knee_rmse_deg", "knee RMSE vs measured (deg)"),
                          (axes[2], "stance_knee_flexion_deg", "mean stance knee flexion (deg)")):
        for j, s in enumerate(("right", "left")):
            ax.bar(x + (j - 0.5) * 0.38, [get(sm, key, s) for _, _, sm in items], width=0.38, color=f"C{j + 1}",
                   label=s)
        ax.set_ylabel(unit, fontsize=8)
        ax.legend(fontsize=7)
    measured = items[0][2].get("measured_stance_knee_flexion_deg") or {}
    for j, s in enumerate(("right", "left")):
        if s in measured:
            axes[2].axhline(float(measured[s]), color=f"C{j + 1}", ls="--", lw=1.0)
    for ax in axes:
        ax.set_xticks(x, labels, rotation=20, ha="right", fontsize=7)
        if not any(np.isfinite(b.get_height()) for b in ax.patches):
            ax.text(0.5, 0.5, "not available for these results", transform=ax.transAxes, ha="center",
                    fontsize=8, color="0.4")
            ax.get_legend() and ax.get_legend().remove()
    fig.suptitle("Gait metrics" + (" (dashed: measured)" if measured else ""), fontsize=10)
    return fig


def plot_comparison(results: Mapping[str, str | os.PathLike], out_dir: str | os.PathLike,
                    experimental: Mapping | None = None, joints=None) -> list[Path]:
    """Write the comparison figures (module doc) of ``results`` (label → results folder) into
    ``out_dir`` and return their paths. ``experimental``: side → ExperimentalData of the
    measured gait (bands), or None. ``joints``: panels ((coordinate stem, title), …); default
    up to four flexion joints the results share."""
    if not results:
        raise ValueError("no results to compare")
    items = [(label, *load_result(folder)) for label, folder in results.items()]
    exp = dict(experimental or {})
    joints = tuple(joints) if joints is not None else _default_joints([t for _, t, _ in items])
    out = Path(out_dir)
    figs = {"comparison_kinematics.png": lambda: _kinematics(items, exp, joints),
            "comparison_grf.png": lambda: _grf(items, exp),
            "comparison_cost_terms.png": lambda: _cost_terms(items),
            "comparison_metrics.png": lambda: _metrics(items)}
    return [save_figure(make(), out / name) for name, make in figs.items()]
