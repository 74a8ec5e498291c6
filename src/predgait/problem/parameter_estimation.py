"""The muscle-parameter estimation as a nonlinear program (docs/muscle-parameter-estimation.md).

Over gait cycles of one or both legs, find each leg's optimal fiber lengths lMo and tendon slack
lengths lTs (as ratios to the generic values, in [0.5, 2]) together with the muscle activations
and normalized tendon forces that produce the measured inverse-dynamics torques, informed by EMG:

* states per cycle, at the mesh points k = 0 … N: activations a ∈ [0, 1] and normalized tendon
  forces F̃T ∈ [0, 5] of every muscle of the leg;
* controls per mesh interval: activation rates ȧ = 100·v̂A, tendon-force rates dF̃T = 10·dF̂
  (dF̂ ∈ [−10, 10]) and reserve torques 150·r (N·m, r ∈ [−1, 1]) of each leg coordinate;
* static parameters per leg: the length ratios, one EMG scale factor s ∈ [0.01, 5] per
  (channel, muscle) pair, and the tendon forces of the muscles at their longest and shortest
  lengths of the data (a = 0, at rest);
* constraints: a_{k+1} = a_k + h·ȧ_k and F̃T_{k+1} = F̃T_k + h·dF̃T_k (Radau collocation of a
  piecewise-constant derivative: the collocation polynomial is the line between mesh points, so
  its interior points are eliminated exactly); at the midpoint of every interval the Hill
  equilibrium of every muscle (:func:`predgait.physics.muscle.hill_equilibrium`, with a and F̃T
  the means of the interval's ends and dF̃T its rate) and the torque of every leg coordinate
  τ_ID = Σ F^T·MA + 150·r; at the mesh points k = 0 … N−1 the activation-rate bounds of the
  implicit activation dynamics and |a − s·EMG| ≤ 0.1 for the bounded pairs; per leg the fiber
  length at the longest length of the
  data at most 1.5·lMo and at the shortest at least 0.5·lMo; across legs 0.95 ≤ lMo_l/lMo_r ≤
  1.05 and the same for lTs;
* cost: W_a·∫a² + W_r·∫r² + W_v·∫v̂A² + W_F·∫dF̂² + W_EMG·(50/N)·Σ_k Σ_pairs w·(a − s·EMG)²
  + W_lMo·Σ lMo (m), over every cycle and both legs.

Muscle–tendon lengths, velocities (−MA·q̇) and moment arms are data of the program, from the
muscle polynomials at the measured joint angles.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from types import SimpleNamespace

import casadi as ca
import numpy as np
from scipy.interpolate import CubicSpline, PchipInterpolator

from ..errors import ConfigError, DataError, SolverError
from ..physics.activation import TAU_ACTIVATION, TAU_DEACTIVATION
from ..physics.muscle import MuscleOptions, MuscleParameters, hill_equilibrium, static_equilibrium
from .program import Program

__all__ = ["EstimationWeights", "REFERENCE_WEIGHTS", "EmgPair", "LegData", "ParameterProblem",
           "parameter_estimation_problem", "extreme_lengths", "RATIO_BOUNDS", "SCALE_BOUNDS", "EMG_TOLERANCE",
           "FIBER_AT_LONGEST", "FIBER_AT_SHORTEST", "SIMILARITY", "RESERVE_TORQUE", "REFERENCE_FRAMES"]

RATIO_BOUNDS = (0.5, 2.0)          #: lMo and lTs as multiples of the generic value (–)
SCALE_BOUNDS = (0.01, 5.0)         #: EMG scale factors (–)
SCALE_GUESS = 1.0
EMG_TOLERANCE = 0.1                #: bound on |a − s·EMG| (–)
#: bounds on l̃M (–) at the longest and at the shortest muscle–tendon length of the data. The
#: reference also asks l̃M ≥ 1 at the longest and ≤ 1 at the shortest length, over extremes that
#: include passive stretches and a clinical exam (the muscle's range of motion); gait cycles reach a
#: fraction of that range, so only these two bounds, which hold on any part of it, are kept
#: (docs/muscle-parameter-estimation.md, "Fiber lengths at the extremes")
FIBER_AT_LONGEST = (-np.inf, 1.5)
FIBER_AT_SHORTEST = (0.5, np.inf)
SIMILARITY = 0.05                  #: left/right ratios of lMo and lTs within 1 ± this (–)
RESERVE_TORQUE = 150.0             #: N·m per unit reserve activation
ACTIVATION_RATE_SCALE = 100.0      #: ȧ = 100·v̂A (1/s)
TENDON_RATE_SCALE = 10.0           #: dF̃T = 10·dF̂ (1/s)
TENDON_RATE_BOUND = 100.0          #: |dF̃T| ≤ 100 1/s
TENDON_FORCE_BOUNDS = (0.0, 5.0)   #: F̃T (–)
ACTIVATION_GUESS = 0.1
#: frames per cycle of the reference's EMG sum; the EMG term is scaled by this over N, so that it
#: weighs against the integrals as it does there whatever the mesh
REFERENCE_FRAMES = 50


@dataclass(frozen=True)
class EstimationWeights:
    """Cost weights (docs/muscle-parameter-estimation.md, "Cost"): ``activation`` (W_a, on ∫a²
    dt, s), ``reserve`` (on ∫r² dt), ``activation_rate`` (on ∫v̂A² dt), ``tendon_force_rate`` (on
    ∫dF̂² dt), ``emg`` (on the sum of squared EMG misfits at the mesh points) and
    ``optimal_fiber_length`` (1/m, on Σ lMo)."""

    activation: float
    reserve: float
    activation_rate: float
    tendon_force_rate: float
    emg: float
    optimal_fiber_length: float


#: the reference's final weights
REFERENCE_WEIGHTS = EstimationWeights(8.998999e-4, 0.5399399, 8.998999e-6, 8.998999e-6, 3.1316517e-3, 0.101)


@dataclass(frozen=True)
class EmgPair:
    """One EMG scale factor: channel ``channel`` (code without the side letter) informs muscle
    ``muscle`` (with side suffix); ``weight`` of its misfit in the cost; ``bounded``: whether
    |a − s·EMG| ≤ 0.1 holds for it."""

    channel: str
    muscle: str
    weight: float = 1.0
    bounded: bool = True


@dataclass
class LegData:
    """The inputs of one leg: ``generic`` parameters of its muscles (in the order of
    ``polynomials``), the ``polynomials`` over the leg's coordinates, its gait ``trials``
    (:class:`~predgait.data.gait_trials.GaitTrial`) and the EMG ``pairs``. ``source`` names
    where the trials come from (for errors)."""

    side: str
    generic: MuscleParameters
    polynomials: object
    trials: list
    pairs: tuple[EmgPair, ...]
    source: str = ""

    def __post_init__(self):
        names = tuple(self.polynomials.muscle_names)
        if tuple(self.generic.names) != names:
            raise ConfigError(f"legs.{self.side}.generic", "parameters must list the polynomials' muscles in order")
        if not self.trials:
            raise DataError(self.source, "no gait cycles", field=f"trials.{self.side}")
        for t in self.trials:
            if tuple(t.coordinates) != tuple(self.polynomials.coordinates):
                raise DataError(self.source, f"cycle {t.name} has coordinates {t.coordinates}, the polynomials "
                                             f"{self.polynomials.coordinates}", field=f"trials.{self.side}")
        for p in self.pairs:
            if p.muscle not in names:
                raise ConfigError(f"legs.{self.side}.pairs", f"EMG muscle {p.muscle!r} is not a muscle of the leg")
            if p.channel not in self.trials[0].channels:
                raise DataError(self.source, f"no EMG channel {p.channel!r}", field=f"trials.{self.side}.channels")

    @property
    def muscles(self) -> tuple[str, ...]:
        return tuple(self.generic.names)

    def emg_maxima(self) -> dict[str, float]:
        """Channel code → its largest sample over the leg's trials (a.u.), the normalization."""
        out = {}
        for p in self.pairs:
            m = max(float(np.max(t.channel(p.channel))) for t in self.trials)
            if not m > 0:
                raise DataError(self.source, f"EMG channel {self.side.upper()}{p.channel} is zero in every cycle",
                                field=f"EMG.{self.side.upper()}{p.channel}")
            out[p.channel] = m
        return out

    def poses(self) -> np.ndarray:
        """(P, K) every pose of the leg's trials (rad): the set whose extreme lengths bound the
        fiber lengths (a clinical exam would add its poses here)."""
        return np.hstack([t.q for t in self.trials]).T


