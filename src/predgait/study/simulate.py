"""Run one scenario: build and transcribe the problem once, solve from every guess, keep the best.

The model-specific part (problem, guesses, report data) is :func:`predgait.study.prepare.prepare`;
everything here is the same for the CP child and for gait2d models.

:func:`run_scenario` is what ``predgait simulate`` calls. Multi-start follows the reference
("best optimal cost among guesses", spec §1.2): every guess of the scenario is solved with the
same NLP; the converged solve with the lowest objective is written with
:func:`predgait.analysis.report.write_results`, together with each guess's outcome. When no
guess converges, the best partial result (lowest constraint violation, then objective) is
still written, with its IPOPT status, and :class:`~predgait.errors.SolverError` is raised.
"""
from __future__ import annotations

import sys
import time
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import Callable

import numpy as np

from ..data.motion import atomic_write_text
from ..data.subject import SubjectFiles
from ..errors import ConfigError, DataError, SolverError
from ..problem.cp_child import data_guess, solution_guess
from ..problem.nlp import TranscribedNLP
from ..problem.transcribed import COLLOCATION, interp_rows, resample_mesh
from ..problem.ocp import PARAMETER, STATE
from ..scenario import TRAJECTORIES_FILE, GuessSpec
from ..solve.ipopt import SolveResult, phase_record, print_progress, shifted_progress, solve_nlp
from ..solve.state import STATE_DIR, Checkpoint, WarmStart, interrupted_state, load_state, nlp_fingerprint, \
    resume_options, save_state, state_file
from .multistart import parallel_allowed, solve_guesses

__all__ = ["run_scenario", "build_guess", "previous_guess", "resume_file", "continue_saved", "guess_outcome",
           "coarse_runs", "solve_guess"]

PROGRESS_EVERY = 10  # IPOPT iterations between progress lines
KINEMATICS_FILE = "kinematics.mot"   # a result folder's kinematics from right heel strike (analysis.report)


def previous_guess(folder, nlp: TranscribedNLP) -> tuple[dict[str, np.ndarray], float]:
    """Guess from an earlier result's ``trajectories.nc`` (spec §1.11 IG = 3, but every variable,
    not only the kinematics): each NLP state and control block the file holds, resampled in
    normalized time t/tf to this mesh, static parameters (synergy weights) when their sizes match,
    and the final time tf (s).

    Blocks the file lacks keep their default guesses; a block whose labels the file does not all
    hold raises DataError (the result is of another model).
    """
    import json

    from ..analysis.trajectory import read_netcdf

    path = Path(folder) / TRAJECTORIES_FILE
    if not path.is_file():
        raise DataError(path, "previous result has no trajectories file")
    try:
        traj = read_netcdf(path)
    except (OSError, ValueError, KeyError) as e:
        raise DataError(path, f"cannot read the previous result: {e}") from None
    N = nlp.layout.N
    params = json.loads(traj.attrs.get("parameters", "{}")) if isinstance(traj.attrs.get("parameters"), str) else {}
    out: dict[str, np.ndarray] = {}
    col: dict[str, np.ndarray] = {}
    for name, var in nlp.layout.blocks.items():
        if var.kind == PARAMETER:
            vals = np.asarray(params.get(name, []), dtype=float).reshape(-1)
            if vals.size == var.size:
                out[name] = vals
            continue
        if name not in traj.quantities:
            continue
        qn = traj.quantities[name]
        labels = traj.labels.get(qn.dim, ())
        missing = [lab for lab in var.labels if lab not in labels]
        if missing:
            raise DataError(path, f"lacks labels {missing[:5]} of the problem", field=name)
        cols = [labels.index(lab) for lab in var.labels]
        vals = np.asarray(qn.values, dtype=float).reshape(traj.n, -1)[:, cols]
        if var.kind == STATE and qn.end is not None:
            vals = np.vstack([vals, np.asarray(qn.end, dtype=float).reshape(-1)[cols]])
            out[name] = resample_mesh(vals, traj.n, N, with_end=True)
            if name not in nlp.layout.chains:   # collocation points: linear between the samples
                t_to = nlp.collocation_times(N)
                col[name] = interp_rows(t_to, np.arange(traj.n + 1) / traj.n, vals.T)
        else:
            out[name] = resample_mesh(vals, traj.n, N, with_end=False)
            if var.kind == STATE:
                out[name] = np.hstack([out[name], out[name][:, -1:]])
    if not any(n in out for n, v in nlp.layout.blocks.items() if v.kind != PARAMETER):
        raise DataError(path, f"holds none of the problem's variables {list(nlp.layout.blocks)}")
    if col:
        out[COLLOCATION] = col
    return out, float(traj.tf)


