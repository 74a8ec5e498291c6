"""``summary_schema.json``: what each key of a run's ``summary.json`` means, with its units.

:func:`summary_schema` returns a JSON Schema (draft 2020-12) of ``summary.json`` whose every
property carries a one-line ``description`` and, for numbers, ``units`` (an annotation keyword:
``"1"`` for dimensionless ratios, ``"count"`` for counts, ``"%"`` for percentages of the gait
cycle, ``"BW"`` for body weights). Given a summary, the names of its cost terms and constraint
blocks are listed too. :func:`write_summary_schema` writes it beside the summary; every run
folder gets one from :func:`~predgait.analysis.report.write_results`, older folders from
``predgait report DIR``.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

__all__ = ["summary_schema", "write_summary_schema", "SCHEMA_FILE", "COST_TERM_DEFINITIONS", "undocumented_keys"]

SCHEMA_FILE = "summary_schema.json"
_NUM = ["number", "null"]


def _num(units: str, description: str, kind=_NUM) -> dict:
    return {"type": kind, "units": units, "description": description}


def _sided(units: str, description: str) -> dict:
    return {"type": ["object", "null"], "units": units, "description": description + " (per leg)",
            "properties": {"right": _num(units, "right leg"), "left": _num(units, "left leg")}}


def _obj(description: str, properties: dict | None = None, **extra) -> dict:
    d = {"type": ["object", "null"], "description": description, **extra}
    if properties:
        d["properties"] = properties
    return d


#: cost term → one-line definition (docs/formulation.md, "Cost"); each term is its weight times
#: the integral over the cycle of the mean over muscles, joints or actuators, divided by the
#: distance walked (the tracking term is not)
COST_TERM_DEFINITIONS = {
    "metabolic_energy": "weight · mean over muscles of the squared metabolic rate Ė (W) per body mass, integrated "
                        "over the cycle, per distance walked",
    "muscle_activity": "weight · mean over muscles of the feed-forward activation to the 10th power",
    "joint_acceleration": "weight · mean over joints of the squared scaled joint accelerations",
    "passive_torque": "weight · mean over joints of the squared passive joint torques (N·m)",
    "actuator_excitation": "weight · mean over the trunk actuators of their squared excitations",
    "activation_rate": "weight · mean of the squared scaled activation derivatives",
    "tendon_force_rate": "weight · mean of the squared scaled tendon-force derivatives",
    "kinematics_tracking": "weight · mean squared difference between the scaled joint angles and the typically "
                           "developing child's (not divided by distance)",
}

_TIMING = {
    "function_evaluations_s": _num("s", "wall time IPOPT spent evaluating the NLP functions and derivatives "
                                        "(sum of the t_wall_nlp_* entries)"),
    "ipopt_and_linear_algebra_s": _num("s", "the rest of the solve's wall time: IPOPT itself and the linear "
                                            "solver (MUMPS)"),
}


def _schema_properties() -> dict:
    side_bool = {"type": "boolean"}
    hs_side = _obj("heel strike of this leg", {
        "mesh_index": _num("count", "mesh point (0 … N−1) where the leg's cycle starts: the first sample after "
                                    "the last one with vertical GRF below threshold_n", ["integer", "null"]),
        "found": {**side_bool, "description": "false when the vertical GRF never crosses the threshold (the "
                                              "cycle then starts at mesh point 0)"},
        "threshold_n": _num("N", "vertical-GRF threshold of the heel strike")})
    syn_side = _obj("synergies of this leg's predicted activations against the child's experimental ones", {
        "n": _num("count", "synergies per leg", ["integer", "null"]),
        "vaf": _num("1", "variance of the predicted activations accounted for by the n synergies"),
        "pairs": {"type": "array", "description": "index of the experimental synergy paired with each predicted one"},
        "weights_r": {"type": "array", "units": "1", "description": "Pearson r of the paired synergy weights"},
        "weights_r2": {"type": "array", "units": "1", "description": "R² of the paired weights (experimental as "
                                                                     "reference)"},
        "mean_weights_r": _num("1", "mean of weights_r"),
        "mean_weights_r2": _num("1", "mean of weights_r2"),
        "activations_r": {"type": ["array", "null"], "units": "1",
                          "description": "Pearson r of the paired activation profiles over the cycle"},
        "mean_activations_r": _num("1", "mean of activations_r"),
        "aligned_to_heel_strike": {**side_bool, "description": "the predicted profiles start at this leg's heel "
                                                               "strike"}})
    guess = _obj("one initial guess's solve", {
        "guess": {"type": "string", "description": "guess label (td, cp, previous:…, run:…)"},
        "status": {"type": "string", "description": "IPOPT return status"},
        "success": {**side_bool, "description": "IPOPT converged"},
        "objective": _num("1", "optimal (or last) objective"),
        "iterations": _num("count", "IPOPT iterations", ["integer", "null"]),
        "wall_time_s": _num("s", "wall time of the solve"),
        "max_infeasibility": _num("residual units", "largest constraint violation at the last iterate"),
        "selected": {**side_bool, "description": "this guess's solution is the folder's result"},
        "trace": {"type": "array", "description": "[iteration, objective (1), constraint violation] every 10 "
                                                  "iterations and at the last"},
        "phases": {"type": "array", "description": "one record per IPOPT run of the solve (see solver_phases)"},
        "stages": {"type": "array", "description": "mesh-continuation stages: one outcome per mesh"}})
    phase = _obj("one IPOPT run of a phased solve", {
        "hessian_approximation": {"type": "string", "description": "limited-memory (L-BFGS) or exact"},
        "status": {"type": "string", "description": "IPOPT return status of this run"},
        "iterations": _num("count", "iterations of this run", ["integer", "null"]),
        "wall_time_s": _num("s", "wall time of this run"),
        "objective": _num("1", "objective at the run's end"),
        "slowdown": _num("1", "in records that have it: the CPU-time slowdown that ended the run, or null"),
        "stall": _num("1", "relative objective decrease that ended the run (exact_hessian_on_stall), or null")})
    solver = _obj("the selected solve, gathered in one place (the same numbers as the top-level keys)", {
        "status": {"type": "string", "description": "IPOPT return status"},
        "success": {**side_bool, "description": "IPOPT converged"},
        "selected_guess": {"type": ["string", "null"], "description": "label of the guess whose solution this is"},
        "objective": _num("1", "optimal objective"),
        "iterations": _num("count", "IPOPT iterations of the selected solve", ["integer", "null"]),
        "wall_time_s": _num("s", "wall time of the selected solve"),
        "time_per_iteration_s": _num("s", "wall_time_s / iterations"),
        "all_guesses_wall_time_s": _num("s", "summed wall time of every guess's solve"),
        "build_time_s": _num("s", "building and transcribing the problem"),
        "function_evaluations_s": _TIMING["function_evaluations_s"],
        "ipopt_and_linear_algebra_s": _TIMING["ipopt_and_linear_algebra_s"],
        "hessian_approximation": {"type": ["string", "null"], "description": "IPOPT Hessian of the (first) phase"},
        "max_constraint_violation": _num("residual units", "largest constraint violation of the solution"),
        "n_variables": _num("count", "NLP variables", ["integer", "null"]),
        "n_constraints": _num("count", "NLP constraints", ["integer", "null"]),
        "mesh_intervals": _num("count", "mesh intervals N", ["integer", "null"]),
        "peak_rss_mib": _num("MiB", "peak resident memory of the process that wrote the result"),
        "phases": {"type": "array", "items": phase, "description": "one record per IPOPT run (phased solves)"}})
    props = {
        "status": {"type": "string", "description": "IPOPT return status of the selected solve"},
        "success": {"type": "boolean", "description": "the selected solve converged"},
        "iterations": _num("count", "IPOPT iterations of the selected solve", ["integer", "null"]),
        "wall_time_s": _num("s", "wall time of the selected solve"),
        "objective": _num("1", "optimal objective (sum of cost_terms)"),
        "cost_terms": _obj("each cost term's contribution to the objective (they sum to it)", units="1"),
        "cot_j_per_kg_m": _num("J/(kg·m)", "metabolic cost of transport: energy over the cycle (muscles' rates plus "
                                           "1.2 W/kg basal) per body mass and per distance walked"),
        "stride_length_m": _num("m", "horizontal displacement of the right calcaneus over the cycle"),
        "gait_cycle_s": _num("s", "duration of the full gait cycle"),
        "half_cycle_s": _num("s", "duration of the solved half cycle (symmetric problems)"),
        "step_width_m": _obj("mediolateral distance |z_calcn,r − z_calcn,l| over the cycle", {
            "mean": _num("m", "mean over the mesh points"), "std": _num("m", "standard deviation (ddof = 1)")},
            units="m"),
        "speed_m_per_s": _num("m/s", "average forward speed: pelvis forward displacement from mesh point 0 to N "
                                     "divided by the cycle duration"),
        "constrained_speed_m_per_s": _num("m/s", "the constrained speed: displacement from mesh point 0 to N−1 "
                                                 "divided by the cycle duration (equals imposed_speed_m_per_s)"),
        "imposed_speed_m_per_s": _num("m/s", "the speed the problem imposes"),
        "time_origin_s": _num("s", "time of the first sample in kinematics.mot and grf.mot: a tracked window's "
                                   "start in the data's time, else 0"),
        "heel_strike": _obj("where each leg's cycle starts", {"right": hs_side, "left": hs_side}),
        "heel_strike_percent": _sided("%", "heel strike in % of the solved cycle from its mesh point 0"),
        "toe_off_percent": _sided("%", "toe-off (first sample after heel strike with vertical GRF below the "
                                       "threshold) in % of that leg's cycle from its heel strike"),
        "events_percent_of_right_cycle": _obj("gait events in % of the cycle from right heel strike", {
            "left_toe_off": _num("%", "left toe-off"), "left_heel_strike": _num("%", "left heel strike"),
            "right_toe_off": _num("%", "right toe-off")}, units="%"),
        "cadence_steps_per_min": _num("steps/min", "two steps per gait cycle: 120 / gait_cycle_s"),
        "stance_percent": _sided("%", "share of the cycle with the foot's vertical GRF at or above 30 N"),
        "double_support_percent": _num("%", "share of the cycle with both feet's vertical GRFs at or above 30 N"),
        "peak_knee_flexion_stance_deg": _sided("deg", "largest knee flexion while the foot's vertical GRF ≥ 30 N"),
        "peak_knee_flexion_swing_deg": _sided("deg", "largest knee flexion while the foot's vertical GRF < 30 N"),
        "peak_vertical_grf_bw": _sided("BW", "largest vertical ground reaction force on the foot, in body weights "
                                             "(m·9.81 N)"),
        "peak_braking_grf_bw": _sided("BW", "most negative (backward) fore-aft ground reaction force on the foot"),
        "peak_propulsive_grf_bw": _sided("BW", "largest forward fore-aft ground reaction force on the foot"),
        "knee_rmse_deg": _sided("deg", "RMSE of the knee angle over the leg's cycle against the measured mean cycle"),
        "stance_knee_flexion_deg": _sided("deg", "mean knee flexion during stance (vertical GRF ≥ 30 N)"),
        "stance_knee_flexion_min_deg": _sided("deg", "smallest knee flexion during stance"),
        "measured_stance_knee_flexion_deg": _sided("deg", "mean knee flexion during stance of the measured mean "
                                                          "cycle"),
        "synergy_similarity": _obj("muscle synergies of the prediction against the child's experimental synergies",
                                   {"r": syn_side, "l": syn_side}),
        "guesses": {"type": "array", "items": guess, "description": "every initial guess's solve"},
        "nlp": _obj("size of the transcribed problem", {
            "n_variables": _num("count", "NLP variables", ["integer", "null"]),
            "n_constraints": _num("count", "NLP constraints", ["integer", "null"]),
            "mesh_intervals": _num("count", "mesh intervals N", ["integer", "null"])}),
        "max_constraint_violation": _num("residual units", "largest constraint violation (N, N·m, m or 1, by block)"),
        "constraint_violation": _obj("largest violation per constraint block, in the block's residual units"),
        "half_cycle_unfolded": {"type": "boolean", "description": "the solution is a symmetric half cycle, unfolded "
                                                                  "into the full cycle for figures and metrics"},
        "contact_bodies": _obj("side → body the ground reaction loads act on"),
        "timing": _obj("IPOPT's timing statistics of the selected solve (t_proc_*: CPU s, t_wall_*: wall s)",
                       dict(_TIMING), units="s"),
        "solver_phases": {"type": "array", "items": phase, "description": "one record per IPOPT run of the "
                                                                          "selected solve (phased solves)"},
        "solver": solver,
        "peak_rss_mib": _num("MiB", "peak resident memory of the process that wrote the result"),
        "scenario": _obj("the effective scenario (configuration after overrides) and its run's facts"),
        "metric_errors": _obj("metric → why it could not be computed (its value is null)"),
        "files": _obj("the result files of the folder (relative paths)"),
        "fingerprint": {"type": "string", "description": "SHA-256 of the result files (trajectories, .mot, loads)"},
        "warnings": {"type": ["array", "null"], "items": {"type": "string"},
                     "description": "plausibility findings (analysis.plausibility); empty when none"},
    }
    return props


def summary_schema(summary: dict | None = None) -> dict:
    """The JSON Schema of ``summary.json`` (module doc); with ``summary``, its cost terms and
    constraint blocks are described by name."""
    props = _schema_properties()
    if summary:
        terms = summary.get("cost_terms") or {}
        props["cost_terms"]["properties"] = {
            t: _num("1", COST_TERM_DEFINITIONS.get(t, t.replace("_", " ") + " term")) for t in terms}
        blocks = summary.get("constraint_violation") or {}
        props["constraint_violation"]["properties"] = {
            b: _num("residual units", f"largest violation of the {b.replace('_', ' ')} constraints") for b in blocks}
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": "predgait summary.json",
            "description": "Outcome of one predictive gait simulation: solver result, cost terms and gait measures of "
                           "the full cycle (each leg's cycle from its own heel strike; stance: vertical GRF ≥ 30 N). "
                           "null marks a value that could not be computed (reason under metric_errors).",
            "type": "object", "properties": props}


def undocumented_keys(summary: dict) -> list[str]:
    """Top-level keys of ``summary`` the schema does not describe."""
    props = _schema_properties()
    return sorted(k for k in summary if k not in props)


def write_summary_schema(folder: str | os.PathLike, summary: dict | None = None) -> Path:
    """Write ``folder/summary_schema.json`` (atomically) and return its path."""
    from ..data.motion import atomic_write_text

    return atomic_write_text(Path(folder) / SCHEMA_FILE,
                             json.dumps(summary_schema(summary), indent=2, ensure_ascii=False) + "\n")
