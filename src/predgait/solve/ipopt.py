"""Solve a transcribed NLP with IPOPT: options, progress display, status and timing.

A solve never silently returns a failure as a result: :class:`SolveResult` carries IPOPT's
status string and ``success``; callers decide what to do with a non-converged result (the
CLI saves it as a partial result and exits non-zero).
"""
from __future__ import annotations

import sys
import time
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field, replace
from typing import Callable

import casadi as ca
import numpy as np

from ..errors import ConfigError, DataError
from ..problem.nlp import TranscribedNLP
from .process import limit_blas_threads
from .signals import handlers

SUCCESS_STATUSES = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
#: values of IPOPT's adaptive_mu_globalization (``SolverOptions.lbfgs_mu_globalization``)
MU_GLOBALIZATIONS = ("kkt-error", "obj-constr-filter", "never-monotone-mode")
#: values of IPOPT's mu_oracle (``SolverOptions.lbfgs_mu_oracle``)
MU_ORACLES = ("quality-function", "probing", "loqo")
#: values of IPOPT's limited_memory_aug_solver (``SolverOptions.lbfgs_aug_solver``)
AUG_SOLVERS = ("sherman-morrison", "extended")
#: the settings of the limited-memory runs only: SolverOptions field -> (IPOPT option, allowed
#: values, whether it belongs to the adaptive barrier update)
LBFGS_PHASE_OPTIONS = {"lbfgs_mu_globalization": ("adaptive_mu_globalization", MU_GLOBALIZATIONS, True),
                       "lbfgs_mu_oracle": ("mu_oracle", MU_ORACLES, True),
                       "lbfgs_aug_solver": ("limited_memory_aug_solver", AUG_SOLVERS, False)}
#: IPOPT options (``SolverOptions.extra``) that name a file IPOPT writes: a scenario gives them
#: relative to its result folder, and a run passes IPOPT the path inside it (never outside)
FILE_OPTIONS = ("output_file",)
#: IPOPT options of the exact-Hessian phase that continues from an L-BFGS iterate
WARM_START = {"warm_start_init_point": "yes", "mu_init": 1e-4, "warm_start_bound_push": 1e-6,
              "warm_start_mult_bound_push": 1e-6}
#: ``lbfgs_restart_slowdown``: iterations of a run whose mean CPU time is the reference
#: (the first ones of a run are cheaper than the rest), the window compared with it, and the
#: first iteration at which the comparison is made
SLOWDOWN_REFERENCE = (10, 30)
SLOWDOWN_WINDOW = 10
SLOWDOWN_MIN_ITERATIONS = 40
#: ``exact_hessian_on_stall``: the L-BFGS iterations over which the objective's relative
#: decrease is measured, and the first iteration (of the whole solve) at which it is checked
STALL_WINDOW = 50
STALL_MIN_ITERATIONS = 100


def _ipopt_rejects(options: dict) -> str | None:
    """Why IPOPT refuses ``options`` (an unknown name, a value of the wrong type or range), or
    None: a solver of a one-variable problem is created with them (a few ms, nothing solved).
    What IPOPT prints about a bad value (on the process's stdout) is taken as the reason."""
    x = ca.MX.sym("x")
    with _captured_stdout() as printed:
        try:
            ca.nlpsol("option_check", "ipopt", {"x": x, "f": x ** 2},
                      {"ipopt": {"sb": "yes", "print_level": 0, **options}, "print_time": False})
            why = None
        except RuntimeError as exc:
            lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
            why = lines[-1].split(": ", 1)[-1] if lines else str(exc)
            if len(lines) > 1 and "failed" in lines[-2]:
                why = "a value of the wrong type"
    said = next((ln.strip() for ln in printed() if "not a valid" in ln), None)
    return None if why is None else (said or why)