def extreme_lengths(polynomials, poses) -> tuple[np.ndarray, np.ndarray]:
    """(longest, shortest) muscle–tendon length (m) of each muscle over ``poses`` (P, K) rad."""
    lmt, _ = polynomials.evaluate(np.atleast_2d(poses))
    return lmt.max(axis=0), lmt.min(axis=0)


@dataclass
class _TrialData:
    """A trial's data: ``t`` its N + 1 mesh times and ``tm`` its N interval midpoints (s); at
    the mesh points lMT (n, N+1) m and the normalized EMG of each pair (P, N+1); at the
    midpoints lMT (n, N) m, vMT (n, N) m/s, MA (n, K, N) m and the torques (K, N) N·m."""

    name: str
    N: int
    h: float
    t: np.ndarray
    tm: np.ndarray
    lmt: np.ndarray
    emg: np.ndarray
    lmt_mid: np.ndarray
    vmt_mid: np.ndarray
    ma_mid: np.ndarray
    torques_mid: np.ndarray


def _geometry(leg: LegData, trial, t):
    """lMT (n, T) m, vMT (n, T) m/s and MA (n, K, T) m at the times ``t`` (s) of a trial."""
    q = CubicSpline(trial.time, trial.q, axis=1)(t)
    qd = CubicSpline(trial.time, trial.qdot, axis=1)(t)
    lmt, ma = leg.polynomials.evaluate(q.T)                      # (T, n), (T, n, K)
    vmt = -np.einsum("snk,ks->sn", ma, qd)
    return lmt.T, vmt.T, np.transpose(ma, (1, 2, 0))


