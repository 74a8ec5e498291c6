"""Solve a transcribed NLP with IPOPT: the phase driver (L-BFGS runs, restarts, the switch to the
exact Hessian), progress display, status and timing; the options are :mod:`predgait.solve.options`.

A solve never silently returns a failure as a result: :class:`SolveResult` carries IPOPT's
status string and ``success``; callers decide what to do with a non-converged result (the
CLI saves it as a partial result and exits non-zero).
"""
from __future__ import annotations

import sys
import time
from dataclasses import asdict, dataclass, field, replace
from typing import Callable

import casadi as ca
import numpy as np

from ..errors import DataError
from ..problem.nlp import TranscribedNLP
from .process import limit_blas_threads
from .signals import handlers

from .options import (  # noqa: F401 -- the options of a solve, also importable from solve.ipopt
    STALL_MIN_ITERATIONS, STALL_WINDOW, SUCCESS_STATUSES, WARM_START, SolverOptions)


@dataclass
class SolveResult:
    """Outcome of one IPOPT run. ``w`` is the last iterate (scaled NLP variables)."""

    status: str
    success: bool
    iterations: int
    objective: float
    w: np.ndarray
    wall_time_s: float
    build_time_s: float
    timing: dict
    max_infeasibility: float
    history: list = field(default_factory=list)
    lam_g: np.ndarray | None = None   # constraint multipliers at w (for a warm start)
    lam_x: np.ndarray | None = None   # bound multipliers at w
    phases: list = field(default_factory=list)   # two-phase solves: one record per phase
    interrupted: bool = False   # stopped by SIGINT/SIGTERM (status User_Requested_Stop)
    switched: bool = False      # limited-memory phase ended by SIGUSR1 (continue with the exact Hessian)
    stalled: float | None = None   # limited-memory phase ended by exact_hessian_on_stall: the relative decrease

    def summary(self) -> dict:
        d = asdict(self)
        for k in ("w", "lam_g", "lam_x"):
            d.pop(k)
        return d


