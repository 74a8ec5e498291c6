"""Run one scenario: build and transcribe the problem once, solve from every guess, keep the best.

The model-specific part (problem, guesses, report data) is :func:`predgait.study.prepare.prepare`;
the solve of one guess is :func:`predgait.study.solving.solve_guess` (in parallel processes,
:mod:`predgait.study.multistart`); everything here is the same for the CP child and for gait2d
models. :func:`continue_saved` sets a scenario's guesses to continue the solves an interrupted
run left in its result folder.

:func:`run_scenario` is what ``predgait simulate`` calls. Multi-start follows the reference
("best optimal cost among guesses"; docs/formulation.md, "Cases"): every guess of the scenario is
solved with the same NLP; the converged solve with the lowest objective is written with
:func:`predgait.analysis.report.write_results`, together with each guess's outcome. When no
guess converges, the best partial result (lowest constraint violation, then objective) is
still written, with its IPOPT status, and :class:`~predgait.errors.SolverError` is raised.
"""
from __future__ import annotations

import sys
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import Callable

from ..data.motion import atomic_write_text
from ..errors import DataError, SolverError
from ..solve.ipopt import SolveResult
from ..solve.state import interrupted_state, nlp_fingerprint, save_state, state_file
from .multistart import parallel_allowed, solve_guesses
from .solving import check_continuation, coarse_runs, guess_outcome, solve_guess

__all__ = ["run_scenario", "continue_saved"]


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
    run's ``fingerprint``, states of a folder marked with another scenario's are never continued."""
    from ..analysis.folders import staging_folder

    folders = [f for f in (staging_folder(folder), Path(folder)) if not _of_other_scenario(f, fingerprint)]
    guesses = []
    for g in scenario.guesses:   # the staging folder of a run that did not finish first, then the result
        f = next((f for f in (state_file(d, g.label) for d in folders)
                  if g.kind != "resume" and interrupted_state(f, limits)), None)
        guesses.append(replace(g, state=f) if f is not None else g)
    return replace(scenario, guesses=tuple(guesses))


def _best(results: list[tuple[str, SolveResult]]) -> int:
    conv = [i for i, (_, r) in enumerate(results) if r.success]
    if conv:
        return min(conv, key=lambda i: results[i][1].objective)
    return min(range(len(results)), key=lambda i: (results[i][1].max_infeasibility, results[i][1].objective))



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
    """Solve ``scenario`` (an :class:`~predgait.scenario_osim.OsimScenario`) from each of its
    guesses and write the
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
    continuing = any(getattr(g, "state", None) is not None for g in getattr(scenario, "guesses", ())) or \
        bool(getattr(scenario, "states", ()))
    check_staging(final)
    out_dir = preflight_output(final, overwrite, continuing)
    solving = run_targets(scenario, out_dir)   # what the run writes, inside out_dir
    run = prepare(solving)
    nlp, opts = run.nlp, run.solver
    if progress:
        sys.stderr.write(f"{run.name}: {nlp.n_variables} variables, {nlp.n_constraints} constraints, "
                         f"built in {run.build_s:.1f} s; {len(run.guesses)} guess(es)\n")
    check_continuation(scenario, run)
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
    summary = write_results(out_dir, run.gp, nlp, best, guesses=outcomes, extra=extra, report=run.report,
                            right_heel_strike_n=scenario.right_heel_strike_threshold)
    return summary, best_label, best
