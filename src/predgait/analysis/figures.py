"""Fig-2-style panels of a predicted cycle, against the measured mean ± 2 SD when there is one.

Which joints and muscles are shown, and the experimental reference (the CP child's, or None
for a model without gait data: the prediction alone), come from a
:class:`~predgait.analysis.spec.ReportSpec`. The right leg is shown over the cycle from right heel strike, the left leg over the cycle from
left heel strike (docs/formulation.md, "Gait measures"), each against ``ExperimentalData_r`` /
``_l`` (100 samples, heel strike to heel strike). Simulated samples sit at 100·k/N % of the cycle, the experimental at
0 … 100 %. EMG envelopes (arbitrary units) are scaled so the mean's peak equals the peak of the
simulated activation of that muscle; they show timing, not magnitude.

Rendering uses the Agg backend; files are written atomically (temp file + os.replace).

:func:`report_figures` draws the panels of a run's or a study's ``report.html``: one or several
predicted cycles (:class:`Curve`, overlaid) against the measured gait
(:class:`~predgait.analysis.measures.MeasuredGait`): joint angles of the legs, pelvis and trunk
(deg), joint moments (N·m/kg), joint powers (W/kg), GRFs (body weights), activations against
EMG with on/off bars and Pearson r, muscle-tendon lengths (m) and the cost-term contributions
(–). Toe-off is marked by vertical lines (dashed: predicted, dotted: measured).
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Mapping, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..data.names import is_translation  # noqa: E402
from .metrics import HEEL_STRIKE_THRESHOLD_N  # noqa: E402
from .spec import CP_EMG, CP_JOINTS  # noqa: E402
from .trajectory import GaitTrajectory  # noqa: E402

__all__ = ["JOINTS", "GRF_COMPONENTS", "EMG_MUSCLES", "plot_gait_figures", "save_figure", "Curve", "ReportFigure",
           "report_figures", "axial_coordinates", "AXIAL_TITLES", "figure_png"]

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

def save_figure(fig, path: str | os.PathLike, dpi: int = 150) -> Path:
    """Save ``fig`` as PNG (``dpi`` dots per inch), atomically (a reader sees the old file or the
    new one); closes the figure."""
    from ..data.motion import atomic_write_bytes

    return atomic_write_bytes(path, figure_png(fig, dpi))


def _cycles(traj: GaitTrajectory, threshold: float):
    return {s: traj.cycle(s, threshold) for s in ("r", "l")}


def _suptitle(fig, title: str, cycles) -> None:
    notes = [f"{_SIDE[s]}: from {_SIDE[s]} heel strike" + ("" if c.found else " NOT FOUND (from mesh point 0)")
             for s, c in cycles.items()]
    fig.suptitle(f"{title}\n" + "; ".join(notes), fontsize=10)


#: panels per row of a joint or muscle figure (the child's 6 joints and 8 muscles fit one); more wrap
#: into further pairs of rows (right, left)
MAX_COLUMNS = 8


def _side_grid(n: int, width: float, height: float):
    """A figure of ``n`` panels per side: pairs of rows (right above left) of at most
    :data:`MAX_COLUMNS` panels, each pair ``height`` inches tall and each column ``width`` wide.
    Returns (figure, ``at(side_row, i)`` → the axes of panel ``i`` of that side, columns per row)."""
    cols = min(max(n, 1), MAX_COLUMNS)
    blocks = max(-(-n // cols), 1)
    fig, axes = plt.subplots(2 * blocks, cols, figsize=(width * cols, height * blocks), squeeze=False,
                             layout="constrained")
    for i in range(n, blocks * cols):   # the empty panels of the last pair of rows
        for r in (0, 1):
            axes[2 * (blocks - 1) + r, i % cols].set_visible(False)

    def at(side_row: int, i: int):
        b, c = divmod(i, cols)
        return axes[2 * b + side_row, c]
    return fig, at, cols


def _joint_figure(traj, exp, cycles, joints, quantity: str, exp_attr: str, ylabel: str, title: str, scale):
    fig, at, cols = _side_grid(len(joints), 3.0, 6.2)
    for row, s in enumerate(("r", "l")):
        cyc = cycles[s]
        e = getattr(exp[s], exp_attr) if exp.get(s) is not None else None
        for col, (stem, name) in enumerate(joints):
            ax = at(row, col)
            coord = f"{stem}_{s}"
            if e is not None and coord in e.colheaders:
                j = e.index(coord)
                _rband(ax, e.mean[:, j], e.std[:, j])
            f = scale if np.isscalar(scale) else scale[traj.coordinates.index(coord)]
            ax.plot(cyc.percent, cyc.rotate(traj.column(quantity, coord)) * f, color="C3", lw=1.6,
                    label="predicted")
            _label_axis(ax, f"{name} {_SIDE[s]}", f"{_SIDE[s]}: {ylabel}" if col % cols == 0 else None)
    at(0, cols - 1).legend(fontsize=7, loc="best")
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
                _rband(ax, g.mean[:, g.index(key)], g.std[:, g.index(key)])
            ax.plot(cyc.percent, f[:, ax_i], color="C3", lw=1.6, label="predicted")
            _label_axis(ax, f"GRF {name}, {_SIDE[s]} foot", "force (N)")
    axes[0, -1].legend(fontsize=7, loc="best")
    _suptitle(fig, "Ground reaction forces (ground frame, on the foot)", cycles)
    return fig


def _activation_figure(traj, exp, cycles, names, emg_channels):
    names = list(names)
    act = "a_tot" if "a_tot" in traj else "a"
    fig, at, cols = _side_grid(len(names), 2.6, 6.0)
    for row, s in enumerate(("r", "l")):
        cyc = cycles[s]
        emg = exp[s].EMG if exp.get(s) is not None else None
        for col, m in enumerate(names):
            ax = at(row, col)
            a = cyc.rotate(traj.column(act, f"{m}_{s}"))
            ch = f"{s.upper()}{emg_channels[m]}" if m in emg_channels else None
            if emg is not None and ch in emg.colheaders:
                j = emg.index(ch)
                peak = float(np.max(emg.mean[:, j]))
                k = float(np.max(a)) / peak if peak > 0 else 0.0
                _rband(ax, emg.mean[:, j] * k, emg.std[:, j] * k, label="EMG mean ± 2 SD (scaled)")
            ax.plot(cyc.percent, a, color="C3", lw=1.6, label="predicted activation")
            _label_axis(ax, f"{m}_{s}", f"{_SIDE[s]}: activation (–)" if col % cols == 0 else None)
    at(0, cols - 1).legend(fontsize=7, loc="best")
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
    ``grf.png`` (N), ``activations.png`` (–; only with muscles).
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
    }
    if muscles:   # a torque-driven model has none
        figs["activations.png"] = lambda: _activation_figure(traj, exp, cycles, muscles, emg)
    return [save_figure(make(), out / name) for name, make in figs.items()]


# ====================================================================== report panels (report.html)
#: titles of the midline (unsided) rotational coordinates: pelvis and trunk (the lumbar
#: coordinates are the trunk relative to the pelvis); the panels follow this order
AXIAL_TITLES = {"lower_torso_RZ": "pelvis tilt (+ posterior)", "lower_torso_RX": "pelvis list", "lower_torso_RY": "pelvis rotation",
                "pelvis_tilt": "pelvis tilt (+ posterior)", "pelvis_list": "pelvis list", "pelvis_rotation": "pelvis rotation",
                "lumbar_pitch": "trunk pitch (lumbar pitch, + backward)", "lumbar_roll": "trunk bending (lumbar roll)",
                "lumbar_yaw": "trunk rotation (lumbar yaw)", "lumbar_extension": "trunk extension (+ backward)",
                "lumbar_bending": "trunk bending", "lumbar_rotation": "trunk rotation"}
REPORT_DPI = 100
G = 9.81


@dataclass(frozen=True)
class Curve:
    """One predicted full cycle to draw: ``label`` (legend), ``traj`` (full cycle), matplotlib
    ``color`` and side → heel-strike vertical-GRF threshold (N; default 30)."""

    label: str
    traj: GaitTrajectory
    color: str = "C3"
    thresholds: Mapping[str, float] = field(default_factory=dict)

    def cycle(self, side: str):
        return self.traj.cycle(side, float(self.thresholds.get(side) or HEEL_STRIKE_THRESHOLD_N))

    def toe_off(self, side: str) -> float | None:
        """Toe-off of ``side`` in % of its cycle from its heel strike."""
        from .measures import toe_off_percent

        cyc = self.cycle(side)
        return toe_off_percent(cyc.rotate(self.traj[f"grf_{side}"][:, 1]),
                               float(self.thresholds.get(side) or HEEL_STRIKE_THRESHOLD_N))


@dataclass(frozen=True)
class ReportFigure:
    """A report panel set: file-like ``name``, ``title``, ``caption`` (what is drawn, units) and
    ``make`` (→ a matplotlib Figure)."""

    name: str
    title: str
    caption: str
    make: Callable


def figure_png(fig, dpi: int = REPORT_DPI) -> bytes:
    """``fig`` as PNG bytes (the figure is closed)."""
    import io

    buf = io.BytesIO()
    try:
        fig.savefig(buf, format="png", dpi=dpi)
    finally:
        plt.close(fig)
    return buf.getvalue()


def axial_coordinates(coordinates) -> tuple[tuple[str, str], ...]:
    """(coordinate, title) of the midline rotational coordinates (pelvis, trunk): no side suffix,
    not a translation; those of :data:`AXIAL_TITLES` first, in its order."""
    from ..problem.symmetry import side_of

    mid = [c for c in coordinates if side_of(c) is None and not is_translation(c)]
    known = [c for c in AXIAL_TITLES if c in mid]
    return tuple((c, AXIAL_TITLES.get(c, c.replace("_", " "))) for c in known + [c for c in mid if c not in known])


def _rband(ax, mean, sd, clip0: bool = False, label="measured mean ± 2 SD", grid=None):
    """The measured mean ± 2 SD (clipped at 0 with ``clip0``) as a grey band and line over ``grid``
    (default 0–100 % of the cycle); one measured cycle (SD 0) as a line alone."""
    x = np.linspace(0.0, 100.0, mean.size) if grid is None else grid
    lo = mean - 2 * sd
    if clip0:
        lo = np.maximum(lo, 0.0)
    if not np.any(np.asarray(sd) > 0):   # one measured cycle: a line
        ax.plot(x, mean, color="0.45", lw=1.0, label=label.replace(" mean ± 2 SD", ""))
        return
    ax.fill_between(x, lo, mean + 2 * sd, color="0.82", lw=0, label=label)
    ax.plot(x, mean, color="0.45", lw=1.0)


def _mark_toe_off(ax, curves, side, measured_pct):
    for c in curves:
        p = c.toe_off(side)
        if p is not None:
            ax.axvline(p, color=c.color, ls="--", lw=0.9)
    if measured_pct is not None:
        ax.axvline(measured_pct, color="0.35", ls=":", lw=1.1)


def _panel_axes(rows: int, cols: int, w: float = 2.55, h: float = 2.35):
    fig, axes = plt.subplots(rows, cols, figsize=(w * cols + 0.4, h * rows + 0.7), squeeze=False, layout="constrained")
    return fig, axes


def _label(ax, title: str, ylabel: str) -> None:
    ax.set_title(title, fontsize=8.5)
    ax.set_xlim(0, 100)
    ax.set_xlabel("gait cycle (%)", fontsize=7)
    ax.set_ylabel(ylabel, fontsize=7)
    ax.tick_params(labelsize=7)


def _legend(fig, axes, curves, measured: bool, band_label: str = "measured mean ± 2 SD",
            measured_toe_off: bool = True):
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles = [Line2D([], [], color=c.color, lw=1.6, label=c.label) for c in curves]
    if measured:
        handles.append(Patch(color="0.82", label=band_label))
    handles.append(Line2D([], [], color="0.3", ls="--", lw=0.9, label="toe-off, predicted"))
    if measured and measured_toe_off:
        handles.append(Line2D([], [], color="0.35", ls=":", lw=1.1, label="toe-off, measured"))
    fig.legend(handles=handles, loc="outside lower center", ncol=min(len(handles), 6), fontsize=7, frameon=False)


def _leg_figure(curves, measured, joints, value, band, ylabel: str, title: str, clip0=False):
    """Rows right/left, one column per joint stem; ``value(curve, side, coord)`` → (N,) values
    over the curve's cycle of that side (or None); ``band(side, coord)`` → (mean, sd) or None."""
    from .measures import measured_toe_off

    fig, axes = _panel_axes(2, len(joints))
    any_band = False
    for row, s in enumerate(("r", "l")):
        mto = measured_toe_off(measured, s) if measured is not None else None
        for col, (stem, name) in enumerate(joints):
            ax = axes[row, col]
            coord = f"{stem}_{s}"
            b = band(s, coord) if measured is not None else None
            if b is not None:
                _rband(ax, *b, clip0=clip0)
                any_band = True
            for c in curves:
                v = value(c, s, coord)
                if v is not None:
                    ax.plot(c.cycle(s).percent, v, color=c.color, lw=1.5)
            _mark_toe_off(ax, curves, s, mto)
            _label(ax, f"{name}, {_SIDE[s]}", ylabel)
    _legend(fig, axes, curves, any_band)
    fig.suptitle(f"{title} (right leg from right heel strike, left from left heel strike)", fontsize=10)
    return fig


