"""Gait measures defined once for a predicted cycle and for the child's measured cycles.

Each measure of :data:`MEASURES` has a ``summary.json`` key, a unit and a one-line definition
that holds for both sides of a comparison. The predicted value comes from the full cycle of a
:class:`~predgait.analysis.trajectory.GaitTrajectory` (:func:`cycle_measures`, also written into
``summary.json`` by :func:`~predgait.analysis.report.gait_metrics`), the measured one from the
measured cycles of ``ExperimentalData_{r,l}.mat`` (:func:`measured_measures`), computed the
same way cycle by cycle and given as mean ± SD over the cycles.

Conventions (those of :mod:`predgait.analysis.metrics`):

* stance: a foot's vertical GRF ≥ the heel-strike threshold (30 N); each leg's cycle starts at
  its heel strike; toe-off is the first sample after heel strike below the threshold;
* a predicted cycle has N samples at 100·k/N % (k = 0 … N−1); a measured cycle has 100 samples
  from heel strike (0 %) to the next heel strike (100 %), so its last sample repeats the first
  instant and the time fractions (stance, double support) use the first 99;
* body weight BW = m·g with g = 9.81 m/s² (the model's mass for the prediction, the child's
  33.01394 kg for the measurement, the mass ExperimentalData's GRFs were normalized with);
* the measured cycle duration of a trial is its pelvis forward displacement over the cycle
  divided by its mean forward pelvis velocity (ExperimentalData holds no time axis; the two
  agree with the 1.025 s of the averaged cycle ``KS_Gait_average_r.mot``).

Units: positions m, forces N (BW where stated), angles deg, time s, percentages of the cycle.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from ..data.names import BODY_MASS_KG, GRAVITY
from .metrics import HEEL_STRIKE_THRESHOLD_N, stance_mask

__all__ = ["MeasureDef", "MEASURES", "Stat", "MeasuredGait", "cycle_measures", "measured_measures",
           "toe_off_percent", "measured_toe_off", "on_mask", "ON_FRACTION", "emg_agreement", "joint_power",
           "measured_joint_power",
           "measured_muscle_lengths", "periodic_resample", "LENGTH_MUSCLE_PATTERNS", "length_muscles", "SIDE_NAMES"]

G = GRAVITY
SIDE_NAMES = {"r": "right", "l": "left"}
#: a muscle (or EMG envelope) is "on" where it is at or above this fraction of its range over the
#: cycle above its minimum: x ≥ min + ON_FRACTION·(max − min)
ON_FRACTION = 0.3
#: muscles whose muscle-tendon lengths the report draws (stems; the first pattern each matches)
LENGTH_MUSCLE_PATTERNS = ("semimem", "semiten", "bi_fem_lh", "bi_fem_sh", "hamstring", "psoas", "iliopsoas",
                          "gas_med", "gas_lat", "gastroc")


@dataclass(frozen=True)
class MeasureDef:
    """One gait measure: its ``summary.json`` ``key`` (a number, or {right, left} when ``sided``),
    a short ``label``, its ``unit`` and a one-line ``definition``."""

    key: str
    label: str
    unit: str
    definition: str
    sided: bool = False


MEASURES = (
    MeasureDef("speed_m_per_s", "walking speed", "m/s",
               "forward pelvis displacement over one gait cycle divided by the cycle duration (measured: mean "
               "forward pelvis velocity over each cycle); imposed by the problem when it sets a speed, so "
               "not an outcome of the prediction there"),
    MeasureDef("stride_length_m", "stride length", "m",
               "horizontal distance the right calcaneus travels from one right heel strike to the next (measured: "
               "ExperimentalData StrideLength, the gait lab's value per cycle)"),
    MeasureDef("cadence_steps_per_min", "cadence", "steps/min",
               "steps per minute: two steps per gait cycle, 120 / cycle duration (s)"),
    MeasureDef("gait_cycle_s", "cycle duration", "s",
               "time from a heel strike to the next heel strike of the same foot"),
    MeasureDef("stance_percent", "stance", "% of cycle",
               "share of the cycle during which the foot's vertical GRF is at or above 30 N", sided=True),
    MeasureDef("double_support_percent", "double support", "% of cycle",
               "share of the cycle during which both feet's vertical GRFs are at or above 30 N"),
    MeasureDef("step_width_m", "step width", "m",
               "mediolateral distance between the feet, averaged over the cycle (predicted: mean |z_calcn,r − "
               "z_calcn,l| of the calcaneus origins, which a separation constraint may hold apart (the child's: "
               "0.09 m in the transverse plane); measured: ExperimentalData StepWidth, the mean |z_r − z_l| of a foot point the data do "
               "not name, per cycle)"),
    MeasureDef("peak_knee_flexion_stance_deg", "peak knee flexion in stance", "deg",
               "largest knee flexion angle while that foot's vertical GRF ≥ 30 N", sided=True),
    MeasureDef("peak_knee_flexion_swing_deg", "peak knee flexion in swing", "deg",
               "largest knee flexion angle while that foot's vertical GRF < 30 N", sided=True),
    MeasureDef("peak_vertical_grf_bw", "peak vertical GRF", "BW",
               "largest vertical ground reaction force on the foot over the cycle, in body weights", sided=True),
    MeasureDef("peak_braking_grf_bw", "peak braking GRF", "BW",
               "most negative (backward) fore-aft ground reaction force on the foot, in body weights", sided=True),
    MeasureDef("peak_propulsive_grf_bw", "peak propulsive GRF", "BW",
               "largest forward fore-aft ground reaction force on the foot, in body weights", sided=True),
    MeasureDef("cot_j_per_kg_m", "cost of transport", "J/(kg·m)",
               "metabolic energy over the cycle (muscles' rates plus 1.2 W/kg basal) per body mass and distance "
               "walked"),
)


@dataclass(frozen=True)
class Stat:
    """Mean and standard deviation (ddof = 1; None for one value) of ``n`` values, in the measure's unit."""

    mean: float
    sd: float | None
    n: int

    @classmethod
    def of(cls, values) -> "Stat":
        v = np.asarray(values, dtype=float).ravel()
        v = v[np.isfinite(v)]
        if v.size == 0:
            raise ValueError("no finite value")
        return cls(float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else None, int(v.size))