def _trial_data(leg: LegData, trial, N: int, maxima: dict[str, float]) -> _TrialData:
    t = np.linspace(0.0, trial.duration, N + 1)
    tm = 0.5 * (t[:-1] + t[1:])
    ts = trial.time
    emg = np.vstack([PchipInterpolator(ts, trial.channel(p.channel))(t) / maxima[p.channel] for p in leg.pairs]) \
        if leg.pairs else np.zeros((0, N + 1))
    lmt, _, _ = _geometry(leg, trial, t)
    lmt_m, vmt_m, ma_m = _geometry(leg, trial, tm)
    tau_m = CubicSpline(ts, trial.torques, axis=1)(tm)
    return _TrialData(trial.name, N, trial.duration / N, t, tm, lmt, emg, lmt_m, vmt_m, ma_m, tau_m)


@dataclass
class _Block:
    name: str
    slice: slice
    shape: tuple[int, int]


@dataclass
class ParameterProblem(Program):
    """The program: ``nlp`` (x, f, g), bounds and initial guess; ``blocks`` (name → x-slice and
    shape, column-major) for :meth:`unpack`; ``legs`` and per-leg ``trials`` data; ``outputs``
    a casadi Function x → fiber lengths at the extreme lengths (per leg, l̃M longest then shortest)."""

    legs: list
    trials: dict
    blocks: dict = field(default_factory=dict)
    outputs: ca.Function | None = None
    weights: EstimationWeights = REFERENCE_WEIGHTS
    cost_terms: ca.Function | None = None

    def unpack(self, x) -> dict[str, np.ndarray]:
        """Block name → array of its shape (physical units: ratios, EMG scales, a, F̃T, ȧ (1/s),
        dF̃T (1/s), reserve torques (N·m))."""
        x = np.asarray(x, dtype=float).reshape(-1)
        out = {}
        for b in self.blocks.values():
            v = x[b.slice].reshape(b.shape, order="F")
            if b.name.endswith(".vA"):
                v = v * ACTIVATION_RATE_SCALE
            elif b.name.endswith(".dF"):
                v = v * TENDON_RATE_SCALE
            elif b.name.endswith(".reserve"):
                v = v * RESERVE_TORQUE
            out[b.name] = v
        return out


