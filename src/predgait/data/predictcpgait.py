"""Readers for the predictcpgait data layout (docs/formulation.md, "Data files"), with units made explicit.

Every reader takes a file path (see :class:`~predgait.data.subject.SubjectFiles` for where the
files live) and returns a frozen dataclass. Neuro readers (EMG, synergies, spasticity gains) are
in :mod:`predgait.data.neuro` and re-exported here.
"""
from __future__ import annotations

import importlib
import math
import os
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..errors import DataError
from .matfile import as_array, as_str_tuple, get, load_mat
from .motion import Motion, read_motion
from .names import (BODY_WEIGHT_N, DOF_NAMES, MUSCLE_NAMES, TRUNK_DOFS, coordinate_units, is_translation)
from .neuro import (EmgTrial, SpasticityGains, Synergies, load_emg, load_spasticity_gains,  # noqa: F401
                    load_synergies)
from .processing import GaitBounds, Kinematics, gait_bounds, preprocess_kinematics
from .subject import CpChildData, SubjectFiles  # noqa: F401

__all__ = [
    "MTParameterTable", "load_mt_parameters", "write_mt_parameters", "TrialStats", "ScalarStats", "ExperimentalData",
    "load_experimental_data", "ReferenceTracking", "load_reference_tracking", "load_cp_ik",
    "motion_kinematics", "reference_kinematics", "load_gait_bounds", "EmgTrial", "load_emg",
    "Synergies", "load_synergies", "SpasticityGains", "load_spasticity_gains", "SubjectFiles", "CpChildData",
]

_MT_ROWS = ("FMo", "lMo", "lTs", "alpha0", "vmax")


# ---------------------------------------------------------------------------------- MT parameters
@dataclass(frozen=True)
class MTParameterTable:
    """Muscle–tendon parameters of the 86 muscles (43 ``_l`` then 43 ``_r``), rows of ``MTParameters``.

    Attributes (each (86,)): FMo max isometric force, N; lMo optimal fiber length, m; lTs tendon
    slack length, m; alpha0 pennation at optimal length, rad; vmax max contraction velocity, m/s.
    """

    names: tuple[str, ...]
    FMo: np.ndarray
    lMo: np.ndarray
    lTs: np.ndarray
    alpha0: np.ndarray
    vmax: np.ndarray
    source: str | None = None

    def index(self, name: str) -> int:
        return self.names.index(name)

    def as_matrix(self) -> np.ndarray:
        """(5, 86) in the file's row order FMo, lMo, lTs, alpha0, vmax."""
        return np.vstack([getattr(self, r) for r in _MT_ROWS])

    def side(self, side: str) -> "MTParameterTable":
        """The 43 muscles of one leg (``"l"`` or ``"r"``), names keep their suffix."""
        idx = [i for i, n in enumerate(self.names) if n.endswith("_" + side)]
        return replace(self, names=tuple(self.names[i] for i in idx),
                       **{r: getattr(self, r)[idx] for r in _MT_ROWS})

    def to_muscle_parameters(self):
        """``predgait.physics.muscle.MuscleParameters`` of this table (imported lazily), or self if absent.

        Field mapping: FMo→fmax [N], lMo→lopt [m], lTs→ltslack [m], alpha0 [rad], vmax [m/s].
        """
        try:
            mod = importlib.import_module("predgait.physics.muscle")
        except ModuleNotFoundError as exc:
            if exc.name in ("predgait.physics.muscle", "predgait.physics"):
                return self
            raise
        cls = getattr(mod, "MuscleParameters", None)
        if cls is None:
            return self
        return cls(names=self.names, fmax=self.FMo, lopt=self.lMo, ltslack=self.lTs, alpha0=self.alpha0,
                   vmax=self.vmax)


def load_mt_parameters(path: str | os.PathLike) -> MTParameterTable:
    """Read ``MTParameters_{generic,personalized}.mat`` (variable ``MTParameters``, 5×86)."""
    m = as_array(load_mat(path, "MTParameters"), path, "MTParameters", ndim=2, shape=(5, 86))
    table = MTParameterTable(MUSCLE_NAMES, *(m[i].copy() for i in range(5)), source=str(path))
    for r in ("FMo", "lMo", "lTs", "vmax"):
        bad = np.nonzero(getattr(table, r) <= 0)[0]
        if bad.size:
            raise DataError(path, f"{r} must be positive; {MUSCLE_NAMES[bad[0]]} has {getattr(table, r)[bad[0]]}",
                            field=f"MTParameters[{r}]")
    if np.any(np.abs(table.alpha0) >= math.pi / 2):
        raise DataError(path, "pennation angle ≥ 90°: alpha0 is not in rad", field="MTParameters[alpha0]")
    return table


