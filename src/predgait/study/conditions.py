"""A study's reported conditions: each the converged candidate run with the lowest objective.

The seed reports one result per condition, picked among the cases that differ only in their
initial guess ("best optimal cost among guesses"). :func:`select_conditions` does the same
from the runs' records and says where the candidates disagree; :func:`write_conditions` writes
``OUT/conditions.json``, one object per condition (keys in :data:`CONDITION_KEYS`).
"""
from __future__ import annotations

import math
import re
from pathlib import Path

__all__ = ["select_conditions", "write_conditions", "CONDITION_KEYS", "DISAGREEMENT"]

#: the keys of one condition object of ``conditions.json``
CONDITION_KEYS = ("condition", "description", "case", "run", "candidates", "status", "objective", "cost_terms",
                  "cot_j_per_kg_m", "stride_length_m", "gait_cycle_s", "step_width_m", "knee_rmse_deg",
                  "stance_knee_flexion_deg", "iterations", "wall_time_s", "disagreement", "warnings")
#: converged candidates disagree when their optima differ by more than this relative objective
#: (–) or stance knee flexion (deg, either leg)
DISAGREEMENT = {"objective_rel": 0.02, "stance_knee_flexion_deg": 5.0}


def _case_number(run: str):
    """The case number of a run named ``case_<n>`` (else the run's name)."""
    m = re.fullmatch(r"case_0*(\d+)", run)
    return int(m.group(1)) if m else run


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and math.isfinite(x)


def _candidate(name: str, rec: dict) -> dict:
    s = rec.get("summary") or {}
    return {"case": _case_number(name), "run": name, "state": rec.get("state", "pending"),
            "status": s.get("status"), "objective": s.get("objective"),
            "stance_knee_flexion_deg": s.get("stance_knee_flexion_deg")}


def _disagreement(selected: dict, others: list[dict]) -> list[str]:
    """Sentences on each converged candidate whose optimum differs from the selected one's."""
    out = []
    for c in others:
        notes = []
        rel = (c["objective"] - selected["objective"]) / abs(selected["objective"])
        if rel > DISAGREEMENT["objective_rel"]:
            notes.append(f"objective {100 * rel:.1f} % higher")
        ks, kc = selected.get("stance_knee_flexion_deg") or {}, c.get("stance_knee_flexion_deg") or {}
        for side in ("right", "left"):
            if _finite(ks.get(side)) and _finite(kc.get(side)) and \
                    abs(kc[side] - ks[side]) > DISAGREEMENT["stance_knee_flexion_deg"]:
                notes.append(f"{side} mean stance knee flexion {kc[side]:.1f}° against {ks[side]:.1f}°")
        if notes:
            out.append(f"case {c['case']} converged elsewhere: " + ", ".join(notes))
    return out


def select_conditions(conditions, records: dict[str, dict]) -> list[dict]:
    """One object per condition (``conditions``: objects with ``name``, ``candidates`` and
    ``description``; ``records``: run name → run record). The selected run is the converged
    candidate with the lowest objective; a condition none of whose candidates converged has
    status None and no numbers, with each candidate's state."""
    out = []
    for cond in conditions:
        cands = [_candidate(n, records.get(n, {})) for n in cond.candidates]
        conv = [c for c in cands if c["state"] == "converged" and _finite(c["objective"])]
        obj = {"condition": cond.name, "description": cond.description, "candidates": cands}
        if not conv:
            out.append({**{k: None for k in CONDITION_KEYS}, **obj, "disagreement": [], "warnings": []})
            continue
        best = min(conv, key=lambda c: c["objective"])
        s = records[best["run"]].get("summary") or {}
        out.append({**obj, "case": best["case"], "run": best["run"], "status": s.get("status"),
                    "objective": s.get("objective"), "cost_terms": s.get("cost_terms"),
                    "cot_j_per_kg_m": s.get("cot_j_per_kg_m"), "stride_length_m": s.get("stride_length_m"),
                    "gait_cycle_s": s.get("gait_cycle_s"), "step_width_m": s.get("step_width_m"),
                    "knee_rmse_deg": s.get("knee_rmse_deg"), "stance_knee_flexion_deg": s.get("stance_knee_flexion_deg"),
                    "iterations": s.get("iterations"), "wall_time_s": s.get("wall_time_s"),
                    "warnings": list(s.get("warnings") or []),
                    "disagreement": _disagreement(best, [c for c in conv if c is not best])})
    return out


def write_conditions(conditions, records: dict[str, dict], out_dir) -> Path:
    """``out_dir/conditions.json`` of :func:`select_conditions` (atomic); returns its path."""
    import json

    from ..data.motion import atomic_write_text

    data = select_conditions(conditions, records)
    return atomic_write_text(Path(out_dir) / "conditions.json", json.dumps(data, indent=2, allow_nan=False,
                                                                           default=float) + "\n")
