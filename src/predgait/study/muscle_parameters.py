"""``predgait estimate muscle-parameters``: a subject's optimal fiber and tendon slack lengths from
its gait cycles, EMG and inverse-dynamics torques (docs/muscle-parameter-estimation.md).

:func:`estimate_muscle_parameters` builds the program of
:mod:`predgait.problem.parameter_estimation` for the legs of the config, solves it with IPOPT and
writes into the output folder:

* ``MTParameters_estimated.mat``: the 86 muscles' parameters (``MTParameters``, 5×86) with lMo
  and lTs estimated, vmax = 10·lMo, FMo and α₀ generic; ``[model.muscles] parameters = "DIR/
  MTParameters_estimated.mat"`` predicts with it;
* ``fit_report.json`` and ``fit_report.md``: the solve, torque residuals and reserve use per cycle,
  EMG against activation per (channel, muscle) pair, parameters and constraints at their bounds,
  every muscle's lengths (:mod:`predgait.study.parameter_report`);
* with a stored estimate to compare with (``stored``): ``comparison.json``, ``comparison.md`` and
  ``parameter_ratios.png`` (the ratios to generic, estimated against stored);
* ``ipopt.log``: IPOPT's iteration log.
"""
from __future__ import annotations

import os
import platform
import time
from dataclasses import replace
from pathlib import Path

import casadi as ca
import numpy as np

from ..data.gait_trials import EMG_MUSCLES, load_gait_trials
from ..data.predictcpgait import MTParameterTable, load_mt_parameters, write_mt_parameters
from ..errors import ConfigError, DataError, SolverError
from ..physics.polynomials import load_reference_polynomials
from ..problem.parameter_estimation import EmgPair, LegData, parameter_estimation_problem

__all__ = ["estimate_muscle_parameters", "load_parameter_config", "child_emg_pairs", "build_legs",
           "solve_problem", "parameter_table", "IPOPT_OPTIONS", "RECTUS_FEMORIS_EMG_WEIGHT"]

#: IPOPT settings of the estimation: the reference's tolerance and iteration limit, exact Hessian
IPOPT_OPTIONS = {"tol": 1e-6, "max_iter": 10000, "mu_strategy": "adaptive", "nlp_scaling_method": "gradient-based",
                 "linear_solver": "mumps", "hessian_approximation": "exact"}
#: weight of the rectus femoris EMG misfit (its envelope is the least trusted, and its |a − s·EMG|
#: bound is left out); every other pair weighs 1
RECTUS_FEMORIS_EMG_WEIGHT = 0.1
_CONFIG_KEYS = ("data_root", "generic", "trials", "stored", "mesh_intervals", "max_iterations")


def child_emg_pairs(side: str) -> tuple[EmgPair, ...]:
    """The (channel, muscle) pairs of :data:`~predgait.data.gait_trials.EMG_MUSCLES` for leg ``side``:
    rectus femoris weighted 0.1 and unbounded, the others weight 1 and bounded."""
    return tuple(EmgPair(c, f"{m}_{side}", RECTUS_FEMORIS_EMG_WEIGHT if m == "rectus_fem" else 1.0,
                         m != "rectus_fem") for c, m in EMG_MUSCLES)


def build_legs(generic: MTParameterTable, trials: dict, root) -> list[LegData]:
    """One :class:`LegData` per entry of ``trials`` (side → ExperimentalData file), with the seed's
    muscle polynomials of that leg from the data ``root``."""
    params = generic.to_muscle_parameters()
    legs = []
    for side, path in trials.items():
        poly = load_reference_polynomials(side, root)
        missing = [m for m in poly.muscle_names if m not in params.names]
        if missing:
            raise DataError(generic.source, f"no parameters for {missing[0]} (of the {side} leg's polynomials)",
                            field="MTParameters")
        legs.append(LegData(side, params.select(poly.muscle_names), poly, load_gait_trials(path, side),
                            child_emg_pairs(side), str(path)))
    return legs


def solve_problem(problem, max_iterations: int = 10000, log_file=None) -> dict:
    """Solve ``problem`` with :data:`IPOPT_OPTIONS`: status, success, iterations, wall time (s),
    objective and the solution ``x``."""
    opts = {**IPOPT_OPTIONS, "max_iter": int(max_iterations), "print_level": 0, "sb": "yes"}
    if log_file is not None:
        opts.update(output_file=str(log_file), file_print_level=5)
    solver = ca.nlpsol("muscle_parameters", "ipopt", problem.nlp, {"ipopt": opts, "print_time": False})
    t0 = time.perf_counter()
    r = solver(x0=problem.x0, lbx=problem.lbx, ubx=problem.ubx, lbg=problem.lbg, ubg=problem.ubg)
    st = solver.stats()
    return {"status": str(st["return_status"]), "success": bool(st["success"]), "iterations": int(st["iter_count"]),
            "wall_time_s": time.perf_counter() - t0, "objective": float(r["f"]), "x": np.asarray(r["x"]).reshape(-1)}


def parameter_table(generic: MTParameterTable, problem, x, source: str) -> MTParameterTable:
    """``generic`` with the estimated lMo and lTs of the problem's legs (vmax = 10·lMo)."""
    u = problem.unpack(x)
    lMo, lTs = generic.lMo.copy(), generic.lTs.copy()
    for leg in problem.legs:
        idx = [generic.index(m) for m in leg.muscles]
        lMo[idx] = u[f"{leg.side}.lMo_ratio"].ravel() * leg.generic.lopt
        lTs[idx] = u[f"{leg.side}.lTs_ratio"].ravel() * leg.generic.ltslack
    return replace(generic, lMo=lMo, lTs=lTs, vmax=10.0 * lMo, source=source)


