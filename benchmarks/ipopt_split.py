"""Benchmark: where an IPOPT iteration of the CP child problem spends its time, and what the
process's malloc settings (predgait.solve.process) change.

Runs a fixed number of L-BFGS iterations from the TD guess in fresh processes, with and without
the glibc malloc tunables, and parses IPOPT's timing statistics (CPU, sys and wall seconds of
the whole algorithm, of the primal-dual system solves, of the back-solves and of the function
evaluations). Writes ``benchmarks/results/ipopt_split_N<N>.json``.

Usage::

    python benchmarks/ipopt_split.py --mesh 50 --iterations 30 --repeat 2
    python benchmarks/ipopt_split.py --mesh 50 --iterations 30 --repeat 1 --tuned-only \
        --variant default: --variant extended:limited_memory_aug_solver=extended

A ``--variant LABEL:KEY=VALUE,...`` passes further IPOPT options (numbers parsed as numbers) and
runs with the tuned malloc settings only; its results go to ``ipopt_variants_N<N>.json``.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"
ROWS = {"OverallAlgorithm": "overall", "PDSystemSolverTotal": "pd_system", "LinearSystemBackSolve": "back_solve",
        "LinearSystemSymbolicFactorization": "symbolic_factorization", "Function Evaluations": "function_evaluations"}
_ROW = re.compile(r"^\s*([A-Za-z ]+?)\.{2,}:\s*([\d.]+) \(sys:\s*([\d.]+) wall:\s*([\d.]+)\)")


def parse_variant(text: str) -> tuple[str, dict]:
    """``"label:key=value,key=value"`` -> (label, IPOPT options); values parsed as int/float if possible."""
    label, _, rest = text.partition(":")
    opts = {}
    for item in filter(None, rest.split(",")):
        key, _, value = item.partition("=")
        for conv in (int, float):
            try:
                opts[key] = conv(value)
                break
            except ValueError:
                pass
        else:
            opts[key] = value
    return label, opts


def child(mesh: int, iterations: int, case: str, guess: str, extra: dict) -> None:
    """Run inside the measured process: solve ``iterations`` iterations with timing statistics."""
    from pathlib import Path

    from predgait.problem.nlp import transcribe
    from predgait.scenario import load_scenario
    from predgait.scenario_setup import setup_from_scenario
    from predgait.solve.ipopt import SolverOptions, solve_nlp

    config = Path(__file__).resolve().parent.parent / "configs" / f"cp_child_{case}.toml"
    sc = load_scenario(config, [f"mesh_intervals={mesh}", f'guess.kinds=["{guess}"]'])
    setup = setup_from_scenario(sc.raw, sc.data_root)
    nlp = transcribe(setup.problem.ocp, mesh, parallelization="thread")
    w0 = nlp.initial_guess(setup.guess.overrides(), tf=setup.guess.tf)
    opts = SolverOptions(max_iter=iterations, print_level=5, extra={"print_timing_statistics": "yes", **extra})
    t = time.perf_counter()
    res = solve_nlp(nlp, w0, opts)
    last = res.history[-1] if res.history else {}
    elapsed = [round(h["elapsed_s"], 3) for h in res.history]
    rec = {"wall_s": time.perf_counter() - t, "iterations": res.iterations, "final": last, "elapsed_s": elapsed}
    print(f"RESULT {json.dumps(rec)}")


def parse(text: str) -> dict:
    out = {}
    for line in text.splitlines():
        m = _ROW.match(line)
        if m and m.group(1).strip() in ROWS:
            cpu, sys_, wall = (float(m.group(i)) for i in (2, 3, 4))
            out[ROWS[m.group(1).strip()]] = {"cpu_s": cpu, "sys_s": sys_, "wall_s": wall}
        if line.startswith("RESULT "):
            out.update(json.loads(line[7:]))
    return out


def measure(mesh: int, iterations: int, case: str, guess: str, tuned: bool, extra: dict | None = None) -> dict:
    from predgait.solve.process import tuned_environment

    env = {k: v for k, v in os.environ.items() if k != "GLIBC_TUNABLES"}
    if tuned:
        env = tuned_environment(env)
    cmd = [sys.executable, __file__, "--child", str(mesh), str(iterations), case, guess, json.dumps(extra or {})]
    r = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if r.returncode != 0:
        raise RuntimeError(r.stderr[-2000:])
    return {"tuned_malloc": tuned, "ipopt_options": extra or {}, **parse(r.stdout)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--mesh", type=int, default=50)
    ap.add_argument("--iterations", type=int, default=30)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--case", default="personalized")
    ap.add_argument("--guess", default="td")
    ap.add_argument("--variant", action="append", default=[], help="LABEL:KEY=VALUE,... IPOPT options")
    ap.add_argument("--output", help="results file name in benchmarks/results/ (default ipopt_variants_N<N>.json "
                                     "with variants, else ipopt_split_N<N>.json)")
    ap.add_argument("--child", nargs=5, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.child:
        child(int(a.child[0]), int(a.child[1]), a.child[2], a.child[3], json.loads(a.child[4]))
        return 0
    variants = [parse_variant(v) for v in a.variant]
    if variants:
        runs = [{"label": label, **measure(a.mesh, a.iterations, a.case, a.guess, True, extra)}
                for _ in range(a.repeat) for label, extra in variants]
    else:
        runs = [measure(a.mesh, a.iterations, a.case, a.guess, tuned) for _ in range(a.repeat) for tuned in (False, True)]
    for r in runs:
        fin = r.get("final", {})
        print(f"{r.get('label', '')} tuned={r['tuned_malloc']!s:5} final obj {fin.get('objective')} inf {fin.get('infeasibility')}; wall {r['overall']['wall_s']:6.1f} s (sys {r['overall']['sys_s']:5.1f}); "
              f"PD system {r['pd_system']['wall_s']:6.1f} s; back-solves {r['back_solve']['wall_s']:5.1f} s; "
              f"functions {r['function_evaluations']['wall_s']:5.1f} s")
    command = " ".join(["python benchmarks/ipopt_split.py", *(argv if argv is not None else sys.argv[1:])])
    rec = {"command": command,
           "mesh_intervals": a.mesh, "iterations": a.iterations, "case": a.case, "guess": a.guess,
           "environment": {k: v for k, v in os.environ.items() if k.startswith(("OMP_", "OPENBLAS_"))},
           "load_average_at_end": os.getloadavg(), "cpus": os.cpu_count(), "runs": runs}
    RESULTS.mkdir(parents=True, exist_ok=True)
    path = RESULTS / (a.output or (f"ipopt_variants_N{a.mesh}.json" if variants else f"ipopt_split_N{a.mesh}.json"))
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(rec, indent=2))
    os.replace(tmp, path)
    print(f"written {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