def write_mt_parameters(path: str | os.PathLike, table: MTParameterTable) -> Path:
    """Write ``table`` (the 86 muscles, left then right) as ``MTParameters`` (5×86, rows FMo N,
    lMo m, lTs m, alpha0 rad, vmax m/s), the layout :func:`load_mt_parameters` reads."""
    import io

    import scipy.io as sio

    from .motion import atomic_write_bytes

    if tuple(table.names) != MUSCLE_NAMES:
        raise DataError(path, "MTParameters must hold the 86 muscles, left then right", field="MTParameters")
    m = table.as_matrix()
    if not np.all(np.isfinite(m)):
        raise DataError(path, "parameters hold NaN or infinity", field="MTParameters")
    buf = io.BytesIO()
    sio.savemat(buf, {"MTParameters": m})
    return atomic_write_bytes(path, buf.getvalue())


# ---------------------------------------------------------------------------------- experimental data
@dataclass(frozen=True)
class TrialStats:
    """A quantity over the gait cycle: ``mean``/``std`` (S, C), ``all`` (S, C, n_trials).

    ``units[c]`` is the unit of column ``colheaders[c]``; ``note`` records conversions.
    """

    mean: np.ndarray
    std: np.ndarray
    all: np.ndarray
    colheaders: tuple[str, ...]
    units: tuple[str, ...]
    note: str = ""

    def index(self, name: str) -> int:
        return self.colheaders.index(name)

    def to_radians(self) -> "TrialStats":
        """A copy with every deg-based column (deg, deg/s, deg/s^2) in rad-based units."""
        f = np.array([math.pi / 180 if u.startswith("deg") else 1.0 for u in self.units])
        units = tuple("rad" + u[3:] if u.startswith("deg") else u for u in self.units)
        return replace(self, mean=self.mean * f, std=self.std * f, all=self.all * f[:, None], units=units)


@dataclass(frozen=True)
class ScalarStats:
    """One value per trial (``all`` (n,)), with ``mean`` and ``std`` over trials, in ``units``."""

    all: np.ndarray
    mean: float
    std: float
    units: str


@dataclass(frozen=True)
class ExperimentalData:
    """``ExperimentalData_{r,l}.mat``: gait cycles of one leg (heel strike → heel strike, 100 samples).

    Q deg (translations m, pelvis TX re-zeroed); Qdot deg/s (m/s); Qddot deg/s² (m/s²);
    GRF in **N** (the file stores % body weight; multiplied here by BW = 33.01394·9.81 N);
    torques N·m (pelvis translations N); EMG envelopes in unstated units (``"a.u."``);
    step width and stride length in m.
    """

    side: str
    n_trials: int
    Q: TrialStats
    Qdot: TrialStats
    Qddot: TrialStats
    GRF: TrialStats
    torques: TrialStats
    EMG: TrialStats
    step_width: ScalarStats
    stride_length: ScalarStats
    source: str


def _trial_stats(node, file, path: str, units, n_trials: int | None, scale: float = 1.0, note: str = ""):
    cols = as_str_tuple(get(node, "colheaders", file, path), file, f"{path}.colheaders")
    c = len(cols)
    mean = as_array(get(node, "mean", file, path), file, f"{path}.mean", ndim=2, shape=(None, c))
    std = as_array(get(node, "std", file, path), file, f"{path}.std", ndim=2, shape=mean.shape)
    allv = as_array(get(node, "all", file, path), file, f"{path}.all", ndim=3, shape=(mean.shape[0], c, n_trials))
    u = units(cols) if callable(units) else (units,) * c
    return TrialStats(mean * scale, std * scale, allv * scale, cols, tuple(u), note)


def _scalar_stats(node, file, path: str, units: str) -> ScalarStats:
    allv = as_array(get(node, "all", file, path), file, f"{path}.all", ndim=1)
    mean = float(as_array(get(node, "mean", file, path), file, f"{path}.mean"))
    std = float(as_array(get(node, "std", file, path), file, f"{path}.std"))
    return ScalarStats(allv, mean, std, units)