@contextmanager
def _captured_stdout():
    """What is printed meanwhile, at Python's ``sys.stdout`` (where CasADi sends IPOPT's lines)
    and at file descriptor 1; yields a function returning those lines."""
    import contextlib
    import ctypes
    import io
    import os
    import tempfile

    if sys.stdout is not None:
        sys.stdout.flush()
    try:
        saved = os.dup(1)
    except OSError:   # no descriptor 1: only Python's stdout is captured
        saved = None
    text: list[str] = []
    with tempfile.TemporaryFile(mode="w+b") as tmp, contextlib.redirect_stdout(io.StringIO()) as py:
        if saved is not None:
            os.dup2(tmp.fileno(), 1)
        try:
            yield lambda: text
        finally:
            if saved is not None:
                ctypes.CDLL(None).fflush(None)
                os.dup2(saved, 1)
                os.close(saved)
            tmp.seek(0)
            text.extend(py.getvalue().splitlines() + tmp.read().decode("utf-8", "replace").splitlines())


def check_ipopt_options(extra: dict, file=None) -> None:
    """ConfigError naming ``solver.extra.<option>`` (and ``file``) when IPOPT does not know an
    option of ``extra`` or refuses its value; checked before any problem is built. The
    :data:`FILE_OPTIONS` are left out (checking them would create the file)."""
    opts = {k: v for k, v in extra.items() if k not in FILE_OPTIONS}
    if not opts or _ipopt_rejects(opts) is None:
        return
    for k, v in opts.items():
        why = _ipopt_rejects({k: v})
        if why is not None:
            raise ConfigError(f"solver.extra.{k}", f"IPOPT refuses {k} = {v!r}: {why}", file)
    raise ConfigError("solver.extra", f"IPOPT refuses these options together: {opts}", file)


def _is_int(x) -> bool:
    """An integer setting (Python or NumPy), not a bool."""
    return isinstance(x, (int, np.integer)) and not isinstance(x, bool)


def _is_real(x) -> bool:
    """A real-number setting (int or float, Python or NumPy), not a bool."""
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, bool)