def resume_file(spec: GuessSpec) -> Path:
    """The solver-state file a ``{resume = folder, guess = label}`` guess continues: that
    guess's state in the folder; without ``guess``, the folder's selected guess (its
    ``summary.json``), else its only state. Raises DataError naming the folder otherwise."""
    import json

    from ..analysis.folders import staging_folder

    folder = Path(spec.path)
    if spec.guess:   # the staging folder's state first (a later, unfinished run), as continue_saved does
        staged = state_file(staging_folder(folder), spec.guess)
        return staged if staged.is_file() else state_file(folder, spec.guess)
    if not (folder / "summary.json").is_file() and staging_folder(folder).is_dir():
        folder = staging_folder(folder)   # the run into that folder did not converge: its files are there
    summary = folder / "summary.json"
    if summary.is_file():
        try:
            label = json.loads(summary.read_text(encoding="utf-8")).get("scenario", {}).get("selected_guess")
        except (OSError, ValueError) as e:
            raise DataError(summary, f"cannot read it: {e}") from None
        if label:
            return state_file(folder, label)
    found = sorted(f for f in (folder / STATE_DIR).glob("*.npz") if ".tmp." not in f.name)
    if len(found) == 1:
        return found[0]
    raise DataError(folder / STATE_DIR, f"name the guess to resume (guess = \"label\"); states found: "
                                        f"{[f.stem for f in found]}")


def _of_other_scenario(folder: Path, fingerprint: str | None) -> bool:
    """True when ``folder``'s study record or attempt mark names another scenario fingerprint."""
    import json

    if fingerprint is None:
        return False
    for name in ("attempt.json", "run.json"):
        try:
            fp = json.loads((folder / name).read_text(encoding="utf-8")).get("fingerprint")
        except (OSError, ValueError, AttributeError):
            continue
        if fp is not None:
            return fp != fingerprint
    return False


def continue_saved(scenario, folder, limits: bool = False, fingerprint: str | None = None):
    """``scenario`` with each guess whose interrupted solve left a state in the result folder
    ``folder`` (``solver_states/<label>.npz``: a checkpoint, a signal stop, or converged) set
    to continue from it (:attr:`GuessSpec.state`); the others start over. What a rerun of an
    interrupted study run, or ``predgait simulate --resume``, does; the latter passes
    ``limits`` to continue solves stopped by their iteration or time limit as well. With a study
    run's ``fingerprint``, states of a folder marked with another scenario's are never continued. A gait2d
    scenario (whose guesses are generated, not :class:`GuessSpec`) is returned as it is: its
    solves are short."""
    if not all(isinstance(g, GuessSpec) for g in scenario.guesses):
        return scenario
    from ..analysis.folders import staging_folder

    folders = [f for f in (staging_folder(folder), Path(folder)) if not _of_other_scenario(f, fingerprint)]
    guesses = []
    for g in scenario.guesses:   # the staging folder of a run that did not finish first, then the result
        f = next((f for f in (state_file(d, g.label) for d in folders)
                  if g.kind != "resume" and interrupted_state(f, limits)), None)
        guesses.append(replace(g, state=f) if f is not None else g)
    return replace(scenario, guesses=tuple(guesses))