def load_experimental_data(path_or_root: str | os.PathLike | None = None, side: str | None = None) -> ExperimentalData:
    """Read ``ExperimentalData_{side}.mat``.

    Args:
        path_or_root: the ``.mat`` file, or a data root / predictcpgait folder (then ``side``
            picks the file; default ``"r"``). None uses :meth:`SubjectFiles.locate`.
        side: ``"r"``/``"l"``; inferred from a file name ending in ``_r.mat``/``_l.mat``.
    """
    p = None if path_or_root is None else Path(path_or_root)
    if p is None or p.is_dir():
        side = side or "r"
        p = SubjectFiles.locate(p).experimental(side)
    elif side is None:
        side = "l" if p.stem.endswith("_l") else "r"
    if side not in ("r", "l"):
        raise ValueError(f"side must be 'r' or 'l', not {side!r}")
    ed = load_mat(p, "ExperimentalData")
    n = as_array(get(ed, "StrideLength.subject1.all", p, "ExperimentalData"), p, "StrideLength.all", ndim=1).size
    base = "ExperimentalData."

    def ts(key, units, **kw):
        return _trial_stats(get(ed, key, p, "ExperimentalData"), p, base + key, units, n, **kw)

    bw_note = f"converted from % body weight: N = %BW/100 · {BODY_WEIGHT_N:.6f}"
    return ExperimentalData(
        side=side, n_trials=n,
        Q=ts("Q.subject1.Qs", lambda c: coordinate_units(c, "deg", "m", 0)),
        Qdot=ts("Q.subject1.Qdots", lambda c: coordinate_units(c, "deg", "m", 1)),
        Qddot=ts("Q.subject1.Qdotdots", lambda c: coordinate_units(c, "deg", "m", 2)),
        GRF=ts("GRFs.subject1", "N", scale=BODY_WEIGHT_N / 100.0, note=bw_note),
        torques=ts("Torques.subject1", lambda c: coordinate_units(c, "N*m", "N", 0)),
        EMG=ts("EMG.subject1", "a.u."),
        step_width=_scalar_stats(get(ed, "StepWidth.subject1", p), p, base + "StepWidth.subject1", "m"),
        stride_length=_scalar_stats(get(ed, "StrideLength.subject1", p), p, base + "StrideLength.subject1", "m"),
        source=str(p))


# ---------------------------------------------------------------------------------- TD reference
@dataclass(frozen=True)
class ReferenceTracking:
    """The TD child's tracking result (``ReferenceTracking.mat``), 100 samples, 21 DOFs
    (in the order of docs/formulation.md, "Coordinates and muscles").

    Attributes:
        time: (100,) s (1.61–2.3822). joint_names: the 21 DOF names.
        q: (100, 21) rad, translations m; converted from the file's deg; trunk columns are zeros.
        torques: (100, 21) N·m (pelvis translations N); trunk zeros appended.
        grf: (100, 6) N; grm: (100, 6) N·m; grf_names: the 6 GRF labels.
        activations: (100, 86), muscle_names: 86 (l then r).
        q_to_track: (100, 18) rad/m, the data the TD simulation tracked (time column removed).
        objective: final IPOPT objective; return_status: IPOPT status string.
    """

    time: np.ndarray
    joint_names: tuple[str, ...]
    q: np.ndarray
    torques: np.ndarray
    grf: np.ndarray
    grm: np.ndarray
    grf_names: tuple[str, ...]
    activations: np.ndarray
    muscle_names: tuple[str, ...]
    q_to_track: np.ndarray
    objective: float
    return_status: str
    source: str

    def q_degrees(self) -> np.ndarray:
        """(100, 21) with rotations in deg (translations m), the file's convention."""
        f = np.array([1.0 if is_translation(n) else 180 / math.pi for n in self.joint_names])
        return self.q * f


