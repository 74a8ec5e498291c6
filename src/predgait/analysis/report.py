"""Write everything about one solve into a results folder.

``write_results`` writes (each file atomically; ``summary.json`` last, so its presence means
the folder is complete)::

    trajectories.nc       GaitTrajectory as NetCDF-4 (h5netcdf)
    kinematics.mot        joint angles (deg; translations m) from right heel strike
    grf.mot               GRFs (N), centres of pressure (m), free torques (N·m), same cycle
    external_loads.xml    OpenSim ExternalLoads applying grf.mot to foot_r / foot_l
    figures/*.png         Fig-2-style panels against the measured mean ± 2 SD
    summary.json          solver outcome, cost terms and gait metrics (units in the key names)

A non-converged result is written the same way; its summary has ``success: false``.
"""
from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np

from ..data.motion import atomic_write_text
from ..data.predictcpgait import load_experimental_data
from . import metrics as M
from .export import write_grf_files, write_kinematics_mot
from .figures import plot_gait_figures
from .trajectory import GaitTrajectory

__all__ = ["gait_metrics", "write_results", "jsonable", "SUMMARY_FILE"]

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


def gait_metrics(traj: GaitTrajectory, experimental: dict | None = None,
                 threshold: float = M.HEEL_STRIKE_THRESHOLD_N) -> tuple[dict, dict]:
    """The summary's gait metrics of ``traj`` and the errors of those that could not be computed.

    ``experimental``: side → ExperimentalData (for the knee RMSE). Returns (metrics, errors);
    a metric that fails (e.g. no heel strike in an unconverged iterate) is None and its
    message is in errors.
    """
    out: dict = {}
    errors: dict = {}

    def put(key, fn):
        try:
            out[key] = fn()
        except Exception as exc:  # noqa: BLE001 - reported, not hidden
            out[key] = None
            errors[key] = f"{type(exc).__name__}: {exc}"

    x = traj.forward_position()
    put("cot_j_per_kg_m", lambda: M.cost_of_transport(traj["metabolic_rate"], traj.mass, traj.time, x))
    put("stride_length_m", lambda: M.stride_length(traj["point_calcn_r"]))
    put("gait_cycle_s", lambda: M.gait_cycle_duration(traj.time))
    sw = M.step_width(traj["point_calcn_r"], traj["point_calcn_l"])
    out["step_width_m"] = {"mean": sw[0], "std": sw[1]}
    put("speed_m_per_s", lambda: M.average_speed(x, traj.tf))
    put("constrained_speed_m_per_s", lambda: M.average_speed(x, traj.tf, full_cycle=False))
    cyc = {s: traj.cycle(s, threshold) for s in ("r", "l")}
    out["heel_strike"] = {("right" if s == "r" else "left"): {"mesh_index": c.start, "found": c.found,
                                                                "threshold_n": c.threshold}
                          for s, c in cyc.items()}
    rmse, stance, stance_min = {}, {}, {}
    deg = 180.0 / np.pi
    for s, side in (("r", "right"), ("l", "left")):
        knee = traj.column("q", f"knee_flex_{s}") * deg
        vgrf = traj[f"grf_{s}"][:, 1]
        stance[side] = M.stance_knee_flexion(knee, vgrf, threshold)
        stance_min[side] = M.stance_knee_flexion(knee, vgrf, threshold, "min")
        e = (experimental or {}).get(s)
        if e is None:
            rmse[side] = None
            errors[f"knee_rmse_deg.{side}"] = "no experimental data"
        elif not cyc[s].found:
            rmse[side] = None
            errors[f"knee_rmse_deg.{side}"] = f"no {side} heel strike (vertical GRF never crosses {threshold} N)"
        else:
            rmse[side] = M.knee_rmse_deg(cyc[s].rotate(knee), e.Q.mean[:, e.Q.index(f"knee_flex_{s}")])
    out["knee_rmse_deg"] = rmse
    out["stance_knee_flexion_deg"] = stance
    out["stance_knee_flexion_min_deg"] = stance_min
    if experimental:
        ref = {}
        for s, side in (("r", "right"), ("l", "left")):
            e = experimental.get(s)
            if e is not None:
                knee = e.Q.mean[:, e.Q.index(f"knee_flex_{s}")]
                ref[side] = M.stance_knee_flexion(knee, e.GRF.mean[:, e.GRF.index(f"Vertical-{s}")], threshold)
        out["measured_stance_knee_flexion_deg"] = ref
    return out, errors


def write_results(out_dir: str | os.PathLike, gp, nlp, result, guesses: list[dict], files,
                  extra: dict | None = None) -> dict:
    """Write the results folder of one solve (see module doc) and return the summary dict.

    Args:
        out_dir: folder (created). gp: GaitProblem. nlp: TranscribedNLP. result: SolveResult.
        guesses: one dict per initial guess tried (e.g. name, objective, status).
        files: SubjectFiles (experimental data for figures and knee RMSE).
        extra: scenario description, stored under ``scenario``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    name = str((extra or {}).get("name", out.name))
    traj = GaitTrajectory.from_solution(gp, nlp, result.w, name=name)
    exp = {s: load_experimental_data(files.experimental(s)) for s in ("r", "l")}

    traj.write_netcdf(out / "trajectories.nc")
    right = traj.cycle("r")
    write_kinematics_mot(out / "kinematics.mot", traj, right)
    write_grf_files(out / "grf.mot", out / "external_loads.xml", traj, right)
    figs = plot_gait_figures(traj, exp, out / "figures")

    gm, errors = gait_metrics(traj, exp)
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
        "constraint_violation": viol,
        "timing": dict(result.timing),
        "scenario": dict(extra or {}),
        "metric_errors": errors,
        "files": {"trajectories": "trajectories.nc", "kinematics": "kinematics.mot", "grf": "grf.mot",
                  "external_loads": "external_loads.xml",
                  "figures": [str(p.relative_to(out)) for p in figs]},
    }
    summary = jsonable(summary)
    atomic_write_text(out / SUMMARY_FILE, json.dumps(summary, indent=2, allow_nan=False) + "\n")
    return summary
