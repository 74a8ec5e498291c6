"""Tracking of measured coordinates and ground reaction forces on any system (docs/moco-walk3d.md).

The problem is OpenSim Moco's MocoTrack with a MocoContactTrackingGoal, posed on predgait's
pieces over a fixed time window [t0, t0 + T]:

* state tracking ``w_s · Σ_i w_i (x_i − x_ref,i)²`` over the coordinate values and speeds in
  the reference (per-state weights ``w_i``, default 1);
* GRF tracking ``w_g · Σ_side ‖F_side − F_ref,side‖² / (m·g)`` (N), F_side the summed force of
  that side's contact spheres on the foot, in ground, m·g the model's weight (N);
* control effort ``w_c · Σ u²`` over muscle excitations and coordinate-actuator controls;
* every term is integrated over time (s), not divided by distance;
* the initial states within ``± tolerance`` of the reference at t0;
* optionally periodic states (all but the ``exclude``d coordinate values) for a full cycle.

References enter as per-mesh-point data (``ocp.data``), sampled at the mesh times. Units: SI,
angles in rad.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..errors import ConfigError
from .gait import CostWeights, GaitProblem, ProblemSpec, build_problem
from .ocp import Constraint, CostTerm, Piece
from .pieces import JointBounds
from .settings import ProblemSettings
from .system import GaitSystem


@dataclass
class TrackingReference:
    """The measured trajectories on the mesh (k = 0 … N, times ``time`` in s from t0).

    ``q``, ``qd``: coordinates × N+1 (rad, m; per s), NaN rows where the reference lacks a
    coordinate (untracked); ``grf``: side → 3 × N+1 (N, ground frame, force on the foot).
    """

    time: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    grf: dict[str, np.ndarray] = field(default_factory=dict)


@dataclass
class TrackingSpec:
    """The tracking problem: window (``initial_time``, ``duration``; s), mesh, weights and
    options (module docstring). ``state_weights``: state label (a coordinate for its value,
    ``"<coordinate>/speed"`` for its speed) → weight, multiplying ``state_weight``."""

    bounds: JointBounds
    reference: TrackingReference
    initial_time: float
    duration: float
    mesh_intervals: int
    state_weight: float = 0.05
    state_weights: dict[str, float] = field(default_factory=dict)
    control_weight: float = 0.1
    grf_weight: float = 5e-3
    initial_value_tolerance: float = 0.05      # rad or m
    initial_speed_tolerance: float = 0.1       # rad/s or m/s
    periodic: bool = False
    gravity: float = 9.80665                    # m/s²: the model's, for the body weight of the GRF term
    exclude: tuple[str, ...] = ("pelvis_tx",)
    collocation_degree: int = 3

    # what a guess on the tracked window needs (as of a predictive spec): the fixed duration
    @property
    def final_time(self) -> tuple[float, float, float]:
        return (self.duration, self.duration, self.duration)

    symmetric = False


def state_weight_vectors(system: GaitSystem, spec: TrackingSpec) -> tuple[np.ndarray, np.ndarray]:
    """Per-coordinate weights of the values and of the speeds: 0 where the reference lacks the
    coordinate, else ``state_weight`` × the per-state weight (default 1)."""
    known = set(system.coordinates) | {f"{c}/speed" for c in system.coordinates}
    unknown = sorted(set(spec.state_weights) - known)
    if unknown:
        raise ConfigError("tracking.state_weights", f"no state {unknown} in the model (coordinates, "
                                                    "'<coordinate>/speed')")
    has = ~np.isnan(spec.reference.q[:, 0])
    wq = np.array([spec.state_weights.get(c, 1.0) for c in system.coordinates]) * has * spec.state_weight
    wv = np.array([spec.state_weights.get(f"{c}/speed", 1.0) for c in system.coordinates]) * has * spec.state_weight
    return wq, wv


class StateTracking(Piece):
    """``Σ_i wq_i (q_i − q_ref,i)² + Σ_i wv_i (q̇_i − q̇_ref,i)²`` per second (rad², m²)."""

    name = "state_tracking"

    def __init__(self, wq: np.ndarray, wv: np.ndarray):
        self.wq, self.wv = np.asarray(wq, float), np.asarray(wv, float)

    def cost(self, ctx):
        eq = ctx["q"] - ctx.data["q_reference"]
        ev = ctx["qd"] - ctx.data["qd_reference"]
        value = ca.dot(ca.DM(self.wq), eq * eq) + ca.dot(ca.DM(self.wv), ev * ev)
        return [CostTerm("state_tracking", value, 1.0, per_distance=False)]


class ContactTracking(Piece):
    """``Σ_side ‖F_side − F_ref,side‖² / body_weight`` (N) per second, F_side the side's summed
    contact force, ``body_weight`` in N (Moco's normalization of its contact tracking)."""

    name = "grf_tracking"

    def __init__(self, sides: tuple[str, ...], weight: float, body_weight: float):
        self.sides, self.weight, self.body_weight = tuple(sides), weight, float(body_weight)

    def cost(self, ctx):
        grf = ctx["skeleton"].grf
        value = 0
        for s in self.sides:
            e = grf[s] - ctx.data[f"grf_reference_{s}"]
            value = value + ca.sumsqr(e)
        return [CostTerm("grf_tracking", value / self.body_weight, self.weight, per_distance=False)]


class InitialStates(Piece):
    """q(t0), q̇(t0) within ± the tolerances of the reference on the tracked coordinates."""

    name = "initial_states"

    def __init__(self, rows: list[int], q0: np.ndarray, qd0: np.ndarray, dq: float, dqd: float):
        self.rows, self.q0, self.qd0, self.dq, self.dqd = rows, q0, qd0, dq, dqd

    def boundary(self, bctx):
        if not self.rows:
            return []
        q = bctx.mesh("q")[self.rows, 0]
        qd = bctx.mesh("qd")[self.rows, 0]
        return [Constraint("initial_values", q, self.q0 - self.dq, self.q0 + self.dq),
                Constraint("initial_speeds", qd, self.qd0 - self.dqd, self.qd0 + self.dqd)]


def _check_reference(system: GaitSystem, spec: TrackingSpec) -> None:
    n, N = len(system.coordinates), spec.mesh_intervals
    ref = spec.reference
    if ref.q.shape != (n, N + 1) or ref.qd.shape != (n, N + 1):
        raise ValueError(f"tracking reference must be {n} × {N + 1}, got {ref.q.shape} and {ref.qd.shape}")
    for s, f in ref.grf.items():
        if f.shape != (3, N + 1) or not np.all(np.isfinite(f)):
            raise ValueError(f"GRF reference of side {s} must be 3 × {N + 1} finite values, got {f.shape}")
    rows_q, rows_v = np.isnan(ref.q), np.isnan(ref.qd)
    if np.any(rows_q != rows_v) or np.any(rows_q.any(axis=1) != rows_q.all(axis=1)):
        raise ValueError("each coordinate's reference must be all values or all NaN (untracked), in q and qd alike")
    if not np.allclose(ref.time, np.linspace(0.0, spec.duration, N + 1)):
        raise ValueError(f"the reference must sit on the mesh 0 … {spec.duration} s")


def tracking_problem(system: GaitSystem, spec: TrackingSpec) -> GaitProblem:
    """The tracking problem of ``spec`` on ``system`` (module docstring), built by
    :func:`~predgait.problem.gait.build_problem`.

    Pieces: skeleton (implicit: q̈ controls, no acceleration cost), excitation-driven
    activations and rigid-tendon muscles (if the system has muscles), coordinate actuators,
    joint equilibrium, then the goals: state, GRF and control-effort tracking, initial-state
    bounds. Without ``spec.periodic`` no state is periodic.
    """
    _check_reference(system, spec)
    w_c = spec.control_weight
    ref = spec.reference
    wq, wv = state_weight_vectors(system, spec)
    goals: list[Piece] = [StateTracking(wq, wv)]
    if ref.grf:
        goals.append(ContactTracking(tuple(ref.grf), spec.grf_weight, system.mass * spec.gravity))
    rows = [i for i in range(len(system.coordinates)) if not np.isnan(ref.q[i, 0])]
    goals.append(InitialStates(rows, ref.q[rows, 0], ref.qd[rows, 0], spec.initial_value_tolerance,
                               spec.initial_speed_tolerance))
    N = spec.mesh_intervals
    data = {"q_reference": np.nan_to_num(ref.q[:, :N]), "qd_reference": np.nan_to_num(ref.qd[:, :N])}
    data.update({f"grf_reference_{s}": f[:, :N] for s, f in ref.grf.items()})
    T = spec.duration
    weights = CostWeights(excitation=w_c, excitation_exponent=2.0, actuator=w_c, actuator_exponent=2.0,
                          actuator_mean=False, per_distance=False)
    ix = system.coordinates.index(system.forward_coordinate)
    span = ref.q[ix, -1] - ref.q[ix, 0]
    speed = float(span / T) if np.isfinite(span) else 0.0
    settings = ProblemSettings(mesh_intervals=N, collocation_degree=spec.collocation_degree, speed=speed,
                               final_time=(T, T, T))
    problem = ProblemSpec(spec.bounds, N, spec.collocation_degree, (T, T, T), speed=None,
                          cycle="full" if spec.periodic else "none", exclude=tuple(spec.exclude), weights=weights,
                          goals=tuple(goals), data=data)
    gp = build_problem(system, problem, settings)
    gp.extras["tracking_spec"] = spec
    return gp
