"""The solver state of a solve, saved beside its result so that a later run can resume it.

A stopped solve (SIGINT/SIGTERM, the wall-time cap, an iteration limit) or a converged one leaves
its last iterate ``w`` together with IPOPT's constraint and bound multipliers. Resuming from the
primal trajectories alone (``{previous = ...}``) restarts the interior point from scratch (μ
reset, iterate pushed off its bounds) and loses most of the work; with the multipliers IPOPT
warm-starts (``warm_start_init_point``) where the earlier run stopped.

The state is only meaningful for the very same NLP (same mesh, variables, scaling, bounds and
constraints), so the file carries a fingerprint of the NLP and :func:`load_state` refuses a
state of another problem with a message naming the file.

File layout (``numpy.savez``, written to a temporary name and renamed): ``w``, ``lam_g``,
``lam_x`` (float64), ``fingerprint`` (str), ``iterations`` (int, the solve's total so far),
``hessian`` (str, the Hessian of the phase it stopped in), ``status`` (str), ``wall_time_s``,
``objective``, ``format`` (int, :data:`FORMAT`).
"""
from __future__ import annotations

import hashlib
import json
import os
import re
import zipfile
from dataclasses import dataclass, replace
from pathlib import Path

import casadi as ca
import numpy as np

from ..errors import DataError
from .ipopt import SUCCESS_STATUSES, WARM_START, SolverOptions

__all__ = ["WarmStart", "Checkpoint", "interrupted_state", "nlp_fingerprint", "save_state", "load_state", "resume_options", "state_file",
           "STATE_DIR"]

#: what reading a damaged .npz raises (a truncated zip, a missing entry, bad data)
UNREADABLE = (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile)
STATE_DIR = "solver_states"   # in a result folder: one <guess label>.npz per guess solved
FORMAT = 2   # 1: the fingerprint covered the NLP's structure and bounds only; 2: also its values


@dataclass(frozen=True)
class WarmStart:
    """An iterate with its multipliers: where a resumed solve starts.

    ``w``: scaled NLP variables; ``lam_g``/``lam_x``: constraint and bound multipliers;
    ``iterations``: IPOPT iterations already spent on it; ``hessian``: ``"limited-memory"`` or
    ``"exact"``, the Hessian in use when it was saved; ``source``: the file it came from."""

    w: np.ndarray
    lam_g: np.ndarray
    lam_x: np.ndarray
    iterations: int
    hessian: str
    status: str = ""
    source: str = ""
    wall_time_s: float = 0.0
    objective: float = float("nan")

    def phase(self) -> dict:
        """The earlier run as a phase record of the resumed solve (``SolveResult.phases``)."""
        return {"hessian_approximation": self.hessian, "status": self.status, "iterations": self.iterations,
                "wall_time_s": self.wall_time_s, "objective": self.objective, "resumed_from": self.source}


def nlp_fingerprint(nlp, values: bool = True) -> str:
    """SHA-256 (hex) of what makes two transcribed NLPs interchangeable for a warm start: the
    mesh, the variable blocks (names, labels, scales), the constraint blocks, the cost terms,
    every bound, and the cost terms and constraint values at a fixed point inside the bounds (10
    significant digits), which differ when a weight, a muscle parameter or the model does.
    ``values=False``: without the values (what states of format 1 carry)."""
    lay = nlp.layout
    desc = {"N": lay.N, "d": lay.d,
            "blocks": [[n, v.kind, list(v.labels), np.asarray(v.scale, dtype=float).round(12).tolist()]
                       for n, v in lay.blocks.items()],
            "constraints": [[n, s.start, s.stop] for n, s in nlp.constraint_blocks],
            "costs": list(nlp.cost_names)}
    h = hashlib.sha256(json.dumps(desc, sort_keys=True).encode())
    for a in (nlp.lbw, nlp.ubw, nlp.lbg, nlp.ubg):
        h.update(np.ascontiguousarray(np.asarray(a, dtype=np.float64)).tobytes())
    if not values:
        return h.hexdigest()
    lo, hi = np.asarray(nlp.lbw, dtype=float), np.asarray(nlp.ubw, dtype=float)
    probe = lo + (hi - lo) * (0.25 + 0.5 * ((np.arange(lo.size) * 0.6180339887498949) % 1.0))
    terms = nlp.cost_function(probe)   # per cost term: a weight shows even beside a huge term
    g = ca.Function("fingerprint", [nlp.w], [nlp.g])(probe)
    for v in (np.asarray(terms, dtype=float).reshape(-1), np.asarray(g, dtype=float).reshape(-1)):
        h.update(np.char.mod("%.9e", v).tobytes())
    return h.hexdigest()