def _has(traj, quantity, label) -> bool:
    return quantity in traj and label in traj.labels.get(traj.quantities[quantity].dim, ())


def _angles(curves, measured, joints, translations):
    def value(c, s, coord):
        if not _has(c.traj, "q", coord):
            return None
        f = 1.0 if coord in translations else 180.0 / np.pi
        return c.cycle(s).rotate(c.traj.column("q", coord)) * f

    def band(s, coord):
        e = (measured.experimental or {}).get(s)
        if e is None or coord not in e.Q.colheaders:
            return None
        return e.Q.mean[:, e.Q.index(coord)], e.Q.std[:, e.Q.index(coord)]
    return _leg_figure(curves, measured, joints, value, band, "angle (deg)", "Joint angles")


def _axial(curves, measured, axial, translations):
    from .measures import measured_toe_off

    cols = 3
    rows = int(np.ceil(len(axial) / cols))
    fig, axes = _panel_axes(rows, cols)
    e = (measured.experimental or {}).get("r") if measured is not None else None
    mto = measured_toe_off(measured, "r") if measured is not None else None
    for k, ax in enumerate(axes.flat):
        if k >= len(axial):
            ax.set_visible(False)
            continue
        coord, name = axial[k]
        if e is not None and coord in e.Q.colheaders:
            _rband(ax, e.Q.mean[:, e.Q.index(coord)], e.Q.std[:, e.Q.index(coord)])
        for c in curves:
            if _has(c.traj, "q", coord):
                ax.plot(c.cycle("r").percent, np.degrees(c.cycle("r").rotate(c.traj.column("q", coord))),
                        color=c.color, lw=1.5)
        _mark_toe_off(ax, curves, "r", mto)
        _label(ax, name, "angle (deg)")
    _legend(fig, axes, curves, e is not None)
    fig.suptitle("Pelvis (ground frame) and trunk (relative to the pelvis) angles over the right cycle", fontsize=10)
    return fig