@dataclass(frozen=True)
class MeasuredGait:
    """The measured gait a prediction is set against.

    ``experimental``: side ('r'/'l') → :class:`~predgait.data.predictcpgait.ExperimentalData`
    (that leg's cycles, 100 samples heel strike to heel strike); ``mass_kg``: the body mass the
    data were normalized with (kg; joint moments and powers per kg, GRFs in BW);
    ``geometry``: side → :class:`~predgait.physics.polynomials.MusclePolynomials` of the model's
    muscle paths over the leg coordinates (rad), to evaluate muscle-tendon lengths (m) along the
    measured kinematics, or None.
    """

    experimental: Mapping
    mass_kg: float = BODY_MASS_KG
    geometry: Mapping | None = None
    knee: Mapping[str, str] = field(default_factory=lambda: {s: f"knee_flex_{s}" for s in ("r", "l")})
    forward_coordinate: str = "lower_torso_TX"

    @property
    def body_weight_n(self) -> float:
        return self.mass_kg * G


def measured_gait(spec, geometry: Mapping | None = None) -> "MeasuredGait | None":
    """The :class:`MeasuredGait` of a :class:`~predgait.analysis.spec.ReportSpec`: its experimental
    data with its body mass, knee coordinates and forward coordinate where it states them (else the
    child's); None when it has no experimental data."""
    if spec is None or not spec.experimental:
        return None
    kw = {k: v for k, v in (("mass_kg", spec.mass_kg), ("forward_coordinate", spec.forward_coordinate),
                            ("knee", dict(spec.knee) if spec.knee else None)) if v is not None}
    return MeasuredGait(spec.experimental, geometry=geometry, **kw)


