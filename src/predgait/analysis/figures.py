"""Fig-2-style panels of a predicted cycle, against the measured mean ± 2 SD when there is one.

Which joints and muscles are shown, and the experimental reference (the CP child's, or None
for a model without gait data: the prediction alone), come from a
:class:`~predgait.analysis.spec.ReportSpec`. The right leg is shown over the cycle from right heel strike, the left leg over the cycle from
left heel strike (spec §1.16), each against ``ExperimentalData_r`` / ``_l`` (100 samples, heel
strike to heel strike). Simulated samples sit at 100·k/N % of the cycle, the experimental at
0 … 100 %. EMG envelopes (arbitrary units) are scaled so the mean's peak equals the peak of the
simulated activation of that muscle; they show timing, not magnitude.

Rendering uses the Agg backend; files are written atomically (temp file + os.replace).
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..data.names import is_translation  # noqa: E402
from .metrics import HEEL_STRIKE_THRESHOLD_N  # noqa: E402
from .spec import CP_EMG, CP_JOINTS  # noqa: E402
from .trajectory import GaitTrajectory  # noqa: E402

__all__ = ["JOINTS", "GRF_COMPONENTS", "EMG_MUSCLES", "plot_gait_figures", "save_figure"]

#: The child's joint panels (coordinate stem, title) and EMG muscles (stem → channel stem).
JOINTS, EMG_MUSCLES = CP_JOINTS, CP_EMG
#: GRF panels: (axis index in ground, ExperimentalData column stem, title).
GRF_COMPONENTS = ((0, "Fore-aft", "fore-aft (x)"), (1, "Vertical", "vertical (y)"), (2, "Lateral", "lateral (z)"))
_SIDE = {"r": "right", "l": "left"}



def _label_axis(ax, title: str, ylabel: str | None) -> None:
    """Title, the 0–100 % gait-cycle x axis and (first column only) the y label with units."""
    ax.set_title(title, fontsize=9)
    ax.set_xlim(0, 100)
    ax.set_xlabel("gait cycle (%)", fontsize=8)
    if ylabel:
        ax.set_ylabel(ylabel, fontsize=8)

def save_figure(fig, path: str | os.PathLike, dpi: int = 110) -> Path:
    """Save ``fig`` as PNG through a temporary file and ``os.replace``; closes the figure."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.stem}.", suffix=".png", dir=p.parent)
    os.close(fd)
    try:
        fig.savefig(tmp, format="png", dpi=dpi)
        os.replace(tmp, p)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    finally:
        plt.close(fig)
    return p


def _band(ax, mean, std, label="measured mean ± 2 SD"):
    x = np.linspace(0.0, 100.0, mean.size)
    ax.fill_between(x, mean - 2 * std, mean + 2 * std, color="0.8", lw=0, label=label)
    ax.plot(x, mean, color="0.45", lw=1.0)


def _cycles(traj: GaitTrajectory, threshold: float):
    return {s: traj.cycle(s, threshold) for s in ("r", "l")}


def _suptitle(fig, title: str, cycles) -> None:
    notes = [f"{_SIDE[s]}: from {_SIDE[s]} heel strike" + ("" if c.found else " NOT FOUND (from mesh point 0)")
             for s, c in cycles.items()]
    fig.suptitle(f"{title}\n" + "; ".join(notes), fontsize=10)


def _joint_figure(traj, exp, cycles, joints, quantity: str, exp_attr: str, ylabel: str, title: str, scale):
    fig, axes = plt.subplots(2, len(joints), figsize=(3.0 * len(joints), 6.2), squeeze=False, layout="constrained")
    for row, s in enumerate(("r", "l")):
        cyc = cycles[s]
        e = getattr(exp[s], exp_attr) if exp.get(s) is not None else None
        for col, (stem, name) in enumerate(joints):
            ax = axes[row, col]
            coord = f"{stem}_{s}"
            if e is not None and coord in e.colheaders:
                j = e.index(coord)
                _band(ax, e.mean[:, j], e.std[:, j])
            f = scale if np.isscalar(scale) else scale[traj.coordinates.index(coord)]
            ax.plot(cyc.percent, cyc.rotate(traj.column(quantity, coord)) * f, color="C3", lw=1.6,
                    label="predicted")
            _label_axis(ax, f"{name} {_SIDE[s]}", f"{_SIDE[s]}: {ylabel}" if col == 0 else None)
    axes[0, -1].legend(fontsize=7, loc="best")
    _suptitle(fig, title, cycles)
    return fig


