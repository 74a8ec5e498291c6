"""Race: predgait vs OpenSim Moco on the symmetric half-cycle walking of gait10dof18musc.

Usage: ``.venv/bin/python benchmarks/moco_race.py [--config configs/gait2d_predictive.toml]
[--moco-cap-min 30] [--guesses data,quasi_random] [--exact-hessian-after K]``

For each guess (data-informed, then quasi-random) predgait solves the scenario's problem, then
Moco solves the same problem (``predgait.bridge.moco_worker`` in its own process: opensim and casadi do
not share one) from the same guess trajectory, one after the other on this machine. Moco is
killed after ``--moco-cap-min`` minutes (wall) and recorded as not converged. Results go to
``benchmarks/results/moco_race.json`` after every run (so a long race leaves partial results)
and to a table in ``benchmarks/README.md`` (section "Moco race"). Times are wall seconds of
the solve (predgait: IPOPT call; Moco: ``study.solve()``), excluding model building.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RESULTS = HERE / "results" / "moco_race.json"
README = HERE / "README.md"
SECTION = "## Moco race: gait10dof18musc symmetric half cycle"


def predgait_run(setup, kind: str) -> tuple[dict, object]:
    from predgait.problem.nlp import transcribe
    from predgait.solve.ipopt import solve_nlp

    guess = setup.make_guess(kind)
    t0 = time.perf_counter()
    nlp = transcribe(setup.problem.ocp, setup.spec.mesh_intervals)
    w0 = nlp.initial_guess(guess.overrides(), tf=guess.tf)
    build = time.perf_counter() - t0
    res = solve_nlp(nlp, w0, setup.solver)
    u = nlp.unpack(res.w)
    ix = setup.system.coordinates.index(setup.system.forward_coordinate)
    x = u["states"]["q"][ix]
    dist = float(x[-1] - x[0])
    out = {"status": res.status, "success": bool(res.success), "iterations": res.iterations,
           "wall_time_s": res.wall_time_s, "setup_time_s": build + res.build_time_s, "objective": res.objective,
           "max_infeasibility": res.max_infeasibility, "duration_s": u["tf"], "distance_m": dist,
           "stride_length_m": 2 * dist, "speed_m_s": dist / u["tf"]}
    return out, guess


def moco_problem(setup, guess, tol: float) -> dict:
    from predgait.problem.systems import model_file

    s, sp, ms = setup.system, setup.spec, setup.description
    b = sp.bounds
    c = ms.contact.parameters()
    return {
        "model": str(model_file(ms, None)), "coordinates": list(s.coordinates), "muscles": list(s.muscles),
        "forward_coordinate": s.forward_coordinate, "exclude": list(sp.exclude),
        "spheres": [{"name": x.name, "body": x.body, "center": list(x.center), "radius": x.radius or c.radius}
                    for x in ms.contact.spheres],
        "contact": {k: getattr(c, k) for k in ("stiffness", "dissipation", "static_friction", "dynamic_friction",
                                               "viscous_friction", "transition_velocity", "hertz_smoothing",
                                               "hunt_crossley_smoothing", "constant_contact_force")},
        "actuators": dict(ms.actuators), "active_force_width_scale": ms.muscles.active_force_width_scale,
        "bounds": {n: [float(b.q[0][i]), float(b.q[1][i]), float(b.qd[0][i]), float(b.qd[1][i])]
                   for i, n in enumerate(s.coordinates)},
        "speed": sp.speed, "final_time": list(sp.final_time), "weight": sp.excitation_weight,
        "exponent": sp.excitation_exponent, "acceleration_weight": sp.acceleration_weight,
        "acceleration_scale": {n: float(max(abs(b.qdd[0][i]), abs(b.qdd[1][i]))) for i, n in enumerate(s.coordinates)},
        "mesh_intervals": sp.mesh_intervals, "tol": tol,
        "guess": {"time": guess.time.tolist(),
                  "q": {n: guess.blocks["q"][i].tolist() for i, n in enumerate(s.coordinates)},
                  "qd": {n: guess.blocks["qd"][i].tolist() for i, n in enumerate(s.coordinates)},
                  "a": {n: guess.blocks["a"][i].tolist() for i, n in enumerate(s.muscles)},
                  "e": {n: guess.blocks["e"][i].tolist() for i, n in enumerate(s.muscles)},
                  "e_act": {n: guess.blocks["e_act"][i].tolist() for i, n in enumerate(s.torque_actuators)}},
    }


def moco_run(problem: dict, cap_s: float, log: Path) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        pj, rj = Path(tmp) / "problem.json", Path(tmp) / "result.json"
        pj.write_text(json.dumps(problem))
        t0 = time.perf_counter()
        with open(log, "w") as fh:
            proc = subprocess.Popen([sys.executable, "-m", "predgait.bridge.moco_worker", str(pj), str(rj)],
                                    stdout=fh, stderr=subprocess.STDOUT, cwd=tmp)
            try:
                proc.wait(timeout=cap_s)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        wall = time.perf_counter() - t0
        text = log.read_text(errors="replace")
        ipopt = re.findall(r"Total seconds in IPOPT\s*=\s*([0-9.]+)", text)
        if rj.is_file():
            out = json.loads(rj.read_text())
            out["ipopt_s"] = float(ipopt[-1]) if ipopt else None
            return out
    iters = re.findall(r"^\s*(\d+)r?\s+[-+0-9.e]+\s+[0-9.e+-]+\s", text, re.M)
    return {"status": f"wall-time cap ({cap_s / 60:.0f} min) reached" if wall >= cap_s else
            f"worker failed (see {log.name})", "success": False,
            "iterations": int(iters[-1]) if iters else None, "wall_time_s": wall}


def table(results: dict) -> str:
    rows = ["| guess | tool | status | iterations | wall time (s) | half cycle (s) | stride (m) | speed (m/s) |",
            "|---|---|---|---|---|---|---|---|"]

    def f(v, fmt):
        return format(v, fmt) if isinstance(v, (int, float)) and v is not None else "–"

    for g, r in results["runs"].items():
        for tool in ("predgait", "moco"):
            x = r.get(tool)
            if not x:
                continue
            rows.append(f"| {g} | {tool} | {x['status']} | {f(x.get('iterations'), 'd')} | "
                        f"{f(x.get('wall_time_s'), '.1f')} | {f(x.get('duration_s'), '.3f')} | "
                        f"{f(x.get('stride_length_m'), '.3f')} | {f(x.get('speed_m_s'), '.3f')} |")
        if "moco_over_predgait" in r:
            rows.append(f"| {g} | ratio Moco/predgait | | | {r['moco_over_predgait']:.1f}× | | | |")
    return "\n".join(rows)


def write(results: dict) -> None:
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(results, indent=2))
    text = README.read_text() if README.is_file() else "# Benchmarks\n"
    body = (f"{SECTION}\n\nCommand: `.venv/bin/python benchmarks/moco_race.py` ({results['machine']}). "
            f"Moco wall-time cap {results['moco_cap_min']:.0f} min; tolerance {results['tol']:g} for both; "
            f"50 mesh intervals (predgait: Radau 3, Moco: Hermite–Simpson). Wall time = the solve only.\n\n"
            f"{table(results)}\n\nJSON: `benchmarks/results/moco_race.json`.\n")
    if SECTION in text:
        a = text.index(SECTION)
        nxt = text.find("\n## ", a + len(SECTION))
        text = text[:a] + body + (text[nxt + 1:] if nxt >= 0 else "")
    else:
        text = text.rstrip("\n") + "\n\n" + body
    README.write_text(text)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(ROOT / "configs" / "gait2d_predictive.toml"))
    ap.add_argument("--moco-cap-min", type=float, default=30.0)
    ap.add_argument("--guesses", default="data,quasi_random")
    ap.add_argument("--exact-hessian-after", type=int, default=None, metavar="K",
                    help="predgait: L-BFGS for K iterations, then the exact Hessian (solver.exact_hessian_after)")
    a = ap.parse_args(argv)
    if a.moco_cap_min < 30:
        raise SystemExit("the Moco wall-time cap must be at least 30 minutes")
    from predgait.scenario_setup import setup_from_scenario

    scenario = tomllib.loads(Path(a.config).read_text())
    if a.exact_hessian_after is not None:
        scenario.setdefault("solver", {})["exact_hessian_after"] = a.exact_hessian_after
    setup = setup_from_scenario(scenario)
    results = {"config": os.path.relpath(a.config, ROOT), "moco_cap_min": a.moco_cap_min, "tol": setup.solver.tol,
               "machine": f"{platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}",
               "predgait_solver": {k: v for k, v in vars(setup.solver).items() if v not in (None, {}, ())},
               "malloc_tunables": os.environ.get("GLIBC_TUNABLES", ""), "runs": {}}
    for kind in a.guesses.split(","):
        r = results["runs"].setdefault(kind, {})
        r["predgait"], guess = predgait_run(setup, kind)
        print(kind, "predgait", r["predgait"], flush=True)
        write(results)
        r["moco"] = moco_run(moco_problem(setup, guess, setup.solver.tol), a.moco_cap_min * 60,
                             RESULTS.parent / f"moco_{kind}.log")
        print(kind, "moco", r["moco"], flush=True)
        if r["predgait"]["success"] and r["moco"].get("wall_time_s"):
            r["moco_over_predgait"] = r["moco"]["wall_time_s"] / r["predgait"]["wall_time_s"]
        write(results)


if __name__ == "__main__":
    main()