# ------------------------------------------------------------------------------- shared definitions
def toe_off_percent(vgrf_from_heel_strike, threshold: float = HEEL_STRIKE_THRESHOLD_N,
                    cycle_samples: int | None = None) -> float | None:
    """Toe-off in % of the cycle: the first sample after heel strike (row 0) whose vertical GRF
    (N) is below ``threshold``, at 100·k/``cycle_samples`` % (default the number of rows);
    None when the foot never leaves the ground."""
    v = np.asarray(vgrf_from_heel_strike, dtype=float).ravel()
    below = np.nonzero(v[1:] < threshold)[0]
    if below.size == 0:
        return None
    return 100.0 * float(below[0] + 1) / float(cycle_samples or v.size)


def _peak(x, mask) -> float:
    return float(np.max(x[mask])) if np.any(mask) else float("nan")


def _leg_values(vgrf, fore_aft, knee_deg, bw: float, threshold: float) -> dict:
    """Per-leg measures of one cycle from that leg's heel strike (arrays over the same samples)."""
    on = stance_mask(vgrf, threshold)
    out = {"stance_percent": 100.0 * float(np.mean(on)),
           "peak_vertical_grf_bw": float(np.max(vgrf)) / bw,
           "peak_braking_grf_bw": float(np.min(fore_aft)) / bw,
           "peak_propulsive_grf_bw": float(np.max(fore_aft)) / bw}
    if knee_deg is not None:
        out["peak_knee_flexion_stance_deg"] = _peak(knee_deg, on)
        out["peak_knee_flexion_swing_deg"] = _peak(knee_deg, ~on)
    return out


def periodic_resample(percent, values, grid) -> np.ndarray:
    """``values`` sampled at ``percent`` (0 ≤ p < 100, a periodic cycle) interpolated at ``grid`` (%),
    the first sample repeated at 100 %."""
    p = np.append(np.asarray(percent, float), 100.0)
    v = np.asarray(values, float)
    return np.interp(np.asarray(grid, float), p, np.append(v, v[:1]))


def on_mask(x, fraction: float = ON_FRACTION) -> np.ndarray:
    """Where the signal ``x`` is "on": at or above ``fraction`` of its range above its minimum."""
    x = np.asarray(x, dtype=float)
    lo, hi = float(np.min(x)), float(np.max(x))
    return x >= lo + fraction * (hi - lo)


