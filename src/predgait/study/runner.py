"""Run a study's scenarios in parallel on Dask, resumably.

Layout of a study folder ``OUT``::

    OUT/runs/<run>/          the result folder of one scenario (``predgait simulate`` layout)
    OUT/runs/<run>/run.json  the run's record, written last and atomically: its state
                             ("converged", "not_converged" or "error"), the fingerprint of
                             its effective scenario and the key numbers of its summary
    OUT/study.json           every run's record, rewritten atomically as runs finish
    OUT/study.md             the same as a table
    OUT/report.md            when the runs are done: the table, cost terms, comparison figures (OUT/figures/)

A rerun skips every run whose ``run.json`` exists with the same scenario fingerprint
(converged, or not converged unless ``retry_failed``); a run interrupted before its record
was written runs again, each of its guesses continuing from the solver state its solve left
(``OUT/runs/<run>/solver_states/``, checkpointed during the solve) rather than starting over. Each run is one Dask task in a worker process (one thread per worker);
without a scheduler address a :class:`distributed.LocalCluster` is started and closed.
"""
from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path
from typing import Callable

from ..analysis.folders import staging_folder
from ..errors import PredgaitError, SolverError
from .spec import Study, StudyRun, dependency_order, fingerprint

__all__ = ["RUN_RECORD", "run_study", "run_one"]

RUN_RECORD = "run.json"
SUMMARY_KEYS = ("status", "iterations", "wall_time_s", "all_guesses_wall_time_s", "objective", "cot_j_per_kg_m", "stride_length_m",
                "gait_cycle_s", "step_width_m", "knee_rmse_deg", "stance_knee_flexion_deg", "cost_terms",
                "speed_m_per_s", "max_constraint_violation", "warnings")


def _write_json_atomic(path: Path, data) -> None:
    _write_text(path, json.dumps(data, indent=2, default=float))


def _write_text(path: Path, text: str) -> None:
    """``text`` written atomically to ``path``; an OS error (a full disk) is a DataError naming the file."""
    from ..data.motion import atomic_write_text
    from ..errors import DataError

    try:
        atomic_write_text(path, text)
    except OSError as e:
        raise DataError(e.filename or path, f"cannot write it ({' '.join(str(e.strerror or e).split())})") from None


#: IPOPT iterations between the progress lines a worker prints (its stderr is the terminal's)
WORKER_PROGRESS_EVERY = 100


def _worker_progress(name: str):
    def show(rec: dict) -> None:
        if rec["iteration"] % WORKER_PROGRESS_EVERY == 0:
            sys.stderr.write(f"  [{name} / {rec.get('guess', '')}] iter {rec['iteration']:5d}  objective "
                             f"{rec['objective']:.6e}  infeasibility {rec['infeasibility']:.2e}  "
                             f"{rec['elapsed_s']:7.1f} s\n")
            sys.stderr.flush()
    return show


def skipped_record(run: StudyRun, fingerprint: str, dependencies: dict[str, dict]) -> dict | None:
    """The record of a run that cannot start because a run it starts from did not converge
    (state "skipped", the reason in ``message``); None when every dependency converged."""
    failed = {n: r.get("state", "pending") for n, r in dependencies.items() if r.get("state") != "converged"}
    if not failed:
        return None
    why = ", ".join(f"{n} is {st}" for n, st in failed.items())
    return {"run": run.name, "fingerprint": fingerprint, "state": "skipped",
            "message": f"not started: it starts from a run that did not converge ({why})"}


def run_one(run: StudyRun, out_dir: str, fingerprint: str, scenario=None,
            dependencies: dict[str, dict] | None = None) -> dict:
    """Solve one study run into ``out_dir`` and write its ``run.json``; returns the record.
    Runs in a Dask worker: a solver failure or any error becomes the record's state.
    ``scenario``: the validated scenario the fingerprint was computed from (loaded again from
    ``run`` when None). ``dependencies``: the records of the runs its ``{run = ...}`` guesses
    start from (their result folders are ``out_dir``'s siblings); when one did not converge
    the run is skipped (:func:`skipped_record`, nothing written)."""
    from .simulate import continue_saved, run_scenario

    import traceback

    out = Path(out_dir)
    skipped = skipped_record(run, fingerprint, dependencies or {})
    if skipped is not None:
        return skipped
    for stale in (RUN_RECORD, "summary.json"):   # an earlier attempt's record, never this one's (states kept)
        (staging_folder(out) / stale).unlink(missing_ok=True)
    rec = {"run": run.name, "scenario_file": str(run.scenario_file), "overrides": list(run.overrides),
           "fingerprint": fingerprint, "started": time.strftime("%Y-%m-%dT%H:%M:%S")}
    if run.after:
        rec["after"] = list(run.after)
    t0 = time.perf_counter()
    try:
        sc = scenario if scenario is not None else run.load()
        sc = replace(sc, guesses=tuple(g.resolved(out.parent / g.run) if getattr(g, "kind", None) == "run" else g
                                       for g in sc.guesses))
        sc = continue_saved(sc, out, fingerprint=fingerprint)   # an interrupted attempt's solves, of this scenario
        staging_folder(out).mkdir(parents=True, exist_ok=True)
        _write_json_atomic(staging_folder(out) / "attempt.json", {"fingerprint": fingerprint})
        run_scenario(sc, out, progress=_worker_progress(run.name), overwrite=True)
        rec["state"] = "converged"
    except SolverError as e:
        rec.update(state="not_converged", message=str(e))
    except PredgaitError as e:
        rec.update(state="error", message=str(e))
    except Exception as e:   # a bug, not a user error: keep the traceback in the record
        rec.update(state="error", message=f"{type(e).__name__}: {e}", traceback=traceback.format_exc())
    rec["elapsed_s"] = time.perf_counter() - t0
    where = out if rec["state"] == "converged" else staging_folder(out)   # a failed run's files stay partial
    summary = where / "summary.json"
    if summary.is_file():
        s = json.loads(summary.read_text(encoding="utf-8"))
        rec["summary"] = {k: s.get(k) for k in SUMMARY_KEYS}
    where.mkdir(parents=True, exist_ok=True)
    _write_json_atomic(where / RUN_RECORD, rec)
    return rec