class _Builder:
    """Collects variables, constraints and cost of the program (column-major blocks)."""

    def __init__(self):
        self.x, self.x0, self.lbx, self.ubx = [], [], [], []
        self.g, self.lbg, self.ubg = [], [], []
        self.cost = {}
        self.blocks = {}
        self.n = 0

    def var(self, name: str, shape, lower, upper, guess) -> ca.SX:
        v = ca.SX.sym(name, *shape)
        size = shape[0] * shape[1]
        self.x.append(ca.vec(v))
        for lst, val in ((self.lbx, lower), (self.ubx, upper), (self.x0, guess)):
            a = np.asarray(val, dtype=float)
            a = a.reshape(shape, order="F") if a.ndim == 1 and a.size == size else np.broadcast_to(a, shape)
            lst.append(a.reshape(-1, order="F"))
        self.blocks[name] = _Block(name, slice(self.n, self.n + size), tuple(shape))
        self.n += size
        return v

    def con(self, expr, lower, upper):
        expr = ca.vec(expr)
        self.g.append(expr)
        m = expr.numel()
        self.lbg.append(np.broadcast_to(np.asarray(lower, float).reshape(-1, order="F"), (m,)) if np.size(lower) != 1
                        else np.full(m, float(lower)))
        self.ubg.append(np.broadcast_to(np.asarray(upper, float).reshape(-1, order="F"), (m,)) if np.size(upper) != 1
                        else np.full(m, float(upper)))

    def add_cost(self, term: str, expr):
        self.cost[term] = self.cost.get(term, 0) + expr


def _hill_function(generic: MuscleParameters, options: MuscleOptions) -> ca.Function:
    """(a, F̃T, dF̃T, lMT, vMT, lMo ratio, lTs ratio) → (Hill residual, l̃M), n-vectors."""
    n = len(generic)
    a, F, dF, lmt, vmt, xo, xs = (ca.SX.sym(s, n) for s in ("a", "F", "dF", "lMT", "vMT", "xMo", "xTs"))
    lopt = xo * ca.DM(generic.lopt)
    p = SimpleNamespace(fmax=ca.DM(generic.fmax), lopt=lopt, ltslack=xs * ca.DM(generic.ltslack),
                        alpha0=generic.alpha0, vmax=10.0 * lopt)
    st = hill_equilibrium(p, a, lmt, vmt, F, dF, options)
    return ca.Function("hill", [a, F, dF, lmt, vmt, xo, xs], [st.residual, st.lM_tilde])


def _static_tendon_force(generic, a, lmt):
    """F̃T of a static equilibrium (numpy) with the generic parameters: the tendon-force guess."""
    st = static_equilibrium(generic, a, lmt, 0.0, 0.0)
    return np.clip(np.asarray(st.FT_tilde, dtype=float), 0.0, TENDON_FORCE_BOUNDS[1])


