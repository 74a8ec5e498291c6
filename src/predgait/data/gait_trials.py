"""Gait cycles of one leg for the muscle-parameter estimation (docs/muscle-parameter-estimation.md).

One :class:`GaitTrial` per gait cycle (heel strike to heel strike of the leg): the leg's
coordinates q (rad) and their rates q̇ (rad/s), the inverse-dynamics torques of those coordinates
(N·m) and the leg's EMG envelopes (a.u., as recorded), all on one uniform time grid from 0 to the
cycle's duration (s).

The source is the predictcpgait layout ``ExperimentalData_{l,r}.mat`` (the cycles of that leg,
100 samples each). The file stores no time: each cycle's duration is recovered from its angles and
angular velocities, which the file derived from the angles on the real time base (q̇ = dq/dt =
(dq/du)/T over the normalized time u ∈ [0, 1]); a file whose velocities are not such a derivative is
refused.

EMG channels are named by side letter and muscle code (``RBIF``: right biceps femoris);
:data:`EMG_MUSCLES` pairs each code with the model muscles it informs.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline

from ..errors import DataError
from .predictcpgait import load_experimental_data

__all__ = ["GaitTrial", "load_gait_trials", "EMG_MUSCLES", "LEG_COORDINATES", "DURATION_TOLERANCE"]

#: the leg's coordinates (side suffix added), in the order of the muscle polynomials
LEG_COORDINATES = ("hip_flex", "hip_add", "hip_rot", "knee_flex", "ankle_flex", "subt_angle")
#: (EMG channel code, muscle) pairs: one EMG scale factor each. The vastus lateralis channel
#: (VAL) is recorded but not used (in the child's right-leg file it is zero throughout).
EMG_MUSCLES = (("REF", "rectus_fem"), ("BIF", "bi_fem_lh"), ("MEH", "semiten"), ("MEH", "semimem"),
               ("TIA", "tib_ant"), ("GAS", "gas_lat"), ("GAS", "gas_med"), ("SOL", "soleus"),
               ("GLU", "glut_med2"))
#: largest relative misfit of q̇ against dq/dt (by the cycle's recovered duration) accepted
DURATION_TOLERANCE = 1e-3


@dataclass(frozen=True)
class GaitTrial:
    """One gait cycle of one leg.

    ``coordinates`` (K,) the leg's coordinate names; ``q`` (K, S) rad; ``qdot`` (K, S) rad/s;
    ``torques`` (K, S) N·m, inverse dynamics of those coordinates; ``channels`` (C,) EMG channel
    codes without the side letter; ``emg`` (C, S) envelopes as recorded (a.u.); ``duration`` s;
    the S samples are uniform on [0, duration].
    """

    name: str
    side: str
    duration: float
    coordinates: tuple[str, ...]
    q: np.ndarray
    qdot: np.ndarray
    torques: np.ndarray
    channels: tuple[str, ...]
    emg: np.ndarray

    @property
    def time(self) -> np.ndarray:
        """(S,) sample times, s."""
        return np.linspace(0.0, self.duration, self.q.shape[1])

    def channel(self, code: str) -> np.ndarray:
        """(S,) the EMG envelope of channel ``code`` (e.g. ``"BIF"``), a.u."""
        return self.emg[self.channels.index(code)]


def _duration(q: np.ndarray, qdot: np.ndarray, file, field: str, trial: int) -> float:
    """The cycle duration T (s) with qdot ≈ (dq/du)/T, u the normalized time of the samples;
    raises DataError when qdot is no such derivative."""
    u = np.linspace(0.0, 1.0, q.shape[1])
    dq = CubicSpline(u, q, axis=1)(u, 1)
    den = float(np.sum(dq * qdot))
    T = float(np.sum(dq * dq)) / den if den > 0 else float("nan")
    scale = float(np.max(np.abs(qdot)))
    if not (np.isfinite(T) and T > 0) or np.max(np.abs(dq / T - qdot)) > DURATION_TOLERANCE * scale:
        raise DataError(file, f"cycle {trial + 1}: the velocities are not the time derivative of the angles, "
                              "so its duration cannot be recovered", field=field)
    return T


def load_gait_trials(path: str | os.PathLike, side: str, channels=None) -> list[GaitTrial]:
    """The gait cycles of leg ``side`` (``"l"``/``"r"``) in an ``ExperimentalData_<side>.mat`` file.

    ``channels``: the EMG channel codes to read (default: those of :data:`EMG_MUSCLES`); each must
    be in the file as ``<SIDE><code>``. Raises DataError naming the file and the field for a
    missing channel or coordinate, quantities of different sample counts, or velocities that give
    no cycle duration.
    """
    if side not in ("l", "r"):
        raise DataError(path, f"side must be 'l' or 'r', got {side!r}", field="side")
    p = Path(path)
    if not p.is_file():
        raise DataError(p, "file not found", field="path")
    ed = load_experimental_data(p, side)
    base = "ExperimentalData."
    S = ed.Q.all.shape[0]
    for key, ts in (("Q.subject1.Qdots", ed.Qdot), ("Torques.subject1", ed.torques), ("EMG.subject1", ed.EMG)):
        if ts.all.shape[0] != S:
            raise DataError(p, f"{ts.all.shape[0]} samples per cycle, Q.subject1.Qs has {S}", field=f"{base}{key}.all")
    if S < 4:
        raise DataError(p, f"{S} samples per cycle, need at least 4", field=f"{base}Q.subject1.Qs.all")
    coords = tuple(f"{c}_{side}" for c in LEG_COORDINATES)
    for key, ts in (("Q.subject1.Qs", ed.Q), ("Q.subject1.Qdots", ed.Qdot), ("Torques.subject1", ed.torques)):
        missing = [c for c in coords if c not in ts.colheaders]
        if missing:
            raise DataError(p, f"no column {missing[0]!r}", field=f"{base}{key}.colheaders")
    codes = tuple(dict.fromkeys(c for c, _ in EMG_MUSCLES)) if channels is None else tuple(channels)
    for code in codes:
        if f"{side.upper()}{code}" not in ed.EMG.colheaders:
            raise DataError(p, f"no EMG channel {side.upper() + code!r} (channels: {', '.join(ed.EMG.colheaders)})",
                            field=f"{base}EMG.subject1.colheaders")
    Q, Qd = ed.Q.to_radians(), ed.Qdot.to_radians()
    qi = [Q.index(c) for c in coords]
    ti = [ed.torques.index(c) for c in coords]
    ei = [ed.EMG.index(f"{side.upper()}{c}") for c in codes]
    out = []
    for k in range(ed.n_trials):
        q, qd = Q.all[:, qi, k].T.copy(), Qd.all[:, qi, k].T.copy()
        T = _duration(q, qd, p, f"{base}Q.subject1.Qdots.all", k)
        out.append(GaitTrial(f"{p.name}:{k + 1}", side, T, coords, q, qd, ed.torques.all[:, ti, k].T.copy(),
                             codes, ed.EMG.all[:, ei, k].T.copy()))
    return out