def state_file(folder: str | os.PathLike, label: str) -> Path:
    """Where the state of guess ``label`` of the result folder ``folder`` is kept."""
    return Path(folder) / STATE_DIR / (re.sub(r"[^A-Za-z0-9_.-]", "_", label) + ".npz")


def _write(path: Path, *, fingerprint: str, w, lam_g, lam_x, iterations: int, status: str, wall_time_s: float,
           objective: float, hessian: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp.npz")
    try:
        np.savez(tmp, w=np.asarray(w, dtype=float), lam_g=np.asarray(lam_g, dtype=float),
                 lam_x=np.asarray(lam_x, dtype=float), fingerprint=np.array(fingerprint),
                 iterations=np.array(int(iterations)), status=np.array(str(status)),
                 wall_time_s=np.array(float(wall_time_s)), objective=np.array(float(objective)),
                 hessian=np.array(str(hessian)), format=np.array(FORMAT))
        os.replace(tmp, path)
    except OSError as exc:   # a full disk: no half-written state left, the error names the state
        tmp.unlink(missing_ok=True)
        if exc.errno is not None and exc.filename is None:
            raise OSError(exc.errno, exc.strerror, str(path)) from exc
        raise
    return path


@dataclass
class Checkpoint:
    """Periodic state saving from inside a running solve (IPOPT's iteration callback hands over
    the current iterate and multipliers), so that a solve killed without warning can still be
    resumed. Every ``every_s`` seconds of wall time the state goes to ``path`` with status
    ``"checkpoint"``; ``iterations``/``wall_time_s``/``hessian`` describe what came before
    the current IPOPT run (earlier phases or a resumed run) and its Hessian."""

    path: Path
    fingerprint: str
    every_s: float = 300.0
    iterations: int = 0
    wall_time_s: float = 0.0
    hessian: str = "limited-memory"
    _last: float = 0.0

    def phase(self, iterations: int, wall_time_s: float, hessian: str) -> "Checkpoint":
        """The checkpoint of a following IPOPT run, after ``iterations`` more (s ``wall_time_s``)."""
        return replace(self, iterations=self.iterations + iterations, wall_time_s=self.wall_time_s + wall_time_s,
                       hessian=hessian, _last=0.0)

    def due(self, elapsed_s: float) -> bool:
        """Whether a call at ``elapsed_s`` (s into the current IPOPT run) would save the state."""
        return elapsed_s - self._last >= self.every_s

    def __call__(self, w, lam_g, lam_x, iteration: int, elapsed_s: float, objective: float) -> None:
        if not self.due(elapsed_s):
            return
        self._last = elapsed_s
        _write(self.path, fingerprint=self.fingerprint, w=w, lam_g=lam_g, lam_x=lam_x,
               iterations=self.iterations + iteration, status="checkpoint",
               wall_time_s=self.wall_time_s + elapsed_s, objective=objective, hessian=self.hessian)


def save_state(path: str | os.PathLike, nlp, result, hessian: str, fingerprint: str | None = None) -> Path | None:
    """Write ``result``'s iterate and multipliers (a :class:`~predgait.solve.ipopt.SolveResult`)
    to ``path`` atomically; returns the path, or None when the result carries no multipliers.
    ``hessian``: the Hessian of a single-phase solve; a two-phase one's is that of its last phase.
    ``fingerprint``: ``nlp_fingerprint(nlp)`` when the caller already has it (it evaluates the NLP)."""
    if result.lam_g is None or result.lam_x is None:
        return None
    last = str(result.phases[-1]["hessian_approximation"]) if result.phases else hessian
    return _write(Path(path), fingerprint=fingerprint or nlp_fingerprint(nlp), w=result.w,
                  lam_g=result.lam_g, lam_x=result.lam_x, iterations=result.iterations, status=result.status,
                  wall_time_s=result.wall_time_s, objective=result.objective, hessian=last)


#: statuses of a saved state that mark a solve cut short (continued by a rerun); IPOPT's own
#: failures (restoration failure, ...) are not among them: a rerun starts over
INTERRUPTED = ("checkpoint", "User_Requested_Stop")
#: statuses of a solve stopped by one of its limits (iterations, wall or CPU time): continued
#: only when asked to (``predgait simulate --resume``), since a plain rerun would hit them again
LIMIT_STOPS = ("Maximum_Iterations_Exceeded", "Maximum_WallTime_Exceeded", "Maximum_CpuTime_Exceeded")


def interrupted_state(path: str | os.PathLike, limits: bool = False) -> bool:
    """True when ``path`` is a readable state of a solve that was interrupted (a checkpoint of a
    killed run, or stopped by a signal) or that converged (continuing it costs an iteration);
    with ``limits``, also of one stopped by its iteration or time limit (:data:`LIMIT_STOPS`).
    A missing file is False; a file that cannot be read raises DataError naming it."""
    if not Path(path).is_file():
        return False
    try:
        with np.load(path, allow_pickle=False) as z:
            status = str(z["status"])
    except UNREADABLE as e:
        raise DataError(path, f"cannot read the solver state ({type(e).__name__}: {e}); remove the file, or run "
                              "without --resume to start over") from None
    return status in INTERRUPTED or status in SUCCESS_STATUSES or (limits and status in LIMIT_STOPS)


def load_state(path: str | os.PathLike, nlp) -> WarmStart:
    """Read a state written by :func:`save_state` for ``nlp``. Raises DataError (naming the
    file) when it is missing, unreadable, of another NLP, or not finite."""
    path = Path(path)
    if not path.is_file():
        raise DataError(path, "no solver state (the result was written before states were saved, "
                              "or by a solve without multipliers)")
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except UNREADABLE as e:
        raise DataError(path, f"cannot read the solver state ({type(e).__name__}: {e}); remove the file, or run "
                              "without --resume to start over") from None
    missing = [k for k in ("w", "lam_g", "lam_x", "fingerprint") if k not in data]
    if missing:
        raise DataError(path, f"solver state lacks {missing}")
    if str(data["fingerprint"]) != nlp_fingerprint(nlp, values=int(data.get("format", 1)) >= 2):
        raise DataError(path, "the solver state is of another problem (mesh, variables, scaling, bounds or "
                              "constraints differ); resume only the same scenario, or use "
                              "{previous = ...} to start from its trajectories", field="fingerprint")
    w, lam_g, lam_x = (np.asarray(data[k], dtype=float).reshape(-1) for k in ("w", "lam_g", "lam_x"))
    for k, v in (("w", w), ("lam_g", lam_g), ("lam_x", lam_x)):
        if not np.all(np.isfinite(v)):
            raise DataError(path, "holds NaN or inf", field=k)
    return WarmStart(w=w, lam_g=lam_g, lam_x=lam_x, iterations=int(data.get("iterations", 0)),
                     hessian=str(data.get("hessian", "limited-memory")), status=str(data.get("status", "")),
                     source=str(path), wall_time_s=float(data.get("wall_time_s", 0.0)),
                     objective=float(data.get("objective", np.nan)))


def resume_options(options: SolverOptions, ws: WarmStart) -> SolverOptions:
    """``options`` for continuing the solve that left ``ws``: IPOPT warm-started from its
    multipliers (:data:`~predgait.solve.ipopt.WARM_START`, overridable in ``extra``), the
    iteration budget less the iterations already spent, and the Hessian the solve would now be
    using: exact when it stopped in an exact-Hessian phase or had reached
    ``exact_hessian_after``, else limited-memory with the switch that many iterations sooner."""
    extra = {**WARM_START, **options.extra}
    max_iter = max(1, options.max_iter - ws.iterations)
    k = options.exact_hessian_after
    exact = (options.hessian_approximation == "exact" or ws.hessian == "exact"
             or (k is not None and ws.iterations >= k))
    if exact:
        return replace(options, hessian_approximation="exact", exact_hessian_after=None, max_iter=max_iter,
                       extra=extra)
    return replace(options, max_iter=max_iter, extra=extra,
                   exact_hessian_after=None if k is None else k - ws.iterations)