def _leg_parameters(b: _Builder, leg: LegData, hill: ca.Function, lmt_max, lmt_min, start: dict | None = None):
    """The leg's static parameters and its extreme-length constraints; returns (xMo, xTs, s, lM̃ at
    the longest, lM̃ at the shortest). ``start``: block name → initial guess (default: generic
    lengths, their static tendon forces)."""
    n, s = len(leg.muscles), leg.side
    start = start or {}
    xo = b.var(f"{s}.lMo_ratio", (n, 1), *RATIO_BOUNDS, start.get(f"{s}.lMo_ratio", 1.0))
    xs = b.var(f"{s}.lTs_ratio", (n, 1), *RATIO_BOUNDS, start.get(f"{s}.lTs_ratio", 1.0))
    sc = b.var(f"{s}.emg_scale", (len(leg.pairs), 1), *SCALE_BOUNDS, SCALE_GUESS)
    zero = ca.DM.zeros(n)
    lm = []
    for tag, lmt in (("longest", lmt_max), ("shortest", lmt_min)):
        guess = start.get(f"{s}.FT_{tag}", None)
        F = b.var(f"{s}.FT_{tag}", (n, 1), *TENDON_FORCE_BOUNDS,
                  _static_tendon_force(leg.generic, 0.0, lmt) if guess is None else guess)
        res, lmt_tilde = hill(zero, F, zero, ca.DM(lmt), zero, xo, xs)
        b.con(res, 0.0, 0.0)
        lm.append(lmt_tilde)
    b.con(lm[0], *FIBER_AT_LONGEST)
    b.con(lm[1], *FIBER_AT_SHORTEST)
    b.add_cost("optimal_fiber_length", ca.dot(xo, ca.DM(leg.generic.lopt)))
    return xo, xs, sc, lm[0], lm[1]


def _parameter_start(legs, hills, extremes) -> dict[str, np.ndarray]:
    """The initial guess of the static parameters: the length ratios nearest to generic (least
    squares) that satisfy the fiber-length bounds at the extremes and the left/right similarity,
    with their extreme tendon forces. Generic lengths can put fibers far beyond the bounds, where
    the passive forces (exponential in l̃M) make the first iterations of the full program badly
    conditioned. Raises SolverError when no lengths satisfy those constraints."""
    b = _Builder()
    per_leg = {}
    for leg, hill, (lmax, lmin) in zip(legs, hills, extremes):
        per_leg[leg.side] = _leg_parameters(b, leg, hill, lmax, lmin)[:2]
    if len(per_leg) == 2:
        _similarity(b, legs, per_leg)
    f = sum(ca.sumsqr(xo - 1.0) + ca.sumsqr(xs - 1.0) for xo, xs in per_leg.values())
    nlp = {"x": ca.vertcat(*b.x), "f": f, "g": ca.vertcat(*b.g)}
    solver = ca.nlpsol("start", "ipopt", nlp, {"ipopt": {"print_level": 0, "sb": "yes", "tol": 1e-8},
                                               "print_time": False})
    r = solver(x0=np.concatenate(b.x0), lbx=np.concatenate(b.lbx), ubx=np.concatenate(b.ubx),
               lbg=np.concatenate(b.lbg), ubg=np.concatenate(b.ubg))
    status = solver.stats()["return_status"]
    if not solver.stats()["success"]:
        raise SolverError(status, "no muscle lengths satisfy the fiber-length bounds at the data's extreme "
                                  "lengths and the left/right similarity")
    x = np.asarray(r["x"]).reshape(-1)
    return {name: x[blk.slice] for name, blk in b.blocks.items() if not name.endswith("emg_scale")}


def _start_parameters(leg: LegData, start: dict) -> MuscleParameters:
    """The leg's generic parameters with the lengths of ``start``."""
    g = leg.generic
    lopt = g.lopt * start[f"{leg.side}.lMo_ratio"]
    return MuscleParameters(g.names, g.fmax, lopt, g.ltslack * start[f"{leg.side}.lTs_ratio"], g.alpha0, 10.0 * lopt)


