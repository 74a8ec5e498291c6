"""Figures of the neuromuscular-control impairments against the child's measurements.

* :func:`synergy_figure`: per leg, the ``n`` synergies extracted from the predicted activations
  (weights as bars per muscle, activation profiles over the cycle) beside the experimental
  synergies they are paired with (:func:`~predgait.analysis.synergies.gait_synergy_similarity`,
  the pairing of maximal total weight correlation), with Pearson r of each pair. Weights are
  scaled to a maximum of 1 per synergy (–), activations to a maximum of 1 (–).
* :func:`spasticity_figure`: per spastic muscle and leg, the feed-forward activation and the two
  spastic feedback activations (from muscle force and from its rate, –) stacked to the total,
  over the cycle from that leg's heel strike, with the muscle's EMG envelope (mean ± 2 SD over
  the measured cycles, clipped at 0, scaled so its mean's peak equals the total activation's
  peak: timing, not magnitude) where one was measured.

Both return matplotlib figures; :func:`plot_neuro_figures` writes those that apply to a result.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .figures import save_figure
from .synergies import side_synergies, synergy_similarity
from .trajectory import GaitTrajectory

__all__ = ["synergy_figure", "spasticity_figure", "plot_neuro_figures"]

_SIDE = {"r": "right", "l": "left"}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _unit_peak(x: np.ndarray) -> np.ndarray:
    m = float(np.max(x)) if x.size else 0.0
    return x / m if m > 0 else x


def synergy_figure(traj: GaitTrajectory, reference, n: int):
    """Predicted vs experimental synergies with ``n`` per leg (``reference``: Synergies)."""
    plt = _plt()
    muscles = list(reference.muscles)
    fig, axes = plt.subplots(2 * n, 2, figsize=(13.0, 2.1 * 2 * n), squeeze=False, layout="constrained",
                             gridspec_kw={"width_ratios": [3.2, 1.0]})
    x = np.arange(len(muscles))
    for si, side in enumerate(("r", "l")):
        W, H, v, Wr, Hr, _ = side_synergies(traj, reference, n, side)
        sim = synergy_similarity(W, H, Wr, Hr)
        for i in range(n):
            j = sim["pairs"][i]
            row = si * n + i
            ax = axes[row, 0]
            ax.bar(x - 0.2, W[:, i], 0.4, color="C3", label="predicted")
            ax.bar(x + 0.2, Wr[:, j], 0.4, color="0.55", label="experimental")
            ax.set_xlim(-0.7, len(muscles) - 0.3)
            ax.set_ylabel("weight (–)", fontsize=8)
            ax.set_title(f"{_SIDE[side]} leg, synergy {i + 1} (experimental {j + 1}): "
                         f"weights r = {sim['weights_r'][i]:.2f}", fontsize=9)
            ax.set_xticks(x if row == 2 * n - 1 else [])
            if row == 2 * n - 1:
                ax.set_xticklabels(muscles, rotation=90, fontsize=6)
            ax.tick_params(labelsize=7)
            ax2 = axes[row, 1]
            ax2.plot(np.linspace(0, 100, H.shape[1]), _unit_peak(H[i]), color="C3", lw=1.5)
            ax2.plot(np.linspace(0, 100, Hr.shape[1]), _unit_peak(Hr[j]), color="0.45", lw=1.2)
            ar = sim["activations_r"][i] if sim["activations_r"] else float("nan")
            ax2.set_title(f"activation r = {ar:.2f}", fontsize=9)
            ax2.set_ylabel("activation (–)", fontsize=8)
            ax2.set_xlabel("% gait cycle", fontsize=8)
            ax2.tick_params(labelsize=7)
        axes[si * n, 0].legend(fontsize=7, loc="upper right")
        axes[si * n, 1].text(0.98, 0.95, f"VAF {v:.3f}", transform=axes[si * n, 1].transAxes, fontsize=7, va="top", ha="right")
    fig.suptitle(f"Muscle synergies ({n} per leg) of the predicted activations vs the child's experimental "
                 "synergies\n(cycle from each leg's heel strike; weights scaled to max 1)", fontsize=10)
    return fig


def spasticity_figure(traj: GaitTrajectory, experimental: dict | None, emg: dict[str, str]):
    """Feed-forward and spastic feedback activations of the spastic muscles vs their EMG."""
    plt = _plt()
    spastic = traj.labels.get("spastic_muscle", ())
    stems = list(dict.fromkeys(m[:-2] for m in spastic))
    exp = experimental or {}
    fig, axes = plt.subplots(2, len(stems), figsize=(3.0 * len(stems), 6.0), squeeze=False, layout="constrained")
    for row, side in enumerate(("r", "l")):
        cyc = traj.cycle(side)
        rec = exp.get(side)
        for col, stem in enumerate(stems):
            ax = axes[row, col]
            name = f"{stem}_{side}"
            if name not in spastic:
                ax.set_visible(False)
                continue
            j = spastic.index(name)
            ff = cyc.rotate(traj.column("a_ff", name)) if "a_ff" in traj else cyc.rotate(traj.column("a", name))
            fb_f = cyc.rotate(traj["a_fb_force"][:, j])
            fb_r = cyc.rotate(traj["a_fb_rate"][:, j])
            pct = cyc.percent
            ax.stackplot(pct, ff, fb_f, fb_r, colors=("C0", "C1", "C3"), alpha=0.75,
                         labels=("feed-forward", "force feedback", "force-rate feedback"))
            total = ff + fb_f + fb_r
            ch = f"{side.upper()}{emg[stem]}" if stem in emg else None
            if rec is not None and ch in rec.EMG.colheaders:
                k = rec.EMG.index(ch)
                mean, sd = rec.EMG.mean[:, k], rec.EMG.std[:, k]
                peak = float(np.max(mean))
                s = float(np.max(total)) / peak if peak > 0 else 0.0
                xe = np.linspace(0, 100, mean.size)
                ax.fill_between(xe, np.clip(mean - 2 * sd, 0, None) * s, (mean + 2 * sd) * s, color="0.8", lw=0,
                                label="EMG mean ± 2 SD (scaled)", zorder=0)
                ax.plot(xe, mean * s, color="0.4", lw=1.0)
            ax.set_title(f"{name}", fontsize=9)
            ax.set_xlabel("% gait cycle", fontsize=8)
            if col == 0:
                ax.set_ylabel(f"{_SIDE[side]}: activation (–)", fontsize=8)
            ax.tick_params(labelsize=7)
    axes[0, 0].legend(fontsize=6, loc="upper right")
    fig.suptitle("Spastic muscles: feed-forward and feedback activations vs EMG (EMG scaled to the predicted "
                 "total's peak)", fontsize=10)
    return fig


def plot_neuro_figures(traj: GaitTrajectory, report, n_synergies: int, out_dir: str | os.PathLike) -> list[Path]:
    """Write ``synergies.png`` (when ``report.synergies`` is given and ``n_synergies`` > 0) and
    ``spasticity.png`` (when the result has spastic feedback) into ``out_dir``."""
    out = Path(out_dir)
    paths = []
    if getattr(report, "synergies", None) is not None and n_synergies > 0:
        paths.append(save_figure(synergy_figure(traj, report.synergies, n_synergies), out / "synergies.png"))
    if "a_fb_force" in traj and "a_fb_rate" in traj:
        paths.append(save_figure(spasticity_figure(traj, getattr(report, "experimental", None),
                                                   dict(getattr(report, "emg", {}))), out / "spasticity.png"))
    return paths
