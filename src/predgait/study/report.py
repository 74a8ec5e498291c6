"""Reports over several results folders: the comparison figures with the measured gait, the
table of a study's runs (:func:`study_table`, also ``OUT/study.md``), and the study report
(``OUT/report.md`` and ``OUT/report.html``) written when a study's runs are done; and a run's
own ``report.html`` (:func:`write_run_html`).

The measured gait of a result is found through the ``scenario.toml`` its folder holds: the
measured cycle of its ``[analysis.measured]`` or the lab's data of its ``[analysis.lab]``; a
scenario without gait data has none.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Mapping

__all__ = ["measured_gait", "measured_reference", "comparison_figures", "study_table", "write_study_report",
           "write_run_html", "write_study_html", "rebuild_run_report"]


def measured_gait(folder: str | os.PathLike) -> Mapping | None:
    """Side → ExperimentalData of the subject of the results ``folder`` (from its
    ``scenario.toml``), or None when the model has no measured gait or the data are not found."""
    from ..errors import ConfigError, DataError
    from ..scenario import load_scenario

    p = Path(folder) / "scenario.toml"
    if not p.is_file():
        return None
    try:
        from .prepare import osim_measured

        return osim_measured(load_scenario(p))
    except (ConfigError, DataError, OSError):
        return None


def _osim_spec(sc):
    """The ReportSpec of an OpenSim-model scenario that declares a measured cycle, else None."""
    analysis = sc.raw.get("analysis") or {}
    if not (analysis.get("measured") or analysis.get("lab")):
        return None
    from .prepare import osim_report

    return osim_report(sc)


def measured_reference(folder: str | os.PathLike):
    """(ReportSpec, MeasuredGait) of the results ``folder``'s subject: the scenario's panels and the
    measured cycle of its ``[analysis.measured]`` or ``[analysis.lab]`` (with the subject's
    muscle-path polynomials when its model's geometry is read from them: muscle-tendon lengths
    along the measured kinematics); (None, None) for a model without measured gait or when the
    data are not found."""
    from ..analysis.measures import measured_gait
    from ..errors import ConfigError, DataError

    try:
        from ..scenario import load_scenario
        from .prepare import osim_subject_polynomials

        sc = load_scenario(Path(folder) / "scenario.toml")
        spec = _osim_spec(sc)
        geometry = None if spec is None else osim_subject_polynomials(sc)
    except (ConfigError, DataError, OSError, ValueError):
        return None, None
    return (None, None) if spec is None else (spec, measured_gait(spec, geometry))


def write_run_html(folder: str | os.PathLike, spec=None) -> Path:
    """Write a results folder's ``report.html`` and ``summary_schema.json`` (both atomically)
    and return the report's path. ``spec``: the model's ReportSpec when the caller has it (the
    measured gait is then its experimental data); else found by :func:`measured_reference`."""
    import json

    from ..analysis.html_report import write_run_report
    from ..analysis.summary_schema import write_summary_schema

    folder = Path(folder)
    try:
        summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        summary = None
    if isinstance(summary, dict):
        write_summary_schema(folder, summary)
    ref_spec, measured = measured_reference(folder)
    if measured is None:
        from ..analysis.measures import measured_gait

        measured = measured_gait(spec)
    return write_run_report(folder, measured, spec if spec is not None else ref_spec)


def rebuild_run_report(folder: str | os.PathLike) -> Path:
    """``predgait report RUN_FOLDER``: its ``report.html`` and ``summary_schema.json`` rebuilt
    from the folder alone. DataError when the folder holds no readable summary.json."""
    from ..errors import DataError

    folder = Path(folder)
    if not (folder / "summary.json").is_file():
        raise DataError(folder, "not a results folder (no summary.json) nor a study folder (no study.json)")
    return write_run_html(folder)


def comparison_figures(results: Mapping[str, str | os.PathLike], out_dir) -> list[Path]:
    """:func:`predgait.analysis.compare_figures.plot_comparison` of ``results`` (label → folder),
    with the measured gait of the first result that has one."""
    from ..analysis.compare_figures import plot_comparison

    exp = next((e for e in map(measured_gait, results.values()) if e is not None), None)
    return plot_comparison(results, out_dir, experimental=exp)


def _cost_table(records: list[dict]) -> str:
    from ..analysis.compare import markdown_table

    terms = list(dict.fromkeys(t for r in records for t in ((r.get("summary") or {}).get("cost_terms") or {})))
    rows = []
    for r in records:
        ct = (r.get("summary") or {}).get("cost_terms") or {}
        rows.append([r["run"]] + [f"{ct[t]:.4g}" if t in ct else "–" for t in terms])
    return markdown_table(["run"] + [t.replace("_", " ") for t in terms], rows)


def _has_solution(out: Path, run: str) -> bool:
    return (out / "runs" / run / "trajectories.nc").is_file() and (out / "runs" / run / "summary.json").is_file()


def _cell(v, fmt: str) -> str:
    import math

    return fmt.format(v) if isinstance(v, (int, float)) and math.isfinite(v) else "–"


def _conditions_table(conds: list[dict]) -> str:
    from ..analysis.compare import markdown_table

    rows = []
    for c in conds:
        k, r = c.get("stance_knee_flexion_deg") or {}, c.get("knee_rmse_deg") or {}
        cand = ", ".join(f"{x['case']}: {x['state']}" + (f" {x['objective']:#.5g}" if x.get("objective") is not None
                                                         and x["state"] == "converged" else "")
                         for x in c["candidates"])
        rows.append([c["condition"], str(c["case"] or "–"), cand, c.get("status") or "–",
                     _cell(c.get("objective"), "{:#.5g}"), _cell(c.get("cot_j_per_kg_m"), "{:.2f}"),
                     _cell(c.get("stride_length_m"), "{:.3f}"), _cell(c.get("gait_cycle_s"), "{:.3f}"),
                     _cell((c.get("step_width_m") or {}).get("mean"), "{:.3f}"),
                     f"{_cell(r.get('right'), '{:.1f}')} / {_cell(r.get('left'), '{:.1f}')}",
                     f"{_cell(k.get('right'), '{:.1f}')} / {_cell(k.get('left'), '{:.1f}')}",
                     _cell(c.get("iterations"), "{}"), _cell(c.get("wall_time_s"), "{:.0f}")])
    return markdown_table(["condition", "case", "candidates (case: state objective)", "status", "objective",
                           "COT (J/kg/m)", "stride (m)", "cycle (s)", "step width (m)", "knee RMSE R / L (°)",
                           "mean stance knee flexion R / L (°)", "iterations", "wall time (s)"], rows)


def _conditions_section(conditions, comparisons, records: list[dict], out: Path) -> list[str]:
    """The report's conditions table, cost terms, findings and one figure set per comparison."""
    import re

    import json

    from ..analysis.compare import markdown_table
    from .conditions import select_conditions, write_conditions
    from .findings import comparison_findings, plot_cost_term_changes, synergy_table

    by_run = {r["run"]: r for r in records}
    conds = select_conditions(conditions, by_run)
    write_conditions(conditions, by_run, out)
    lines = ["## Conditions", "",
             "Each condition is its converged candidate case with the lowest optimal cost. Knee RMSE and "
             "mean stance knee flexion (knee flexion averaged over the stance phase, vertical GRF ≥ 30 N) are "
             "against the child's measured mean cycle.", "", _conditions_table(conds),
             "Objective contributions of the cost terms of the selected cases (–):", "",
             _cost_table([{"run": c["condition"], "summary": {"cost_terms": c.get("cost_terms") or {}}}
                          for c in conds])]
    warned = [c for c in conds if c.get("warnings")]
    if warned:
        lines += ["Plausibility warnings of the selected solutions:", ""]
        lines += [f"- {c['condition']} (case {c['case']}): " + "; ".join(c["warnings"]) for c in warned] + [""]
    lines += ["## Findings", ""]
    lines += comparison_findings(comparisons, conds)
    fig = plot_cost_term_changes(comparisons, conds, out / "figures" / "cost_term_changes.png")
    if fig is not None:
        lines += ["Change of each cost term's contribution against the baseline of each comparison:", "",
                  f"![cost term changes](figures/{fig.name})", ""]
    summaries = {}
    for c in conds:
        try:
            summaries[c["run"]] = json.loads((out / "runs" / c["run"] / "summary.json").read_text(encoding="utf-8"))
        except (TypeError, OSError, ValueError):
            continue
    syn = synergy_table(conds, summaries)
    if syn:
        lines += ["### Synergies against the child's experimental synergies", "",
                  "Synergies of the predicted activations (the problem's own, or 4 extracted by NMF without "
                  "synergies), paired one to one with the experimental ones (Synergies.mat): VAF of the "
                  "predicted activations, mean Pearson r and R² of the paired weights, mean r of the paired "
                  "activation profiles.", "",
                  markdown_table(["condition", "leg", "synergies", "VAF", "weights r", "weights R²", "activations r"],
                                 syn)]
    by_cond = {c["condition"]: c for c in conds}
    for comp in comparisons:
        folders = {n: out / "runs" / by_cond[n]["run"] for n in (comp.baseline, *comp.variants)
                   if by_cond.get(n, {}).get("run") and _has_solution(out, by_cond[n]["run"])}
        if len(folders) < 2:
            continue
        slug = re.sub(r"[^a-z0-9]+", "_", comp.title.lower()).strip("_")
        figs = comparison_figures(folders, out / "figures" / slug)
        lines += [f"#### Figures: {comp.title}", ""] + [f"![{p.stem}](figures/{slug}/{p.name})" for p in figs] + [""]
    return lines


