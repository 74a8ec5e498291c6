"""``predgait estimate spasticity``: the spasticity gains of a subject from passive-stretch trials
(docs/spasticity-estimation.md).

For each joint, :func:`estimate_joint` solves the convex program of
:mod:`predgait.problem.gain_estimation` with IPOPT. :func:`estimate_spasticity` writes into the
output folder:

* ``gains.json``: per spastic muscle the force gain (–), the force-rate gain (s) and the gait
  thresholds (the minimum over the trials), for ``[problem.spasticity] gains``;
* ``comparison.json`` (when the trials come with a stored estimate, as the seed's forceModel
  files do): per joint the estimated and stored objectives and each gain side by side with its
  relative difference, and for every gain more than 5 % away the objective of the program with
  that gain held at the stored value (the profile: how flat the optimum is there);
* ``estimation.json``: status, iterations, wall time and program size per joint.
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import casadi as ca
import numpy as np

from ..data.motion import atomic_write_text
from ..data.stretch import load_stretch_trials, stored_estimate
from ..errors import ConfigError, SolverError
from ..problem.gain_estimation import gain_estimation_problem

__all__ = ["estimate_joint", "estimate_spasticity", "GAIN_TOLERANCE", "IPOPT_TOL"]

IPOPT_TOL = 1e-8         # the program is a small convex QP: solved tightly
GAIN_TOLERANCE = 0.05    # relative difference to the stored gain above which the profile is computed
KINDS = ("force", "force_rate")


def _solve(problem, fix: dict[int, float] | None = None) -> dict:
    lbx, ubx = problem.lbx.copy(), problem.ubx.copy()
    x0 = problem.x0.copy()
    for i, v in (fix or {}).items():
        lbx[i] = ubx[i] = x0[i] = v
    solver = ca.nlpsol("gains", "ipopt", problem.nlp, {"ipopt": {"print_level": 0, "tol": IPOPT_TOL, "sb": "yes"},
                                                        "print_time": False})
    t0 = time.perf_counter()
    r = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=problem.lbg, ubg=problem.ubg)
    st = solver.stats()
    return {"status": str(st["return_status"]), "success": bool(st["success"]), "iterations": int(st["iter_count"]),
            "wall_time_s": time.perf_counter() - t0, "objective": float(r["f"]), "x": np.asarray(r["x"]).reshape(-1)}


def estimate_joint(trials, intervals_per_s: float = 300.0) -> dict:
    """Estimate one joint's gains from its ``trials``: the solve's outcome with ``gains``
    (kind → (n,) array), the ``problem`` and its size. Raises SolverError when IPOPT fails."""
    t0 = time.perf_counter()
    problem = gain_estimation_problem(trials, intervals_per_s)
    build = time.perf_counter() - t0
    res = _solve(problem)
    if not res["success"]:
        raise SolverError(res["status"], f"spasticity gains of the {trials[0].joint}")
    gF, gdF = problem.gains(res["x"])
    return {**res, "build_time_s": build, "gains": {"force": gF, "force_rate": gdF}, "problem": problem,
            "n_variables": int(problem.nlp["x"].numel()), "n_constraints": int(problem.nlp["g"].numel())}


def _comparison(joint: str, trials, est: dict, stored) -> dict:
    gF, gdF, obj = stored
    rows, problem = [], est["problem"]
    n = problem.n
    for k, kind in enumerate(KINDS):
        ref = (gF, gdF)[k]
        for i, m in enumerate(trials[0].muscles):
            e = float(est["gains"][kind][i])
            row = {"muscle": m, "kind": kind, "estimated": e, "stored": float(ref[i]),
                   "rel_diff": (e - float(ref[i])) / float(ref[i]) if ref[i] else None}
            if row["rel_diff"] is not None and abs(row["rel_diff"]) > GAIN_TOLERANCE:
                held = _solve(problem, {k * n + i: float(ref[i])})
                row["objective_at_stored_gain"] = held["objective"]
                row["objective_increase_at_stored_gain"] = (held["objective"] - est["objective"]) / est["objective"]
            rows.append(row)
    return {"objective": {"estimated": est["objective"], "stored": obj,
                          "rel_diff": (est["objective"] - obj) / obj}, "gains": rows}


def estimate_spasticity(source, out_dir, joints=("knee", "ankle"), intervals_per_s: float = 300.0,
                        log=None) -> dict:
    """Estimate the gains of ``joints`` from the trials in ``source`` (a forceModel folder, or
    joint → file) and write the files of the module doc into ``out_dir``; returns the gains."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    log = log or (lambda m: None)
    gains, comparison, runs = {}, {}, {}
    for joint in joints:
        src = source[joint] if isinstance(source, dict) else source
        trials = load_stretch_trials(src, joint)
        est = estimate_joint(trials, intervals_per_s)
        log(f"{joint}: {est['status']} after {est['iterations']} iterations, objective {est['objective']:.6g}, "
            f"{est['wall_time_s']:.1f} s")
        thr = np.min([t.threshold for t in trials], axis=0)
        for i, m in enumerate(trials[0].muscles):
            gains[m] = {"joint": joint, "force_gain": float(est["gains"]["force"][i]),
                        "force_rate_gain_s": float(est["gains"]["force_rate"][i]),
                        "force_threshold": float(thr[i]), "force_rate_threshold_per_s": 0.0}
        runs[joint] = {k: est[k] for k in ("status", "iterations", "wall_time_s", "build_time_s", "objective",
                                           "n_variables", "n_constraints")}
        runs[joint]["trials"] = [list(t.window) for t in trials]
        if Path(src).suffix.lower() != ".json":
            comparison[joint] = _comparison(joint, trials, est, stored_estimate(src, joint))
    doc = {"units": {"force_gain": "-", "force_rate_gain_s": "s", "force_threshold": "normalized tendon force (-)",
                     "force_rate_threshold_per_s": "1/s"},
           "note": "gains estimated on the right leg; the prediction applies them to both legs", "muscles": gains}
    atomic_write_text(out / "gains.json", json.dumps(doc, indent=2) + "\n")
    atomic_write_text(out / "estimation.json", json.dumps(runs, indent=2) + "\n")
    if comparison:
        atomic_write_text(out / "comparison.json", json.dumps(comparison, indent=2) + "\n")
    return gains