def _adopted(path: Path, fingerprint: str, dependencies: list[str]) -> dict | None:
    """The record of a converged result in ``path`` that has none (the run ended between moving
    its result into place and writing its record, or the result was solved by ``predgait
    simulate``) when its ``scenario.toml`` is this run's scenario; written as ``run.json``."""
    from ..analysis.compare import load_summary
    from ..errors import PredgaitError
    from ..scenario import load_scenario

    if (path / RUN_RECORD).is_file() or not (path / "summary.json").is_file():
        return None
    try:
        s = load_summary(path)
        fp = run_fingerprint(load_scenario(path / "scenario.toml"), dependencies)
    except PredgaitError:
        return None
    if fp != fingerprint or not s.get("success"):
        return None
    rec = {"run": path.name, "fingerprint": fp, "state": "converged", "adopted": True,
           "message": "a converged result of this scenario found in the run's folder",
           "elapsed_s": s.get("wall_time_s"), "summary": {k: s.get(k) for k in SUMMARY_KEYS}}
    _write_json_atomic(path / RUN_RECORD, rec)
    return rec


def _finished(path: Path, fingerprint: str, retry_failed: bool) -> dict | None:
    """The record of a finished run of this ``fingerprint``: converged in ``path``, or (unless
    ``retry_failed``) not converged, in its staging folder or in ``path``."""
    for folder in (path, staging_folder(path)):
        try:
            rec = json.loads((folder / RUN_RECORD).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        if rec.get("fingerprint") != fingerprint:
            continue
        if rec.get("state") == "converged" or (not retry_failed and rec.get("state") == "not_converged"):
            return rec
    return None


def _last_record(path: Path) -> dict | None:
    """The newest record of a run (in its folder or its staging folder), whatever its state."""
    recs = []
    for folder in (path, staging_folder(path)):
        try:
            recs.append(json.loads((folder / RUN_RECORD).read_text(encoding="utf-8")))
        except (OSError, ValueError):
            continue
    return max(recs, key=lambda r: str(r.get("started", ""))) if recs else None


def run_fingerprint(scenario, dependencies: list[str]) -> str:
    """:func:`~predgait.study.spec.fingerprint` of a run's scenario, combined with its
    dependencies' fingerprints: a run is redone when a run it starts from changes."""
    import hashlib

    own = fingerprint(scenario)
    if not dependencies:
        return own
    return hashlib.sha256(":".join([own, *dependencies]).encode()).hexdigest()


def _ordered(study: Study, records: dict[str, dict]) -> list[dict]:
    """Every run's record in the study's order ("pending" for runs without one yet)."""
    return [records.get(r.name, {"run": r.name, "state": "pending"}) for r in study.runs]


def _write_index(study: Study, out: Path, records: dict[str, dict]) -> None:
    from .report import study_table

    ordered = _ordered(study, records)
    _write_json_atomic(out / "study.json", {"study": study.name, "description": study.description,
                                            "file": str(study.file), "runs": ordered,
                                            "conditions": [asdict(c) for c in study.conditions],
                                            "comparisons": [asdict(c) for c in study.comparisons]})
    _write_text(out / "study.md", f"# {study.name}\n\n{study.description}\n\n" + study_table(ordered))


def run_study(study: Study, out_dir, scheduler: str | None = None, workers: int | None = None,
              retry_failed: bool = False, log: Callable[[str], None] | None = None,
              only: tuple[str, ...] | None = None) -> list[dict]:
    """Run every unfinished run of ``study`` (or of the runs named in ``only``) into ``out_dir``
    and return all records (in the study's order). ``scheduler``: address of an existing Dask scheduler, else a local cluster of
    ``workers`` processes (default: the CPU count). ``log`` receives one line per event.
    Raises ConfigError naming ``--out`` when ``out_dir`` (or a parent) is a file or cannot be written."""
    from ..analysis.folders import check_writable

    check_writable(Path(out_dir), "--out must be a study folder (new or existing)")

    from distributed import Client, LocalCluster, as_completed

    from .outputs import check_run_folders

    log = log or (lambda m: None)
    out = Path(out_dir)
    check_run_folders(study, out)   # every run writes inside OUT (no symbolic link out of it)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    records: dict[str, dict] = {}
    todo: list[tuple[StudyRun, str, object]] = []
    unknown = sorted(set(only or ()) - {r.name for r in study.runs})
    if unknown:
        from ..errors import ConfigError

        raise ConfigError("--only", f"unknown run(s) {unknown} of {study.name}", study.file)
    fps: dict[str, str] = {}
    for r in dependency_order(study.runs, study.file):
        sc = r.load()
        fp = run_fingerprint(sc, [fps[a] for a in r.after])
        fps[r.name] = fp
        if only is not None and r.name not in only:
            last = _last_record(out / "runs" / r.name)
            if last is not None:
                records[r.name] = last
            continue
        done = (_finished(out / "runs" / r.name, fp, retry_failed)
                or _adopted(out / "runs" / r.name, fp, [fps[a] for a in r.after]))
        if done is not None:
            records[r.name] = done
            log(f"{r.name}: already {done['state']}, skipped")
        elif only is None or r.name in only:
            todo.append((r, fp, sc))
    _write_index(study, out, records)
    if not todo:
        _report(study, out, records, log)
        return _ordered(study, records)
    cluster = None
    if scheduler is None:
        n = max(1, min(len(todo), workers or os.cpu_count() or 1))
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                               memory_limit=0)   # no nanny restarts of a long solve
        client = Client(cluster)
    else:
        client = Client(scheduler)
    log(f"{len(todo)} run(s) to do on {scheduler or f'a local cluster of {len(cluster.workers)} worker(s)'}")
    try:
        submitted: dict[str, object] = {}
        futures = {}
        for r, fp, sc in todo:   # dependencies first: a run's task waits for theirs (Dask resolves the futures)
            deps = {a: submitted[a] if a in submitted else records.get(a, {"state": "pending"}) for a in r.after}
            fut = client.submit(run_one, r, str(out / "runs" / r.name), fp, sc, deps,
                                key=f"predgait-{study.name}-{r.name}", pure=False)
            submitted[r.name] = fut
            futures[fut] = r
        for i, fut in enumerate(as_completed(futures), start=1):
            r = futures[fut]
            try:
                rec = fut.result()
            except Exception as e:   # a crash of the worker itself (or of a dependency's), not a solver failure
                rec = {"run": r.name, "state": "error", "message": f"{type(e).__name__}: {e}"}
                failed_deps = [a for a in r.after if records.get(a, {}).get("state") != "converged"]
                if failed_deps:
                    rec = skipped_record(r, fps[r.name], {a: records.get(a, {"state": "error"}) for a in failed_deps})
            records[r.name] = rec
            _write_index(study, out, records)
            s = rec.get("summary") or {}
            log(f"[{i}/{len(todo)}] {r.name}: {rec['state']}" +
                (f", objective {s['objective']:.6g}, {s['iterations']} iterations, {s['wall_time_s']:.1f} s"
                 if s.get("objective") is not None else f" ({rec.get('message', '')})"))
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    _report(study, out, records, log)
    return _ordered(study, records)