def _machine() -> dict:
    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    return {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
            "cpus": os.cpu_count(), "load_average_at_start": list(load) if load else None,
            "casadi": ca.__version__}


def estimate_muscle_parameters(cfg: dict, out_dir, log=None) -> dict:
    """Estimate lMo and lTs of the legs of ``cfg`` (:func:`load_parameter_config`) and write the
    files of the module doc into ``out_dir``; returns the fit report. Raises SolverError (after
    writing ``fit_report.json``) when IPOPT does not converge."""
    from .parameter_report import comparison, fit_report, write_comparison, write_fit_report

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    log = log or (lambda m: None)
    machine = _machine()
    generic = load_mt_parameters(cfg["generic"])
    stored = load_mt_parameters(cfg["stored"]) if cfg.get("stored") else None
    t0 = time.perf_counter()
    legs = build_legs(generic, cfg["trials"], cfg["data_root"])
    problem = parameter_estimation_problem(legs, cfg["mesh_intervals"])
    build = time.perf_counter() - t0
    n_x, n_g = int(problem.nlp["x"].numel()), int(problem.nlp["g"].numel())
    log(f"muscle parameters: {len(legs)} leg(s), {sum(len(leg.trials) for leg in legs)} cycles, "
        f"N = {cfg['mesh_intervals']}: {n_x} variables, {n_g} constraints (built in {build:.1f} s)")
    res = solve_problem(problem, cfg["max_iterations"], out / "ipopt.log")
    log(f"muscle parameters: {res['status']} after {res['iterations']} iterations, objective "
        f"{res['objective']:.6g}, {res['wall_time_s']:.1f} s")
    solver = {k: res[k] for k in ("status", "success", "iterations", "wall_time_s", "objective")}
    solver.update(build_time_s=build, n_variables=n_x, n_constraints=n_g, mesh_intervals=cfg["mesh_intervals"],
                  ipopt=IPOPT_OPTIONS | {"max_iter": cfg["max_iterations"]}, machine=machine)
    estimated = parameter_table(generic, problem, res["x"], str(out / "MTParameters_estimated.mat"))
    report = fit_report(problem, res["x"], generic, estimated, solver, cfg)
    write_fit_report(out, report)
    if not res["success"]:
        raise SolverError(res["status"], f"muscle-parameter estimation (report in {out / 'fit_report.json'})")
    write_mt_parameters(out / "MTParameters_estimated.mat", estimated)
    if stored is not None:
        write_comparison(out, comparison(problem, generic, estimated, stored))
    return report


def _path_of(value, key: str, base: Path, file) -> Path:
    if not isinstance(value, str) or not value:
        raise ConfigError(f"muscle_parameters.{key}", f"expected a path, got {value!r}", file)
    p = Path(value).expanduser()
    p = p if p.is_absolute() else (base / p)
    p = p.resolve()
    if not p.exists():
        raise ConfigError(f"muscle_parameters.{key}", f"{p} does not exist", file)
    return p


def _int_in(value, key: str, lo: int, hi: int, file) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ConfigError(f"muscle_parameters.{key}", f"expected an integer in [{lo}, {hi}], got {value!r}", file)
    return value


def load_parameter_config(path=None) -> dict:
    """The ``[muscle_parameters]`` table of an estimation config (TOML; paths relative to its
    folder): ``data_root`` (the subject layout holding the muscle polynomials), ``generic`` (an
    MTParameters .mat), ``trials`` (side → ExperimentalData .mat, one or both legs), ``stored``
    (an MTParameters .mat to compare with, or ``""`` for none), ``mesh_intervals`` per cycle
    (default 50, the reference's) and ``max_iterations`` (10000). Without a config, or for keys
    it leaves out: the child's files of the located data root."""
    from ..data.subject import SubjectFiles
    from .estimate import estimation_table

    t, file, base = {}, None, Path.cwd()
    if path is not None:
        file = Path(path).resolve()
        base = file.parent
        t = estimation_table(file, "muscle_parameters", _CONFIG_KEYS)
    root = _path_of(t["data_root"], "data_root", base, file) if "data_root" in t else None
    files = SubjectFiles.locate(root)
    cfg = {"data_root": files.root, "mesh_intervals": 50, "max_iterations": 10000}
    cfg["generic"] = _path_of(t["generic"], "generic", base, file) if "generic" in t else files.mt_parameters("generic")
    if "stored" in t:
        cfg["stored"] = _path_of(t["stored"], "stored", base, file) if t["stored"] != "" else None
    else:
        cfg["stored"] = files.mt_parameters("personalized")
    if "trials" in t:
        tr = t["trials"]
        if not isinstance(tr, dict) or not tr or set(tr) - {"l", "r"}:
            raise ConfigError("muscle_parameters.trials", f"expected a table l/r -> ExperimentalData .mat, got {tr!r}",
                              file)
        cfg["trials"] = {s: _path_of(tr[s], f"trials.{s}", base, file) for s in ("l", "r") if s in tr}
    else:
        cfg["trials"] = {s: files.experimental(s) for s in ("l", "r")}
    if "mesh_intervals" in t:
        cfg["mesh_intervals"] = _int_in(t["mesh_intervals"], "mesh_intervals", 2, 1000, file)
    if "max_iterations" in t:
        cfg["max_iterations"] = _int_in(t["max_iterations"], "max_iterations", 1, 100000, file)
    for key in ("generic", "stored"):
        if cfg.get(key) is not None:
            if not Path(cfg[key]).is_file():
                raise DataError(cfg[key], "file not found", field=f"muscle_parameters.{key}")
            load_mt_parameters(cfg[key])   # a bad file is reported now, before any output
    return cfg