def _trial(b: _Builder, leg: LegData, d: _TrialData, k: int, hill: ca.Function, xo, xs, sc, guess_params):
    """Variables, constraints and cost of one trial; tendon-force guesses from static equilibria
    with ``guess_params`` (:class:`MuscleParameters`)."""
    n, K, N, h = len(leg.muscles), d.ma_mid.shape[1], d.N, d.h
    name = f"{leg.side}.trial{k}"
    F0 = _static_tendon_force(guess_params, ACTIVATION_GUESS, d.lmt)                # (n, N+1)
    Fm0 = 0.5 * (F0[:, :-1] + F0[:, 1:])
    A = b.var(f"{name}.a", (n, N + 1), 0.0, 1.0, ACTIVATION_GUESS)
    F = b.var(f"{name}.FT", (n, N + 1), *TENDON_FORCE_BOUNDS, F0)
    vA = b.var(f"{name}.vA", (n, N), -1.0 / (ACTIVATION_RATE_SCALE * TAU_DEACTIVATION),
               1.0 / (ACTIVATION_RATE_SCALE * TAU_ACTIVATION), 0.0)
    dF0 = np.clip(np.diff(F0, axis=1) / h, -TENDON_RATE_BOUND, TENDON_RATE_BOUND) / TENDON_RATE_SCALE
    dF = b.var(f"{name}.dF", (n, N), -TENDON_RATE_BOUND / TENDON_RATE_SCALE, TENDON_RATE_BOUND / TENDON_RATE_SCALE,
               dF0)
    force = leg.generic.fmax[:, None, None] * d.ma_mid                              # (n, K, N) N·m per F̃T
    r0 = np.clip((d.torques_mid - np.einsum("nks,ns->ks", force, Fm0)) / RESERVE_TORQUE, -1.0, 1.0)
    R = b.var(f"{name}.reserve", (K, N), -1.0, 1.0, r0)
    rate_a, rate_F = ACTIVATION_RATE_SCALE * vA, TENDON_RATE_SCALE * dF
    b.con(A[:, 1:] - A[:, :N] - h * rate_a, 0.0, 0.0)
    b.con(F[:, 1:] - F[:, :N] - h * rate_F, 0.0, 0.0)
    Am, Fm = 0.5 * (A[:, :N] + A[:, 1:]), 0.5 * (F[:, :N] + F[:, 1:])
    res, _ = hill.map(N)(Am, Fm, rate_F, ca.DM(d.lmt_mid), ca.DM(d.vmt_mid), ca.repmat(xo, 1, N), ca.repmat(xs, 1, N))
    b.con(res, 0.0, 0.0)
    for j in range(K):
        moment = ca.sum1(ca.DM(force[:, j, :]) * Fm)
        b.con(ca.DM(d.torques_mid[j]).T - moment - RESERVE_TORQUE * R[j, :], 0.0, 0.0)
    b.con(rate_a + A[:, :N] / TAU_DEACTIVATION, 0.0, ca.inf)
    b.con(rate_a + A[:, :N] / TAU_ACTIVATION, -ca.inf, 1.0 / TAU_ACTIVATION)
    idx = [leg.muscles.index(p.muscle) for p in leg.pairs]
    misfit = ca.vertcat(*[A[i, :N] - sc[j] * ca.DM(d.emg[j, :N]).T for j, i in enumerate(idx)]) if idx else None
    bounded = [j for j, p in enumerate(leg.pairs) if p.bounded]
    if bounded:
        b.con(ca.vertcat(*[misfit[j, :] for j in bounded]), -EMG_TOLERANCE, EMG_TOLERANCE)
    b.add_cost("activation", h / 3.0 * ca.sumsqr(A[:, :N]) + h / 3.0 * ca.sumsqr(A[:, 1:])
               + h / 3.0 * ca.sum1(ca.sum2(A[:, :N] * A[:, 1:])))
    b.add_cost("reserve", h * ca.sumsqr(R))
    b.add_cost("activation_rate", h * ca.sumsqr(vA))
    b.add_cost("tendon_force_rate", h * ca.sumsqr(dF))
    if idx:
        w = ca.DM([p.weight for p in leg.pairs])
        b.add_cost("emg", REFERENCE_FRAMES / N * ca.sum1(ca.mtimes(ca.diag(w), misfit ** 2) @ ca.DM.ones(N)))