_CONFIG_KEYS = ("trials", "joints", "intervals_per_s")


def load_estimation_config(path=None) -> dict:
    """The ``[spasticity]`` table of an estimation config (TOML): ``trials`` (a forceModel folder,
    or a table joint → .mat/.json file; relative to the config's folder), ``joints`` and
    ``intervals_per_s``. Without a config: the child's forceModel folder of the data root, both
    joints, 300 intervals per second."""
    from ..data.subject import SubjectFiles

    cfg = {"trials": None, "joints": ["knee", "ankle"], "intervals_per_s": 300.0}
    if path is not None:
        path = Path(path).resolve()
        t = estimation_table(path, "spasticity", _CONFIG_KEYS)
        if "joints" in t:
            j = t["joints"]
            if not isinstance(j, list) or not j or any(x not in ("knee", "ankle") for x in j):
                raise ConfigError("spasticity.joints", f"expected a list of 'knee', 'ankle', got {j!r}", path)
            cfg["joints"] = j
        if "intervals_per_s" in t:
            v = t["intervals_per_s"]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 10 <= v <= 5000:
                raise ConfigError("spasticity.intervals_per_s", f"expected a number in [10, 5000], got {v!r}", path)
            cfg["intervals_per_s"] = float(v)
        if "trials" in t:
            tr = t["trials"]
            rel = lambda x: (path.parent / x).resolve()  # noqa: E731
            if isinstance(tr, str):
                cfg["trials"] = rel(tr)
            elif isinstance(tr, dict) and all(isinstance(v, str) for v in tr.values()):
                extra = sorted(set(tr) - {"knee", "ankle"})
                if extra:
                    raise ConfigError("spasticity.trials", f"unknown joint(s) {extra} (joints: knee, ankle)", path)
                cfg["trials"] = {k: rel(v) for k, v in tr.items()}
            else:
                raise ConfigError("spasticity.trials", f"expected a path or a table joint -> path, got {tr!r}", path)
            missing = [j for j in cfg["joints"] if isinstance(cfg["trials"], dict) and j not in cfg["trials"]]
            if missing:
                raise ConfigError("spasticity.trials", f"no trials file for {missing}", path)
    if cfg["trials"] is None:
        cfg["trials"] = SubjectFiles.locate().check().spasticity_dir
    return cfg


def estimation_table(path: Path, table: str, keys) -> dict:
    """The one table ``[table]`` of the estimation config at ``path``, its keys among ``keys``;
    ConfigError naming the file and the field otherwise."""
    from ..scenario import read_toml

    raw = read_toml(path, "estimation config")
    bad = set(raw) - {table}
    if bad:
        raise ConfigError(sorted(bad)[0], f"unknown table (allowed: {table})", path)
    t = raw.get(table, {})
    if not isinstance(t, dict):
        raise ConfigError(table, f"expected a table, got {t!r}", path)
    for k in t:
        if k not in keys:
            raise ConfigError(f"{table}.{k}", f"unknown key (allowed: {', '.join(keys)})", path)
    return t