# ------------------------------------------------------------------------------- predicted
def cycle_measures(traj, knee: Mapping[str, str] | None = None, knee_sign: float = 1.0,
                   thresholds: Mapping[str, float] | None = None) -> tuple[dict, dict]:
    """The :data:`MEASURES` that :func:`~predgait.analysis.report.gait_metrics` does not already
    hold, plus the gait events, of the full cycle ``traj``: (values, errors).

    ``knee``: side → knee coordinate (rad, times ``knee_sign`` is flexion); ``thresholds``:
    side → heel-strike vertical-GRF threshold (N, default 30). Values: ``cadence_steps_per_min``,
    ``stance_percent``, ``double_support_percent``, ``peak_knee_flexion_{stance,swing}_deg``,
    ``peak_{vertical,braking,propulsive}_grf_bw`` (sided ones as {right, left}),
    ``heel_strike_percent`` ({right, left}: heel strike in % of the solved cycle from its mesh
    point 0), ``toe_off_percent`` ({right, left}: in % of that leg's cycle from its heel
    strike) and ``events_percent_of_right_cycle`` (left toe-off, left heel strike and right
    toe-off in % of the cycle from right heel strike). A value that cannot be computed is None
    with its reason in errors.
    """
    thr = {s: float((thresholds or {}).get(s) or HEEL_STRIKE_THRESHOLD_N) for s in ("r", "l")}
    bw = traj.mass * G
    out: dict = {}
    errors: dict = {}
    deg = 180.0 / math.pi
    legs, hs, to = {}, {}, {}
    for s, side in SIDE_NAMES.items():
        try:
            cyc = traj.cycle(s, thr[s])
            if not cyc.found:
                raise ValueError(f"no {side} heel strike (vertical GRF never crosses {thr[s]:g} N)")
            f = cyc.rotate(traj[f"grf_{s}"])
            kn = None
            if knee and s in knee:
                kn = knee_sign * cyc.rotate(traj.column("q", knee[s])) * deg
            legs[side] = _leg_values(f[:, 1], f[:, 0], kn, bw, thr[s])
            hs[side] = 100.0 * cyc.start / cyc.n
            to[side] = toe_off_percent(f[:, 1], thr[s])
        except (KeyError, ValueError) as exc:
            errors[f"cycle.{side}"] = f"{type(exc).__name__}: {exc}"
    sided = ("stance_percent", "peak_knee_flexion_stance_deg", "peak_knee_flexion_swing_deg",
             "peak_vertical_grf_bw", "peak_braking_grf_bw", "peak_propulsive_grf_bw")
    for key in sided:
        out[key] = {side: _finite_or_none(legs.get(side, {}).get(key)) for side in SIDE_NAMES.values()}
        for side in SIDE_NAMES.values():
            if out[key][side] is None:
                if f"cycle.{side}" in errors:
                    why = errors[f"cycle.{side}"]
                elif key not in legs.get(side, {}):
                    why = "no knee coordinate"
                else:
                    why = f"no {'swing' if 'swing' in key else 'stance'} samples in the cycle"
                errors[f"{key}.{side}"] = why
    try:
        both = stance_mask(traj["grf_r"][:, 1], thr["r"]) & stance_mask(traj["grf_l"][:, 1], thr["l"])
        out["double_support_percent"] = 100.0 * float(np.mean(both))
    except KeyError as exc:
        out["double_support_percent"] = None
        errors["double_support_percent"] = f"KeyError: {exc}"
    out["cadence_steps_per_min"] = 120.0 / traj.tf if traj.tf > 0 else None
    out["heel_strike_percent"] = {side: hs.get(side) for side in SIDE_NAMES.values()}
    out["toe_off_percent"] = {side: to.get(side) for side in SIDE_NAMES.values()}
    if "right" in hs and "left" in hs:
        shift = lambda p: (p - hs["right"]) % 100.0   # noqa: E731 - % of the solved cycle → % of the right cycle
        lto = None if to["left"] is None else (hs["left"] + to["left"] - hs["right"]) % 100.0
        out["events_percent_of_right_cycle"] = {"left_toe_off": lto, "left_heel_strike": shift(hs["left"]),
                                                "right_toe_off": to["right"]}
    else:
        out["events_percent_of_right_cycle"] = None
    for k in [k for k in errors if k.startswith("cycle.")]:
        errors.pop(k)
    return out, errors


def _finite_or_none(x):
    return float(x) if isinstance(x, (int, float)) and math.isfinite(x) else None


# ------------------------------------------------------------------------------- measured
def _col(stats, name: str, trial: int) -> np.ndarray:
    return stats.all[:, stats.index(name), trial]


