"""IPOPT options of a solve: :class:`SolverOptions` (validated), the L-BFGS-phase settings,
the warm start of a continued run, and the check of extra IPOPT options against IPOPT itself.
Used by :mod:`predgait.solve.ipopt`, which runs the solves."""
from __future__ import annotations

import sys
from contextlib import contextmanager
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..errors import ConfigError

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