def _solve_time(record: dict) -> float:
    """A finished run's solve wall time (s): every guess's solve over every attempt (its summary),
    else the selected guess's, else its last attempt's elapsed time."""
    s = record.get("summary") or {}
    return s.get("all_guesses_wall_time_s") or s.get("wall_time_s") or record["elapsed_s"]


def _progress_line(records: list[dict]) -> str:
    """How far the study is: runs per state, the runs' summed wall time and the span from the
    first run's start to the last one's end (h)."""
    import datetime as dt
    from collections import Counter

    states = Counter(r.get("state", "pending") for r in records)
    timed = [r for r in records if isinstance(r.get("elapsed_s"), (int, float))]
    spans = []
    for r in timed:
        if r.get("started"):
            t0 = dt.datetime.fromisoformat(r["started"])
            spans.append((t0, t0 + dt.timedelta(seconds=r["elapsed_s"])))
    text = f"Runs: {len(records)}; " + ", ".join(f"{n} {s}" for s, n in sorted(states.items())) + "."
    if timed:   # a resumed run's solve time sums its attempts (its summary), its span is the last attempt's
        total = sum(_solve_time(r) for r in timed) / 3600
        text += f" The finished runs took {total:.2f} h of solve wall time in all, over every attempt"
        if len(spans) == len(timed):
            span = (max(b for _, b in spans) - min(a for a, _ in spans)).total_seconds() / 3600
            text += f"; their last attempts spanned {span:.2f} h from the first start to the last end"
        text += "."
    return text