def build_guess(spec: GuessSpec, files: SubjectFiles, gp, nlp: TranscribedNLP) -> tuple[dict | WarmStart,
                                                                                         float | None]:
    """(block overrides, tf or None) for one guess of the scenario; for a resume guess
    (:class:`~predgait.solve.state.WarmStart`, None)."""
    N = nlp.layout.N
    if spec.state is not None:
        try:
            return load_state(spec.state, nlp), None
        except DataError as e:
            sys.stderr.write(f"[{spec.label}] not continuing the saved solve ({e}); starting over\n")
    if spec.kind in ("td", "cp"):
        return data_guess(files, gp.system, spec.kind, N), None
    if spec.kind == "previous" and spec.warm == "kinematics":
        return solution_guess(gp.system, Path(spec.path) / KINEMATICS_FILE, N), None
    if spec.kind == "previous":
        return previous_guess(spec.path, nlp)
    if spec.kind == "run":
        raise ConfigError("guesses", f"guess {{run = {spec.run!r}}} names a study run: it works only in a study")
    if spec.kind == "resume":
        return load_state(resume_file(spec), nlp), None
    raise ConfigError("guesses", f"unknown guess kind {spec.kind!r}")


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


def _best(results: list[tuple[str, SolveResult]]) -> int:
    conv = [i for i, (_, r) in enumerate(results) if r.success]
    if conv:
        return min(conv, key=lambda i: results[i][1].objective)
    return min(range(len(results)), key=lambda i: (results[i][1].max_infeasibility, results[i][1].objective))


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
    from .prepare import prepare

    _check_continuation(scenario, run)
    return [(m, prepare(scenario.with_mesh(m))) for m in run.solver.mesh_continuation]


def _check_continuation(scenario, run) -> None:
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


def write_viewer_page(folder, scenario) -> None:
    """The results folder's ``viewer.html`` (:mod:`predgait.study.viewer`); a failure to draw it
    is reported on stderr, never fatal: the result is already written."""
    try:
        from .prepare import viewer_model
        from ..analysis.viewer import write_viewer
        from .viewer import VIEWER_FILE

        write_viewer([folder], [viewer_model(scenario)], Path(folder) / VIEWER_FILE, title=f"predgait: {scenario.name}")
    except Exception as e:  # noqa: BLE001 - reported, the result is safe
        sys.stderr.write(f"{Path(folder) / 'viewer.html'} not written: {type(e).__name__}: {e}\n")


def write_report_page(folder, spec=None) -> None:
    """The results folder's ``report.html`` (:func:`predgait.study.report.write_run_html`); a
    failure to draw it is reported on stderr, never fatal: the result is already written."""
    try:
        from .report import write_run_html

        write_run_html(folder, spec)
    except Exception as e:  # noqa: BLE001 - reported, the result is safe
        sys.stderr.write(f"{Path(folder) / 'report.html'} not written: {type(e).__name__}: {e}\n")


def run_scenario(scenario, out_dir, progress: bool | Callable[[dict], None] = True, overwrite: bool = False) -> dict:
    """Solve ``scenario`` (a :class:`~predgait.scenario.Scenario` or a
    :class:`~predgait.scenario_gait2d.Gait2DScenario`) from each of its guesses and write the
    best result to ``out_dir``.

    ``progress``: True prints IPOPT progress lines (iteration, objective, infeasibility,
    elapsed s) on stderr every few iterations; a callable receives each record (with its
    ``guess`` label); False is silent. Returns the summary dict of ``write_results`` (its
    ``guesses`` entry lists every guess's outcome). With ``solver.guess_workers`` > 1 the
    guesses are solved in parallel processes (:mod:`predgait.study.multistart`), except inside
    a daemonic process or with a callable ``progress``. Raises DataError for missing data files
    (before any work), SolverError(status) after writing when no guess converged.

    The run works in ``<out_dir>.partial`` (:mod:`predgait.analysis.folders`); a converged
    result is then moved into place as ``out_dir``, a failed one stays ``<out_dir>.partial``.
    ``out_dir`` holding a result is refused (ConfigError, before any work) unless ``overwrite``
    or a guess continues a saved solve; the earlier result stays until the new one converged.
    Everything the run writes lies inside ``<out_dir>.partial`` (:mod:`predgait.study.outputs`);
    a write that fails (a full disk) is a DataError naming the file, the earlier result untouched.
    """
    from ..analysis.folders import move_into_place, preflight_output
    from .outputs import check_staging, run_targets
    from .prepare import prepare

    final = Path(out_dir)
    continuing = any(getattr(g, "state", None) is not None for g in getattr(scenario, "guesses", ()))
    check_staging(final)
    out_dir = preflight_output(final, overwrite, continuing)
    solving = run_targets(scenario, out_dir)   # what the run writes, inside out_dir
    run = prepare(solving)
    nlp, opts = run.nlp, run.solver
    if progress:
        sys.stderr.write(f"{run.name}: {nlp.n_variables} variables, {nlp.n_constraints} constraints, "
                         f"built in {run.build_s:.1f} s; {len(run.guesses)} guess(es)\n")
    _check_continuation(scenario, run)
    if opts.mesh_continuation and progress:
        sys.stderr.write(f"mesh continuation: N = {', '.join(map(str, opts.mesh_continuation))}, then "
                         f"{nlp.layout.N}\n")
    workers = min(int(opts.guess_workers), len(run.guesses))
    if workers > 1 and parallel_allowed() and not callable(progress):
        if progress:
            sys.stderr.write(f"solving {len(run.guesses)} guesses in {workers} processes\n")
        solved = solve_guesses(solving, len(run.guesses), workers, bool(progress), out_dir)
    else:
        coarse = coarse_runs(solving, run)
        solved = []
        for i in range(len(run.guesses)):
            solved.append(solve_guess(run, coarse, i, progress, out_dir))
            if solved[-1][1].interrupted:   # SIGINT/SIGTERM: write what there is, try no further guess
                break
    with _writing(out_dir, final):
        summary, best_label, best = _write_run(scenario, run, solved, out_dir)
    if not best.success:   # the partial result's report says what it is; no viewer for it
        write_report_page(out_dir, run.report)
        tried = ", ".join(f"{o['guess']}: {o['status']}" for o in summary["guesses"])
        kept = f"; {final} keeps the earlier result" if (final / "summary.json").is_file() else ""
        raise SolverError(best.status, f"no guess converged ({tried}); best partial result ({best_label}) "
                                       f"written to {out_dir}{kept}")
    move_into_place(out_dir, final)
    write_viewer_page(final, scenario)
    write_report_page(final, run.report)
    return summary


