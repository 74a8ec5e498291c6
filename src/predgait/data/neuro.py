"""Readers of the neural data of the predictcpgait subject: EMG, synergies, spasticity gains
(docs/formulation.md, "Data files" and "Impairments"; docs/spasticity-estimation.md)."""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import DataError
from .matfile import as_array, as_list, as_str_tuple, fields, get, load_mat
from .names import MUSCLES_43

__all__ = ["EmgTrial", "load_emg", "Synergies", "load_synergies", "SpasticityGains", "load_spasticity_gains",
           "SPASTIC_MUSCLES", "load_gains_json"]


# ---------------------------------------------------------------------------------- EMG
@dataclass(frozen=True)
class EmgTrial:
    """Filtered EMG envelopes of one gait trial (``EMG_filt.<trial>``).

    Attributes: time (n,) s; channels (16,) e.g. ``RREF``; data (n, 16) in unstated units
    (``units = "a.u."``, likely mV).
    """

    name: str
    time: np.ndarray
    channels: tuple[str, ...]
    data: np.ndarray
    units: str = "a.u."

    @property
    def fs(self) -> float:
        """Sampling frequency, Hz (1 kHz in the shared data)."""
        return float(1.0 / np.mean(np.diff(self.time)))

    def channel(self, name: str) -> np.ndarray:
        return self.data[:, self.channels.index(name)]


def load_emg(path: str | os.PathLike) -> dict[str, EmgTrial]:
    """Read ``EMG_filt.mat`` → trial name (``gait_10`` …) → :class:`EmgTrial`."""
    root = load_mat(path, "EMG_filt")
    out = {}
    for trial in fields(root):
        node = get(root, trial, path, "EMG_filt")
        where = f"EMG_filt.{trial}"
        heads = as_str_tuple(get(node, "colheaders", path, where), path, where + ".colheaders")
        data = as_array(get(node, "data", path, where), path, where + ".data", ndim=2, shape=(None, len(heads)))
        if heads[0].lower() != "time":
            raise DataError(path, f"first column is '{heads[0]}', expected Time", field=where + ".colheaders")
        if np.any(np.diff(data[:, 0]) <= 0):
            raise DataError(path, "time is not strictly increasing", field=where + ".data")
        out[trial] = EmgTrial(trial, data[:, 0].copy(), heads[1:], data[:, 1:].copy())
    if not out:
        raise DataError(path, "no trials", field="EMG_filt")
    return out


# ---------------------------------------------------------------------------------- synergies
@dataclass(frozen=True)
class Synergies:
    """Experimental muscle synergies (``Synergies.mat``), per leg ``"l"``/``"r"`` and per count n = 1..15.

    ``W[side][n-1]``: (43, n) weights (columns scaled to max 1), muscles in the 43-muscle order;
    ``H[side][n-1]``: (n, 303) activation profiles (dimensionless). Unused by the reference OCP.
    """

    W: dict
    H: dict
    muscles: tuple[str, ...] = MUSCLES_43

    def weights(self, side: str, n: int) -> np.ndarray:
        return self.W[side][n - 1]

    def activations(self, side: str, n: int) -> np.ndarray:
        return self.H[side][n - 1]


def load_synergies(path: str | os.PathLike) -> Synergies:
    """Read ``Synergies.mat`` (structs ``Left``/``Right`` with cells ``W{n}``, ``H{n}``)."""
    d = load_mat(path)
    W, H = {}, {}
    for side, var in (("l", "Left"), ("r", "Right")):
        if var not in d:
            raise DataError(path, f"variable '{var}' not in file", field=var)
        ws = as_list(get(d[var], "W", path, var))
        hs = as_list(get(d[var], "H", path, var))
        if len(ws) != len(hs):
            raise DataError(path, f"{len(ws)} W cells but {len(hs)} H cells", field=var)
        wl, hl = [], []
        for n, (w, h) in enumerate(zip(ws, hs), start=1):
            w = as_array(w, path, f"{var}.W{{{n}}}", ndim=2)
            h = as_array(h, path, f"{var}.H{{{n}}}")
            h = h.reshape(1, -1) if h.ndim == 1 else h
            if w.shape != (len(MUSCLES_43), n) or h.shape[0] != n:
                raise DataError(path, f"W{{{n}}} {w.shape} / H{{{n}}} {h.shape} inconsistent with {n} synergies",
                                field=f"{var}.W{{{n}}}")
            wl.append(w)
            hl.append(h)
        W[side], H[side] = tuple(wl), tuple(hl)
    return Synergies(W, H)


# ---------------------------------------------------------------------------------- spasticity
#: Spastic muscles per joint file, in the order of ``Muscles_spas`` (indices into the joint's 12 muscles).
SPASTIC_MUSCLES = {
    "knee": ((1, 8, 9), ("bi_fem_lh", "semimem", "semiten")),
    "ankle": ((1, 2), ("gas_med", "gas_lat")),
}


@dataclass(frozen=True)
class SpasticityGains:
    """Force- and force-rate-feedback gains of the spastic muscles (right-leg estimates;
    docs/formulation.md, "Model constants").

    All arrays have one entry per muscle in ``muscles`` (BFLH, SM, ST, GM, GL):
    gFf (dimensionless, multiplies normalized tendon force), gdFf (s, multiplies dF̃T in s⁻¹),
    threshold_Ff (normalized tendon force) = minimum over the 3 passive trials,
    threshold_dFf (s⁻¹, zeros). ``threshold_Ff_trials`` and ``baseline`` (EMG baseline b0) are
    (3, 5), one row per trial. ``mt_parameters`` (5, 5): the personalized MT parameters the
    estimation used (rows FMo N, lMo m, lTs m, alpha0 rad, vmax m/s).
    """

    muscles: tuple[str, ...]
    gFf: np.ndarray
    gdFf: np.ndarray
    threshold_Ff: np.ndarray
    threshold_dFf: np.ndarray
    threshold_Ff_trials: np.ndarray
    baseline: np.ndarray
    mt_parameters: np.ndarray
    sources: tuple[str, ...]

    def bilateral(self):
        """(names, gFf, gdFf, threshold_Ff) for the 10-vector [left muscles, right muscles] of the OCP."""
        names = tuple(f"{m}_l" for m in self.muscles) + tuple(f"{m}_r" for m in self.muscles)
        tile = lambda a: np.concatenate([a, a])  # noqa: E731
        return names, tile(self.gFf), tile(self.gdFf), tile(self.threshold_Ff)


