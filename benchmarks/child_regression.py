"""The child through the one model path against a committed record of the same scenario: the
N = 150 optimum within 0.5 % in objective and the mean stance knee flexion within 1° per side.

    python benchmarks/child_regression.py RECORD_DIR NEW_DIR --json OUT.json

``RECORD_DIR``: a committed result folder (e.g. ``benchmarks/results/paper/runs/case_03``);
``NEW_DIR``: the same scenario solved again (``predgait simulate RECORD_DIR/scenario.toml --out
NEW_DIR``). Both ``scenario.toml`` files must give the same fingerprint
(:func:`predgait.study.spec.fingerprint`), so the two solves posed the same problem. The JSON holds
both solves' status, iterations, wall time (s), objective, cost terms, COT (J/kg/m), stance knee
flexion and knee RMSE (°), the differences, whether each criterion holds, and the first traced
iteration at which the two objectives part by more than 1e-6 relative (where the solver's paths
diverge in floating point).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

OBJECTIVE_REL = 0.005      # the optimum's objective, relative
STANCE_KNEE_DEG = 1.0      # mean stance knee flexion per side, degrees
PART_REL = 1e-6            # relative objective difference at which two traces count as parted


def solve_facts(folder: Path) -> dict:
    """What the comparison needs from a result folder's ``summary.json``."""
    s = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    g = next((x for x in s.get("guesses", []) if x.get("selected")), {})
    return {"folder": str(folder), "status": s["status"], "success": bool(s["success"]),
            "iterations": s["iterations"], "wall_time_s": s["wall_time_s"], "objective": s["objective"],
            "cost_terms": s.get("cost_terms"), "cot_j_per_kg_m": s.get("cot_j_per_kg_m"),
            "stance_knee_flexion_deg": s.get("stance_knee_flexion_deg"), "knee_rmse_deg": s.get("knee_rmse_deg"),
            "trace": g.get("trace", [])}


def parting_iteration(trace_a, trace_b, rel: float = PART_REL) -> int | None:
    """The first iteration both traces ([iteration, objective, violation] rows) hold at which
    the objectives differ by more than ``rel`` relative; None when they never do."""
    b = {int(r[0]): float(r[1]) for r in trace_b}
    for it, fa, *_ in trace_a:
        fb = b.get(int(it))
        if fb is not None and abs(fa - fb) > rel * max(abs(fa), abs(fb), 1e-300):
            return int(it)
    return None


def compare(record: dict, new: dict) -> dict:
    """The differences of ``new`` from ``record`` and whether the regression criteria hold."""
    rel = (new["objective"] - record["objective"]) / abs(record["objective"])
    knee = {side: abs(new["stance_knee_flexion_deg"][side] - record["stance_knee_flexion_deg"][side])
            for side in ("right", "left")}
    return {"objective_rel_diff": rel, "stance_knee_flexion_abs_diff_deg": knee,
            "objective_within": abs(rel) <= OBJECTIVE_REL, "stance_knee_within": max(knee.values()) <= STANCE_KNEE_DEG,
            "both_converged": record["success"] and new["success"],
            "paths_part_at_iteration": parting_iteration(record["trace"], new["trace"]),
            "criteria": {"objective_rel": OBJECTIVE_REL, "stance_knee_flexion_deg": STANCE_KNEE_DEG}}


def same_problem(a: Path, b: Path) -> bool:
    from predgait.scenario import load_scenario
    from predgait.study.spec import fingerprint

    return fingerprint(load_scenario(a / "scenario.toml")) == fingerprint(load_scenario(b / "scenario.toml"))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("record", type=Path)
    ap.add_argument("new", type=Path)
    ap.add_argument("--json", type=Path, required=True)
    a = ap.parse_args(argv)
    for folder in (a.record, a.new):
        if not (folder / "summary.json").is_file():
            print(f"{folder}: no summary.json (not a result folder)", file=sys.stderr)
            return 2
    if not same_problem(a.record, a.new):
        print(f"{a.new / 'scenario.toml'}: not the scenario of {a.record / 'scenario.toml'} (fingerprints differ)",
              file=sys.stderr)
        return 2
    record, new = solve_facts(a.record), solve_facts(a.new)
    out = {"record": record, "new": new, **compare(record, new)}
    a.json.parent.mkdir(parents=True, exist_ok=True)
    a.json.write_text(json.dumps(out, indent=2) + "\n", encoding="utf-8")
    holds = out["both_converged"] and out["objective_within"] and out["stance_knee_within"]
    print(f"objective {100 * out['objective_rel_diff']:+.3f} %, stance knee flexion differs by "
          f"{out['stance_knee_flexion_abs_diff_deg']['right']:.2f}° / {out['stance_knee_flexion_abs_diff_deg']['left']:.2f}°"
          f" (R / L): {'holds' if holds else 'does not hold'}; written {a.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
