"""Initial guesses for :func:`~predgait.problem.predictive.predictive_problem`.

* :func:`standing_guess` ("quasi-random"): the model's default pose, lowered until the feet
  touch the ground, translating at the imposed speed; constant low activations/excitations.
* :func:`data_guess` ("data-informed"): a measured trajectory (an OpenSim .sto/.mot of
  coordinates), cut to the window that best satisfies the half-cycle symmetry (or a full
  cycle), resampled to the mesh, with the forward translation replaced by speed·t (the data
  may be treadmill walking) and the vertical translation shifted so that the lowest contact
  sphere of the window just touches the ground (the lab's floor need not be the model's y = 0:
  gait10dof18musc's CMC kinematics hold the feet 7-8 cm above it).

Both return a :class:`Guess`: the final time (s) and block overrides (labels × N+1) for
:meth:`~predgait.problem.nlp.TranscribedNLP.initial_guess`, plus the mesh times, so another
tool can be started from exactly the same trajectory.

* :func:`trajectory_on_mesh` and :func:`kinematic_guess` (the reference's data guesses,
  docs/formulation.md "Initial guesses"): q, q̇ and q̈ of a measured trajectory preprocessed as
  the bounds' data are, resampled to the mesh by sample index, chosen coordinates at zero; every
  other variable keeps its default.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from ..data.motion import read_motion
from ..errors import DataError
from .bounds import measured_trajectory
from .predictive import PredictiveSpec
from .symmetry import mirror_name
from .system import GaitSystem


@dataclass
class Guess:
    """``tf`` (s), ``time`` (N+1,) mesh times (s), ``blocks``: block → (labels × N+1) physical values."""

    name: str
    tf: float
    time: np.ndarray
    blocks: dict[str, np.ndarray]
    info: dict = field(default_factory=dict)

    def overrides(self) -> dict[str, np.ndarray]:
        return dict(self.blocks)


def _muscle_blocks(system: GaitSystem, N: int, level: float) -> dict[str, np.ndarray]:
    m = len(system.muscles)
    out = {"a": np.full((m, N + 1), level), "e": np.full((m, N + 1), level)}
    if system.torque_actuators:
        out["e_act"] = np.zeros((len(system.torque_actuators), N + 1))
    return out


def lowest_sphere_heights(system: GaitSystem, q: np.ndarray) -> np.ndarray:
    """Height (m) above the ground plane (y = 0) of the lowest contact-sphere bottom at each pose
    of ``q`` (coordinates,) or (coordinates × samples): shape (samples,)."""
    skel = system.extras["skeleton"]
    q = np.asarray(q, dtype=float)
    poses = q.reshape(q.shape[0], -1)
    lows = []
    for s in system.extras.get("spheres", ()):
        c = ca.Function("centre", [skel.q], [skel.point_position(s.body, s.center)]).map(poses.shape[1])(poses)
        lows.append(np.asarray(c)[1] - s.params.radius)
    if not lows:
        raise ValueError("the system has no contact spheres")
    return np.min(np.vstack(lows), axis=0)


def foot_clearance(system: GaitSystem, q: np.ndarray) -> float:
    """Height (m) of the lowest contact-sphere bottom above the ground plane (y = 0) at pose
    ``q`` (coordinates,), or over all the poses of ``q`` (coordinates × samples)."""
    return float(np.min(lowest_sphere_heights(system, q)))


def standing_guess(system: GaitSystem, spec: PredictiveSpec, level: float = 0.05,
                   penetration: float = 0.002) -> Guess:
    """Default pose with the floating base lowered so the lowest sphere penetrates by
    ``penetration`` (m), moving forward at ``spec.speed``; q̇ = speed on the forward
    coordinate, q̈ = 0; activations and excitations ``level``."""
    model = system.extras["model"]
    N = spec.mesh_intervals
    tf = spec.final_time[2]
    t = np.linspace(0.0, tf, N + 1)
    q0 = np.array([model.coordinates[c].default_value for c in system.coordinates])
    vertical = _vertical_coordinate(system)
    if vertical is not None and system.extras.get("spheres"):
        iv = system.coordinates.index(vertical)
        q0[iv] -= foot_clearance(system, q0) + penetration
    q0 = np.clip(q0, spec.bounds.q[0], spec.bounds.q[1])
    ix = system.coordinates.index(system.forward_coordinate)
    q = np.repeat(q0[:, None], N + 1, axis=1)
    q[ix] = spec.speed * t
    qd = np.zeros_like(q)
    qd[ix] = spec.speed
    blocks = {"q": q, "qd": qd, "qdd": np.zeros_like(q), **_muscle_blocks(system, N, level)}
    return Guess("quasi_random", tf, t, blocks, {"pose": dict(zip(system.coordinates, q0.tolist()))})


def _vertical_coordinate(system: GaitSystem) -> str | None:
    for c in system.residual_coordinates:
        if c.endswith("_ty"):
            return c
    return None


def symmetric_window(time: np.ndarray, q: np.ndarray, names, exclude=(), t_range=(0.4, 0.8),
                     step: float = 0.005) -> tuple[float, float, float]:
    """(t0, T, mismatch): the window [t0, t0+T], T in ``t_range`` (s), minimizing the RMS of
    q_mirror(l)(t0+T) − q_l(t0) over the non-excluded labels (rad or m; uniform ``time``)."""
    names = list(names)
    keep = [i for i, n in enumerate(names) if n not in exclude]
    mir = [names.index(mirror_name(names[i])) for i in keep]
    best = (np.inf, 0.0, 0.0)
    dt = time[1] - time[0]
    for T in np.arange(t_range[0], t_range[1] + 1e-9, step):
        k = int(round(T / dt))
        if k >= len(time):
            break
        err = q[k:, mir] - q[:len(time) - k, keep]
        rms = np.sqrt(np.mean(err ** 2, axis=1))
        i = int(np.argmin(rms))
        if rms[i] < best[0]:
            best = (float(rms[i]), float(time[i]), float(k * dt))
    return best[1], best[2], best[0]


def data_guess(system: GaitSystem, spec: PredictiveSpec, path, level: float = 0.05,
               rate_hz: float = 200.0, penetration: float = 0.002, hold=(), start: float | None = None,
               per_frame_ground: bool = False) -> Guess:
    """Data-informed guess from the coordinates file ``path`` (see module docstring; columns named
    by coordinate or by OpenSim's absolute state name); the lowest contact sphere of the window
    penetrates the ground by ``penetration`` (m). ``hold``: coordinates the file lacks, kept at
    the model's default value. ``start`` (s, file time): the window's start for a full cycle
    (default: the file's first sample). The forward coordinate becomes ``spec.speed``·t (m/s);
    a spec without a speed (a tracking window) keeps the data's.
    ``per_frame_ground``: shift the vertical coordinate at every pose so that its lowest sphere
    penetrates by ``penetration`` (a foot on the ground throughout), instead of one shift for
    the whole window."""
    model = system.extras["model"]
    mot = read_motion(path).with_coordinate_labels()
    missing = [c for c in system.coordinates if c not in mot.labels and c not in hold]
    if missing:
        raise DataError(str(path), f"no columns for {missing}", field="labels")
    rot = [c for c in system.coordinates if model.coordinates[c].motion_type == "rotational" and c in mot.labels]
    mot = mot.to_radians(rot)   # a DataError naming the file when its header does not say its units
    # a half cycle is searched on a uniform resampling; a full cycle reads the file's own samples
    tu = np.arange(mot.time[0], mot.time[-1], 1.0 / rate_hz) if spec.symmetric else np.asarray(mot.time, float)
    qd_data = np.column_stack([np.interp(tu, mot.time, mot.column(c)) if c in mot.labels else
                               np.full(tu.shape, float(model.coordinates[c].default_value))
                               for c in system.coordinates])
    N = spec.mesh_intervals
    lo, up, _ = spec.final_time
    if spec.symmetric:
        t0, T, mis = symmetric_window(tu, qd_data, system.coordinates, spec.exclude, (lo, up))
    else:
        t0, T, mis = float(tu[0] if start is None else start), float(np.clip(spec.final_time[2], lo, up)), float("nan")
        step = float(np.max(np.diff(tu))) if tu.size > 1 else 0.0   # the last sample may end one step short
        if t0 < tu[0] - 1e-9 or t0 + T > tu[-1] + step + 1e-9:
            raise DataError(str(path), f"covers {tu[0]:.3f}-{tu[-1]:.3f} s, not the window {t0:.3f}-{t0 + T:.3f} s",
                            field="time")
    t = np.linspace(0.0, T, N + 1)
    q = np.vstack([np.interp(t0 + t, tu, qd_data[:, j]) for j in range(len(system.coordinates))])
    ix = system.coordinates.index(system.forward_coordinate)
    v = getattr(spec, "speed", None)
    if v is not None:
        q[ix] = v * t
    vertical, shift = _vertical_coordinate(system), 0.0
    if vertical is not None and system.extras.get("spheres"):
        heights = lowest_sphere_heights(system, q)
        shift = -((heights if per_frame_ground else np.min(heights)) + penetration)
        q[system.coordinates.index(vertical)] += shift
        shift = float(np.mean(shift))
    qd = np.gradient(q, t, axis=1)
    qdd = np.gradient(qd, t, axis=1)
    q = np.clip(q, spec.bounds.q[0][:, None], spec.bounds.q[1][:, None])
    blocks = {"q": q, "qd": qd, "qdd": qdd, **_muscle_blocks(system, N, level)}
    return Guess("data_informed", T, t, blocks, {"file": str(path), "t0_s": t0, "duration_s": T,
                                                  "symmetry_rms": mis, "vertical_shift_m": shift})


#: N: the least vertical load :func:`carry_load` places the body to carry (below it: no contact)
LOAD_MIN_N = 1.0


def carry_load(system: GaitSystem, guess: Guess, grf: dict[str, np.ndarray], span: float = 0.1,
               steps: int = 40) -> Guess:
    """``guess`` with its vertical coordinate shifted at every mesh point so that the contact
    spheres of the sides in ``grf`` (side → (3, N+1) measured force, N) carry the sum of their
    vertical forces there (bisection within ± ``span`` m, at the guess's speeds); q̇ and q̈ of
    that coordinate follow. A mesh point whose load is below :data:`LOAD_MIN_N` (no foot on the
    ground) keeps its height. A tracking guess whose feet bear the measured vertical ground
    reaction force."""
    load = sum(np.asarray(f, float)[1] for f in grf.values())
    vertical = _vertical_coordinate(system)
    if vertical is None or not system.extras.get("spheres"):
        return guess
    iv = system.coordinates.index(vertical)
    q, qd = np.array(guess.blocks["q"], float), np.array(guess.blocks["qd"], float)
    n = len(system.coordinates)
    Q, QD = ca.SX.sym("q", n), ca.SX.sym("qd", n)
    out = system.skeleton(Q, QD, ca.SX.zeros(n))
    fy = ca.Function("vertical_load", [Q, QD], [sum(out.grf[side][1] for side in grf)]).map(q.shape[1])
    lo, hi = np.full(q.shape[1], -span), np.full(q.shape[1], span)
    for _ in range(steps):   # the load falls as the body rises
        mid = 0.5 * (lo + hi)
        trial = q.copy()
        trial[iv] += mid
        too_high = np.asarray(fy(trial, qd)).ravel() < load
        hi = np.where(too_high, mid, hi)
        lo = np.where(too_high, lo, mid)
    q[iv] += np.where(load >= LOAD_MIN_N, 0.5 * (lo + hi), 0.0)
    t = guess.time
    qd[iv] = np.gradient(q[iv], t)
    qdd = np.array(guess.blocks["qdd"], float)
    qdd[iv] = np.gradient(qd[iv], t)
    blocks = {**guess.blocks, "q": q, "qd": qd, "qdd": qdd}
    return Guess(guess.name, guess.tf, t, blocks, {**guess.info, "vertical": "carries the measured load"})


def resampled(kin, N: int):
    """A preprocessed trajectory (:class:`~predgait.data.processing.Kinematics`) resampled
    linearly, by sample index, to N samples."""
    if kin.q.shape[0] == N:
        return kin
    x0 = np.linspace(0.0, 1.0, kin.q.shape[0])
    x1 = np.linspace(0.0, 1.0, N)
    res = {a: np.column_stack([np.interp(x1, x0, getattr(kin, a)[:, j]) for j in range(len(kin.names))])
           for a in ("q", "qdot", "qddot")}
    return type(kin)(time=np.interp(x1, x0, kin.time), names=kin.names, **res)


def kinematic_guess(system: GaitSystem, kin, N: int, zero=()) -> dict[str, np.ndarray]:
    """q, q̇, q̈ guesses (coordinates × N+1; rad, m and their rates) from a preprocessed
    trajectory of N samples: mesh point N repeats sample N−1; the coordinates in ``zero`` and those
    the trajectory lacks at 0 (docs/formulation.md, "Initial guesses")."""
    out = {}
    for key, attr in (("q", "q"), ("qd", "qdot"), ("qdd", "qddot")):
        arr = np.zeros((len(system.coordinates), N + 1))
        data = getattr(kin, attr)
        if data.shape[0] != N:
            raise ValueError(f"guess trajectory has {data.shape[0]} samples, need {N}")
        for i, c in enumerate(system.coordinates):
            if c in zero or c not in kin.names:
                continue
            col = data[:, kin.names.index(c)]
            arr[i, :N] = col
            arr[i, N] = col[-1]
        out[key] = arr
    return out


def trajectory_on_mesh(system: GaitSystem, source: dict, N: int, samples: int | None = None, zero=(),
                       where: str = "guesses"):
    """The measured trajectory ``source`` (absolute ``file``, ``cutoff_hz``, ``in_degrees``,
    window; :func:`~predgait.problem.bounds.measured_trajectory`) preprocessed on ``samples``
    points (default: N) and resampled by sample index to N samples (rad, m and their rates). A
    DataError names the file when it lacks a coordinate of the system that is not in ``zero``."""
    kin = measured_trajectory(source, system, int(samples or N), where)
    missing = [c for c in system.coordinates if c not in kin.names and c not in zero]
    if missing:
        raise DataError(str(source["file"]), f"lacks coordinates {missing[:5]} of the model", field=missing[0])
    return resampled(kin, N)


def kinematics_reference(system: GaitSystem, source: dict, N: int, coordinates, samples: int | None = None, zero=(),
                         where: str = "kinematics_tracking"):
    """The kinematics-tracking reference (docs/formulation.md, "Cost"): q (rad, m) of
    ``coordinates``, in that order, of the measured trajectory ``source``
    (:func:`trajectory_on_mesh`) on N samples; a ConfigError names ``where`` for a coordinate the
    trajectory lacks."""
    from ..errors import ConfigError
    from .gait import TrackingSpec

    kin = trajectory_on_mesh(system, source, N, samples, zero, where)
    coords = tuple(coordinates)
    missing = [c for c in coords if c not in kin.names]
    if missing:
        raise ConfigError(f"{where}.coordinates", f"{missing} are not coordinates of the trajectory")
    return TrackingSpec(coordinates=coords, q=np.vstack([kin.q[:, kin.names.index(c)] for c in coords]))


#: Cut-off frequency (Hz) of the filter applied to an earlier solution's kinematics (seed IG = 3)
SOLUTION_CUTOFF_HZ = 6.0


def solution_kinematics_guess(system: GaitSystem, kinematics_mot, N: int, zero=()) -> dict[str, np.ndarray]:
    """The seed's warm start from an earlier solution (docs/formulation.md, "Initial guesses"):
    its kinematics file (from right heel strike, forward translation re-zeroed; rotations deg,
    translations m) filtered at :data:`SOLUTION_CUTOFF_HZ`, resampled to N samples and
    differentiated by splines like a measured trajectory; the coordinates in ``zero`` at 0. Every
    other variable keeps its default guess (the caller's tf too)."""
    path = Path(kinematics_mot)
    if not path.is_file():
        raise DataError(path, "earlier solution has no kinematics file")
    kin = trajectory_on_mesh(system, {"file": path, "cutoff_hz": SOLUTION_CUTOFF_HZ, "in_degrees": True}, N,
                             zero=zero, where="the earlier solution's kinematics")
    return kinematic_guess(system, kin, N, zero)


def trajectory_guess(system: GaitSystem, spec, source: dict, samples: int | None = None, zero=(),
                     where: str = "guess.trajectories") -> Guess:
    """The guess of a measured trajectory ``source`` (:func:`trajectory_on_mesh`, then
    :func:`kinematic_guess`) on ``spec``'s mesh, with its final-time guess (s); every other
    variable keeps its default guess."""
    N = spec.mesh_intervals
    blocks = kinematic_guess(system, trajectory_on_mesh(system, source, N, samples, zero, where), N, zero)
    tf = float(spec.final_time[2])
    return Guess("trajectory", tf, np.linspace(0.0, tf, N + 1), blocks, {"file": str(source["file"])})
