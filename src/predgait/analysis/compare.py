"""Compare the ``summary.json`` of several scenarios in one markdown table (study reports)."""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Iterable

__all__ = ["load_summary", "compare_summaries", "summary_cells", "COLUMNS"]

#: (header, summary key path, format). Units are in the headers.
COLUMNS = (
    ("converged", ("success",), "{}"),
    ("COT (J/kg/m)", ("cot_j_per_kg_m",), "{:.3f}"),
    ("stride (m)", ("stride_length_m",), "{:.3f}"),
    ("cycle (s)", ("gait_cycle_s",), "{:.3f}"),
    ("knee RMSE R (deg)", ("knee_rmse_deg", "right"), "{:.1f}"),
    ("knee RMSE L (deg)", ("knee_rmse_deg", "left"), "{:.1f}"),
    ("stance knee flex R (deg)", ("stance_knee_flexion_deg", "right"), "{:.1f}"),
    ("stance knee flex L (deg)", ("stance_knee_flexion_deg", "left"), "{:.1f}"),
)


def load_summary(path: str | os.PathLike) -> dict:
    """A summary dict from a ``summary.json`` or a results folder that holds one."""
    p = Path(path)
    if p.is_dir():
        p = p / "summary.json"
    with open(p, encoding="utf-8") as fh:
        return json.load(fh)


def _get(d: dict, keys):
    for k in keys:
        if not isinstance(d, dict) or k not in d:
            return None
        d = d[k]
    return d


def _scenario_name(summary: dict, path: Path) -> str:
    sc = summary.get("scenario") or {}
    return str(sc.get("name") or (path.name if path.is_dir() else path.parent.name))


def summary_cells(summary: dict, columns=COLUMNS) -> list[str]:
    """The formatted cells of ``columns`` for one summary ("–" where a value is missing)."""
    cells = []
    for _, keys, fmt in columns:
        v = _get(summary, keys)
        if v is None:
            cells.append("–")
        elif isinstance(v, bool):
            cells.append("yes" if v else "no")
        else:
            cells.append(fmt.format(v))
    return cells


def markdown_table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(["---"] * len(header)) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def compare_summaries(paths: Iterable[str | os.PathLike]) -> str:
    """Markdown table, one row per scenario (name from ``scenario.name`` or the folder name):
    convergence, COT, stride length, cycle duration, knee RMSE and mean stance knee flexion
    per leg. Missing values show as "–"."""
    rows = []
    for path in paths:
        p = Path(path)
        s = load_summary(p)
        rows.append([_scenario_name(s, p)] + summary_cells(s))
    return markdown_table(["scenario"] + [c[0] for c in COLUMNS], rows)