def _moments(curves, measured, joints):
    def value(c, s, coord):
        if not _has(c.traj, "tau", coord):
            return None
        return c.cycle(s).rotate(c.traj.column("tau", coord)) / c.traj.mass

    def band(s, coord):
        e = (measured.experimental or {}).get(s)
        if e is None or coord not in e.torques.colheaders:
            return None
        j = e.torques.index(coord)
        return e.torques.mean[:, j] / measured.mass_kg, e.torques.std[:, j] / measured.mass_kg
    return _leg_figure(curves, measured, joints, value, band, "moment (N·m/kg)", "Joint moments per body mass")


def _powers(curves, measured, joints):
    from .measures import joint_power, measured_joint_power

    def value(c, s, coord):
        if not (_has(c.traj, "tau", coord) and _has(c.traj, "qd", coord)):
            return None
        return c.cycle(s).rotate(joint_power(c.traj, coord))

    def band(s, coord):
        return measured_joint_power(measured, s, coord)
    return _leg_figure(curves, measured, joints, value, band, "power (W/kg)",
                       "Joint powers (moment × angular velocity) per body mass")


def _grf_bw(curves, measured):
    from .measures import measured_toe_off

    fig, axes = _panel_axes(2, 3)
    any_band = False
    for row, s in enumerate(("r", "l")):
        e = (measured.experimental or {}).get(s) if measured is not None else None
        mto = measured_toe_off(measured, s) if measured is not None else None
        for col, (ax_i, stem, name) in enumerate(GRF_COMPONENTS):
            ax = axes[row, col]
            key = f"{stem}-{s}"
            if e is not None and key in e.GRF.colheaders:
                j = e.GRF.index(key)
                _rband(ax, e.GRF.mean[:, j] / measured.body_weight_n, e.GRF.std[:, j] / measured.body_weight_n)
                any_band = True
            for c in curves:
                f = c.cycle(s).rotate(c.traj[f"grf_{s}"])[:, ax_i] / (c.traj.mass * G)
                ax.plot(c.cycle(s).percent, f, color=c.color, lw=1.5)
            _mark_toe_off(ax, curves, s, mto)
            _label(ax, f"GRF {name}, {_SIDE[s]} foot", "force (BW)")
    _legend(fig, axes, curves, any_band)
    fig.suptitle("Ground reaction forces on the feet in body weights (ground frame: x forward, y up, z right)",
                 fontsize=10)
    return fig