def _grf_figure(traj, exp, cycles):
    fig, axes = plt.subplots(2, 3, figsize=(10.5, 6.2), squeeze=False, layout="constrained")
    for row, s in enumerate(("r", "l")):
        cyc = cycles[s]
        g = exp[s].GRF if exp.get(s) is not None else None
        f = cyc.rotate(traj[f"grf_{s}"])
        for col, (ax_i, stem, name) in enumerate(GRF_COMPONENTS):
            ax = axes[row, col]
            key = f"{stem}-{s}"
            if g is not None and key in g.colheaders:
                _band(ax, g.mean[:, g.index(key)], g.std[:, g.index(key)])
            ax.plot(cyc.percent, f[:, ax_i], color="C3", lw=1.6, label="predicted")
            _label_axis(ax, f"GRF {name}, {_SIDE[s]} foot", "force (N)")
    axes[0, -1].legend(fontsize=7, loc="best")
    _suptitle(fig, "Ground reaction forces (ground frame, on the foot)", cycles)
    return fig


def _activation_figure(traj, exp, cycles, names, emg_channels):
    names = list(names)
    act = "a_tot" if "a_tot" in traj else "a"
    fig, axes = plt.subplots(2, len(names), figsize=(2.6 * len(names), 6.0), squeeze=False, layout="constrained")
    for row, s in enumerate(("r", "l")):
        cyc = cycles[s]
        emg = exp[s].EMG if exp.get(s) is not None else None
        for col, m in enumerate(names):
            ax = axes[row, col]
            a = cyc.rotate(traj.column(act, f"{m}_{s}"))
            ch = f"{s.upper()}{emg_channels[m]}" if m in emg_channels else None
            if emg is not None and ch in emg.colheaders:
                j = emg.index(ch)
                peak = float(np.max(emg.mean[:, j]))
                k = float(np.max(a)) / peak if peak > 0 else 0.0
                _band(ax, emg.mean[:, j] * k, emg.std[:, j] * k, label="EMG mean ± 2 SD (scaled)")
            ax.plot(cyc.percent, a, color="C3", lw=1.6, label="predicted activation")
            _label_axis(ax, f"{m}_{s}", f"{_SIDE[s]}: activation (–)" if col == 0 else None)
    axes[0, -1].legend(fontsize=7, loc="best")
    _suptitle(fig, "Muscle activations vs EMG envelopes (EMG scaled to the predicted peak)" if emg_channels
              and any(exp.get(s) is not None for s in ("r", "l")) else "Muscle activations", cycles)
    return fig


def plot_gait_figures(traj: GaitTrajectory, experimental: dict | None, out_dir: str | os.PathLike,
                      threshold: float = HEEL_STRIKE_THRESHOLD_N, joints=None, muscles=None, emg=None,
                      translations=None) -> list[Path]:
    """Write the panels as PNGs into ``out_dir`` and return their paths.

    ``experimental``: side ('r'/'l') → :class:`~predgait.data.predictcpgait.ExperimentalData`
    (or None to plot the prediction alone). ``threshold``: heel-strike vertical GRF, N.
    ``joints`` ((stem, title), …), ``muscles`` (stems) and ``emg`` (stem → channel stem) default
    to the child's panels; ``translations``: coordinates in m (not converted to deg; default by name).
    Files: ``joint_angles.png`` (deg; m for translations), ``joint_torques.png`` (N·m),
    ``grf.png`` (N), ``activations.png`` (–).
    """
    out = Path(out_dir)
    exp = experimental or {}
    joints = CP_JOINTS if joints is None else tuple(joints)
    muscles = tuple(CP_EMG) if muscles is None else tuple(muscles)
    emg = CP_EMG if emg is None else dict(emg)
    cycles = _cycles(traj, threshold)
    trans = set(translations) if translations is not None else {c for c in traj.coordinates if is_translation(c)}
    deg = np.array([1.0 if c in trans else 180.0 / np.pi for c in traj.coordinates])
    figs = {
        "joint_angles.png": lambda: _joint_figure(traj, exp, cycles, joints, "q", "Q", "angle (deg)",
                                                  "Joint angles", deg),
        "joint_torques.png": lambda: _joint_figure(traj, exp, cycles, joints, "tau", "torques", "torque (N·m)",
                                                   "Joint torques (generalized forces)", 1.0),
        "grf.png": lambda: _grf_figure(traj, exp, cycles),
        "activations.png": lambda: _activation_figure(traj, exp, cycles, muscles, emg),
    }
    return [save_figure(make(), out / name) for name, make in figs.items()]
