"""Passive-stretch trials for the spasticity-gain estimation (docs/spasticity-estimation.md).

One :class:`StretchTrial` per fast passive stretch of a joint: the time window and, per spastic
muscle, the normalized tendon force F̃T (–) and its rate dF̃T (1/s) of an EMG-driven forward
simulation, the normalized EMG (–), the force threshold θ (–) and the EMG baseline b0 (–).
They are sampled on one time grid (s); the estimation interpolates them with not-a-knot cubic
splines.

Two sources, the same content:

* the seed's GPOPS-II outputs ``output_<joint>_forceModel_<segments>.mat``: the splines, thresholds
  and baselines of ``output.result.setup.auxdata`` (the splines' breaks are the samples);
* a JSON file ``{"joint": ..., "muscles": [...], "trials": [{"time": [...], "ftilde": [[...]],
  "dftilde": [[...]], "emg": [[...]], "threshold": [...], "baseline": [...]}]}`` with one inner
  list per muscle (:func:`write_stretch_json` writes one from trials).
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import DataError
from .matfile import as_array, get, load_mat
from .neuro import SPASTIC_MUSCLES

__all__ = ["StretchTrial", "load_stretch_trials", "write_stretch_json", "stored_estimate", "STRETCH_JOINTS"]

STRETCH_JOINTS = tuple(SPASTIC_MUSCLES)
#: samples at the start of a window whose EMG maximum bounds the initial total activation, and
#: at its end for the final one, and the factor on those maxima (docs/spasticity-estimation.md)
INITIAL_SAMPLES, FINAL_SAMPLES, ENDPOINT_FACTOR = 10, 2, 1.5


@dataclass(frozen=True)
class StretchTrial:
    """One stretch: ``time`` (T,) s; ``ftilde``, ``dftilde`` (1/s), ``emg`` (n, T); ``threshold``
    and ``baseline`` (n,) for the ``muscles``."""

    joint: str
    muscles: tuple[str, ...]
    time: np.ndarray
    ftilde: np.ndarray
    dftilde: np.ndarray
    emg: np.ndarray
    threshold: np.ndarray
    baseline: np.ndarray

    @property
    def window(self) -> tuple[float, float]:
        return float(self.time[0]), float(self.time[-1])

    @property
    def emg_max(self) -> np.ndarray:
        """(n,) the largest EMG sample per muscle: the bound on |b0 + feedback − EMG|."""
        return self.emg.max(axis=1)

    def endpoint_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(initial, final) (n,) upper bounds on the total activation b0 + feedback at the window's
        ends: 1.5 × the EMG maximum over its first 10 and its last 2 samples."""
        return (ENDPOINT_FACTOR * self.emg[:, :INITIAL_SAMPLES].max(axis=1),
                ENDPOINT_FACTOR * self.emg[:, -FINAL_SAMPLES:].max(axis=1))


def _pp_samples(pp, file, field: str) -> tuple[np.ndarray, np.ndarray]:
    """(breaks, values at the breaks) of a MATLAB cubic ``pp`` struct."""
    br = as_array(get(pp, "breaks", file, field), file, f"{field}.breaks", ndim=1)
    c = as_array(get(pp, "coefs", file, field), file, f"{field}.coefs", ndim=2, shape=(br.size - 1, 4))
    last = np.polyval(c[-1], br[-1] - br[-2])
    return br, np.append(c[:, 3], last)


def _mat_trials(path: Path, joint: str) -> list[StretchTrial]:
    out = load_mat(path, "output")
    aux = get(out, "result.setup.auxdata", path, "output")
    where = "output.result.setup.auxdata"
    if str(get(aux, "joint", path, where)) != joint:
        raise DataError(path, f"file is for joint {get(aux, 'joint', path, where)!r}, expected {joint!r}",
                        field=f"{where}.joint")
    names = SPASTIC_MUSCLES[joint][1]
    n = len(names)
    thr = as_array(get(aux, "threshold_Ff", path, where), path, f"{where}.threshold_Ff", ndim=2, shape=(None, n))
    base = as_array(get(aux, "min_EMG_ordered_beg_mat", path, where), path, f"{where}.min_EMG_ordered_beg_mat",
                    ndim=2, shape=thr.shape)
    trials = []
    for p in range(thr.shape[0]):
        cols = {}
        for key in ("FtildeSpline", "dFtildeSpline", "EMGSpline"):
            per = np.atleast_1d(get(aux, key, path, where))
            if per.size != thr.shape[0]:
                raise DataError(path, f"{per.size} trials, threshold_Ff has {thr.shape[0]}", field=f"{where}.{key}")
            ms = np.atleast_1d(get(per[p], "MS", path, f"{where}.{key}({p + 1})"))
            if ms.size != n:
                raise DataError(path, f"{ms.size} muscles, expected {n}", field=f"{where}.{key}({p + 1}).MS")
            samples = [_pp_samples(m, path, f"{where}.{key}({p + 1}).MS({i + 1})") for i, m in enumerate(ms)]
            t = samples[0][0]
            if any(s[0].shape != t.shape or not np.allclose(s[0], t) for s in samples):
                raise DataError(path, "muscles sampled on different times", field=f"{where}.{key}({p + 1})")
            cols[key] = (t, np.vstack([s[1] for s in samples]))
        t = cols["EMGSpline"][0]
        if any(c[0].shape != t.shape or not np.allclose(c[0], t) for c in cols.values()):
            raise DataError(path, f"trial {p + 1}: F̃T, dF̃T and EMG sampled on different times", field=where)
        trials.append(StretchTrial(joint, names, t, cols["FtildeSpline"][1], cols["dFtildeSpline"][1],
                                   cols["EMGSpline"][1], thr[p], base[p]))
    return trials


