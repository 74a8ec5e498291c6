"""The fit report and the comparison of a muscle-parameter estimation
(docs/muscle-parameter-estimation.md, "Outputs").

:func:`fit_report` measures a solution of :mod:`predgait.problem.parameter_estimation`: per cycle
and leg coordinate the RMS of the inverse-dynamics torque and of the reserve torque (N·m), which
is the torque residual of the muscles; per (EMG channel, muscle) pair the scale factor and the
Pearson r of the activation against the normalized EMG at the mesh points; every muscle's lengths
and the parameters and constraints at their bounds. :func:`comparison` sets the ratios to generic
of lMo and lTs against those of a stored estimate, muscle by muscle.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..data.motion import atomic_write_text
from ..problem.parameter_estimation import (FIBER_AT_LONGEST, FIBER_AT_SHORTEST, RATIO_BOUNDS, SCALE_BOUNDS,
                                            SIMILARITY)

__all__ = ["fit_report", "comparison", "write_fit_report", "write_comparison", "pearson", "BOUND_TOLERANCE"]

#: a value within this of a bound counts as at the bound (ratios and normalized lengths, –)
BOUND_TOLERANCE = 1e-3


def pearson(a, b) -> float | None:
    """Pearson r of two equally long series, None when either is constant."""
    a, b = np.asarray(a, float).ravel(), np.asarray(b, float).ravel()
    if a.size < 2 or np.std(a) == 0 or np.std(b) == 0:
        return None
    return float(np.corrcoef(a, b)[0, 1])


def _rms(v, axis=None):
    return np.sqrt(np.mean(np.square(v), axis=axis))


def _at(value, bounds) -> str | None:
    lo, hi = bounds
    if abs(value - lo) <= BOUND_TOLERANCE:
        return "lower"
    if abs(value - hi) <= BOUND_TOLERANCE:
        return "upper"
    return None


def _cycles(problem, u, leg) -> list[dict]:
    rows = []
    for k, d in enumerate(problem.trials[leg.side]["data"]):
        R = u[f"{leg.side}.trial{k}.reserve"]
        tau = d.torques_mid
        coords = leg.polynomials.coordinates
        rows.append({"cycle": d.name, "duration_s": float(d.t[-1]), "mesh_intervals": d.N, "torques": {
            c: {"id_rms_Nm": float(_rms(tau[j])), "reserve_rms_Nm": float(_rms(R[j])),
                "reserve_max_abs_Nm": float(np.max(np.abs(R[j]))),
                "reserve_share": float(_rms(R[j]) / _rms(tau[j])) if _rms(tau[j]) > 0 else None}
            for j, c in enumerate(coords)}})
    return rows


def _emg(problem, u, leg) -> list[dict]:
    data = problem.trials[leg.side]["data"]
    scale = u[f"{leg.side}.emg_scale"].ravel()
    out = []
    for j, p in enumerate(leg.pairs):
        i = leg.muscles.index(p.muscle)
        acts = [u[f"{leg.side}.trial{k}.a"][i, :d.N] for k, d in enumerate(data)]
        emgs = [scale[j] * d.emg[j, :d.N] for d in data]
        out.append({"channel": f"{leg.side.upper()}{p.channel}", "muscle": p.muscle, "scale": float(scale[j]),
                    "scale_at_bound": _at(float(scale[j]), SCALE_BOUNDS), "weight": p.weight, "bounded": p.bounded,
                    "emg_max_au": problem.trials[leg.side]["maxima"][p.channel],
                    "r_per_cycle": [pearson(a, e) for a, e in zip(acts, emgs)],
                    "r_pooled": pearson(np.concatenate(acts), np.concatenate(emgs)),
                    "misfit_rms": float(_rms(np.concatenate(acts) - np.concatenate(emgs)))})
    return out


def _muscles(problem, u, leg, lm_long, lm_short, estimated) -> list[dict]:
    t = problem.trials[leg.side]
    rows = []
    for i, m in enumerate(leg.muscles):
        xo, xs = float(u[f"{leg.side}.lMo_ratio"][i, 0]), float(u[f"{leg.side}.lTs_ratio"][i, 0])
        rows.append({"muscle": m, "lMo_generic_m": float(leg.generic.lopt[i]),
                     "lMo_m": float(estimated.lMo[estimated.index(m)]), "lMo_ratio": xo,
                     "lMo_ratio_at_bound": _at(xo, RATIO_BOUNDS), "lTs_generic_m": float(leg.generic.ltslack[i]),
                     "lTs_m": float(estimated.lTs[estimated.index(m)]), "lTs_ratio": xs,
                     "lTs_ratio_at_bound": _at(xs, RATIO_BOUNDS), "lmt_longest_m": float(t["lmt_longest"][i]),
                     "lM_tilde_at_longest": float(lm_long[i]), "at_longest_bound": _at(float(lm_long[i]),
                                                                                       FIBER_AT_LONGEST),
                     "lmt_shortest_m": float(t["lmt_shortest"][i]), "lM_tilde_at_shortest": float(lm_short[i]),
                     "at_shortest_bound": _at(float(lm_short[i]), FIBER_AT_SHORTEST)})
    return rows


def _bounds_summary(muscles, emg) -> dict:
    def names(key, side):
        return [r["muscle"] for r in muscles if r[key] == side]
    return {"lMo_ratio_lower": names("lMo_ratio_at_bound", "lower"),
            "lMo_ratio_upper": names("lMo_ratio_at_bound", "upper"),
            "lTs_ratio_lower": names("lTs_ratio_at_bound", "lower"),
            "lTs_ratio_upper": names("lTs_ratio_at_bound", "upper"),
            "lM_tilde_at_longest_lower": names("at_longest_bound", "lower"),
            "lM_tilde_at_longest_upper": names("at_longest_bound", "upper"),
            "lM_tilde_at_shortest_lower": names("at_shortest_bound", "lower"),
            "lM_tilde_at_shortest_upper": names("at_shortest_bound", "upper"),
            "emg_scale_lower": [f"{e['channel']}/{e['muscle']}" for e in emg if e["scale_at_bound"] == "lower"],
            "emg_scale_upper": [f"{e['channel']}/{e['muscle']}" for e in emg if e["scale_at_bound"] == "upper"]}


def _similarity(problem, estimated) -> dict:
    """Left/right pairs whose lMo or lTs ratio sits at 1 ± SIMILARITY."""
    sides = {leg.side for leg in problem.legs}
    if sides != {"l", "r"}:
        return {}
    left = next(leg for leg in problem.legs if leg.side == "l")
    out = {"lMo": [], "lTs": []}
    for m in left.muscles:
        stem, r = m[:-2], m[:-2] + "_r"
        if r not in estimated.names:
            continue
        for attr in ("lMo", "lTs"):
            v = getattr(estimated, attr)
            ratio = float(v[estimated.index(m)] / v[estimated.index(r)])
            if _at(ratio, (1 - SIMILARITY, 1 + SIMILARITY)):
                out[attr].append(stem)
    return {"lMo_at_bound": out["lMo"], "lTs_at_bound": out["lTs"]}


def fit_report(problem, x, generic, estimated, solver: dict, cfg: dict) -> dict:
    """The report of the module doc for the solution ``x`` (a JSON-ready dict)."""
    u = problem.unpack(x)
    lms = [np.asarray(v).ravel() for v in problem.outputs(np.asarray(x))]
    legs = {}
    for j, leg in enumerate(problem.legs):
        muscles = _muscles(problem, u, leg, lms[2 * j], lms[2 * j + 1], estimated)
        emg = _emg(problem, u, leg)
        legs[leg.side] = {"cycles": _cycles(problem, u, leg), "emg": emg, "muscles": muscles,
                          "at_bounds": _bounds_summary(muscles, emg)}
    terms = {k: float(v) for k, v in problem.cost_terms(x=np.asarray(x)).items()}
    return {"units": {"torques": "N*m", "lengths": "m", "ratios": "-", "lM_tilde": "-", "scale": "-",
                      "emg_max_au": "a.u. (as recorded)", "wall_time_s": "s"},
            "solver": solver, "config": json.loads(json.dumps(cfg, default=str)), "cost_terms": terms,
            "legs": legs, "similarity": _similarity(problem, estimated)}


def _fmt(v, digits=3) -> str:
    return "–" if v is None else f"{v:.{digits}f}"


def fit_report_markdown(rep: dict) -> str:
    s = rep["solver"]
    lines = ["# Muscle-parameter estimation: fit report", "",
             f"IPOPT: **{s['status']}** after {s['iterations']} iterations, {s['wall_time_s']:.1f} s "
             f"(build {s['build_time_s']:.1f} s); objective {s['objective']:.6g}; {s['n_variables']} variables, "
             f"{s['n_constraints']} constraints; N = {s['mesh_intervals']} intervals per cycle.", "",
             "Cost terms: " + ", ".join(f"{k} {v:.4g}" for k, v in rep["cost_terms"].items()) + ".", ""]
    for side, leg in rep["legs"].items():
        coords = list(leg["cycles"][0]["torques"])
        lines += [f"## Leg {side}", "", "### Torque residuals (reserve torque RMS / inverse-dynamics RMS, N·m)", "",
                  "| cycle | duration (s) | " + " | ".join(coords) + " |", "|---|---|" + "---|" * len(coords)]
        for c in leg["cycles"]:
            cells = [f"{c['torques'][k]['reserve_rms_Nm']:.2f} / {c['torques'][k]['id_rms_Nm']:.2f}" for k in coords]
            lines.append(f"| {c['cycle']} | {c['duration_s']:.3f} | " + " | ".join(cells) + " |")
        lines += ["", "### EMG against activation (Pearson r at the mesh points)", "",
                  "| channel | muscle | scale (–) | r per cycle | r pooled | RMS of a − s·EMG (–) |",
                  "|---|---|---|---|---|---|"]
        for e in leg["emg"]:
            bound = f" ({e['scale_at_bound']} bound)" if e["scale_at_bound"] else ""
            lines.append(f"| {e['channel']} | {e['muscle']} | {e['scale']:.3f}{bound} | "
                         f"{', '.join(_fmt(r, 2) for r in e['r_per_cycle'])} | {_fmt(e['r_pooled'], 2)} | "
                         f"{e['misfit_rms']:.3f} |")
        lines += ["", "### At their bounds", ""]
        for k, v in leg["at_bounds"].items():
            lines.append(f"- {k}: {len(v)}" + (f" ({', '.join(v)})" if v else ""))
        lines += ["", "### Muscles", "",
                  "| muscle | lMo generic (m) | lMo ratio | lTs generic (m) | lTs ratio | l̃M at longest | "
                  "l̃M at shortest |", "|---|---|---|---|---|---|---|"]
        for m in leg["muscles"]:
            lines.append(f"| {m['muscle']} | {m['lMo_generic_m']:.4f} | {m['lMo_ratio']:.3f} | "
                         f"{m['lTs_generic_m']:.4f} | {m['lTs_ratio']:.3f} | {m['lM_tilde_at_longest']:.3f} | "
                         f"{m['lM_tilde_at_shortest']:.3f} |")
        lines.append("")
    if rep["similarity"]:
        sim = rep["similarity"]
        lines += ["## Left/right similarity at ±5 %", "",
                  f"- lMo: {len(sim['lMo_at_bound'])} of the muscle pairs ({', '.join(sim['lMo_at_bound'])})",
                  f"- lTs: {len(sim['lTs_at_bound'])} ({', '.join(sim['lTs_at_bound'])})", ""]
    return "\n".join(lines)


def write_fit_report(out: Path, rep: dict) -> None:
    atomic_write_text(out / "fit_report.json", json.dumps(rep, indent=2) + "\n")
    atomic_write_text(out / "fit_report.md", fit_report_markdown(rep) + "\n")


def comparison(problem, generic, estimated, stored) -> dict:
    """Per muscle of the estimated legs: lMo and lTs ratios to generic, estimated and stored, and
    per leg the Pearson r of the ratios, their median absolute difference and the bound counts."""
    rows, legs = [], {}
    for leg in problem.legs:
        sub = []
        for m in leg.muscles:
            i = generic.index(m)
            row = {"muscle": m}
            for attr in ("lMo", "lTs"):
                g = getattr(generic, attr)[i]
                row[f"{attr}_ratio_estimated"] = float(getattr(estimated, attr)[i] / g)
                row[f"{attr}_ratio_stored"] = float(getattr(stored, attr)[i] / g)
            sub.append(row)
        rows += sub
        summary = {}
        for attr in ("lMo", "lTs"):
            e = np.array([r[f"{attr}_ratio_estimated"] for r in sub])
            s = np.array([r[f"{attr}_ratio_stored"] for r in sub])
            count = lambda v, b: int(np.sum(np.abs(v - b) <= BOUND_TOLERANCE))  # noqa: E731
            summary[attr] = {"r": pearson(e, s), "median_abs_difference": float(np.median(np.abs(e - s))),
                             "at_lower_bound": {"estimated": count(e, RATIO_BOUNDS[0]),
                                                "stored": count(s, RATIO_BOUNDS[0])},
                             "at_upper_bound": {"estimated": count(e, RATIO_BOUNDS[1]),
                                                "stored": count(s, RATIO_BOUNDS[1])}}
        legs[leg.side] = summary
    return {"stored": stored.source, "units": "ratios to the generic value (-)", "legs": legs, "muscles": rows}


def comparison_markdown(comp: dict) -> str:
    lines = ["# Estimated against stored muscle parameters", "", f"Stored: `{comp['stored']}`. "
             "Ratios to the generic values (–); the bounds of the estimation are 0.5 and 2.", ""]
    lines += ["| leg | parameter | r (ratios) | median abs. difference | at 0.5× (est. / stored) | "
              "at 2× (est. / stored) |", "|---|---|---|---|---|---|"]
    for side, s in comp["legs"].items():
        for attr, v in s.items():
            lines.append(f"| {side} | {attr} | {_fmt(v['r'], 2)} | {v['median_abs_difference']:.3f} | "
                         f"{v['at_lower_bound']['estimated']} / {v['at_lower_bound']['stored']} | "
                         f"{v['at_upper_bound']['estimated']} / {v['at_upper_bound']['stored']} |")
    lines += ["", "| muscle | lMo ratio, estimated | lMo ratio, stored | lTs ratio, estimated | lTs ratio, stored |",
              "|---|---|---|---|---|"]
    for r in comp["muscles"]:
        lines.append(f"| {r['muscle']} | {r['lMo_ratio_estimated']:.3f} | {r['lMo_ratio_stored']:.3f} | "
                     f"{r['lTs_ratio_estimated']:.3f} | {r['lTs_ratio_stored']:.3f} |")
    return "\n".join(lines)


def comparison_figure(comp: dict, path: Path) -> Path:
    """Two panels (lMo, lTs): estimated ratio to generic against the stored one, per muscle,
    markers by leg, the identity and the bounds drawn."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4.8), constrained_layout=True)
    styles = {"l": dict(marker="o", color="tab:blue", label="left leg"),
              "r": dict(marker="^", color="tab:orange", label="right leg")}
    titles = {"lMo": "optimal fiber length lMo", "lTs": "tendon slack length lTs"}
    for ax, attr in zip(axes, ("lMo", "lTs")):
        for side, st in styles.items():
            rows = [r for r in comp["muscles"] if r["muscle"].endswith("_" + side)]
            if rows:
                ax.scatter([r[f"{attr}_ratio_stored"] for r in rows], [r[f"{attr}_ratio_estimated"] for r in rows],
                           s=22, alpha=0.75, linewidths=0, **st)
        lo, hi = RATIO_BOUNDS
        ax.plot([lo, hi], [lo, hi], color="0.4", lw=0.8, label="equal")
        for b in (lo, hi):
            ax.axhline(b, color="0.7", lw=0.6, ls="--")
            ax.axvline(b, color="0.7", lw=0.6, ls="--")
        ax.set_xlim(lo - 0.08, hi + 0.08)
        ax.set_ylim(lo - 0.08, hi + 0.08)
        ax.set_aspect("equal")
        ax.set_xlabel(f"stored {attr} / generic {attr} (–)")
        ax.set_ylabel(f"predgait {attr} / generic {attr} (–)")
        ax.set_title(titles[attr])
        ax.legend(loc="upper left", fontsize=8)
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def write_comparison(out: Path, comp: dict) -> None:
    atomic_write_text(out / "comparison.json", json.dumps(comp, indent=2) + "\n")
    atomic_write_text(out / "comparison.md", comparison_markdown(comp) + "\n")
    comparison_figure(comp, out / "parameter_ratios.png")
