"""Run one scenario: build and transcribe the problem once, solve from every guess, keep the best.

:func:`run_scenario` is what ``predgait simulate`` calls. Multi-start follows the reference
("best optimal cost among guesses", spec §1.2): every guess of the scenario is solved with the
same NLP; the converged solve with the lowest objective is written with
:func:`predgait.analysis.report.write_results`, together with each guess's outcome. When no
guess converges, the best partial result (lowest constraint violation, then objective) is
still written, with its IPOPT status, and :class:`~predgait.errors.SolverError` is raised.
"""
from __future__ import annotations

import os
import sys
import time
from pathlib import Path
from typing import Callable

import numpy as np

from ..data.subject import SubjectFiles
from ..errors import ConfigError, DataError, SolverError
from ..physics.contact import ContactParameters
from ..problem.cp_child import cp_child_problem, data_guess
from ..problem.nlp import TranscribedNLP, transcribe
from ..problem.ocp import PARAMETER, STATE
from ..scenario import TRAJECTORIES_FILE, GuessSpec, Scenario
from ..solve.ipopt import SolveResult, print_progress, solve_nlp

__all__ = ["run_scenario", "build_guess", "previous_guess", "guess_outcome"]

PROGRESS_EVERY = 10  # IPOPT iterations between progress lines


def _resample(arr: np.ndarray, n: int) -> np.ndarray:
    """Rows of ``arr`` (labels × m samples, uniform in normalized time) linearly resampled to n."""
    arr = np.asarray(arr, dtype=float)
    if arr.shape[1] == n:
        return arr
    x0 = np.linspace(0.0, 1.0, arr.shape[1])
    x1 = np.linspace(0.0, 1.0, n)
    return np.vstack([np.interp(x1, x0, row) for row in arr])


def previous_guess(folder, nlp: TranscribedNLP) -> tuple[dict[str, np.ndarray], float | None]:
    """Guess from an earlier result's ``trajectories.nc``: every NLP block the file holds (a
    variable named as the block, one label dimension matching the block's labels and one time
    dimension), resampled in normalized time to the mesh (states N+1, controls N samples), and
    the final time ``tf`` (s) when the file records it.

    Blocks the file lacks keep their default guesses; labels the block has but the file lacks
    raise DataError (the result is of another model).
    """
    import xarray as xr

    path = Path(folder) / TRAJECTORIES_FILE
    if not path.is_file():
        raise DataError(path, "previous result has no trajectories file")
    N = nlp.layout.N
    out: dict[str, np.ndarray] = {}
    with xr.open_dataset(path) as ds:
        for name, var in nlp.layout.blocks.items():
            if name not in ds.data_vars:
                continue
            da = ds[name]
            label_dims = [d for d in da.dims if d in da.coords and da.coords[d].dtype.kind in "OUS"]
            if var.kind == PARAMETER:
                vals = np.asarray(da.values, dtype=float).reshape(-1)
                if vals.size != var.size:
                    raise DataError(path, f"holds {vals.size} values, the problem {var.size}", field=name)
                out[name] = vals
                continue
            if len(label_dims) != 1 or da.ndim != 2:
                raise DataError(path, f"expected dims (labels, time), got {da.dims}", field=name)
            ld = label_dims[0]
            labels = [str(x) for x in da.coords[ld].values]
            missing = [lab for lab in var.labels if lab not in labels]
            if missing:
                raise DataError(path, f"lacks labels {missing[:5]} of the problem", field=name)
            da = da.transpose(ld, ...)
            arr = np.asarray(da.values, dtype=float)[[labels.index(lab) for lab in var.labels]]
            out[name] = _resample(arr, N + 1 if var.kind == STATE else N)
        tf = None
        if "tf" in ds.data_vars:
            tf = float(np.asarray(ds["tf"].values).reshape(-1)[0])
        elif "tf" in ds.attrs:
            tf = float(ds.attrs["tf"])
    if not out:
        raise DataError(path, f"holds none of the problem's variables {list(nlp.layout.blocks)}")
    return out, tf