def _finite_matrix(value, shape, file, field) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise DataError(file, "expected numbers", field=field) from None
    if a.shape != shape:
        raise DataError(file, f"expected shape {shape}, got {a.shape}", field=field)
    if not np.all(np.isfinite(a)):
        raise DataError(file, "holds NaN or infinity", field=field)
    return a


def _json_trials(path: Path, joint: str) -> list[StretchTrial]:
    try:
        raw = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        raise DataError(path, f"cannot read the stretch trials: {e}") from None
    if not isinstance(raw, dict):
        raise DataError(path, "expected a JSON object")
    if raw.get("joint") != joint:
        raise DataError(path, f"file is for joint {raw.get('joint')!r}, expected {joint!r}", field="joint")
    names = raw.get("muscles")
    if not isinstance(names, list) or not names or not all(isinstance(m, str) for m in names):
        raise DataError(path, "expected a list of muscle names", field="muscles")
    trials = raw.get("trials")
    if not isinstance(trials, list) or not trials:
        raise DataError(path, "expected a non-empty list of trials", field="trials")
    n, out = len(names), []
    for i, tr in enumerate(trials):
        w = f"trials[{i}]"
        if not isinstance(tr, dict):
            raise DataError(path, "expected an object", field=w)
        for key in ("time", "ftilde", "dftilde", "emg", "threshold", "baseline"):
            if key not in tr:
                raise DataError(path, "missing", field=f"{w}.{key}")
        t = _finite_matrix(tr["time"], (len(tr["time"]) if isinstance(tr["time"], list) else -1,), path, f"{w}.time")
        if t.size < max(INITIAL_SAMPLES, 4) or np.any(np.diff(t) <= 0):
            raise DataError(path, f"need at least {max(INITIAL_SAMPLES, 4)} increasing times (s)", field=f"{w}.time")
        arrays = {k: _finite_matrix(tr[k], (n, t.size), path, f"{w}.{k}") for k in ("ftilde", "dftilde", "emg")}
        vecs = {k: _finite_matrix(tr[k], (n,), path, f"{w}.{k}") for k in ("threshold", "baseline")}
        out.append(StretchTrial(joint, tuple(names), t, arrays["ftilde"], arrays["dftilde"], arrays["emg"],
                                vecs["threshold"], vecs["baseline"]))
    return out


def load_stretch_trials(path: str | os.PathLike, joint: str) -> list[StretchTrial]:
    """The stretch trials of ``joint`` (``"knee"`` or ``"ankle"``) in ``path``: a forceModel
    ``.mat`` file, a folder holding ``output_<joint>_forceModel_*.mat``, or a JSON file (module doc)."""
    if joint not in STRETCH_JOINTS:
        raise DataError(path, f"joint must be one of {STRETCH_JOINTS}, got {joint!r}", field="joint")
    p = _force_model_file(Path(path), joint)
    if not p.is_file():
        raise DataError(p, "file not found", field="path")
    return _json_trials(p, joint) if p.suffix.lower() == ".json" else _mat_trials(p, joint)


def write_stretch_json(path: str | os.PathLike, trials: list[StretchTrial]) -> Path:
    """Write ``trials`` (one joint) in the JSON format of the module doc."""
    from .motion import atomic_write_text

    t0 = trials[0]
    data = {"joint": t0.joint, "muscles": list(t0.muscles),
            "trials": [{"time": t.time.tolist(), "ftilde": t.ftilde.tolist(), "dftilde": t.dftilde.tolist(),
                        "emg": t.emg.tolist(), "threshold": t.threshold.tolist(), "baseline": t.baseline.tolist()}
                       for t in trials]}
    if not all(math.isfinite(x) for t in trials for x in np.concatenate([t.emg.ravel(), t.ftilde.ravel()])):
        raise DataError(path, "trials hold NaN or infinity")
    return atomic_write_text(path, json.dumps(data) + "\n")


def _force_model_file(path: Path, joint: str) -> Path:
    if path.is_dir():
        hits = sorted(path.glob(f"output_{joint}_forceModel_*.mat"))
        if len(hits) != 1:
            raise DataError(path, f"expected one output_{joint}_forceModel_*.mat, found {len(hits)}", field=joint)
        return hits[0]
    return path


def stored_estimate(path: str | os.PathLike, joint: str) -> tuple[np.ndarray, np.ndarray, float]:
    """The seed's estimate in a forceModel ``.mat`` (or its folder): force gains (–), force-rate
    gains (s) per spastic muscle and the optimal objective (``output.result.objective``)."""
    p = _force_model_file(Path(path), joint)
    out = load_mat(p, "output")
    n = len(SPASTIC_MUSCLES[joint][1])
    par = as_array(get(out, "result.solution.parameter", p, "output"), p, "output.result.solution.parameter",
                   ndim=1, shape=(2 * n,))
    obj = float(as_array(get(out, "result.objective", p, "output"), p, "output.result.objective").reshape(-1)[0])
    return par[:n], par[n:], obj