def _segments(mask, width: float):
    """(start %, width %) of the runs of True in ``mask`` (one sample = ``width`` %)."""
    out, start = [], None
    for k, on in enumerate(list(mask) + [False]):
        if on and start is None:
            start = k
        elif not on and start is not None:
            out.append((start * width, (k - start) * width))
            start = None
    return out


def _activations(curves, measured, muscles, emg, agreement):
    from .measures import ON_FRACTION, measured_toe_off, on_mask

    muscles = list(muscles)
    fig, axes = _panel_axes(2, len(muscles), w=2.3, h=2.5)
    any_band = False
    for row, s in enumerate(("r", "l")):
        e = (measured.experimental or {}).get(s) if measured is not None else None
        mto = measured_toe_off(measured, s) if measured is not None else None
        for col, m in enumerate(muscles):
            ax = axes[row, col]
            name = f"{m}_{s}"
            series = []
            for c in curves:
                act = "a_tot" if "a_tot" in c.traj else "a"
                if name in c.traj.muscles:
                    cyc = c.cycle(s)
                    series.append((c, cyc.percent, cyc.rotate(c.traj.column(act, name))))
            top = max([float(np.max(a)) for _, _, a in series] + [1e-3])
            ch = f"{s.upper()}{emg[m]}" if m in emg else None
            env = None
            if e is not None and ch in e.EMG.colheaders:
                j = e.EMG.index(ch)
                peak = float(np.max(e.EMG.mean[:, j]))
                k = top / peak if peak > 0 else 0.0
                env = e.EMG.mean[:, j] * k
                _rband(ax, env, e.EMG.std[:, j] * k, clip0=True)
                top = max(top, float(np.max(env + 2 * e.EMG.std[:, j] * k)))
                any_band = True
            for c, p, a in series:
                ax.plot(p, a, color=c.color, lw=1.5)
            # on/off bars below zero: EMG (grey) first, then each curve
            rows_ = ([("0.45", on_mask(env[:-1]), 100.0 / (env.size - 1))] if env is not None else []) + \
                    [(c.color, on_mask(a), 100.0 / a.size) for c, _, a in series]
            h = 0.06 * top
            for i, (color, mask, width) in enumerate(rows_):
                ax.broken_barh(_segments(mask, width), (-(i + 1) * 1.4 * h, h), facecolors=color)
            ax.set_ylim(-(len(rows_) + 0.5) * 1.4 * h, 1.08 * top)
            ax.axhline(0.0, color="0.6", lw=0.5)
            _mark_toe_off(ax, curves, s, mto)
            r = (agreement or {}).get(s, {}).get(m, {}).get("r") if len(curves) == 1 else None
            _label(ax, name + (f"  (r = {r:.2f})" if r is not None else ""), "activation (–)")
    _legend(fig, axes, curves, any_band)
    fig.suptitle("Muscle activations against EMG envelopes (EMG mean ± 2 SD scaled to the largest predicted peak, "
                 f"band clipped at 0). Bars under 0: on where ≥ {100 * ON_FRACTION:.0f} % of the signal's range "
                 "above its minimum (grey: EMG)", fontsize=9)
    return fig