def measured_measures(measured: MeasuredGait, threshold: float = HEEL_STRIKE_THRESHOLD_N,
                      knee_sign: float = 1.0) -> dict:
    """Measure key → value of the measured cycles: a :class:`Stat` (mean ± SD over the cycles),
    for sided measures a {right, left} dict of them, or a str saying why there is none.

    Per leg, the cycles of that leg's file (``ExperimentalData_<side>``); the measures of a
    whole cycle (speed, stride, cadence, duration, double support, step width) pool the
    cycles of both files."""
    exp = measured.experimental or {}
    bw = measured.body_weight_n
    out: dict = {}
    pooled: dict[str, list] = {k: [] for k in ("speed_m_per_s", "gait_cycle_s", "cadence_steps_per_min",
                                                "double_support_percent", "stride_length_m", "step_width_m")}
    per_leg: dict[str, dict[str, list]] = {}
    sources: set = set()
    for s, side in SIDE_NAMES.items():
        e = exp.get(s)
        if e is None:
            continue
        whole = e.source not in sources   # a window both legs' cycles come from counts once
        sources.add(e.source)
        leg = per_leg.setdefault(side, {})
        fx = measured.forward_coordinate
        for t in range(e.n_trials):
            v = _col(e.GRF, f"Vertical-{s}", t)
            fa = _col(e.GRF, f"Fore-aft-{s}", t)
            kn = knee_sign * _col(e.Q, measured.knee[s], t) if measured.knee.get(s) in e.Q.colheaders else None
            vals = _leg_values(v[:-1], fa[:-1], None if kn is None else kn[:-1], bw, threshold)
            if kn is not None:   # the peaks over every sample, the repeated heel strike included
                on = stance_mask(v, threshold)
                vals["peak_knee_flexion_stance_deg"] = _peak(kn, on)
                vals["peak_knee_flexion_swing_deg"] = _peak(kn, ~on)
            for k, x in vals.items():
                leg.setdefault(k, []).append(x)
            if not whole:
                continue
            other = "l" if s == "r" else "r"
            both = stance_mask(v[:-1], threshold) & stance_mask(_col(e.GRF, f"Vertical-{other}", t)[:-1], threshold)
            pooled["double_support_percent"].append(100.0 * float(np.mean(both)))
            if fx in e.Q.colheaders and fx in e.Qdot.colheaders:
                x = _col(e.Q, fx, t)
                xd = _col(e.Qdot, fx, t)
                vel = float((xd.sum() - 0.5 * (xd[0] + xd[-1])) / (xd.size - 1))   # m/s, trapezoid mean over the cycle
                dur = (x[-1] - x[0]) / vel if vel > 0 else float("nan")
                pooled["speed_m_per_s"].append(vel)
                pooled["gait_cycle_s"].append(dur)
                pooled["cadence_steps_per_min"].append(120.0 / dur)
        if whole:
            pooled["stride_length_m"] += list(e.stride_length.all)
            pooled["step_width_m"] += list(e.step_width.all)
    if not per_leg:
        return {m.key: "no measured gait for this model" for m in MEASURES}
    for m in MEASURES:
        if m.key == "cot_j_per_kg_m":
            out[m.key] = "no metabolic (gas-exchange) measurement in the measured data"
        elif m.sided:
            out[m.key] = {side: _stat_or_reason(per_leg.get(side, {}).get(m.key), f"no {side} cycles")
                          for side in SIDE_NAMES.values()}
        else:
            reason = "no pelvis forward position and velocity in the measured kinematics" \
                if m.key in ("speed_m_per_s", "gait_cycle_s", "cadence_steps_per_min") else "not in the measured data"
            out[m.key] = _stat_or_reason(pooled.get(m.key), reason)
    return out


def _stat_or_reason(values, reason: str):
    try:
        return Stat.of(values if values is not None else [])
    except ValueError:
        return reason


def measured_toe_off(measured: MeasuredGait, side: str, threshold: float = HEEL_STRIKE_THRESHOLD_N) -> float | None:
    """Toe-off (% of the cycle) of the mean measured vertical GRF of ``side``'s cycles."""
    e = (measured.experimental or {}).get(side)
    if e is None:
        return None
    v = e.GRF.mean[:, e.GRF.index(f"Vertical-{side}")]
    return toe_off_percent(v, threshold, cycle_samples=v.size - 1)


