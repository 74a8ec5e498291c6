"""Benchmark: predictive full-cycle solves of the CP child (issue #3).

For each case (MT parameter set) and initial guess it records the NLP size, iterations,
wall time, peak memory (RSS) and IPOPT's split between function evaluations and the rest
(linear algebra + IPOPT internals), and writes one JSON per run into benchmarks/results/.

Usage (each run in its own process so peak memory is per run)::

    python benchmarks/cp_child.py --cases personalized generic --guesses td cp --mesh 150

The solver settings are those of the shipped scenario ``configs/cp_child_<case>.toml`` (so the
benchmark measures what ``predgait simulate`` does); ``--hessian``, ``--parallelization``,
``--max-iter`` and ``--max-wall`` override them, and a capped run is recorded with its status.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"
CONFIGS = Path(__file__).resolve().parent.parent / "configs"


def run_one(case: str, guess: str, mesh: int, hessian: str, parallelization: str, max_iter: int,
            max_wall: float | None) -> dict:
    from predgait.problem.nlp import transcribe
    from predgait.scenario import load_scenario
    from predgait.scenario_setup import setup_from_scenario
    from predgait.solve.ipopt import print_progress, solve_nlp
    from predgait.solve.process import blas_threads

    sc = load_scenario(CONFIGS / f"cp_child_{case}.toml", [f"mesh_intervals={mesh}", f'guess.kinds=["{guess}"]'])
    opts = sc.solver
    changes = {"hessian_approximation": hessian, "parallelization": parallelization, "max_iter": max_iter,
               "max_wall_time_s": max_wall}
    opts = replace(opts, **{k: v for k, v in changes.items() if v is not None})
    hessian, parallelization = opts.hessian_approximation, opts.parallelization
    t0 = time.perf_counter()
    setup = setup_from_scenario(sc.raw, sc.data_root)
    nlp = transcribe(setup.problem.ocp, mesh, parallelization=parallelization)
    t_build = time.perf_counter() - t0
    w0 = nlp.initial_guess(setup.guess.overrides(), tf=setup.guess.tf)
    res = solve_nlp(nlp, w0, opts, progress=print_progress, progress_every=100)
    out = nlp.unpack(res.w)
    return {
        "case": case, "guess": guess, "mesh_intervals": mesh, "hessian_approximation": hessian,
        "parallelization": parallelization, "n_variables": nlp.n_variables, "n_constraints": nlp.n_constraints,
        "status": res.status, "success": res.success, "iterations": res.iterations, "objective": res.objective,
        "wall_time_s": res.wall_time_s, "build_time_s": t_build + res.build_time_s,
        "function_evaluations_s": res.timing.get("function_evaluations_s"),
        "ipopt_and_linear_algebra_s": res.timing.get("ipopt_and_linear_algebra_s"),
        "timing": res.timing, "final_time_s": out["tf"],
        "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "cost_terms": nlp.cost_contributions(res.w),
        "solver_options": asdict(opts), "solver_phases": res.phases,
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "blas_threads": blas_threads(),
                    "load_average_at_end": os.getloadavg()},
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cases", nargs="+", default=["personalized", "generic"])
    ap.add_argument("--guesses", nargs="+", default=["td", "cp"])
    ap.add_argument("--mesh", type=int, default=150)
    ap.add_argument("--hessian", default=None, choices=["limited-memory", "exact"], help="default: the config's")
    ap.add_argument("--parallelization", default=None, choices=["serial", "thread"], help="default: the config's")
    ap.add_argument("--max-iter", type=int, default=None, help="default: the config's")
    ap.add_argument("--max-wall", type=float, default=None, help="seconds")
    ap.add_argument("--one", nargs=2, metavar=("CASE", "GUESS"), help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    RESULTS.mkdir(parents=True, exist_ok=True)
    if a.one:
        rec = run_one(a.one[0], a.one[1], a.mesh, a.hessian, a.parallelization, a.max_iter, a.max_wall)
        name = (f"cp_child_{rec['case']}_{rec['guess']}_N{a.mesh}_{rec['hessian_approximation']}_"
                f"{rec['parallelization']}.json")
        tmp = RESULTS / (name + ".tmp")
        tmp.write_text(json.dumps(rec, indent=2))
        os.replace(tmp, RESULTS / name)
        print(json.dumps({k: rec[k] for k in ("case", "guess", "status", "iterations", "wall_time_s")}))
        return 0 if rec["success"] else 1
    rc = 0
    for case in a.cases:
        for guess in a.guesses:
            cmd = [sys.executable, __file__, "--one", case, guess, "--mesh", str(a.mesh)]
            for flag, value in (("--hessian", a.hessian), ("--parallelization", a.parallelization),
                                ("--max-iter", a.max_iter), ("--max-wall", a.max_wall)):
                if value is not None:
                    cmd += [flag, str(value)]
            rc |= subprocess.call(cmd)
    return rc


if __name__ == "__main__":
    sys.exit(main())