@dataclass
class SolverOptions:
    """IPOPT settings (the reference: limited-memory Hessian, adaptive μ, tol 1e−4, 20 000 iterations).

    ``parallelization`` is how per-node functions are mapped: 'serial' or 'thread'
    (``n_threads`` workers). ``max_wall_time_s`` stops IPOPT after that many seconds (per solve).

    ``mesh_continuation``: coarser meshes (numbers of intervals, increasing, each below the
    problem's) solved first from each guess; each solution, resampled in normalized time, is
    the guess of the next mesh, the last one of the problem's own mesh. Empty = solve the
    problem's mesh directly from the guess.

    ``exact_hessian_after``: with the limited-memory Hessian, stop L-BFGS after this many
    iterations if it has not converged and continue with the exact Hessian (structured),
    warm-started from its iterate and multipliers (:data:`WARM_START`); ``max_iter`` and
    ``max_wall_time_s`` bound both phases together. None = L-BFGS only.

    ``lbfgs_restart_every``: with the limited-memory Hessian, restart IPOPT every this many
    iterations (counted from the previous restart, whatever caused it), warm-started from its
    iterate and multipliers: a fresh L-BFGS memory and fresh
    linear-solver state. Measured on the CP guess of the child (``benchmarks/README.md``): a
    late L-BFGS iteration cost 5–30 s, the same iterate restarted 2.6 s. None = one run.

    ``lbfgs_restart_slowdown``: with the limited-memory Hessian, also restart IPOPT (as above)
    when its iterations have become this many times slower than they were at the start of the
    run: when the mean CPU time of the last :data:`SLOWDOWN_WINDOW` iterations exceeds the
    factor times the mean over the run's iterations :data:`SLOWDOWN_REFERENCE`. Checked from
    iteration :data:`SLOWDOWN_MIN_ITERATIONS` of each run. None = no such restart.

    ``exact_hessian_on_stall``: with the limited-memory Hessian, also switch to the exact
    Hessian (as ``exact_hessian_after`` does) as soon as L-BFGS creeps: when the objective has
    decreased by less than this fraction of its value over the last :data:`STALL_WINDOW`
    L-BFGS iterations (counted across restarts) while the constraint violation (max over
    the constraints, in the NLP's scaled constraint units) is below ``stall_infeasibility``.
    Checked from iteration :data:`STALL_MIN_ITERATIONS` on; see :func:`lbfgs_stall`.
    None = no such switch.

    ``lbfgs_mu_globalization``: IPOPT's ``adaptive_mu_globalization`` in the limited-memory
    runs only, with ``mu_strategy = "adaptive"``: ``"kkt-error"`` (IPOPT's default, the
    reference's), ``"obj-constr-filter"`` or ``"never-monotone-mode"`` (the μ oracle picks μ at
    every iteration and never falls back to the monotone mode, where the child's L-BFGS solve
    from the TD guess sat at μ = 1e-3 for a hundred iterations). The exact-Hessian phase keeps
    IPOPT's default. None = IPOPT's default throughout. ``lbfgs_mu_oracle`` likewise sets
    IPOPT's ``mu_oracle`` of the limited-memory runs: ``"quality-function"`` (IPOPT's
    default), ``"probing"`` or ``"loqo"`` (μ from the complementarity alone, no extra linear
    solve per iteration).

    ``lbfgs_aug_solver``: IPOPT's ``limited_memory_aug_solver`` in the limited-memory runs:
    ``"sherman-morrison"`` (IPOPT's default, the reference's: every iteration solves the
    factorized system for the 2 × 6 columns of the L-BFGS update, one back-solve each) or
    ``"extended"`` (the update's columns become dense rows and columns of the factorized
    matrix; one factorization, no extra back-solves). None = IPOPT's default.

    ``guess_workers``: how many of a scenario's initial guesses are solved at once, each in its
    own process (``predgait.study.multistart``); 1 = one after the other. With 2 on a 2-core
    machine, use ``parallelization = "serial"`` so each process keeps to its core.

    ``checkpoint_every_s``: wall time (s) between saves of the running solve's iterate and
    multipliers in the result folder (``solver_states/``), so that a run killed without
    warning can be resumed (``{resume = folder}``); 0 = every iteration, None = only at the end.
    """

    tol: float = 1e-4
    max_iter: int = 20000
    hessian_approximation: str = "limited-memory"
    mu_strategy: str = "adaptive"
    linear_solver: str = "mumps"
    print_level: int = 0
    max_wall_time_s: float | None = None
    parallelization: str = "thread"
    n_threads: int = 2
    structured_hessian: bool = True  # with the exact Hessian: assemble it per node (problem/hessian.py)
    mesh_continuation: tuple[int, ...] = ()
    compiled: bool = False  # node functions as compiled C (problem/codegen.py); measured slower for the Jacobian
    exact_hessian_after: int | None = None
    lbfgs_restart_every: int | None = None
    lbfgs_restart_slowdown: float | None = None
    exact_hessian_on_stall: float | None = None
    stall_infeasibility: float = 0.02
    lbfgs_mu_globalization: str | None = None
    lbfgs_mu_oracle: str | None = None
    lbfgs_aug_solver: str | None = None
    guess_workers: int = 1
    checkpoint_every_s: float | None = 300.0
    extra: dict = field(default_factory=dict)

    def __post_init__(self):
        if not (self.tol > 0):
            raise ConfigError("solver.tol", f"must be positive, got {self.tol}")
        if int(self.max_iter) < 0:
            raise ConfigError("solver.max_iter", f"must be >= 0, got {self.max_iter}")
        if self.hessian_approximation not in ("limited-memory", "exact"):
            raise ConfigError("solver.hessian_approximation", "must be 'limited-memory' or 'exact'")
        if self.exact_hessian_after is not None and not (_is_int(self.exact_hessian_after)
                                                         and self.exact_hessian_after >= 1):
            raise ConfigError("solver.exact_hessian_after", f"must be an integer >= 1, got {self.exact_hessian_after}")
        r = self.lbfgs_restart_every
        if r is not None and not (_is_int(r) and r >= 1):
            raise ConfigError("solver.lbfgs_restart_every", f"must be an integer >= 1, got {r!r}")
        f = self.lbfgs_restart_slowdown
        if f is not None and not (_is_real(f) and f > 1):
            raise ConfigError("solver.lbfgs_restart_slowdown", f"must be a factor > 1, got {f!r}")
        f = self.exact_hessian_on_stall
        if f is not None and not (_is_real(f) and 0 < f < 1):
            raise ConfigError("solver.exact_hessian_on_stall",
                              f"must be a fraction between 0 and 1 (relative objective decrease), got {f!r}")
        f = self.stall_infeasibility
        if not (_is_real(f) and f > 0):
            raise ConfigError("solver.stall_infeasibility", f"must be a positive constraint violation, got {f!r}")
        for name, (_, allowed, adaptive_only) in LBFGS_PHASE_OPTIONS.items():
            g = getattr(self, name)
            if g is not None and g not in allowed:
                raise ConfigError(f"solver.{name}", f"must be one of {list(allowed)}, got {g!r}")
            if g is not None and adaptive_only and self.mu_strategy != "adaptive":
                raise ConfigError(f"solver.{name}", f"applies to mu_strategy = 'adaptive' only, not {self.mu_strategy!r}")
        if self.compiled and not self.structured_hessian and (self.hessian_approximation == "exact" or
                                                              self.exact_hessian_after is not None or
                                                              self.exact_hessian_on_stall is not None):
            raise ConfigError("solver.compiled", "compiled node functions carry first derivatives only: an exact "
                              "Hessian needs structured_hessian = true")
        if not (_is_int(self.guess_workers) and self.guess_workers >= 1):
            raise ConfigError("solver.guess_workers", f"must be an integer >= 1, got {self.guess_workers!r}")
        c = self.checkpoint_every_s
        if c is not None and not (_is_real(c) and c >= 0):
            raise ConfigError("solver.checkpoint_every_s", f"must be a number of seconds >= 0, got {c!r}")
        mc = tuple(self.mesh_continuation)
        if not all(_is_int(m) and m >= 2 for m in mc) or \
                list(mc) != sorted(set(mc)):
            raise ConfigError("solver.mesh_continuation",
                              f"must be increasing integers >= 2 (coarse numbers of mesh intervals), got {list(mc)}")
        self.mesh_continuation = tuple(int(m) for m in mc)
        if self.parallelization not in ("serial", "thread", "openmp"):
            raise ConfigError("solver.parallelization", "must be 'serial', 'thread' or 'openmp'")

    def ipopt_dict(self) -> dict:
        opts = {"tol": self.tol, "max_iter": int(self.max_iter),
                "hessian_approximation": self.hessian_approximation,
                "mu_strategy": self.mu_strategy, "linear_solver": self.linear_solver,
                "print_level": int(self.print_level)}
        if self.max_wall_time_s is not None:
            opts["max_wall_time"] = float(self.max_wall_time_s)
        opts.update(self.extra)
        return opts

    def lbfgs_extra(self, warm: bool) -> dict:
        """``extra`` of one limited-memory run of :func:`solve_nlp`: :data:`WARM_START` when it
        continues an earlier run (``warm``), the set :data:`LBFGS_PHASE_OPTIONS`, then ``extra``."""
        phase = {key: getattr(self, name) for name, (key, _, _) in LBFGS_PHASE_OPTIONS.items()
                 if getattr(self, name) is not None}
        return {**(WARM_START if warm else {}), **phase, **self.extra}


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
    slowed: float = 0.0         # limited-memory phase ended by lbfgs_restart_slowdown: the slowdown measured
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
        self.cpu0 = time.process_time()
        self.history: list[dict] = []
        self.last_w: np.ndarray | None = None
        self.switchable = False   # a limited-memory phase that SIGUSR1 may end
        self.checkpoint = None    # a state.Checkpoint: due(elapsed_s), and (w, lam_g, lam_x, iteration, elapsed_s, objective)
        self.slowdown = None      # lbfgs_restart_slowdown factor of this run
        self.checkpoint_error = None   # (path, OSError) of a checkpoint that could not be written
        self.slowed = 0.0         # the slowdown measured when it ended the run (0 = it did not)
        self.cpu_times: list[float] = []   # CPU time (s) at each iteration's callback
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
        self.cpu_times.append(time.process_time() - self.cpu0)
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
        if self.slowdown is not None and not self.slowed:
            ratio = iteration_slowdown(self.cpu_times)
            if ratio is not None and ratio > self.slowdown:
                self.slowed = ratio
        if self.stall is not None and self.stalled is None:
            self.stalled = self.stall.update(rec["iteration"], f, inf)
        stop = _STOP.requested or (self.switchable and _STOP.switch) or self.slowed or self.stalled is not None
        return [1 if stop else 0]   # nonzero: IPOPT stops (User_Requested_Stop)