def study_table(records: list[dict]) -> str:
    """Markdown table of the runs: state, iterations, wall time (s), objective, then the
    :data:`~predgait.analysis.compare.COLUMNS` of their summaries (COT, stride, knee RMSE, ...)."""
    from ..analysis.compare import COLUMNS, markdown_table, summary_cells

    cols = (("iterations", ("iterations",), "{}"), ("wall time (s)", ("wall_time_s",), "{:.1f}"),
            ("objective", ("objective",), "{:#.5g}")) + tuple(c for c in COLUMNS if c[0] != "converged")
    rows = [[r["run"], r.get("state", "pending")] + summary_cells(r.get("summary") or {}, cols) for r in records]
    return markdown_table(["run", "state"] + [c[0] for c in cols], rows)


def write_study_report(name: str, description: str, records: list[dict], out_dir, conditions=(),
                       comparisons=(), html: bool = True) -> Path:
    """``out_dir/report.md``: with ``conditions`` (:class:`~predgait.study.spec.Condition`), the
    selected conditions (also ``conditions.json``), the findings of the ``comparisons`` and their
    figures; then the runs table, the cost-term contributions of each run, the comparison figures
    of the runs with a solution (``out_dir/figures/``) and each run's status. Written atomically;
    returns its path. With ``html``, ``out_dir/report.html`` as well (:func:`write_study_html`;
    a failure to write it is reported on stderr and leaves ``report.md`` in place)."""
    out = Path(out_dir)
    with_solution = {r["run"]: out / "runs" / r["run"] for r in records
                     if r.get("state") == "converged" and _has_solution(out, r["run"])}
    lines = [f"# {name}: study report", "", description, "", _progress_line(records), ""]
    if conditions:
        lines += _conditions_section(conditions, comparisons, records, out)
    lines += ["## Runs", "", study_table(records),
              "Objective contributions of the cost terms (–):", "", _cost_table(records)]
    if with_solution and not conditions:
        figs = comparison_figures(with_solution, out / "figures")
        lines += ["## Figures", "", "Each run's own figures are in `runs/<run>/figures/`; the runs side by side:", ""]
        lines += [f"![{p.stem}](figures/{p.name})" for p in figs]
    failed = [r for r in records if r.get("state") not in ("converged", None)]
    if failed:
        lines += ["", "## Runs without a converged solution", ""]
        lines += [f"- {r['run']}: {r.get('state')} {r.get('message', '')}".rstrip() for r in failed]
    from ..data.motion import atomic_write_text

    path = atomic_write_text(out / "report.md", "\n".join(lines) + "\n")
    if html:
        try:
            write_study_html(name, description, records, out, conditions, comparisons)
        except Exception as e:  # noqa: BLE001 - the Markdown report stands; say why the page is missing
            import sys

            sys.stderr.write(f"{out / 'report.html'} not written: {type(e).__name__}: {e}\n")
    return path


