"""Joint bounds of a problem from declared values and measured data (docs/formulation.md, "Bounds").

:func:`joint_bounds` turns a ``[problem.bounds]`` table into :class:`~predgait.problem.pieces.JointBounds`:
a coordinate's own entry wins, then the ranges the reference's rule derives from measured
coordinates (:func:`data_ranges`), then the entry by kind or the model's range. Degrees in the
table (angles, angular speeds and accelerations) become rad here; data files are relative to the
data root unless absolute.
"""
from __future__ import annotations

import numpy as np

from .. import paths
from .pieces import JointBounds
from .system import GaitSystem

#: s: how far a window's ends may lie outside a data file's time range (rounding of t0 + T)
TIME_TOLERANCE_S = 1e-9


def coordinate_bound(c: str, rotational: bool, table: dict) -> np.ndarray | None:
    """The [lower, upper] bound of coordinate ``c`` in ``table`` (rad or m), keyed by its full
    name or by its name without the side suffix (degrees for a rotational one); None if absent."""
    key = c if c in table else c[:-2] if c[-2:] in ("_l", "_r") and c[:-2] in table else None
    if key is None or key in ("rotational", "translational"):
        return None
    return np.deg2rad(table[key]) if rotational else np.asarray(table[key], float)


#: ``[problem.bounds.data]`` defaults: the reference's rule (docs/formulation.md, "Bounds"),
#: with its CP-kinematics cut-off (Hz)
DATA_BOUND_DEFAULTS = {"cutoff_hz": 6.0, "samples": 150, "widen": (3.0, 3.0, 1.0)}
#: the least samples of a window the rule's filter takes (a 2nd-order filtfilt pads 6 samples)
DATA_BOUND_MIN_SAMPLES = 7
#: speed and acceleration bounds of a coordinate no entry names: rotational (deg/s, deg/s²) and
#: translational (m/s, m/s²), 15 rad/s and 500 rad/s²
KIND_BOUNDS = {"qd": ((-860.0, 860.0), (-3.0, 3.0)), "qdd": ((-28650.0, 28650.0), (-50.0, 50.0))}


def _source(entry, sec: dict, root) -> dict:
    """One ``files`` entry (a path, or a table with ``file`` and its own ``cutoff_hz``,
    ``start_time``, ``end_time``, ``in_degrees``) with the section's values where it sets none."""
    own = {k: v for k, v in (entry if isinstance(entry, dict) else {"file": entry}).items() if v is not None}
    out = {k: sec.get(k) for k in ("cutoff_hz", "start_time", "end_time", "in_degrees")}
    out.update(own)
    out["file"] = paths.data_file(own["file"], root)
    return out


def measured_trajectory(src: dict, system: GaitSystem, samples: int, where: str = "problem.bounds.data"):
    """A measured file's coordinates preprocessed by the reference's rule (docs/formulation.md,
    "Bounds"): ``src`` holds the ``file`` (absolute), its ``cutoff_hz`` (Hz), ``in_degrees`` and
    window (``start_time``, ``end_time``, s; None: the file's ends). Returns the
    :class:`~predgait.data.processing.Kinematics` of the system's coordinates the file holds, on
    ``samples`` points (rad, m; per s; per s², q̈ filtered at 10 Hz). ``where``: the declaring
    table, named in the errors."""
    from ..data.processing import preprocess_kinematics
    from ..errors import DataError

    from ..data.coordinates import read_coordinates

    f = src["file"]
    mot = read_coordinates(f, src.get("in_degrees"))
    names = [c for c in system.coordinates if c in mot.labels]
    if not names:
        raise DataError(f, f"holds none of the model's coordinates {list(system.coordinates)}", field="labels")
    model = system.extras["model"]
    mot = mot.to_radians([c for c in names if model.coordinates[c].motion_type == "rotational"])
    t0 = mot.time[0] if src.get("start_time") is None else src["start_time"]
    t1 = mot.time[-1] if src.get("end_time") is None else src["end_time"]
    if t0 < mot.time[0] - TIME_TOLERANCE_S or t1 > mot.time[-1] + TIME_TOLERANCE_S:
        raise DataError(f, f"covers {mot.time[0]:.3f}-{mot.time[-1]:.3f} s, not the window {t0:.3f}-{t1:.3f} s "
                           f"of {where}", field="time")
    keep = (mot.time >= t0 - TIME_TOLERANCE_S) & (mot.time <= t1 + TIME_TOLERANCE_S)
    t = mot.time[keep]
    filtered = t.size < 2 or float(src["cutoff_hz"]) < 0.5 / float(np.mean(np.diff(t)))   # below Nyquist
    if filtered and keep.sum() < DATA_BOUND_MIN_SAMPLES:
        raise DataError(f, f"holds {int(keep.sum())} samples in the window of {where}; the rule's filter needs at "
                           f"least {DATA_BOUND_MIN_SAMPLES}", field="time")
    return preprocess_kinematics(mot.time[keep], mot.columns(names)[keep], names, float(src["cutoff_hz"]), samples)