def iteration_slowdown(times_s) -> float | None:
    """How many times slower a run's latest iterations are than its early ones.

    ``times_s[i]``: time (s) from the start of the run to the callback of iteration i; the
    solve passes the process's CPU time, so that other work on the machine counts far less than
    in wall time (heavy contention still shows: beside a CI run, install and test suite, the
    CPU time per iteration once grew 1.5×, ``benchmarks/README.md``).
    Returns the mean time per iteration over the last :data:`SLOWDOWN_WINDOW` iterations
    divided by the mean over iterations :data:`SLOWDOWN_REFERENCE`, or None before
    :data:`SLOWDOWN_MIN_ITERATIONS` iterations."""
    n = len(times_s) - 1
    if n < max(SLOWDOWN_MIN_ITERATIONS, SLOWDOWN_REFERENCE[1] + SLOWDOWN_WINDOW):
        return None
    i0, i1 = SLOWDOWN_REFERENCE
    reference = (times_s[i1] - times_s[i0]) / (i1 - i0)
    recent = (times_s[n] - times_s[n - SLOWDOWN_WINDOW]) / SLOWDOWN_WINDOW
    return recent / reference if reference > 0 else None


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
                     slowdown=options.lbfgs_restart_slowdown, stall=stall)
        runs.append(("limited-memory", res))
        done, wall = done + res.iterations, wall + res.wall_time_s
        w, lam_g, lam_x = res.w, res.lam_g, res.lam_x
        limit_hit = res.status == "Maximum_Iterations_Exceeded" and done >= stop_at
        restart = res.slowed or (limit_hit and stop_at not in (options.max_iter, k))
        if res.success or res.interrupted or res.switched or res.stalled is not None or not restart:
            break
        if res.slowed:
            sys.stderr.write(f"  L-BFGS iterations {res.slowed:.1f}x slower (CPU time) than at the start of this "
                             f"run: restarting IPOPT from iteration {done}\n")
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
            "slowdown": float(res.slowed) or None, "stall": res.stalled}


def _ipopt(nlp: TranscribedNLP, w0: np.ndarray, options: SolverOptions, progress, progress_every: int,
           lam_g0, lam_x0, switchable: bool = False, checkpoint=None, slowdown: float | None = None,
           stall: StallWatch | None = None) -> SolveResult:
    """One IPOPT run (see :func:`solve_nlp`); ``switchable``: SIGUSR1 ends it (``switched``);
    ``slowdown``: the run ends when its iterations slow down that much (``slowed``, see
    :func:`iteration_slowdown`); ``stall``: the run ends when that watch, which the solve's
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
    cb.slowdown = slowdown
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
    cb.t0, cb.cpu0 = t0, time.process_time()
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
                       slowed=0.0 if interrupted else float(cb.slowed),
                       stalled=None if interrupted else cb.stalled)