def parameter_estimation_problem(legs, mesh_intervals: int = 50,
                                 weights: EstimationWeights = REFERENCE_WEIGHTS,
                                 options: MuscleOptions = MuscleOptions()) -> ParameterProblem:
    """The program of the module doc over ``legs`` (one :class:`LegData` per leg; the left/right
    similarity constraints join muscles of the same name stem when both legs are given), each
    cycle on ``mesh_intervals`` intervals."""
    if not isinstance(mesh_intervals, int) or mesh_intervals < 2:
        raise ConfigError("mesh_intervals", f"expected an integer >= 2, got {mesh_intervals!r}")
    hills = [_hill_function(leg.generic, options) for leg in legs]
    extremes = [extreme_lengths(leg.polynomials, leg.poses()) for leg in legs]
    start = _parameter_start(legs, hills, extremes)
    b = _Builder()
    per_leg, trials, out_lm = {}, {}, []
    for leg, hill, (lmt_max, lmt_min) in zip(legs, hills, extremes):
        xo, xs, sc, lm_long, lm_short = _leg_parameters(b, leg, hill, lmt_max, lmt_min, start)
        out_lm += [lm_long, lm_short]
        maxima = leg.emg_maxima()
        data = [_trial_data(leg, t, mesh_intervals, maxima) for t in leg.trials]
        guess = _start_parameters(leg, start)
        for k, d in enumerate(data):
            _trial(b, leg, d, k, hill, xo, xs, sc, guess)
        per_leg[leg.side] = (xo, xs)
        trials[leg.side] = {"data": data, "maxima": maxima, "lmt_longest": lmt_max, "lmt_shortest": lmt_min}
    if len(per_leg) == 2:
        _similarity(b, legs, per_leg)
    terms = {k: getattr(weights, k) * v for k, v in b.cost.items()}
    x = ca.vertcat(*b.x)
    f = sum(terms.values())
    cat = lambda parts: np.concatenate(parts) if parts else np.zeros(0)  # noqa: E731
    problem = ParameterProblem({"x": x, "f": f, "g": ca.vertcat(*b.g)}, cat(b.x0), cat(b.lbx), cat(b.ubx),
                               cat(b.lbg), cat(b.ubg), list(legs), trials, b.blocks, weights=weights)
    problem.outputs = ca.Function("fiber_extremes", [x], out_lm)
    problem.cost_terms = ca.Function("cost_terms", [x], list(terms.values()), ["x"], list(terms))
    return problem


def _similarity(b: _Builder, legs, per_leg):
    """0.95 ≤ lMo_l/lMo_r ≤ 1.05 and the same for lTs, as linear rows lMo_l − c·lMo_r."""
    left, right = ({leg.side: leg for leg in legs}[s] for s in ("l", "r"))
    stem = lambda m: m[:-2] if m[-2:] in ("_l", "_r") else m  # noqa: E731
    rstem = [stem(m) for m in right.muscles]
    pairs = [(i, rstem.index(stem(m))) for i, m in enumerate(left.muscles) if stem(m) in rstem]
    if not pairs:
        return
    il, ir = (list(z) for z in zip(*pairs))
    for j, attr in ((0, "lopt"), (1, "ltslack")):
        gl = ca.DM(getattr(left.generic, attr)[il])
        gr = ca.DM(getattr(right.generic, attr)[ir])
        vl = per_leg["l"][j][il] * gl
        vr = per_leg["r"][j][ir] * gr
        b.con(vl - (1.0 - SIMILARITY) * vr, 0.0, ca.inf)
        b.con(vl - (1.0 + SIMILARITY) * vr, -ca.inf, 0.0)
