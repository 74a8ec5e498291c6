"""Solving one guess of a prepared run, and the record of a solve.

:func:`solve_guess` solves guess ``index`` of a :class:`~predgait.study.prepare.PreparedRun`:
first through the coarser meshes of ``solver.mesh_continuation`` (:func:`coarse_runs`, each
stage's solution resampled onto the next mesh), or, for a guess that is a saved solver state
(:class:`~predgait.solve.state.WarmStart`), continuing that solve; with an output folder the final mesh's
solve is checkpointed there. :func:`guess_outcome` is the JSON-able record of one solve.
The same code solves the guesses one after the other (:func:`predgait.study.simulate.run_scenario`)
and each in a process of its own (:mod:`predgait.study.multistart`).
"""
from __future__ import annotations

import sys
from dataclasses import replace
from typing import Callable

from ..errors import ConfigError
from ..solve.ipopt import SolveResult, phase_record, print_progress, shifted_progress, solve_nlp
from ..solve.state import Checkpoint, WarmStart, nlp_fingerprint, resume_options, state_file
from .prepare import prepare

__all__ = ["solve_guess", "coarse_runs", "check_continuation", "guess_outcome"]

PROGRESS_EVERY = 10  # IPOPT iterations between progress lines

#: iterations between the entries of a solve's ``trace`` (:func:`guess_outcome`)
TRACE_EVERY = 10


def guess_outcome(label: str, res: SolveResult) -> dict:
    """JSON-able record of one solve: status, success, objective (–), iterations, wall time (s),
    max constraint violation (physical residual units), and ``trace``: [iteration, objective,
    constraint violation] at every :data:`TRACE_EVERY`-th iteration of this run and at its last
    (full precision: two runs of one scenario can be compared iterate by iterate)."""
    hist = res.history or []
    trace = [[int(h["iteration"]), float(h["objective"]), float(h["infeasibility"])] for i, h in enumerate(hist)
             if h["iteration"] % TRACE_EVERY == 0 or i == len(hist) - 1]
    return {"guess": label, "status": res.status, "success": bool(res.success), "objective": float(res.objective),
            "iterations": int(res.iterations), "wall_time_s": float(res.wall_time_s),
            "max_infeasibility": float(res.max_infeasibility),
            **({"phases": list(res.phases)} if res.phases else {}), "trace": trace}


def _progress_fn(label: str, progress) -> Callable[[dict], None] | None:
    if not progress:
        return None
    if callable(progress):
        return lambda rec: progress({**rec, "guess": label})

    def show(rec):
        sys.stderr.write(f"[{label}]")
        print_progress(rec, sys.stderr)
    return show


def _resume(label, nlp, ws: WarmStart, opts, progress, checkpoint) -> SolveResult:
    """Continue the solve that left ``ws``; iterations, wall time and phases are the totals
    over the earlier run(s) and this one."""
    ropts = resume_options(opts, ws)
    if progress:
        sys.stderr.write(f"[{label}] resuming {ws.source} after {ws.iterations} iterations ({ws.status}), "
                         f"{ropts.hessian_approximation} Hessian, warm start\n")
    ck = None if checkpoint is None else checkpoint.phase(ws.iterations, ws.wall_time_s, ropts.hessian_approximation)
    res = _solve_logged(label, nlp, ws.w, ropts, progress, ws.lam_g, ws.lam_x, ck, offset=ws.iterations)
    phases = [ws.phase()] + (res.phases or [phase_record(ropts.hessian_approximation, res)])
    return replace(res, iterations=ws.iterations + res.iterations, wall_time_s=ws.wall_time_s + res.wall_time_s,
                   phases=phases)


