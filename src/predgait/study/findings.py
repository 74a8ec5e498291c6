"""What a study's comparisons say, in sentences computed from the selected conditions.

Each :class:`~predgait.study.spec.Comparison` sets variant conditions against a baseline
condition. :func:`comparison_findings` states, per variant, the change of the gait measures
(cost of transport, stride length, cycle duration, mean stance knee flexion, knee RMSE against the
child) and of the optimal cost and each cost-term contribution, or why it cannot.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["comparison_findings", "changes", "synergy_table", "plot_cost_term_changes"]

#: (label, key, side or None, unit, format) of the gait measures compared
MEASURES = (("COT", "cot_j_per_kg_m", None, "J/kg/m", "{:.2f}"),
            ("stride length", "stride_length_m", None, "m", "{:.3f}"),
            ("gait cycle", "gait_cycle_s", None, "s", "{:.3f}"),
            ("mean stance knee flexion right", "stance_knee_flexion_deg", "right", "°", "{:.1f}"),
            ("mean stance knee flexion left", "stance_knee_flexion_deg", "left", "°", "{:.1f}"),
            ("knee RMSE right", "knee_rmse_deg", "right", "°", "{:.1f}"),
            ("knee RMSE left", "knee_rmse_deg", "left", "°", "{:.1f}"))


def _value(cond: dict, key: str, side):
    v = cond.get(key)
    if side is not None:
        v = (v or {}).get(side)
    return v if isinstance(v, (int, float)) and math.isfinite(v) else None


def changes(base: dict, var: dict) -> dict:
    """Measure → (baseline, variant, variant − baseline) for the measures both have, and
    ``cost_terms`` → term → (baseline, variant, change in % of the baseline's term, or None
    when the baseline term is zero)."""
    out = {}
    for label, key, side, _, _ in MEASURES:
        a, b = _value(base, key, side), _value(var, key, side)
        if a is not None and b is not None:
            out[label] = (a, b, b - a)
    a, b = _value(base, "objective", None), _value(var, "objective", None)
    if a is not None and b is not None:
        out["objective"] = (a, b, b - a)
    terms = {}
    bt, vt = base.get("cost_terms") or {}, var.get("cost_terms") or {}
    for t in dict.fromkeys([*bt, *vt]):
        x, y = bt.get(t), vt.get(t)
        if isinstance(x, (int, float)) and isinstance(y, (int, float)):
            terms[t] = (x, y, 100.0 * (y - x) / x if x else None)
    out["cost_terms"] = terms
    return out


def _sentence(base: dict, var: dict) -> str:
    c = changes(base, var)
    parts = []
    for label, key, side, unit, fmt in MEASURES:
        if label in c:
            a, b, d = c[label]
            rel = f", {100 * d / a:+.0f} %" if key in ("cot_j_per_kg_m", "stride_length_m") and a else ""
            parts.append(f"{label} {fmt.format(a)} → {fmt.format(b)} {unit} ({'+' if d >= 0 else '−'}"
                         f"{fmt.format(abs(d))}{rel})")
    if "objective" in c:
        a, b, _ = c["objective"]
        parts.append(f"optimal cost {a:#.4g} → {b:#.4g} ({100 * (b - a) / a:+.1f} %)")
    text = f"**{var['condition']}** (case {var['case']}) against **{base['condition']}** (case {base['case']}): " \
           + "; ".join(parts) + "."
    big = sorted(((t, p) for t, (_, _, p) in c["cost_terms"].items() if p is not None),
                 key=lambda tp: -abs(tp[1]))
    if big:
        text += " Cost terms: " + ", ".join(f"{t.replace('_', ' ')} {p:+.0f} %" for t, p in big) + "."
    return text


def comparison_findings(comparisons, conditions: list[dict]) -> list[str]:
    """Markdown lines: per comparison a heading and one paragraph per variant (see module doc);
    a condition without a converged candidate is named as such."""
    by_name = {c["condition"]: c for c in conditions}
    lines = []
    for comp in comparisons:
        lines += [f"### {comp.title}", ""]
        base = by_name.get(comp.baseline)
        for v in comp.variants:
            var = by_name.get(v)
            missing = [n for n, c in ((comp.baseline, base), (v, var)) if c is None or c.get("case") is None]
            if missing:
                lines += [f"- {v} against {comp.baseline}: not yet comparable, no converged candidate for "
                          f"{' and '.join(missing)}.", ""]
                continue
            lines += [f"- {_sentence(base, var)}", ""]
            for d in var.get("disagreement") or []:
                lines += [f"  - The candidates of {v} disagree: {d}.", ""]
    return lines


def synergy_table(conditions: list[dict], summaries: dict[str, dict]) -> list[list[str]]:
    """Rows (condition, leg, VAF, mean r and R² of the paired weights, mean r of the paired
    activations) of the similarity of each selected solution's synergies with the child's
    experimental ones (``synergy_similarity`` of the runs' summaries; ``summaries``: run → summary)."""
    rows = []
    for c in conditions:
        sim = (summaries.get(c.get("run") or "", {}) or {}).get("synergy_similarity") or {}
        for leg in ("r", "l"):
            v = sim.get(leg)
            if not v:
                continue
            rows.append([c["condition"], {"r": "right", "l": "left"}[leg], f"{v['n']}", f"{v['vaf']:.3f}",
                         f"{v['mean_weights_r']:.2f}", f"{v['mean_weights_r2']:.2f}", f"{v['mean_activations_r']:.2f}"])
    return rows


def plot_cost_term_changes(comparisons, conditions: list[dict], path):
    """One panel per comparison with its variants' change of each cost-term contribution, in % of
    the baseline's (bars); None when no comparison has two selected conditions."""
    from ..analysis.figures import plt, save_figure

    by_name = {c["condition"]: c for c in conditions}
    panels = []
    for comp in comparisons:
        base = by_name.get(comp.baseline)
        vars_ = [by_name[v] for v in comp.variants if by_name.get(v, {}).get("case") is not None]
        if base is None or base.get("case") is None or not vars_:
            continue
        panels.append((comp, base, vars_))
    if not panels:
        return None
    fig, axes = plt.subplots(len(panels), 1, figsize=(9, 2.6 * len(panels)), squeeze=False)
    for ax, (comp, base, vars_) in zip(axes[:, 0], panels):
        terms = list((base.get("cost_terms") or {}))
        width = 0.8 / len(vars_)
        for j, var in enumerate(vars_):
            ch = changes(base, var)["cost_terms"]
            vals = [ch[t][2] if t in ch and ch[t][2] is not None else np.nan for t in terms]
            ax.bar(np.arange(len(terms)) + j * width, vals, width, label=f"{var['condition']} (case {var['case']})")
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_xticks(np.arange(len(terms)) + 0.4 - width / 2, [t.replace("_", " ") for t in terms], fontsize=8)
        ax.set_ylabel("change (% of baseline)")
        ax.set_title(f"{comp.title}: against {comp.baseline} (case {base['case']})", fontsize=9)
        ax.legend(fontsize=7)
    fig.tight_layout()
    return save_figure(fig, path)
