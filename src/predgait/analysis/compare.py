"""Compare the ``summary.json`` of several scenarios in one markdown table (study reports)."""
from __future__ import annotations

import json
import math
import os
from numbers import Real
from pathlib import Path
from typing import Iterable

from ..errors import DataError

__all__ = ["load_summary", "compare_summaries", "summary_cells", "COLUMNS"]

#: (header, summary key path, format). Units are in the headers.
COLUMNS = (
    ("converged", ("success",), "{}"),
    ("COT (J/kg/m)", ("cot_j_per_kg_m",), "{:.3f}"),
    ("stride (m)", ("stride_length_m",), "{:.3f}"),
    ("cycle (s)", ("gait_cycle_s",), "{:.3f}"),
    ("knee RMSE R (deg)", ("knee_rmse_deg", "right"), "{:.1f}"),
    ("knee RMSE L (deg)", ("knee_rmse_deg", "left"), "{:.1f}"),
    ("mean stance knee flex R (deg)", ("stance_knee_flexion_deg", "right"), "{:.1f}"),
    ("mean stance knee flex L (deg)", ("stance_knee_flexion_deg", "left"), "{:.1f}"),
)


def load_summary(path: str | os.PathLike) -> dict:
    """A summary dict from a ``summary.json`` or a results folder that holds one.

    Raises DataError naming the file when it cannot be read, is not valid JSON, is not a JSON
    object, or holds a field of :data:`COLUMNS` (or ``scenario``) of the wrong type."""
    p = Path(path)
    if p.is_dir():
        p = p / "summary.json"
    try:
        with open(p, encoding="utf-8") as fh:
            summary = json.load(fh)
    except OSError as exc:
        raise DataError(p, f"cannot read the summary: {exc.strerror or exc}") from None
    except ValueError as exc:   # JSONDecodeError, UnicodeDecodeError
        raise DataError(p, f"not a valid summary (truncated or not JSON): {exc}") from None
    if not isinstance(summary, dict):
        raise DataError(p, f"expected a JSON object, got {type(summary).__name__}")
    _check_fields(summary, p)
    from .folders import check_result_folder

    check_result_folder(p.parent, summary)   # never a partial result, never two runs mixed
    return summary


def _check_fields(summary: dict, file: Path) -> None:
    """Raise DataError naming ``file`` and the field where a table field has the wrong type:
    ``scenario`` and the parents of nested columns objects, the ``"{}"`` columns booleans, the
    others numbers (a missing field or null is allowed)."""
    sc = summary.get("scenario")
    if sc is not None and not isinstance(sc, dict):
        raise DataError(file, f"expected an object, got {sc!r}", field="scenario")
    for _, keys, fmt in COLUMNS:
        d = summary
        for depth, k in enumerate(keys[:-1], 1):
            d = d.get(k)
            if d is None:
                break
            if not isinstance(d, dict):
                raise DataError(file, f"expected an object, got {d!r}", field=".".join(keys[:depth]))
        problem = None if d is None else _value_problem(d.get(keys[-1]), flag=fmt == "{}")
        if problem:
            raise DataError(file, problem, field=".".join(keys))


def _value_problem(value, flag: bool) -> str | None:
    """Why ``value`` cannot fill a column, None if it can: a ``flag`` column takes true/false,
    the others a number (NaN and ±Infinity included; they show as "–")."""
    if value is None:
        return None
    if flag:
        return None if isinstance(value, bool) else f"expected true or false, got {value!r}"
    if isinstance(value, Real) and not isinstance(value, bool):
        return None
    return f"expected a number, got {value!r}"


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
    """The formatted cells of ``columns`` for one summary ("–" where a value is missing or is
    not a finite number: NaN, ±Infinity)."""
    cells = []
    for _, keys, fmt in columns:
        v = _get(summary, keys)
        if v is None or (isinstance(v, float) and not math.isfinite(v)):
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
    per leg. Missing and non-finite values show as "–"; an unreadable summary raises DataError."""
    rows = []
    for path in paths:
        p = Path(path)
        s = load_summary(p)
        rows.append([_scenario_name(s, p)] + summary_cells(s))
    return markdown_table(["scenario"] + [c[0] for c in COLUMNS], rows)