# ------------------------------------------------------------------------------- EMG, powers, lengths
def emg_agreement(traj, measured: MeasuredGait, emg: Mapping[str, str], thresholds: Mapping[str, float] | None = None,
                  activation: str | None = None) -> dict:
    """Side ('r'/'l') → muscle stem → {channel, r, on_agreement_percent} for every muscle of
    ``emg`` (stem → EMG channel stem) with a measured envelope: Pearson r of the predicted
    activation (over that leg's cycle, interpolated at the 100 measured samples) with the mean
    envelope, and the share of the cycle (%) where both are on or both off (:func:`on_mask`)."""
    from .synergies import pearson_r

    act = activation or ("a_tot" if "a_tot" in traj else "a")
    out: dict = {}
    for s in ("r", "l"):
        e = (measured.experimental or {}).get(s)
        if e is None:
            continue
        cyc = traj.cycle(s, float((thresholds or {}).get(s) or HEEL_STRIKE_THRESHOLD_N))
        grid = np.linspace(0.0, 100.0, e.EMG.mean.shape[0])
        for m, ch in emg.items():
            name, chan = f"{m}_{s}", f"{s.upper()}{ch}"
            if name not in traj.muscles or chan not in e.EMG.colheaders:
                continue
            a = periodic_resample(cyc.percent, cyc.rotate(traj.column(act, name)), grid)
            env = e.EMG.mean[:, e.EMG.index(chan)]
            agree = on_mask(a[:-1]) == on_mask(env[:-1])
            out.setdefault(s, {})[m] = {"channel": chan, "r": _finite_or_none(pearson_r(a, env)),
                                        "on_agreement_percent": 100.0 * float(np.mean(agree))}
    return out


def joint_power(traj, coordinate: str) -> np.ndarray:
    """(N,) joint power of ``coordinate``, W/kg: generalized force (N·m) × velocity (rad/s) / mass."""
    return traj.column("tau", coordinate) * traj.column("qd", coordinate) / traj.mass


def measured_joint_power(measured: MeasuredGait, side: str, coordinate: str):
    """(mean, sd) (100,) of the measured joint power (W/kg) of ``coordinate`` over ``side``'s
    cycles: per cycle the inverse-dynamics moment (N·m) × angular velocity (deg/s → rad/s) / mass;
    None when the data lack the coordinate."""
    e = (measured.experimental or {}).get(side)
    if e is None or coordinate not in e.torques.colheaders or coordinate not in e.Qdot.colheaders:
        return None
    p = e.torques.all[:, e.torques.index(coordinate), :] * np.radians(e.Qdot.all[:, e.Qdot.index(coordinate), :])
    p = p / measured.mass_kg
    return p.mean(axis=1), (p.std(axis=1, ddof=1) if p.shape[1] > 1 else np.zeros(p.shape[0]))


def measured_muscle_lengths(measured: MeasuredGait, side: str, muscles) -> dict:
    """Muscle → (mean, sd) (100,) muscle-tendon length (m) along ``side``'s measured cycles: the
    model's path polynomials (``measured.geometry``) evaluated at each cycle's joint angles;
    {} without geometry or data."""
    e = (measured.experimental or {}).get(side)
    geo = (measured.geometry or {}).get(side)
    if e is None or geo is None or any(c not in e.Q.colheaders for c in geo.coordinates):
        return {}
    cols = [e.Q.index(c) for c in geo.coordinates]
    lengths = []
    for t in range(e.n_trials):
        lmt, _ = geo.evaluate(np.radians(e.Q.all[:, cols, t]))
        lengths.append(lmt)
    L = np.stack(lengths, axis=-1)   # (100, M, trials)
    out = {}
    for m in muscles:
        if m in geo.muscle_names:
            j = geo.muscle_names.index(m)
            out[m] = (L[:, j].mean(axis=1), L[:, j].std(axis=1, ddof=1) if L.shape[2] > 1 else np.zeros(L.shape[0]))
    return out


def length_muscles(muscle_names) -> tuple[str, ...]:
    """Stems (both sides present) of the hamstrings, psoas and gastrocnemii among ``muscle_names``
    (:data:`LENGTH_MUSCLE_PATTERNS`, in that order)."""
    names = set(muscle_names)
    stems = [n[:-2] for n in muscle_names if n.endswith("_r") and f"{n[:-2]}_l" in names]
    out = []
    for pat in LENGTH_MUSCLE_PATTERNS:
        out += [s for s in stems if pat in s.lower() and s not in out]
    return tuple(out)