def _study_items(records: list[dict], out: Path, conditions) -> tuple[list, list[dict], object]:
    """(StudyItem per compared solution, selected conditions, MeasuredGait or None): the
    conditions' selected runs with a solution, or without conditions every converged run with
    one. Run folders without a ``summary_schema.json`` get one."""
    from ..analysis.html_report import StudyItem, load_run_view
    from ..analysis.summary_schema import SCHEMA_FILE, write_summary_schema
    from .conditions import select_conditions

    by_run = {r["run"]: r for r in records}
    conds = select_conditions(conditions, by_run) if conditions else []
    if conditions:
        chosen = [(c["condition"], c["run"], f"case {c['case']}: {c.get('description') or ''}".rstrip(": "))
                  for c in conds if c.get("run") and _has_solution(out, c["run"])]
    else:
        chosen = [(r["run"], r["run"], "") for r in records
                  if r.get("state") == "converged" and _has_solution(out, r["run"])]
    spec = measured = None
    items = []
    for label, run, note in chosen:
        folder = out / "runs" / run
        if spec is None and measured is None:
            spec, measured = measured_reference(folder)
        view = load_run_view(folder, spec)
        if not (folder / SCHEMA_FILE).is_file():
            try:
                write_summary_schema(folder, view.summary)
            except OSError:
                pass
        items.append(StudyItem(label, run, view, note))
    return items, conds, measured


def write_study_html(name: str, description: str, records: list[dict], out_dir, conditions=(),
                     comparisons=()) -> Path:
    """``out_dir/report.html``: the study's selected solutions (its conditions' selected runs,
    or every converged run) side by side: measures table with one column per solution against
    the measured gait, overlaid curves, EMG agreement, cost terms, solver numbers, plausibility
    warnings and the comparisons' findings (the same records as ``report.md``)."""
    from ..analysis.html_report import write_study_report_html
    from .findings import comparison_findings

    out = Path(out_dir)
    items, conds, measured = _study_items(records, out, conditions)
    findings = comparison_findings(comparisons, conds) if conditions else []
    return write_study_report_html(out, name, description, _progress_line(records), items, measured, conds, findings)