class _Progress(ca.Callback):
    """IPOPT iteration callback: records (iteration, objective, infeasibility, elapsed)."""

    def __init__(self, nlp: TranscribedNLP, report: Callable[[dict], None] | None, every: int = 1):
        ca.Callback.__init__(self)
        self.nx = nlp.n_variables
        self.ng = nlp.n_constraints
        self.lbg, self.ubg = nlp.lbg, nlp.ubg
        self.report = report
        self.every = max(1, every)
        self.t0 = time.perf_counter()
        self.history: list[dict] = []
        self.last_w: np.ndarray | None = None
        self.switchable = False   # a limited-memory phase that SIGUSR1 may end
        self.checkpoint = None    # a state.Checkpoint: due(elapsed_s), and (w, lam_g, lam_x, iteration, elapsed_s, objective)
        self.checkpoint_error = None   # (path, OSError) of a checkpoint that could not be written
        self.stall: StallWatch | None = None   # exact_hessian_on_stall's test, shared by the solve's L-BFGS runs
        self.stalled = None       # the relative decrease measured when it ended the run
        self.construct("progress", {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        n = ca.nlpsol_out(i)
        if n == "f":
            return ca.Sparsity.scalar()
        if n in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nx)
        if n in ("g", "lam_g"):
            return ca.Sparsity.dense(self.ng)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        x = np.asarray(arg[0]).reshape(-1)
        f = float(arg[1])
        g = np.asarray(arg[2]).reshape(-1)
        inf = float(np.max(np.maximum(self.lbg - g, 0) + np.maximum(g - self.ubg, 0))) if g.size else 0.0
        rec = {"iteration": len(self.history), "objective": f, "infeasibility": inf,
               "elapsed_s": time.perf_counter() - self.t0}
        self.history.append(rec)
        self.last_w = x
        if self.report is not None and rec["iteration"] % self.every == 0:
            self.report(rec)
        if self.checkpoint is not None and self.checkpoint.due(rec["elapsed_s"]):   # multipliers copied only then
            try:
                self.checkpoint(x, np.asarray(arg[4]).reshape(-1), np.asarray(arg[3]).reshape(-1), rec["iteration"],
                                rec["elapsed_s"], f)
            except OSError as e:   # the solve stops; the caller raises DataError naming the file
                self.checkpoint_error = (self.checkpoint.path, e)
                return [1]
        if self.stall is not None and self.stalled is None:
            self.stalled = self.stall.update(rec["iteration"], f, inf)
        stop = _STOP.requested or (self.switchable and _STOP.switch) or self.stalled is not None
        return [1 if stop else 0]   # nonzero: IPOPT stops (User_Requested_Stop)


def lbfgs_stall(trace, fraction: float, infeasibility: float) -> float | None:
    """Whether L-BFGS creeps: ``trace[i]`` = (objective, constraint violation) at the solve's
    L-BFGS iteration i. Returns the objective's relative decrease over the last
    :data:`STALL_WINDOW` iterations, ``(f[n − W] − f[n]) / |f[n]|``, when it is below
    ``fraction`` and the current violation is below ``infeasibility``; None otherwise, and
    before iteration :data:`STALL_MIN_ITERATIONS`."""
    n = len(trace) - 1
    if n < max(STALL_MIN_ITERATIONS, STALL_WINDOW):
        return None
    f, inf = trace[n]
    decrease = (trace[n - STALL_WINDOW][0] - f) / abs(f) if f != 0 else np.inf
    return float(decrease) if decrease < fraction and inf < infeasibility else None


@dataclass
class StallWatch:
    """:func:`lbfgs_stall` over the L-BFGS iterations of one solve, across its restarts:
    ``trace`` holds each iterate's (objective, violation) once."""

    fraction: float
    infeasibility: float
    trace: list = field(default_factory=list)

    def update(self, run_iteration: int, objective: float, infeasibility: float) -> float | None:
        """Record an iterate (``run_iteration`` counts within the IPOPT run: a later run's
        iteration 0 is its predecessor's last iterate, already recorded) and test for a stall."""
        if run_iteration == 0 and self.trace:
            return None
        self.trace.append((objective, infeasibility))
        return lbfgs_stall(self.trace, self.fraction, self.infeasibility)


class _StopRequest:
    """Signals during a solve. SIGINT/SIGTERM: IPOPT stops at its next iteration and the solve
    returns its last iterate with status ``User_Requested_Stop`` (so a partial result can be
    written) instead of dying mid-iteration; a second signal interrupts at once. SIGUSR1 during
    a limited-memory phase: that phase ends at its next iteration and the solve continues with
    the exact Hessian from its iterate and multipliers (as ``exact_hessian_after`` does)."""

    def __init__(self):
        self.requested = False
        self.switch = False

    def _handler(self, signum, frame):
        if self.requested:   # second signal: give up waiting for the iteration to end
            raise KeyboardInterrupt
        self.requested = True
        sys.stderr.write(f"\nsignal {signum}: stopping IPOPT after this iteration (again to abort)\n")

    def _switch_handler(self, signum, frame):
        self.switch = True
        sys.stderr.write(f"\nsignal {signum}: switching to the exact Hessian after this iteration\n")

    def __enter__(self):
        import signal

        self.requested = self.switch = False
        self._block = handlers({signal.SIGINT: self._handler, signal.SIGTERM: self._handler,
                                signal.SIGUSR1: self._switch_handler})
        self._block.__enter__()
        return self

    def __exit__(self, *exc):
        self._block.__exit__(*exc)
        return False


_STOP = _StopRequest()


def print_progress(rec: dict, stream=sys.stderr) -> None:
    """Default progress line: iteration, objective, infeasibility, elapsed time."""
    stream.write(f"  iter {rec['iteration']:5d}  objective {rec['objective']:.6e}  "
                 f"infeasibility {rec['infeasibility']:.2e}  elapsed {rec['elapsed_s']:7.1f} s\n")
    stream.flush()


def solve_nlp(nlp: TranscribedNLP, w0: np.ndarray, options: SolverOptions | None = None,
              progress: Callable[[dict], None] | None = None, progress_every: int = 10,
              lam_g0: np.ndarray | None = None, lam_x0: np.ndarray | None = None,
              checkpoint=None) -> SolveResult:
    """Run IPOPT on ``nlp`` from ``w0``; never raises on non-convergence (see ``success``).

    ``lam_g0``/``lam_x0``: initial multipliers (e.g. a previous result's ``lam_g``/``lam_x``),
    used by IPOPT with ``warm_start_init_point = "yes"`` in ``options.extra``.

    A limited-memory solve may run in phases, each a new IPOPT run warm-started from the
    previous one's iterate and multipliers (:data:`WARM_START`):
    ``options.lbfgs_restart_every`` restarts L-BFGS every that many iterations (fresh
    quasi-Newton memory and linear-solver state); ``options.exact_hessian_after`` ends the
    L-BFGS phases after that many iterations in all and continues with the exact Hessian, and
    ``options.exact_hessian_on_stall`` does so sooner when L-BFGS creeps (:func:`lbfgs_stall`). The
    result's iterations, wall time, timing and history are the totals, and ``phases`` lists
    each phase's Hessian, status, iterations and wall time.

    SIGUSR1 during a limited-memory solve ends it at the next iteration and continues with the
    exact Hessian likewise (also without ``exact_hessian_after``): the operator's way to skip a
    creeping L-BFGS tail.

    ``checkpoint``: a :class:`predgait.solve.state.Checkpoint` that saves the current iterate
    and multipliers every so often during the solve (for resuming a killed run)."""
    options = options or SolverOptions()
    if options.hessian_approximation != "limited-memory":
        ck = None if checkpoint is None else checkpoint.phase(0, 0.0, options.hessian_approximation)
        return _ipopt(nlp, w0, options, progress, progress_every, lam_g0, lam_x0, checkpoint=ck)
    k, every = options.exact_hessian_after, options.lbfgs_restart_every
    runs: list[tuple[str, SolveResult]] = []
    w, lam_g, lam_x, done, wall = w0, lam_g0, lam_x0, 0, 0.0
    stall = None if options.exact_hessian_on_stall is None else StallWatch(options.exact_hessian_on_stall,
                                                                           options.stall_infeasibility)
    while True:   # the L-BFGS phases
        stop_at = min(x for x in (options.max_iter, k, None if every is None else done + every) if x is not None)
        left_s = None if options.max_wall_time_s is None else options.max_wall_time_s - wall
        opts = replace(options, max_iter=max(stop_at - done, 0), max_wall_time_s=left_s,
                       extra=options.lbfgs_extra(warm=bool(runs)))
        res = _ipopt(nlp, w, opts, shifted_progress(progress, done), progress_every, lam_g, lam_x, switchable=True,
                     checkpoint=None if checkpoint is None else checkpoint.phase(done, wall, "limited-memory"),
                     stall=stall)
        runs.append(("limited-memory", res))
        done, wall = done + res.iterations, wall + res.wall_time_s
        w, lam_g, lam_x = res.w, res.lam_g, res.lam_x
        limit_hit = res.status == "Maximum_Iterations_Exceeded" and done >= stop_at
        restart = limit_hit and stop_at not in (options.max_iter, k)
        if res.success or res.interrupted or res.switched or res.stalled is not None or not restart:
            break
    if res.stalled is not None and not res.interrupted:
        sys.stderr.write(f"  L-BFGS objective down only {100 * res.stalled:.2f} % over the last {STALL_WINDOW} "
                         f"iterations: switching to the exact Hessian at iteration {done}\n")
    exact = res.switched or res.stalled is not None or (k is not None and done >= k and limit_hit
                                                       and k < options.max_iter)
    left_s = None if options.max_wall_time_s is None else options.max_wall_time_s - wall
    if exact and not res.success and not res.interrupted and (left_s is None or left_s > 0):
        opts = replace(options, hessian_approximation="exact", max_iter=options.max_iter - done, max_wall_time_s=left_s,
                       extra={**WARM_START, **options.extra})
        res = _ipopt(nlp, w, opts, shifted_progress(progress, done), progress_every, lam_g, lam_x,
                     checkpoint=None if checkpoint is None else checkpoint.phase(done, wall, "exact"))
        runs.append(("exact", res))
    return _combined(runs)


def shifted_progress(progress, offset: int):
    """``progress`` with the iteration numbers of a later phase counted on from ``offset``."""
    if progress is None or offset == 0:
        return progress
    return lambda rec: progress({**rec, "iteration": rec["iteration"] + offset})


def _combined(runs: list[tuple[str, "SolveResult"]]) -> "SolveResult":
    """One result for consecutive IPOPT runs: the last one's outcome with summed counts."""
    if len(runs) == 1:
        return runs[0][1]
    last = runs[-1][1]
    history, offset = [], 0
    for _, r in runs:   # a later run's iteration 0 is the iterate its predecessor ended at
        history += [{**h, "iteration": h["iteration"] + offset} for h in r.history if not (offset and
                                                                                          h["iteration"] == 0)]
        offset += r.iterations
    timing = {key: sum(r.timing.get(key, 0.0) for _, r in runs) for _, r in runs for key in r.timing}
    return replace(last, iterations=offset, wall_time_s=sum(r.wall_time_s for _, r in runs),
                   build_time_s=sum(r.build_time_s for _, r in runs), timing=timing, history=history,
                   phases=[phase_record(h, r) for h, r in runs])


def phase_record(hessian: str, res: "SolveResult") -> dict:
    """One phase of a solve as a JSON-able record (``SolveResult.phases``)."""
    return {"hessian_approximation": hessian, "status": res.status, "iterations": int(res.iterations),
            "wall_time_s": float(res.wall_time_s), "objective": float(res.objective),
            "stall": res.stalled}


def _ipopt(nlp: TranscribedNLP, w0: np.ndarray, options: SolverOptions, progress, progress_every: int,
           lam_g0, lam_x0, switchable: bool = False, checkpoint=None,
           stall: StallWatch | None = None) -> SolveResult:
    """One IPOPT run (see :func:`solve_nlp`); ``switchable``: SIGUSR1 ends it (``switched``);
    ``stall``: the run ends when that watch, which the solve's
    L-BFGS runs share, reports a stall (``stalled``)."""
    w0 = np.asarray(w0, dtype=float).reshape(-1)
    if w0.size != nlp.n_variables:
        raise ValueError(f"initial guess has {w0.size} entries, the NLP {nlp.n_variables}")
    if not np.all(np.isfinite(w0)):
        raise ValueError("initial guess holds NaN or inf")
    t_build = time.perf_counter()
    cb = _Progress(nlp, progress, progress_every)
    cb.switchable = switchable
    cb.checkpoint = checkpoint
    cb.stall = stall
    opts = {"ipopt": options.ipopt_dict(), "print_time": False, "iteration_callback": cb,
            "iteration_callback_ignore_errors": False}
    if options.hessian_approximation == "exact" and options.structured_hessian:
        hess = nlp.hessian_function()
        if hess is not None:
            opts["hess_lag"] = hess
    limit_blas_threads()
    solver = ca.nlpsol("solver", "ipopt", nlp.solver_problem(), opts)
    build = time.perf_counter() - t_build
    w0c = np.clip(w0, nlp.lbw, nlp.ubw)
    t0 = time.perf_counter()
    cb.t0 = t0
    warm = {k: np.asarray(v, dtype=float).reshape(-1) for k, v in (("lam_g0", lam_g0), ("lam_x0", lam_x0))
            if v is not None}
    with _STOP:
        sol = solver(x0=w0c, lbx=nlp.lbw, ubx=nlp.ubw, lbg=nlp.lbg, ubg=nlp.ubg, **warm)
        interrupted = _STOP.requested
        switched = switchable and _STOP.switch and not interrupted
    wall = time.perf_counter() - t0
    if cb.checkpoint_error is not None:
        path, err = cb.checkpoint_error
        raise DataError(path, f"cannot write the checkpoint ({err.strerror or err}); the solve stopped at "
                              f"iteration {len(cb.history) - 1}")
    st = solver.stats()
    status = str(st.get("return_status", "unknown"))
    w = np.asarray(sol["x"]).reshape(-1)
    g = np.asarray(sol["g"]).reshape(-1)
    inf = float(np.max(np.maximum(nlp.lbg - g, 0) + np.maximum(g - nlp.ubg, 0))) if g.size else 0.0
    timing = {k: float(st[k]) for k in st if k.startswith("t_wall_") or k.startswith("t_proc_")}
    fun_eval = sum(v for k, v in timing.items() if k.startswith("t_wall_nlp_"))
    timing["function_evaluations_s"] = fun_eval
    timing["ipopt_and_linear_algebra_s"] = max(wall - fun_eval, 0.0)
    iters = int(st.get("iter_count", len(cb.history)))
    return SolveResult(status=status, success=bool(st.get("success", False)) or status in SUCCESS_STATUSES,
                       iterations=iters, objective=float(sol["f"]), w=w, wall_time_s=wall,
                       build_time_s=build, timing=timing, max_infeasibility=inf, history=cb.history,
                       lam_g=np.asarray(sol["lam_g"]).reshape(-1), lam_x=np.asarray(sol["lam_x"]).reshape(-1),
                       interrupted=interrupted, switched=bool(switched),
                       stalled=None if interrupted else cb.stalled)
