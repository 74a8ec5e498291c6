"""The estimation's program with the lengths held at the stored estimate (MTParameters_personalized.mat).

Run from the repository root:

    python benchmarks/results/muscle_parameters/hold_stored.py configs/muscle_parameters.toml OUT_DIR

Builds the program of ``predgait estimate muscle-parameters`` for the config, fixes every lMo and
lTs ratio to the stored value over generic, solves for the rest (activations, tendon forces,
reserves, EMG scale factors) and writes ``OUT_DIR/fit_report.{json,md}`` (the same report as the
estimation's), so that the two optima can be compared term by term. The bounds on l̃M at the
extreme lengths are left out: they constrain the lengths only, which are held here (the stored set
meets them but for glut_min3_l, l̃M = 0.499 at its shortest length, just below 0.5).
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from predgait.data.predictcpgait import load_mt_parameters
import predgait.problem.parameter_estimation as pe
from predgait.problem.parameter_estimation import parameter_estimation_problem
from predgait.study.muscle_parameters import build_legs, load_parameter_config, solve_problem
from predgait.study.parameter_report import fit_report, write_fit_report


def main(config: str, out: str) -> None:
    cfg = load_parameter_config(config)
    generic, stored = load_mt_parameters(cfg["generic"]), load_mt_parameters(cfg["stored"])
    pe.FIBER_AT_LONGEST, pe.FIBER_AT_SHORTEST = (-np.inf, np.inf), (-np.inf, np.inf)
    t0 = time.perf_counter()
    legs = build_legs(generic, cfg["trials"], cfg["data_root"])
    problem = parameter_estimation_problem(legs, cfg["mesh_intervals"])
    build = time.perf_counter() - t0
    for leg in legs:
        idx = [generic.index(m) for m in leg.muscles]
        for attr in ("lMo", "lTs"):
            sl = problem.blocks[f"{leg.side}.{attr}_ratio"].slice
            ratio = getattr(stored, attr)[idx] / getattr(generic, attr)[idx]
            problem.lbx[sl] = problem.ubx[sl] = problem.x0[sl] = np.clip(ratio, 0.5, 2.0)
    Path(out).mkdir(parents=True, exist_ok=True)
    res = solve_problem(problem, cfg["max_iterations"], Path(out) / "ipopt.log")
    print(f"{res['status']} after {res['iterations']} iterations, objective {res['objective']:.6g}, "
          f"{res['wall_time_s']:.1f} s", file=sys.stderr)
    solver = {k: res[k] for k in ("status", "success", "iterations", "wall_time_s", "objective")}
    solver.update(build_time_s=build, n_variables=int(problem.nlp["x"].numel()),
                  n_constraints=int(problem.nlp["g"].numel()), mesh_intervals=cfg["mesh_intervals"],
                  lengths="held at the stored estimate")
    write_fit_report(Path(out), fit_report(problem, res["x"], generic, stored, solver, cfg))


if __name__ == "__main__":
    main(*sys.argv[1:3])