def _read_force_model(path: Path, joint: str):
    out = load_mat(path, "output")
    where = "output.result"
    idx_expected, names = SPASTIC_MUSCLES[joint]
    aux = get(out, "result.setup.auxdata", path, "output")
    file_joint = str(get(aux, "joint", path, where + ".setup.auxdata"))
    if file_joint != joint:
        raise DataError(path, f"file is for joint '{file_joint}', expected '{joint}'", field="auxdata.joint")
    idx = tuple(int(i) for i in as_array(get(aux, "Muscles_spas", path, "auxdata"), path, "auxdata.Muscles_spas",
                                         ndim=1))
    if idx != idx_expected:
        raise DataError(path, f"spastic muscle indices {idx}, expected {idx_expected}", field="auxdata.Muscles_spas")
    n = len(names)
    par = as_array(get(out, "result.solution.parameter", path, "output"), path, where + ".solution.parameter",
                   ndim=1, shape=(2 * n,))
    thr = as_array(get(aux, "threshold_Ff", path, "auxdata"), path, "auxdata.threshold_Ff", ndim=2, shape=(None, n))
    thr_d = as_array(get(aux, "threshold_dFf", path, "auxdata"), path, "auxdata.threshold_dFf", ndim=2,
                     shape=thr.shape)
    base = as_array(get(aux, "min_EMG_ordered_beg_mat", path, "auxdata"), path, "auxdata.min_EMG_ordered_beg_mat",
                    ndim=2, shape=thr.shape)
    mt = as_array(get(aux, "params", path, "auxdata"), path, "auxdata.params", ndim=2, shape=(5, None))
    return names, par[:n], par[n:], thr, thr_d, base, mt[:, [i - 1 for i in idx]]


def load_spasticity_gains(folder: str | os.PathLike) -> SpasticityGains:
    """Read the two GPOPS-II ``output_{knee,ankle}_forceModel_*.mat`` files in ``folder``.

    The gait threshold of each muscle is the minimum of ``threshold_Ff`` over the trials; the
    force-rate threshold is the minimum of ``threshold_dFf`` (all zero in the data).
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise DataError(folder, "folder not found", field="path")
    parts, srcs = [], []
    for joint in ("knee", "ankle"):
        hits = sorted(folder.glob(f"output_{joint}_forceModel_*.mat"))
        if len(hits) != 1:
            raise DataError(folder, f"expected one output_{joint}_forceModel_*.mat, found {len(hits)}",
                            field=joint)
        parts.append(_read_force_model(hits[0], joint))
        srcs.append(str(hits[0]))
    if parts[0][3].shape[0] != parts[1][3].shape[0]:
        raise DataError(folder, "knee and ankle files have different trial counts", field="threshold_Ff")
    names = parts[0][0] + parts[1][0]
    cat = lambda k: np.concatenate([p[k] for p in parts], axis=-1)  # noqa: E731
    thr = cat(3)
    return SpasticityGains(muscles=names, gFf=cat(1), gdFf=cat(2), threshold_Ff=thr.min(axis=0),
                           threshold_dFf=cat(4).min(axis=0), threshold_Ff_trials=thr, baseline=cat(5), mt_parameters=cat(6),
                           sources=tuple(srcs))


def load_gains_json(path: str | os.PathLike) -> SpasticityGains:
    """The gains of a ``gains.json`` written by ``predgait estimate spasticity`` (``muscles`` →
    force_gain (–), force_rate_gain_s (s), force_threshold (–), force_rate_threshold_per_s (1/s)),
    for the spastic muscles of :data:`SPASTIC_MUSCLES` in their order."""
    import json

    p = Path(path)
    try:
        raw = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        raise DataError(p, f"not a gains file: {type(e).__name__}: {e}") from None
    table = raw.get("muscles") if isinstance(raw, dict) else None
    if not isinstance(table, dict):
        raise DataError(p, "expected a table of muscle -> gains", field="muscles")
    names = tuple(m for _, ms in SPASTIC_MUSCLES.values() for m in ms)
    missing = [m for m in names if m not in table]
    if missing:
        raise DataError(p, f"no gains for {missing}", field=f"muscles.{missing[0]}")
    keys = ("force_gain", "force_rate_gain_s", "force_threshold", "force_rate_threshold_per_s")
    vals = {k: np.zeros(len(names)) for k in keys}
    for i, m in enumerate(names):
        for key in keys:
            v = table[m].get(key) if isinstance(table[m], dict) else None
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
                raise DataError(p, f"expected a finite number, got {v!r}", field=f"muscles.{m}.{key}")
            vals[key][i] = float(v)
    empty = np.zeros((0, len(names)))
    return SpasticityGains(muscles=names, gFf=vals["force_gain"], gdFf=vals["force_rate_gain_s"],
                           threshold_Ff=vals["force_threshold"], threshold_dFf=vals["force_rate_threshold_per_s"],
                           threshold_Ff_trials=empty, baseline=empty, mt_parameters=np.zeros((5, len(names))),
                           sources=(str(p),))