def _report(study: Study, out: Path, records: dict[str, dict], log) -> None:
    """The study report (``report.md`` + comparison figures); a failure to draw it is logged,
    never lost work: every run's results are already written."""
    from .report import write_study_report

    try:
        path = write_study_report(study.name, study.description, _ordered(study, records), out,
                                  study.conditions, study.comparisons)
        log(f"report: {path}")
    except Exception as e:   # noqa: BLE001 - reported, the runs are safe
        log(f"report not written: {type(e).__name__}: {e}")


def print_log(msg: str) -> None:
    sys.stderr.write(msg + "\n")
    sys.stderr.flush()


def report_from_index(out_dir, log: Callable[[str], None] | None = None) -> Path:
    """Rebuild ``out_dir/report.md`` (and ``conditions.json``, figures) from the study folder
    alone: its ``study.json`` index (runs' records, conditions, comparisons) and the runs' result
    folders. Raises DataError naming the index when it is missing or unreadable."""
    from ..errors import DataError
    from .report import write_study_report
    from .spec import Comparison, Condition

    out = Path(out_dir)
    index = out / "study.json"
    try:
        data = json.loads(index.read_text(encoding="utf-8"))
        conds = tuple(Condition(c["name"], tuple(c["candidates"]), c.get("description", ""))
                      for c in data.get("conditions", []))
        comps = tuple(Comparison(c["title"], c["baseline"], tuple(c["variants"])) for c in data.get("comparisons", []))
        records = list(data["runs"])
    except FileNotFoundError:
        raise DataError(index, "not a study folder (no study.json)") from None
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise DataError(index, f"cannot read the study index: {type(e).__name__}: {e}") from None
    path = write_study_report(data.get("study", out.name), data.get("description", ""), records, out, conds, comps)
    if log:
        log(f"report: {path}")
    return path
