"""Write everything about one solve into a results folder.

``write_results`` writes (each file atomically; ``summary.json`` last, so its presence means
the folder is complete)::

    trajectories.nc       GaitTrajectory as NetCDF-4 (h5netcdf), time from 0 s
    kinematics.mot        joint angles (deg; translations m; the model's coordinate names)
                          over the full cycle from right heel strike; a tracked window as solved,
                          in the data's time (``time_origin_s`` of the summary)
    grf.mot               GRFs (N), centres of pressure (m), free torques (N·m), same cycle and time
    external_loads.xml    OpenSim ExternalLoads applying grf.mot to the contact bodies
    figures/*.png         Fig-2-style panels (against the measured mean ± 2 SD when there is one)
    summary_schema.json   units and a one-line definition of every summary key (analysis.summary_schema)
    summary.json          solver outcome, cost terms and gait metrics (units in the key names)

What differs between models (experimental data or None, contact bodies, calcaneus points,
panels, half cycle) comes in a :class:`~predgait.analysis.spec.ReportSpec`. A symmetric half
cycle is written to ``trajectories.nc`` as solved (N points) and unfolded into the full stride
(2N points) for everything else. A metric that cannot be computed (e.g. the COT of a model
without metabolic rates) is null, with its reason under ``metric_errors``.

A non-converged result is written the same way; its summary has ``success: false``.
"""
from __future__ import annotations

import json
import math
import os
import sys
from pathlib import Path

import numpy as np

from ..data.motion import atomic_write_text
from . import metrics as M
from .export import write_grf_files, write_kinematics_mot
from .folders import fingerprint_files
from .plausibility import plausibility_warnings
from .figures import plot_gait_figures
from .halfcycle import add_points, unfold_half_cycle
from .spec import ReportSpec, system_report
from .trajectory import GaitTrajectory

__all__ = ["gait_metrics", "write_results", "jsonable", "solver_section", "SUMMARY_FILE"]

SUMMARY_FILE = "summary.json"


