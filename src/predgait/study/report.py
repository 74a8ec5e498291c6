"""Reports over several results folders: the comparison figures with the measured gait, and
the study report (``OUT/report.md``) written when a study's runs are done.

The measured gait of a result is found through the ``scenario.toml`` its folder holds: for the
CP child, the experimental mean ± SD of its data root; a model without gait data has none.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Mapping

__all__ = ["measured_gait", "comparison_figures", "write_study_report"]


def measured_gait(folder: str | os.PathLike) -> Mapping | None:
    """Side → ExperimentalData of the subject of the results ``folder`` (from its
    ``scenario.toml``), or None when the model has no measured gait or the data are not found."""
    from ..errors import ConfigError, DataError
    from ..scenario import load_scenario

    p = Path(folder) / "scenario.toml"
    if not p.is_file():
        return None
    try:
        sc = load_scenario(p)
        if sc.kind != "cp_child":
            return None
        from ..analysis.spec import cp_child_report
        from ..data.subject import SubjectFiles

        return cp_child_report(SubjectFiles.locate(sc.data_root).check()).experimental
    except (ConfigError, DataError, OSError):
        return None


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


def write_study_report(name: str, description: str, records: list[dict], out_dir) -> Path:
    """``out_dir/report.md``: the runs table, the cost-term contributions of each run, the
    comparison figures of the runs with a solution (``out_dir/figures/``) and each run's
    status. Written atomically; returns its path."""
    from .runner import study_table

    out = Path(out_dir)
    with_solution = {r["run"]: out / "runs" / r["run"] for r in records
                     if (out / "runs" / r["run"] / "trajectories.nc").is_file()
                     and (out / "runs" / r["run"] / "summary.json").is_file()}
    lines = [f"# {name}: study report", "", description, "", "## Runs", "", study_table(records),
             "Objective contributions of the cost terms (–):", "", _cost_table(records)]
    if with_solution:
        figs = comparison_figures(with_solution, out / "figures")
        lines += ["## Figures", "", "Each run's own figures are in `runs/<run>/figures/`; the runs side by side:", ""]
        lines += [f"![{p.stem}](figures/{p.name})" for p in figs]
    failed = [r for r in records if r.get("state") not in ("converged", None)]
    if failed:
        lines += ["", "## Runs without a converged solution", ""]
        lines += [f"- {r['run']}: {r.get('state')} {r.get('message', '')}".rstrip() for r in failed]
    from ..data.motion import atomic_write_text

    return atomic_write_text(out / "report.md", "\n".join(lines) + "\n")