def build_guess(spec: GuessSpec, files: SubjectFiles, gp, nlp: TranscribedNLP) -> tuple[dict, float | None]:
    """(block overrides, tf or None) for one guess of the scenario."""
    N = nlp.layout.N
    if spec.kind in ("td", "cp"):
        return data_guess(files, gp.system, spec.kind, N), None
    if spec.kind == "previous":
        return previous_guess(spec.path, nlp)
    raise ConfigError("guesses", f"unknown guess kind {spec.kind!r}")


def guess_outcome(label: str, res: SolveResult) -> dict:
    """JSON-able record of one solve: status, success, objective (–), iterations, wall time (s),
    max constraint violation (physical residual units)."""
    return {"guess": label, "status": res.status, "success": bool(res.success), "objective": float(res.objective),
            "iterations": int(res.iterations), "wall_time_s": float(res.wall_time_s),
            "max_infeasibility": float(res.max_infeasibility)}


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


def _write_text_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def run_scenario(scenario: Scenario, out_dir, progress: bool | Callable[[dict], None] = True) -> dict:
    """Solve ``scenario`` from each of its guesses and write the best result to ``out_dir``.

    ``progress``: True prints IPOPT progress lines (iteration, objective, infeasibility,
    elapsed s) on stderr every few iterations; a callable receives each record (with its
    ``guess`` label); False is silent. Returns the summary dict of ``write_results`` (its
    ``guesses`` entry lists every guess's outcome). Raises DataError for missing data files
    (before any work), SolverError(status) after writing when no guess converged.
    """
    from ..analysis.report import write_results

    out_dir = Path(out_dir)
    files = SubjectFiles.locate(scenario.data_root).check()
    if scenario.model.kind != "cp_child":
        raise ConfigError("model.kind", f"unsupported model kind {scenario.model.kind!r}", scenario.file)
    t0 = time.perf_counter()
    contact = ContactParameters(friction_law=scenario.model.contact_friction)
    gp = cp_child_problem(files, scenario.problem, scenario.model.muscle_parameters, contact)
    opts = scenario.solver
    nlp = transcribe(gp.ocp, scenario.problem.mesh_intervals, degree=scenario.problem.collocation_degree,
                     parallelization=opts.parallelization, n_threads=opts.n_threads)
    build_s = time.perf_counter() - t0
    guesses = [(g.label, *build_guess(g, files, gp, nlp)) for g in scenario.guesses]
    if progress:
        sys.stderr.write(f"{scenario.name}: {nlp.n_variables} variables, {nlp.n_constraints} constraints, "
                         f"built in {build_s:.1f} s; {len(guesses)} guess(es)\n")
    results: list[tuple[str, SolveResult]] = []
    for label, overrides, tf in guesses:
        w0 = nlp.initial_guess(overrides, tf=tf)
        res = solve_nlp(nlp, w0, opts, progress=_progress_fn(label, progress), progress_every=PROGRESS_EVERY)
        results.append((label, res))
        if progress:
            sys.stderr.write(f"[{label}] {res.status} after {res.iterations} iterations, objective "
                             f"{res.objective:.6g}, infeasibility {res.max_infeasibility:.2e}, "
                             f"{res.wall_time_s:.1f} s\n")
    outcomes = [guess_outcome(lab, r) for lab, r in results]
    ib = _best(results)
    best_label, best = results[ib]
    for i, o in enumerate(outcomes):
        o["selected"] = i == ib
    extra = {"scenario": scenario.to_dict(), "scenario_file": None if scenario.file is None else str(scenario.file),
             "overrides": list(scenario.overrides), "selected_guess": best_label, "converged": bool(best.success),
             "build_time_s": build_s, "n_variables": nlp.n_variables, "n_constraints": nlp.n_constraints}
    summary = write_results(out_dir, gp, nlp, best, guesses=outcomes, files=files, extra=extra)
    _write_text_atomic(out_dir / "scenario.toml", scenario.to_toml())
    if not best.success:
        tried = ", ".join(f"{o['guess']}: {o['status']}" for o in outcomes)
        raise SolverError(best.status, f"no guess converged ({tried}); best partial result ({best_label}) "
                                       f"written to {out_dir}")
    return summary
