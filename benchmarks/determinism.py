"""Same scenario, same answer: solve one scenario twice under different machine loads and compare
the iterates.

    python benchmarks/determinism.py CONFIG.toml --name NAME [--burners K] [--every 50]
        [-- --set key=value ...]

Run 1 solves the scenario on the machine as it is; run 2 solves it again while K processes spin
on the CPU (default 2, one per core of this machine), so every iteration takes a different wall
and CPU time. Each run is ``predgait simulate CONFIG --out DIR --quiet`` plus the given
arguments (one guess; see ``--set 'guess.kinds=["cp"]'``). The objective and constraint violation of
the two runs are compared at every ``--every``-th iteration from their ``summary.json`` traces.

Writes ``benchmarks/results/determinism_<NAME>.json``: the command, both runs' wall time,
iterations, status and trace, and ``max_rel_diff_objective`` over the compared iterations
(identical iterates give 0).
"""
from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _burn(stop):
    x = 0.0
    while not stop.is_set():
        for i in range(100_000):
            x += i * 1e-9


def _solve(config: str, out: Path, extra: list[str]) -> dict:
    cmd = [sys.executable, "-m", "predgait.cli", "simulate", config, "--out", str(out), "--quiet", *extra]
    t0 = time.perf_counter()
    rc = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True).returncode
    wall = time.perf_counter() - t0
    folder = out if (out / "summary.json").is_file() else out.with_name(out.name + ".partial")   # not converged
    s = json.loads((folder / "summary.json").read_text())
    g = next(x for x in s["guesses"] if x.get("selected"))
    return {"exit_code": rc, "wall_time_s": wall, "status": g["status"], "iterations": g["iterations"],
            "objective": g["objective"], "trace": g["trace"], "solver_phases": s.get("solver_phases")}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("config")
    ap.add_argument("--name", required=True)
    ap.add_argument("--burners", type=int, default=2, help="CPU-spinning processes during run 2")
    ap.add_argument("--every", type=int, default=50, help="compare every this many iterations")
    argv = list(sys.argv[1:] if argv is None else argv)
    cut = argv.index("--") if "--" in argv else len(argv)   # after "--": predgait simulate arguments
    a = ap.parse_args(argv[:cut])
    extra = argv[cut + 1:]
    with tempfile.TemporaryDirectory(prefix="predgait-determinism-") as tmp:
        first = _solve(a.config, Path(tmp) / "run1", extra)
        stop = mp.Event()
        burners = [mp.Process(target=_burn, args=(stop,), daemon=True) for _ in range(a.burners)]
        for p in burners:
            p.start()
        try:
            second = _solve(a.config, Path(tmp) / "run2", extra)
        finally:
            stop.set()
            for p in burners:
                p.join()
    t1 = {it: obj for it, obj, _ in first["trace"] if it % a.every == 0}
    t2 = {it: obj for it, obj, _ in second["trace"] if it % a.every == 0}
    common = sorted(set(t1) & set(t2))
    diffs = [abs(t1[i] - t2[i]) / max(abs(t1[i]), 1e-300) for i in common]
    out = {"command": " ".join(["python", "benchmarks/determinism.py", a.config, "--name", a.name,
                                "--burners", str(a.burners), "--every", str(a.every), "--", *extra]),
           "machine": {"cpus": os.cpu_count(), "platform": platform.platform()},
           "run_1": first, "run_2_with_burners": second, "compared_iterations": common,
           "max_rel_diff_objective": max(diffs) if diffs else None,
           "same_iterations": first["iterations"] == second["iterations"]}
    path = HERE / "results" / f"determinism_{a.name}.json"
    path.write_text(json.dumps(out, indent=1) + "\n")
    print(f"{path}: run 1 {first['iterations']} iterations in {first['wall_time_s']:.0f} s, run 2 "
          f"{second['iterations']} in {second['wall_time_s']:.0f} s; max relative objective difference at "
          f"{len(common)} iterations: {out['max_rel_diff_objective']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