def _lengths(curves, measured, stems):
    from .measures import measured_muscle_lengths

    fig, axes = _panel_axes(2, len(stems), w=2.3)
    any_band = False
    for row, s in enumerate(("r", "l")):
        names = [f"{m}_{s}" for m in stems]
        ref = measured_muscle_lengths(measured, s, names) if measured is not None else {}
        for col, name in enumerate(names):
            ax = axes[row, col]
            if name in ref:
                _rband(ax, *ref[name], label="along the measured kinematics, mean ± 2 SD")
                any_band = True
            for c in curves:
                if _has(c.traj, "lMT", name):
                    ax.plot(c.cycle(s).percent, c.cycle(s).rotate(c.traj.column("lMT", name)), color=c.color, lw=1.5)
            _mark_toe_off(ax, curves, s, None)
            _label(ax, name, "length (m)")
    _legend(fig, axes, curves, any_band, band_label="model paths at the measured angles, mean ± 2 SD",
            measured_toe_off=False)
    fig.suptitle("Muscle-tendon lengths (grey: the model's muscle paths along the measured joint angles)", fontsize=10)
    return fig


def cost_terms_figure(items: Sequence[tuple[str, Mapping[str, float]]], colors: Sequence[str] | None = None):
    """Horizontal bars of each cost term's contribution to the objective (–), one bar per item
    ((label, term → contribution)) and term."""
    terms = list(dict.fromkeys(t for _, ct in items for t in ct))
    n = max(len(items), 1)
    fig, ax = plt.subplots(figsize=(7.5, 0.32 * len(terms) * n + 1.4), layout="constrained")
    hgt = 0.8 / n
    for i, (label, ct) in enumerate(items):
        y = np.arange(len(terms)) + i * hgt
        v = [float(ct.get(t) or 0.0) for t in terms]
        ax.barh(y, v, height=hgt, color=(colors[i] if colors else f"C{i}"), label=label)
        total = sum(v)
        for yy, vv in zip(y, v):
            if total > 0:
                ax.text(vv, yy, f" {100 * vv / total:.1f} %", va="center", fontsize=6.5)
    ax.set_yticks(np.arange(len(terms)) + 0.4 - hgt / 2, [t.replace("_", " ") for t in terms], fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel("contribution to the objective (–); labels: % of that solution's objective", fontsize=8)
    ax.set_title("Cost-term contributions", fontsize=9)
    if len(items) > 1:
        ax.legend(fontsize=7, loc="lower right")
    return fig


def report_figures(curves: Sequence[Curve], measured=None, joints=None, muscles=None, emg=None,
                   translations=None, agreement: Mapping | None = None,
                   cost_terms: Sequence[tuple[str, Mapping[str, float]]] = ()) -> list[ReportFigure]:
    """The panel sets of a report (module doc) of ``curves`` against ``measured``
    (:class:`~predgait.analysis.measures.MeasuredGait` or None). ``joints``: leg panels
    ((stem, title), …; default the child's); ``muscles``/``emg``: activation panels and their
    EMG channels (default the child's eight); ``translations``: coordinates in m;
    ``agreement``: :func:`~predgait.analysis.measures.emg_agreement` of a single curve (r in
    the titles); ``cost_terms``: (label, term → contribution) per solution. Nothing is drawn
    until a figure's ``make`` is called."""
    from .measures import length_muscles

    if not curves:
        raise ValueError("no predicted cycle to draw")
    t0 = curves[0].traj
    joints = CP_JOINTS if joints is None else tuple(joints)
    emg = CP_EMG if emg is None else dict(emg)
    muscles = tuple(emg) if muscles is None else tuple(muscles)
    trans = set(translations) if translations is not None else {c for c in t0.coordinates if is_translation(c)}
    axial = axial_coordinates(t0.coordinates)
    stems = length_muscles(t0.muscles) if "lMT" in t0 else ()
    with_emg = measured is not None and bool(emg)
    out = [ReportFigure("joint_angles", "Joint angles",
                        "Joint angles of the legs (deg; translations m) over each leg's cycle from its heel strike.",
                        lambda: _angles(curves, measured, joints, trans))]
    if axial:
        out.append(ReportFigure("pelvis_trunk", "Pelvis and trunk",
                                "Pelvis angles (ground frame) and trunk angles (lumbar joint, relative to the pelvis), "
                                "deg, over the right cycle.", lambda: _axial(curves, measured, axial, trans)))
    out += [ReportFigure("joint_moments", "Joint moments",
                         "Generalized forces of the leg joints per body mass (N·m/kg); measured: inverse dynamics "
                         "of the gait-lab data.", lambda: _moments(curves, measured, joints)),
            ReportFigure("joint_powers", "Joint powers",
                         "Joint power = joint moment × angular velocity per body mass (W/kg); positive: the joint "
                         "generates energy.", lambda: _powers(curves, measured, joints)),
            ReportFigure("grf", "Ground reaction forces",
                         "Ground reaction forces on each foot in body weights (BW = m·9.81 N).",
                         lambda: _grf_bw(curves, measured))]
    if muscles and len(t0.muscles):   # a torque-driven model has none
        out.append(ReportFigure("activations", "Activations and EMG",
                                "Predicted muscle activations (–) against the EMG envelopes" +
                                (" of the measured muscles" if with_emg else "") + "; EMG shows timing, not magnitude.",
                                lambda: _activations(curves, measured, muscles, emg, agreement)))
    if stems:
        out.append(ReportFigure("muscle_lengths", "Muscle-tendon lengths",
                                "Muscle-tendon lengths (m) of the hamstrings, psoas and gastrocnemii.",
                                lambda: _lengths(curves, measured, stems)))
    if cost_terms:
        out.append(ReportFigure("cost_terms", "Cost terms", "Each cost term's contribution to the objective (–).",
                                lambda: cost_terms_figure(cost_terms, [c.color for c in curves]
                                                          if len(cost_terms) == len(curves) else None)))
    return out