def data_ranges(sec: dict, system: GaitSystem, root=None) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """``[problem.bounds.data]`` → the widened ranges (rad, m; per s; per s²) of q, q̇ and q̈
    (keys ``"q"``, ``"qd"``, ``"qdd"``) per coordinate of the system by the rule of
    docs/formulation.md, "Bounds"; NaN for coordinates no file holds. Each file (relative to the
    data ``root`` unless absolute) is cut to its window, filtered at its cut-off (Hz), resampled
    to ``samples`` points and splined (:func:`measured_trajectory`); unset fields take
    :data:`DATA_BOUND_DEFAULTS`."""
    from ..data.processing import widened_ranges

    sec = {**DATA_BOUND_DEFAULTS, **{k: v for k, v in sec.items() if v is not None}}
    trajs = [measured_trajectory(_source(x, sec, root), system, int(sec["samples"]), f"problem.bounds.data.files[{i}]")
             for i, x in enumerate(sec["files"])]
    ranges = widened_ranges(trajs, system.coordinates, tuple(sec["widen"]))
    return {key: ranges[attr][2:] for key, attr in (("q", "q"), ("qd", "qdot"), ("qdd", "qddot"))}


def joint_bounds(sec: dict, system: GaitSystem, root=None) -> JointBounds:
    """``[problem.bounds]`` → :class:`JointBounds` of q (rad, m), q̇ (rad/s, m/s) and q̈ (rad/s²,
    m/s²). A coordinate's own entry (by full name or by the name without its side suffix; deg,
    deg/s, deg/s² for a rotational one) wins; then the ranges derived from measured data
    (``data``, :func:`data_ranges`, files relative to the data ``root``); then, for q, the
    model's range and for speeds and accelerations the entry by kind (``rotational`` in deg/s or
    deg/s², ``translational`` in m/s or m/s²; default :data:`KIND_BOUNDS`)."""
    model = system.extras["model"]
    rot = np.array([model.coordinates[c].motion_type == "rotational" for c in system.coordinates])
    data = data_ranges(sec["data"], system, root) if sec.get("data") else {}

    def block(name, lower, upper):   # defaults, then the data where they hold the coordinate, then own entries
        lower, upper = np.array(lower, float), np.array(upper, float)
        if name in data:
            held = np.isfinite(data[name][0]) & np.isfinite(data[name][1])
            lower[held], upper[held] = data[name][0][held], data[name][1][held]
        for i, (c, is_rot) in enumerate(zip(system.coordinates, rot)):
            v = coordinate_bound(c, is_rot, sec.get(name, {}))
            if v is not None:
                lower[i], upper[i] = v
        return lower, upper

    def by_kind(name):
        s = sec.get(name, {})
        r = np.deg2rad(s.get("rotational", KIND_BOUNDS[name][0]))
        t = np.asarray(s.get("translational", KIND_BOUNDS[name][1]), float)
        return block(name, np.where(rot, r[0], t[0]), np.where(rot, r[1], t[1]))

    ranges = np.array([model.coordinates[c].range for c in system.coordinates], float).reshape(-1, 2)
    return JointBounds(q=block("q", ranges[:, 0], ranges[:, 1]), qd=by_kind("qd"), qdd=by_kind("qdd"))