def _solve_from(label, nlp, overrides, tf, opts, coarse, progress, checkpoint=None) -> tuple[SolveResult, list[dict]]:
    """Solve ``nlp`` from one guess, first through the ``coarse`` stages ((N, nlp, (label,
    overrides, tf)) per coarser mesh, increasing). Returns the final SolveResult, its iterations
    and wall time the totals over the stages, and the per-stage outcomes (empty without stages).
    A :class:`~predgait.solve.state.WarmStart` guess continues on the problem's mesh (no stages)."""
    if isinstance(overrides, WarmStart):
        return _resume(label, nlp, overrides, opts, progress, checkpoint), []
    stages: list[dict] = []
    prev = None
    for m, cnlp, (_, c_over, c_tf) in coarse:
        if prev is not None and prev[1].interrupted:
            break
        if prev is not None:
            c_over, c_tf = prev[0].resampled(prev[1].w, m)
        res = _solve_logged(f"{label}@N{m}", cnlp, cnlp.initial_guess(c_over, tf=c_tf), opts, progress)
        stages.append({"mesh_intervals": m, **guess_outcome(label, res)})
        prev = (cnlp, res)
    if prev is not None:
        overrides, tf = prev[0].resampled(prev[1].w, nlp.layout.N)
        if prev[1].interrupted:   # stopped in a coarse stage: its iterate, on this mesh, is the partial result
            w = nlp.initial_guess(overrides, tf=tf)
            return _totals(replace(prev[1], w=w, lam_g=None, lam_x=None,
                                   max_infeasibility=_infeasibility(nlp, w)), stages), stages
    res = _solve_logged(label if not stages else f"{label}@N{nlp.layout.N}", nlp,
                        nlp.initial_guess(overrides, tf=tf), opts, progress, checkpoint=checkpoint)
    if not stages:
        return res, stages
    stages.append({"mesh_intervals": nlp.layout.N, **guess_outcome(label, res)})
    return _totals(res, stages), stages


def _totals(res: SolveResult, stages: list[dict]) -> SolveResult:
    """``res`` with the iterations and wall time summed over the continuation ``stages``."""
    return replace(res, iterations=sum(s["iterations"] for s in stages),
                   wall_time_s=sum(s["wall_time_s"] for s in stages))


def _infeasibility(nlp, w) -> float:
    v = nlp.constraint_violation(w)
    return max(v.values()) if v else 0.0


def _solve_logged(label: str, nlp, w0, opts, progress, lam_g0=None, lam_x0=None, checkpoint=None,
                  offset: int = 0) -> SolveResult:
    show = shifted_progress(_progress_fn(label, progress), offset)
    res = solve_nlp(nlp, w0, opts, progress=show, progress_every=PROGRESS_EVERY, lam_g0=lam_g0, lam_x0=lam_x0,
                    checkpoint=checkpoint)
    if progress:
        sys.stderr.write(f"[{label}] {res.status} after {res.iterations} iterations, objective "
                         f"{res.objective:.6g}, infeasibility {res.max_infeasibility:.2e}, "
                         f"{res.wall_time_s:.1f} s\n")
    return res


def coarse_runs(scenario, run) -> list:
    """(N, PreparedRun) of each coarse mesh of ``solver.mesh_continuation`` (validated against
    the problem's mesh)."""
    check_continuation(scenario, run)
    return [(m, prepare(scenario.with_mesh(m))) for m in run.solver.mesh_continuation]


def check_continuation(scenario, run) -> None:
    """ConfigError unless every coarse mesh of ``solver.mesh_continuation`` has fewer intervals
    than the problem's."""
    N = run.nlp.layout.N
    if any(m >= N for m in run.solver.mesh_continuation):
        raise ConfigError("solver.mesh_continuation", f"every coarse mesh must have fewer than the problem's "
                          f"{N} intervals, got {list(run.solver.mesh_continuation)}", scenario.file)


def solve_guess(run, coarse: list, index: int, progress, out_dir=None) -> tuple[str, SolveResult, list[dict]]:
    """Solve guess ``index`` of the prepared ``run`` (through the ``coarse`` stages of
    :func:`coarse_runs`): (label, result, per-stage outcomes). With ``out_dir`` the solver
    state is checkpointed there every ``solver.checkpoint_every_s`` s of the final mesh's solve
    (``solver_states/<label>.npz``, resumable with ``{resume = out_dir, guess = label}``)."""
    label, overrides, tf = run.guesses[index]
    every = run.solver.checkpoint_every_s
    ck = None if out_dir is None or every is None else Checkpoint(state_file(out_dir, label),
                                                                  nlp_fingerprint(run.nlp), float(every))
    res, st = _solve_from(label, run.nlp, overrides, tf, run.solver,
                          [(m, r.nlp, r.guesses[index]) for m, r in coarse], progress, ck)
    return label, res, st