@contextmanager
def _writing(stage: Path, final: Path):
    """Writing a run's files into ``stage``: an OS error (a full disk, a file-size limit) becomes a
    DataError naming the file (else ``stage``); ``stage`` stays partial and ``final`` untouched."""
    try:
        yield
    except OSError as e:
        kept = f"; {final} keeps the earlier result" if (final / "summary.json").is_file() else ""
        reason = " ".join(str(e.strerror or e).split())
        raise DataError(e.filename or stage, f"cannot write the result ({reason}); the run's files stay in "
                                             f"{stage}, marked partial{kept}") from None


def _write_run(scenario, run, solved, out_dir: Path) -> tuple[dict, str, SolveResult]:
    """Write the solver states of every guess, ``scenario.toml`` and the best guess's result
    (:func:`~predgait.analysis.report.write_results`, ``summary.json`` last) into ``out_dir``;
    returns (summary, the best guess's label, its result)."""
    from ..analysis.report import write_results

    nlp, opts = run.nlp, run.solver
    results = [(label, res) for label, res, _ in solved]
    (out_dir / "summary.json").unlink(missing_ok=True)   # an earlier attempt's, never beside this one's files
    fp = nlp_fingerprint(nlp)   # once: it evaluates the NLP (0.6 s at N = 150)
    for label, res in results:   # first, so that a failure below loses no solve
        if len(res.w) == nlp.n_variables:
            save_state(state_file(out_dir, label), nlp, res, opts.hessian_approximation, fp)
    atomic_write_text(out_dir / "scenario.toml", scenario.to_toml())
    stages = [st for _, _, st in solved]
    outcomes = [guess_outcome(lab, r) for lab, r in results]
    for o, st in zip(outcomes, stages):
        if st:
            o["stages"] = st
    ib = _best(results)
    best_label, best = results[ib]
    for i, o in enumerate(outcomes):
        o["selected"] = i == ib
    extra = {**scenario.to_dict(), "file": None if scenario.file is None else str(scenario.file),
             "overrides": list(scenario.overrides), "selected_guess": best_label, "converged": bool(best.success),
             "build_time_s": run.build_s}
    analysis = getattr(scenario, "analysis", None)
    summary = write_results(out_dir, run.gp, nlp, best, guesses=outcomes, extra=extra, report=run.report,
                            right_heel_strike_n=getattr(analysis, "right_heel_strike_threshold", None))
    return summary, best_label, best