def load_reference_tracking(path: str | os.PathLike) -> ReferenceTracking:
    """Read ``ReferenceTracking.mat``; convert Qs_opt deg→rad and append 3 zero trunk columns."""
    rt = load_mat(path, "ReferenceTracking")
    r = "ReferenceTracking"
    joints = as_str_tuple(get(rt, "colheaders.joints", path, r), path, r + ".colheaders.joints")
    if joints != DOF_NAMES:
        raise DataError(path, f"joint names differ from the 21-DOF list: {joints}", field=r + ".colheaders.joints")
    t = as_array(get(rt, "Results.tgrid.mp", path, r), path, r + ".Results.tgrid.mp", ndim=1)
    n = t.size
    q18 = as_array(get(rt, "Results.Qs_opt.mp", path, r), path, r + ".Results.Qs_opt.mp", shape=(n, 18))
    t18 = as_array(get(rt, "Results.Ts_opt.mp", path, r), path, r + ".Results.Ts_opt.mp", shape=(n, 18))
    if joints[18:] != TRUNK_DOFS:
        raise DataError(path, "last three joints are not the trunk", field=r + ".colheaders.joints")
    rad = np.array([1.0 if is_translation(j) else math.pi / 180 for j in joints[:18]])
    q = np.hstack([q18 * rad, np.zeros((n, 3))])
    qtt = as_array(get(rt, "Results.Qs_toTrack.mp", path, r), path, r + ".Results.Qs_toTrack.mp", shape=(n, 19))
    obj = as_array(get(rt, "Results.stats.iterations.obj", path, r), path, r + ".Results.stats.iterations.obj",
                   ndim=1)
    status = get(rt, "Results.stats.return_status", path, r)
    return ReferenceTracking(
        time=t, joint_names=joints, q=q, torques=np.hstack([t18, np.zeros((n, 3))]),
        grf=as_array(get(rt, "Results.GRFs_opt.mp", path, r), path, r + ".Results.GRFs_opt.mp", shape=(n, 6)),
        grm=as_array(get(rt, "Results.GRMs_opt.mp", path, r), path, r + ".Results.GRMs_opt.mp", shape=(n, 6)),
        grf_names=as_str_tuple(get(rt, "colheaders.GRF", path, r), path, r + ".colheaders.GRF"),
        activations=as_array(get(rt, "Results.Acts_opt.mp", path, r), path, r + ".Results.Acts_opt.mp",
                             shape=(n, 86)),
        muscle_names=as_str_tuple(get(rt, "colheaders.muscles", path, r), path, r + ".colheaders.muscles"),
        q_to_track=qtt[:, 1:], objective=float(obj[-1]), return_status=str(status), source=str(path))


# ---------------------------------------------------------------------------------- CP IK, kinematics
def load_cp_ik(path: str | os.PathLike) -> Motion:
    """Read ``KS_Gait_average_r.mot`` (no inDegrees entry: deg assumed, as docs/formulation.md,
    "Data files" says; translations m).

    Returns a :class:`Motion` holding the 21 DOFs in the order of
    docs/formulation.md, "Coordinates and muscles", ``in_degrees=True``.
    """
    m = read_motion(path, in_degrees=True)
    missing = [n for n in DOF_NAMES if n not in m.labels]
    if missing:
        raise DataError(path, f"missing coordinates {missing}", field=missing[0])
    return m.select(DOF_NAMES)


def motion_kinematics(motion: Motion, cutoff: float, n_points: int = 150, names=DOF_NAMES,
                      qddot_cutoff: float = 10.0) -> Kinematics:
    """Preprocess a kinematics :class:`Motion` (docs/formulation.md, "Bounds" and "Initial
    guesses"): rad conversion, filter, resample, splines."""
    rot = [n for n in names if not is_translation(n)]
    mr = motion.select(list(names)).to_radians(rot)
    return preprocess_kinematics(mr.time, mr.values, names, cutoff, n_points, qddot_cutoff)


def reference_kinematics(which: str, files: SubjectFiles | None = None, n_points: int = 150) -> Kinematics:
    """The input trajectories of the bounds (docs/formulation.md, "Bounds"): ``"td"``
    (ReferenceTracking, 20 Hz) or ``"cp"`` (CP IK, 6 Hz).

    Returns :class:`Kinematics` on ``n_points`` samples (rad, m; q̈ filtered at 10 Hz).
    """
    files = files or SubjectFiles.locate()
    if which == "td":
        rt = load_reference_tracking(files.reference_tracking)
        return preprocess_kinematics(rt.time, rt.q, rt.joint_names, 20.0, n_points)
    if which == "cp":
        return motion_kinematics(load_cp_ik(files.cp_ik), 6.0, n_points)
    raise ValueError(f"which must be 'td' or 'cp', not {which!r}")


def load_gait_bounds(files: SubjectFiles | None = None, n_points: int = 150, **kw) -> GaitBounds:
    """Joint bounds (docs/formulation.md, "Bounds") from the subject's TD reference and CP IK
    (keywords go to :func:`gait_bounds`)."""
    files = files or SubjectFiles.locate()
    return gait_bounds(reference_kinematics("td", files, n_points), reference_kinematics("cp", files, n_points), **kw)