def jsonable(x):
    """``x`` with numpy scalars/arrays turned into Python values and NaN/inf into None."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, (np.bool_, bool)):
        return bool(x)
    if isinstance(x, (np.integer, int)):
        return int(x)
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(float(x)) else None
    if x is None or isinstance(x, str):
        return x
    if isinstance(x, os.PathLike):
        return os.fspath(x)
    return str(x)


def _cot(traj: GaitTrajectory) -> float:
    if "metabolic_rate" not in traj:
        raise LookupError("the model has no metabolic energy model (no metabolic rates)")
    return M.cost_of_transport(traj["metabolic_rate"], traj.mass, traj.time, traj.forward_position())


def _stride(points: dict, end_offset: int = 0) -> float:
    """Stride length (m) from the right calcaneus: rows 0 → mesh point N − ``end_offset`` (the
    whole cycle when the quantity has its end point and the offset is 0), else the reference's rows
    0 → N−1."""
    p = np.asarray(points["values"], float)
    if points["end"] is not None:
        p = np.vstack([p, np.asarray(points["end"], float).reshape(1, 3)])
        if end_offset > 0:
            p = p[:p.shape[0] - end_offset]
    return M.stride_length(p)


def gait_metrics(traj: GaitTrajectory, experimental: dict | None = None,
                 threshold: float = M.HEEL_STRIKE_THRESHOLD_N, spec: ReportSpec | None = None,
                 right_heel_strike_n: float | None = None) -> tuple[dict, dict]:
    """The summary's gait metrics of the full cycle ``traj`` and the errors of those that could
    not be computed.

    ``experimental``: side → ExperimentalData (knee RMSE; default ``spec.experimental``).
    ``spec``: calcaneus points and knee coordinates (default: the child's names). Returns
    (metrics, errors). ``right_heel_strike_n``: the right heel strike's own threshold (N; default
    ``threshold``, which also gives the left heel strike and the stance phases). A metric that fails (no metabolic model, no heel strike in an unconverged
    iterate) is None and its reason is in errors.
    """
    heel = dict(spec.heel_points) if spec else {s: f"point_calcn_{s}" for s in ("r", "l")}
    knee = (dict(spec.knee) if spec.knee else {}) if spec else {s: f"knee_flex_{s}" for s in ("r", "l")}
    ksign = float(spec.knee_flexion_sign) if spec else 1.0
    if experimental is None and spec is not None:
        experimental = spec.experimental
    out: dict = {}
    errors: dict = {}

    def put(key, fn):
        try:
            out[key] = fn()
        except Exception as exc:  # noqa: BLE001 - reported, not hidden
            out[key] = None
            errors[key] = f"{type(exc).__name__}: {exc}"

    x = traj.forward_position()

    def heel_point(s):
        qn = traj.quantities[heel[s]]
        return {"values": qn.values, "end": qn.end}

    put("cot_j_per_kg_m", lambda: _cot(traj))
    put("stride_length_m", lambda: _stride(heel_point("r"), spec.stride_end_offset if spec else 0))
    put("gait_cycle_s", lambda: M.gait_cycle_duration(traj.time))
    if "half_cycle_s" in traj.attrs:
        out["half_cycle_s"] = float(traj.attrs["half_cycle_s"])
    try:
        sw = M.step_width(traj[heel["r"]], traj[heel["l"]])
    except (KeyError, ValueError) as exc:
        sw = (None, None)
        errors["step_width_m"] = f"{type(exc).__name__}: {exc}"
    out["step_width_m"] = {"mean": sw[0], "std": sw[1]}
    put("speed_m_per_s", lambda: M.average_speed(x, traj.tf))
    put("constrained_speed_m_per_s", lambda: M.average_speed(x, traj.tf, full_cycle=False))
    cyc = {"r": traj.cycle("r", right_heel_strike_n or threshold), "l": traj.cycle("l", threshold)}
    out["heel_strike"] = {("right" if s == "r" else "left"): {"mesh_index": c.start, "found": c.found,
                                                                "threshold_n": c.threshold}
                          for s, c in cyc.items()}
    rmse, stance, stance_min = {}, {}, {}
    deg = 180.0 / np.pi
    for s, side in (("r", "right"), ("l", "left")):
        if s not in knee:
            stance[side] = stance_min[side] = rmse[side] = None
            errors[f"knee_rmse_deg.{side}"] = errors[f"stance_knee_flexion_deg.{side}"] = "no knee coordinate"
            continue
        kflex = ksign * traj.column("q", knee[s]) * deg
        vgrf = traj[f"grf_{s}"][:, 1]
        stance[side] = M.stance_knee_flexion(kflex, vgrf, threshold)
        stance_min[side] = M.stance_knee_flexion(kflex, vgrf, threshold, "min")
        e = (experimental or {}).get(s)
        if e is None:
            rmse[side] = None
            errors[f"knee_rmse_deg.{side}"] = "no experimental data"
        elif not cyc[s].found:
            rmse[side] = None
            errors[f"knee_rmse_deg.{side}"] = f"no {side} heel strike (vertical GRF never crosses {threshold} N)"
        else:
            rmse[side] = M.knee_rmse_deg(cyc[s].rotate(kflex), ksign * e.Q.mean[:, e.Q.index(knee[s])])
    out["knee_rmse_deg"] = rmse
    out["stance_knee_flexion_deg"] = stance
    out["stance_knee_flexion_min_deg"] = stance_min
    if experimental:
        ref = {}
        for s, side in (("r", "right"), ("l", "left")):
            e = experimental.get(s)
            if e is not None and s in knee:
                kn = ksign * e.Q.mean[:, e.Q.index(knee[s])]
                ref[side] = M.stance_knee_flexion(kn, e.GRF.mean[:, e.GRF.index(f"Vertical-{s}")], threshold)
        out["measured_stance_knee_flexion_deg"] = ref
    try:   # cadence, stance and double support, knee and GRF peaks, gait events (analysis.measures)
        from .measures import cycle_measures

        more, more_errors = cycle_measures(traj, knee or None, ksign,
                                           {"r": right_heel_strike_n or threshold, "l": threshold})
        out.update({k: v for k, v in more.items() if k not in out})
        errors.update({k: v for k, v in more_errors.items() if k not in errors})
    except Exception as exc:  # noqa: BLE001 - reported, not hidden
        errors["cycle_measures"] = f"{type(exc).__name__}: {exc}"
    return out, errors


def solver_section(summary: dict) -> dict:
    """The ``solver`` section of a summary, gathered from its other keys (so that it can be
    built for a summary written without one): status, objective (–), iterations, wall time,
    time per iteration, function-evaluation and IPOPT/linear-algebra time, build time and
    every guess's summed wall time (s), Hessian approximation, largest constraint violation,
    NLP size, peak memory (MiB) and the IPOPT runs of a phased solve."""
    sc = summary.get("scenario") if isinstance(summary.get("scenario"), dict) else {}
    timing = summary.get("timing") if isinstance(summary.get("timing"), dict) else {}
    nlp = summary.get("nlp") if isinstance(summary.get("nlp"), dict) else {}
    it, wall = summary.get("iterations"), summary.get("wall_time_s")
    guesses = [g for g in summary.get("guesses") or [] if isinstance(g, dict)]
    walls = [g.get("wall_time_s") for g in guesses if isinstance(g.get("wall_time_s"), (int, float))]
    phases = list(summary.get("solver_phases") or [])
    hess = (phases[0].get("hessian_approximation") if phases and isinstance(phases[0], dict) else None) \
        or (sc.get("solver") or {}).get("hessian_approximation")
    return {"status": summary.get("status"), "success": summary.get("success"),
            "selected_guess": sc.get("selected_guess"), "objective": summary.get("objective"),
            "iterations": it, "wall_time_s": wall,
            "time_per_iteration_s": wall / it if isinstance(wall, (int, float)) and isinstance(it, int) and it > 0
            else None,
            "all_guesses_wall_time_s": sum(walls) if walls else None, "build_time_s": sc.get("build_time_s"),
            "function_evaluations_s": timing.get("function_evaluations_s"),
            "ipopt_and_linear_algebra_s": timing.get("ipopt_and_linear_algebra_s"),
            "hessian_approximation": hess, "max_constraint_violation": summary.get("max_constraint_violation"),
            "n_variables": nlp.get("n_variables"), "n_constraints": nlp.get("n_constraints"),
            "mesh_intervals": nlp.get("mesh_intervals"), "peak_rss_mib": summary.get("peak_rss_mib"),
            "phases": phases}


def _peak_rss_mib() -> float | None:
    """Peak resident memory of this process so far (MiB), None where unknown."""
    try:
        import resource
    except ImportError:   # Windows
        return None
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return float(rss) / (1024.0 * 1024.0 if sys.platform == "darwin" else 1024.0)


def write_results(out_dir: str | os.PathLike, gp, nlp, result, guesses: list[dict],
                  extra: dict | None = None, report: ReportSpec | None = None,
                  right_heel_strike_n: float | None = None) -> dict:
    """Write the results folder of one solve (see module doc) and return the summary dict.

    Args:
        out_dir: folder (created). gp: GaitProblem. nlp: TranscribedNLP. result: SolveResult.
        guesses: one dict per initial guess tried (e.g. name, objective, status).
        extra: scenario description, stored under ``scenario``.
        report: the model's :class:`ReportSpec` (default :func:`system_report` of ``gp``, without
            measured bands).
        right_heel_strike_n: vertical-GRF threshold (N) of the right heel strike the cycle is cut
            at (default :data:`~predgait.analysis.metrics.HEEL_STRIKE_THRESHOLD_N`).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if report is None:
        report = system_report(gp)
    name = str((extra or {}).get("name", out.name))
    solved = add_points(GaitTrajectory.from_solution(gp, nlp, result.w, name=name), report.points)
    solved.write_netcdf(out / "trajectories.nc")
    traj = unfold_half_cycle(solved, report.antisymmetric) if report.half_cycle else solved
    right = traj.cycle("r", right_heel_strike_n or M.HEEL_STRIKE_THRESHOLD_N)
    tracked = gp.extras.get("tracking_spec")
    origin = 0.0
    if tracked is not None:   # a fixed window, not a cycle: its files keep the data's time
        right = M.CycleReconstruction(0, "r", False, right.threshold, np.zeros(right.n))
        origin = float(tracked.initial_time)
    write_kinematics_mot(out / "kinematics.mot", traj, right, translations=report.translations, time_origin_s=origin)
    write_grf_files(out / "grf.mot", out / "external_loads.xml", traj, right, bodies=dict(report.contact_bodies),
                    heel_points=dict(report.heel_points), time_origin_s=origin)
    figs = plot_gait_figures(traj, report.experimental, out / "figures", joints=report.joints,
                             muscles=report.muscles, emg=report.emg, translations=report.translations)

    gm, errors = gait_metrics(traj, spec=report, right_heel_strike_n=right_heel_strike_n)
    if report.synergies is not None:
        from .synergies import gait_synergy_similarity

        n = int(getattr(gp.settings, "synergies", 0) or report.synergy_count)
        try:
            gm["synergy_similarity"] = gait_synergy_similarity(traj, report.synergies, n)
        except (ValueError, KeyError, IndexError) as e:
            gm["synergy_similarity"] = None
            errors["synergy_similarity"] = str(e)
    viol = nlp.constraint_violation(result.w)
    summary = {
        "status": result.status, "success": bool(result.success), "iterations": int(result.iterations),
        "wall_time_s": float(result.wall_time_s), "objective": float(result.objective),
        "cost_terms": nlp.cost_contributions(result.w),
        **gm,
        "guesses": list(guesses),
        "nlp": {"n_variables": int(nlp.n_variables), "n_constraints": int(nlp.n_constraints),
                "mesh_intervals": int(nlp.layout.N)},
        "max_constraint_violation": max(viol.values()) if viol else 0.0,
        "imposed_speed_m_per_s": float(gp.settings.speed),
        "time_origin_s": origin,
        "half_cycle_unfolded": bool(report.half_cycle),
        "contact_bodies": dict(report.contact_bodies),
        "constraint_violation": viol,
        "timing": dict(result.timing),
        "solver_phases": list(getattr(result, "phases", None) or []),
        "peak_rss_mib": _peak_rss_mib(),
        "scenario": dict(extra or {}),
        "metric_errors": errors,
        "files": {"trajectories": "trajectories.nc", "kinematics": "kinematics.mot", "grf": "grf.mot",
                  "external_loads": "external_loads.xml",
                  "figures": [str(p.relative_to(out)) for p in figs]},
    }
    summary["fingerprint"] = fingerprint_files(out)   # the result files just written (analysis.folders)
    ft = getattr(gp.settings, "final_time", None)
    summary["warnings"] = plausibility_warnings(traj, summary, None if ft is None else tuple(ft[:2]), solved.tf)
    summary["solver"] = solver_section(summary)
    summary = jsonable(summary)
    try:   # what each key means (a failure costs the explanation, never the result)
        from .summary_schema import write_summary_schema

        write_summary_schema(out, summary)
    except Exception as exc:  # noqa: BLE001 - reported, not hidden
        sys.stderr.write(f"summary_schema.json not written: {type(exc).__name__}: {exc}\n")
    atomic_write_text(out / SUMMARY_FILE, json.dumps(summary, indent=2, allow_nan=False) + "\n")
    return summary
