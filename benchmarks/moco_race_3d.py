"""Race: predgait vs OpenSim Moco on Moco's example3DWalking tracking problems (3D).

Usage: ``.venv/bin/python benchmarks/moco_race_3d.py [--phase moco|predgait|both|table]
[--moco-cap-min 120] [--moco-dir results/moco_race_3d/moco]
[--predgait-dir results/moco_race_3d/predgait] [--json FILE] [--readme FILE]``

Two problems, solved by each tool in turn: the torque-driven tracking, then the muscle-driven
tracking started from the torque-driven solution (as Moco's example does; Moco's from predgait's
torque-driven kinematics when its own torque-driven run ended at the cap without a solution).

* ``moco``: ``predgait.bridge.moco_walk3d_worker`` in its own process (opensim and casadi do not
  share one), torque then muscle, each killed after ``--moco-cap-min`` minutes (wall); a
  problem's earlier outputs in ``--moco-dir`` are removed before it runs.
* ``predgait``: ``predgait simulate`` on ``configs/moco_walk3d_torque_tracking.toml``, then on
  ``configs/moco_walk3d_tracking.toml`` with ``guess.file`` set to the torque result's
  ``kinematics.mot``.
* ``both`` (the default): Moco in a background process while predgait runs in the foreground,
  on the same machine at the same time.
* ``table``: only collects the results from the two folders.

Every phase but a background Moco ends by collecting: ``--json`` (default
``benchmarks/results/moco_race_3d.json``) and the section "Moco race: example3DWalking (3D)" of
``--readme`` (default ``benchmarks/README.md``; the rest of the file is kept). Each run folder gets
``walls.txt`` (``<problem> rc=<exit code> wall=<s> cap=<s> capped=<0|1>``), ``machine.json``
(load average at start) and one log per problem.

Tracking errors are computed the same way for both tools from their files, against the data
(``coordinates.sto``, ``grf_walk.mot``) at the data's sample times inside the tracked window;
each solution is interpolated linearly onto them. predgait's files are in the data's time
(``summary.json`` ``time_origin_s``); a record without it starts at 0 and is shifted by the
window's start. Units: coordinate RMSE in deg (rotational coordinates; pelvis
translations separately, in cm), GRF RMSE in N and in body weights (model mass × 9.81 m/s²)
per foot and force component. Coupled coordinates (``knee_angle_*_beta``, set by their
CoordinateCouplerConstraints; ``coordinates.sto`` holds them in deg under ``inDegrees=no``) are
left out. Wall times: predgait's IPOPT solve
(``summary.json`` ``wall_time_s``), Moco's ``study.solve()``; a killed Moco run has its process
wall time. ``ratio`` = Moco wall time / predgait wall time when both converged; with Moco at its
cap and predgait converged, ``ratio_lower_bound`` = cap / predgait wall time.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import re
import signal
import subprocess
import sys
import time
import tomllib
from dataclasses import dataclass, replace
from datetime import datetime
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RESULTS_JSON = HERE / "results" / "moco_race_3d.json"
README = HERE / "README.md"
SECTION = "## Moco race: example3DWalking (3D)"
EXAMPLE = Path("opensim-core/OpenSim/Examples/Moco/example3DWalking")
GRAVITY_M_S2 = 9.81  # body weight = model mass × this
SIDES = ("r", "l")
FORCE_COMPONENTS = ("vx", "vy", "vz")
TIME_TOLERANCE_S = 1e-6
#: exit codes of a worker ended by a signal: as a subprocess (−N) or through a shell (128 + N)
KILLED_CODES = {"-15": "SIGTERM", "143": "SIGTERM", "-9": "SIGKILL", "137": "SIGKILL", "-2": "SIGINT", "130": "SIGINT"}


@dataclass(frozen=True)
class Problem:
    name: str          # the race's name
    config: Path       # predgait's scenario
    moco_kind: str     # the worker's argument
    moco_name: str     # the worker's file prefix


PROBLEMS = (
    Problem("torque_tracking", ROOT / "configs" / "moco_walk3d_torque_tracking.toml", "torque",
            "torque_driven_tracking"),
    Problem("muscle_tracking", ROOT / "configs" / "moco_walk3d_tracking.toml", "muscle",
            "muscle_driven_tracking"),
)


@dataclass(frozen=True)
class ModelFacts:
    """What the error measures need from the model."""

    body_weight_n: float
    rotational: frozenset[str]   # coordinates whose values are angles
    coupled: frozenset[str]      # dependent coordinates of coupler constraints


@dataclass(frozen=True)
class References:
    """The data the solutions are compared with (coordinates in rad and m, forces in N)."""

    coordinates: object   # predgait.data.motion.Motion
    grf: object           # predgait.data.motion.Motion
    window_s: tuple[float, float]
    facts: ModelFacts


# ---------------------------------------------------------------- tracking errors

def model_facts(osim_file: Path) -> ModelFacts:
    from predgait.osim.reader import read_osim

    model = read_osim(osim_file)
    rotational = {n for n, c in model.coordinates.items() if c.motion_type == "rotational"}
    return ModelFacts(body_weight_n=model.total_mass() * GRAVITY_M_S2, rotational=frozenset(rotational),
                      coupled=frozenset(c.dependent for c in model.couplers))


def read_coordinates(path: Path, rotational, time_offset_s: float = 0.0, in_degrees: bool | None = None):
    """The file's coordinate values (plain names; rotational in rad), times shifted by ``time_offset_s``."""
    from predgait.data.motion import read_motion

    motion = read_motion(path, in_degrees=in_degrees, allow_nan=True).with_coordinate_labels()
    motion = motion.to_radians([n for n in motion.labels if n in rotational])
    return replace(motion, time=motion.time + time_offset_s)


def read_forces(path: Path, time_offset_s: float = 0.0):
    from predgait.data.motion import read_motion

    motion = read_motion(path, in_degrees=False, allow_nan=True)
    return replace(motion, time=motion.time + time_offset_s)


def comparison_times(reference_time: np.ndarray, window_s, solution_time: np.ndarray) -> np.ndarray:
    """The reference's sample times inside the window and inside the solution's time span."""
    start = max(window_s[0], solution_time[0]) - TIME_TOLERANCE_S
    end = min(window_s[1], solution_time[-1]) + TIME_TOLERANCE_S
    times = reference_time[(reference_time >= start) & (reference_time <= end)]
    if times.size < 2:
        raise ValueError(f"the solution ({solution_time[0]:.3f}–{solution_time[-1]:.3f} s) does not cover "
                         f"the window {window_s[0]}–{window_s[1]} s")
    return times


def resampled(motion, name: str, times: np.ndarray) -> np.ndarray:
    """Column ``name`` interpolated linearly at ``times`` (non-finite samples skipped)."""
    values = motion.column(name)
    finite = np.isfinite(values)
    if finite.sum() < 2:
        raise ValueError(f"column {name} has fewer than 2 finite values")
    return np.interp(times, motion.time[finite], values[finite])


def rmse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean((np.asarray(a) - np.asarray(b)) ** 2)))


def coordinate_errors(solution, refs: References) -> dict:
    """RMSE of each reference coordinate: rotational in deg, translational in cm."""
    reference = refs.coordinates
    times = comparison_times(reference.time, refs.window_s, solution.time)
    values = [n for n in reference.labels if "/" not in n]   # not speeds (``/jointset/.../speed``)
    compared = [n for n in values if n not in refs.facts.coupled]
    angle_deg, translation_cm = {}, {}
    for name in compared:
        if name not in solution.labels:
            continue
        error = rmse(resampled(solution, name, times), resampled(reference, name, times))
        if name in refs.facts.rotational:
            angle_deg[name] = float(np.degrees(error))
        else:
            translation_cm[name] = 100.0 * error
    worst = max(angle_deg, key=angle_deg.get) if angle_deg else None
    return {"times_s": [float(times[0]), float(times[-1])], "samples": int(times.size),
            "mean_rmse_deg": float(np.mean(list(angle_deg.values()))) if angle_deg else None,
            "worst": {"coordinate": worst, "rmse_deg": angle_deg[worst]} if worst else None,
            "rmse_deg": angle_deg, "translation_rmse_cm": translation_cm,
            "missing": [n for n in compared if n not in solution.labels],
            "excluded_coupled": sorted(set(values) & refs.facts.coupled)}


def grf_errors(solution, refs: References) -> dict:
    """RMSE of each foot's force components, N and body weights."""
    reference = refs.grf
    times = comparison_times(reference.time, refs.window_s, solution.time)
    per_foot, all_n = {}, {}
    for side in SIDES:
        per_foot[side] = {}
        for component in FORCE_COMPONENTS:
            label = f"ground_force_{side}_{component}"
            error = rmse(resampled(solution, label, times), resampled(reference, label, times))
            per_foot[side][component] = {"rmse_n": error, "rmse_bw": error / refs.facts.body_weight_n}
            all_n[label] = error
    worst = max(all_n, key=all_n.get)
    mean_n = float(np.mean(list(all_n.values())))
    return {"times_s": [float(times[0]), float(times[-1])], "samples": int(times.size),
            "mean_rmse_n": mean_n, "mean_rmse_bw": mean_n / refs.facts.body_weight_n,
            "worst": {"column": worst, "rmse_n": all_n[worst], "rmse_bw": all_n[worst] / refs.facts.body_weight_n},
            "per_foot": per_foot}


def tracking_errors(coordinates_file: Path | None, grf_file: Path | None, refs: References,
                    time_offset_s: float, in_degrees: bool | None = None) -> dict:
    """Both error sets for one solution's files; a file missing or unreadable gives an ``error``."""
    from predgait.errors import PredgaitError

    out = {}
    for key, path, compute in (("coordinates", coordinates_file, coordinate_errors), ("grf", grf_file, grf_errors)):
        if path is None or not Path(path).is_file():
            out[key] = {"error": f"no file {path}"}
            continue
        try:
            solution = (read_coordinates(path, refs.facts.rotational, time_offset_s, in_degrees) if key == "coordinates"
                        else read_forces(path, time_offset_s))
            out[key] = compute(solution, refs)
        except (PredgaitError, ValueError) as exc:
            out[key] = {"error": str(exc)}
    return out


def load_references(data_dir: Path, window_s, facts: ModelFacts) -> References:
    coordinates = read_coordinates(data_dir / "coordinates.sto", facts.rotational, in_degrees=False)
    return References(coordinates=coordinates, grf=read_forces(data_dir / "grf_walk.mot"),
                      window_s=tuple(window_s), facts=facts)


def tracked_window(config: Path) -> tuple[float, float]:
    problem = tomllib.loads(config.read_text())["problem"]
    return float(problem["initial_time"]), float(problem["final_time"])


# ---------------------------------------------------------------- run records

def read_walls(path: Path) -> dict[str, dict]:
    """``walls.txt`` → {problem: {key: value}} (the last line of each problem)."""
    records = {}
    if not path.is_file():
        return records
    for line in path.read_text().splitlines():
        words = line.split()
        if words:
            records[words[0]] = dict(w.split("=", 1) for w in words[1:] if "=" in w)
    return records


def append_wall(path: Path, problem: str, exit_code: int, wall_s: float, cap_s: float | None, capped: bool,
                guess: str | None = None) -> None:
    """One line of ``walls.txt``: the problem's exit code, wall time (s), cap (s), whether the cap
    ended it and, for a Moco problem started from a file, that guess's path (no spaces)."""
    cap = f" cap={cap_s:.0f}" if cap_s is not None else ""
    start = f" guess={guess}" if guess else ""
    with open(path, "a") as fh:
        fh.write(f"{problem} rc={exit_code} wall={wall_s:.1f}{cap} capped={int(capped)}{start}\n")


def cap_was_hit(record: dict) -> bool:
    """``capped=1`` (this script) or exit code 124 (coreutils ``timeout``)."""
    return record.get("capped") == "1" or record.get("rc") == "124"


def write_machine(folder: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "machine.json").write_text(json.dumps({"load_average_at_start": list(os.getloadavg()),
                                                     "started": time.strftime("%Y-%m-%dT%H:%M:%S")}, indent=2))


def last_iteration(log: Path, pattern: str) -> int | None:
    if not log.is_file():
        return None
    found = re.findall(pattern, log.read_text(errors="replace"), re.M)
    return int(found[-1]) if found else None


IPOPT_ITERATION = r"^\s*(\d+)r?\s+[-+0-9.e]+\s+[0-9.e+-]+\s"
PREDGAIT_PROGRESS = r"iter\s+(\d+)\s+objective"


def relative(path: Path | None) -> str | None:
    return None if path is None else os.path.relpath(path, ROOT)


# ---------------------------------------------------------------- running

def run_capped(command: list[str], log: Path, cwd: Path, cap_s: float | None) -> tuple[int, float, bool]:
    """Run ``command`` (stdout and stderr into ``log``), killed after ``cap_s``: (exit code, wall s, killed)."""
    t0 = time.perf_counter()
    with open(log, "w") as fh:
        proc = subprocess.Popen(command, stdout=fh, stderr=subprocess.STDOUT, cwd=cwd)
        try:
            exit_code, capped = proc.wait(timeout=cap_s), False
        except subprocess.TimeoutExpired:
            proc.kill()
            exit_code, capped = proc.wait(), True
    return exit_code, time.perf_counter() - t0, capped


def moco_outputs(moco_dir: Path, problem: Problem) -> dict[str, Path]:
    return {"solution": moco_dir / f"{problem.moco_name}_solution.sto",
            "ground_reactions": moco_dir / f"{problem.moco_name}_ground_reactions.sto",
            "result": moco_dir / f"{problem.moco_name}_result.json",
            "log": moco_dir / f"{problem.moco_kind}.out"}


def run_moco(moco_dir: Path, data_dir: Path, cap_s: float, problems=PROBLEMS,
             predgait_dir: Path | None = None) -> None:
    """Moco's torque then muscle problem (or ``problems``), each capped; an earlier run's outputs
    are removed first. The muscle problem starts from Moco's torque solution; where that is
    missing (its run hit the cap), from predgait's converged torque-tracking kinematics in
    ``predgait_dir``."""
    write_machine(moco_dir)
    for problem in problems:
        files = moco_outputs(moco_dir, problem)
        for key in ("solution", "ground_reactions", "result"):
            files[key].unlink(missing_ok=True)
        command = [sys.executable, "-m", "predgait.bridge.moco_walk3d_worker", str(data_dir), str(moco_dir),
                   problem.moco_kind]
        guess = muscle_guess(moco_dir, predgait_dir) if problem is PROBLEMS[1] else None
        if guess is not None:
            command.append(guess)
        exit_code, wall_s, capped = run_capped(command, files["log"], moco_dir, cap_s)
        append_wall(moco_dir / "walls.txt", problem.moco_kind, exit_code, wall_s, cap_s, capped, guess)
        print(f"moco {problem.name}: rc={exit_code} wall={wall_s:.0f} s{' (cap)' if capped else ''}", flush=True)


def muscle_guess(moco_dir: Path, predgait_dir: Path | None) -> str | None:
    """What Moco's muscle-driven problem is given to start from: nothing while Moco's own
    torque-driven solution is there (the worker uses it), else predgait's converged
    torque-driven kinematics, when there are any."""
    if (moco_dir / f"{PROBLEMS[0].moco_name}_solution.sto").is_file() or predgait_dir is None:
        return None
    kinematics = torque_kinematics(predgait_dir)
    return None if kinematics is None else str(kinematics)


def selected(names: str) -> tuple[Problem, ...]:
    """The problems named in a comma-separated list, in the race's order."""
    wanted = {n.strip() for n in names.split(",") if n.strip()}
    unknown = wanted - {p.name for p in PROBLEMS}
    if unknown:
        raise SystemExit(f"--moco-problems: unknown problem(s) {', '.join(sorted(unknown))}; "
                         f"known: {', '.join(p.name for p in PROBLEMS)}")
    return tuple(p for p in PROBLEMS if p.name in wanted)


def predgait_executable() -> list[str]:
    script = Path(sys.executable).with_name("predgait")
    return [str(script)] if script.is_file() else [sys.executable, "-m", "predgait.cli"]


def predgait_result_dir(out: Path) -> Path | None:
    """``out`` or ``out.partial``, whichever holds the newer ``summary.json``."""
    found = [d for d in (out, out.with_name(out.name + ".partial")) if (d / "summary.json").is_file()]
    return max(found, key=lambda d: (d / "summary.json").stat().st_mtime, default=None)


def predgait_command(problem: Problem, out: Path, guess_file: Path | None) -> list[str]:
    command = predgait_executable() + ["simulate", str(problem.config), "--out", str(out), "--overwrite"]
    if guess_file is not None:
        command += ["--set", f"guess.file={json.dumps(str(guess_file))}"]
        summary = Path(guess_file).parent / "summary.json"
        if not (summary.is_file() and "time_origin_s" in json.loads(summary.read_text())):
            command += ["--set", "guess.start_time=0"]   # a result written before its files kept the data's time
    return command


def torque_kinematics(predgait_dir: Path) -> Path | None:
    """The kinematics of predgait's torque-tracking solution when it converged, else None."""
    result = predgait_result_dir(predgait_dir / PROBLEMS[0].name)
    if result is None or not (result / "kinematics.mot").is_file():
        return None
    return result / "kinematics.mot" if json.loads((result / "summary.json").read_text()).get("success") else None


def run_predgait(predgait_dir: Path) -> None:
    """predgait's torque then muscle problem, the muscle one from the torque result's kinematics."""
    write_machine(predgait_dir)
    for problem in PROBLEMS:
        guess = torque_kinematics(predgait_dir) if problem is PROBLEMS[1] else None
        command = predgait_command(problem, predgait_dir / problem.name, guess)
        exit_code, wall_s, _ = run_capped(command, predgait_dir / f"{problem.name}.log", ROOT, None)
        append_wall(predgait_dir / "walls.txt", problem.name, exit_code, wall_s, None, False)
        print(f"predgait {problem.name}: rc={exit_code} wall={wall_s:.0f} s", flush=True)


def run_both(args) -> None:
    """Moco in a background process (its own session, ended if this one is interrupted), predgait here."""
    args.moco_dir.mkdir(parents=True, exist_ok=True)
    command = [sys.executable, str(Path(__file__).resolve()), "--phase", "moco", "--no-collect",
               "--moco-cap-min", str(args.moco_cap_min), "--moco-dir", str(args.moco_dir),
               "--data-dir", str(args.data_dir), "--predgait-dir", str(args.predgait_dir)]
    with open(args.moco_dir / "race.log", "w") as log:
        background = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        run_predgait(args.predgait_dir)
        background.wait()
    except BaseException:
        if background.poll() is None:
            os.killpg(background.pid, signal.SIGTERM)
        raise


# ---------------------------------------------------------------- collecting

def entry(status: str, converged: bool, iterations, wall_time_s, objective, cap_s, cap_hit: bool,
          tracking: dict | None, files: dict) -> dict:
    return {"status": status, "converged": bool(converged), "iterations": iterations, "wall_time_s": wall_time_s,
            "objective": objective, "wall_time_cap_s": cap_s, "cap_hit": bool(cap_hit), "tracking": tracking,
            "files": {k: relative(v) for k, v in files.items() if v is not None and Path(v).exists()}}


def predgait_entry(problem: Problem, predgait_dir: Path, refs: References) -> dict:
    out = predgait_dir / problem.name
    record = read_walls(predgait_dir / "walls.txt").get(problem.name, {})
    result = predgait_result_dir(out)
    log = predgait_dir / f"{problem.name}.log"
    if result is None:
        status = (f"failed (rc={record['rc']}, see {log.name})" if record else
                  "running (no wall time recorded)" if log.is_file() else "not run")
        return entry(status, False, last_iteration(log, PREDGAIT_PROGRESS), None, None, None, False, None,
                     {"log": log}) | {"process_wall_s": float(record["wall"]) if record else None}
    summary = json.loads((result / "summary.json").read_text())
    names = summary.get("files", {})
    kinematics, grf = result / names.get("kinematics", "kinematics.mot"), result / names.get("grf", "grf.mot")
    scenario = summary.get("scenario", {})
    cap_s = scenario.get("solver", {}).get("max_wall_time_s")
    status = summary.get("status", "unknown")
    # files in the data's time carry their origin; a record without one starts at 0
    shift = refs.window_s[0] - summary.get("time_origin_s", 0.0)
    tracking = tracking_errors(kinematics, grf, refs, time_offset_s=shift)
    files = {"summary": result / "summary.json", "kinematics": kinematics, "grf": grf, "log": log}
    return entry(status, summary.get("success", False), summary.get("iterations"), summary.get("wall_time_s"),
                 summary.get("objective"), cap_s, status == "Maximum_WallTime_Exceeded", tracking, files) | {
        "process_wall_s": float(record["wall"]) if record else None,
        "guess_file": scenario.get("guess", {}).get("file")}


def moco_entry(problem: Problem, moco_dir: Path, refs: References, default_cap_s: float) -> dict:
    files = moco_outputs(moco_dir, problem)
    record = read_walls(moco_dir / "walls.txt").get(problem.moco_kind, {})
    cap_s = float(record.get("cap", default_cap_s))
    tracking = (tracking_errors(files["solution"], files["ground_reactions"], refs, 0.0, in_degrees=False)
                if files["solution"].is_file() else None)
    process_wall_s = float(record["wall"]) if record else None
    if files["result"].is_file():
        result = json.loads(files["result"].read_text())
        return entry(result["status"], result["success"], result.get("iterations"), result.get("wall_time_s"),
                     result.get("objective"), cap_s, False, tracking, files) | {
            "process_wall_s": process_wall_s, "opensim_version": result.get("opensim_version"),
            "guess_file": result.get("guess")}
    if record and cap_was_hit(record):
        status = f"wall-time cap ({cap_s / 60:.0f} min) reached"
    elif record and record.get("rc") in KILLED_CODES:
        status = f"killed by signal {KILLED_CODES[record['rc']]} before it finished (not a measurement)"
    elif record:
        status = f"worker failed (rc={record.get('rc')}, see {files['log'].name})"
    else:
        status = "running (no wall time recorded)" if files["log"].is_file() else "not run"
    out = entry(status, False, last_iteration(files["log"], IPOPT_ITERATION), process_wall_s, None, cap_s,
                bool(record) and cap_was_hit(record), tracking, files) | {"process_wall_s": process_wall_s,
                                                                          "guess_file": record.get("guess")}
    started = moco_start(moco_dir, problem)
    if not record and started is not None:   # still running: how long so far
        out["running_for_s"] = time.time() - started
        out["status"] = f"running ({out['running_for_s'] / 60:.0f} min at collection)"
    return out


def moco_start(moco_dir: Path, problem: Problem) -> float | None:
    """When the worker started ``problem`` (epoch s): the first time stamp of its OpenSim log."""
    log = moco_dir / f"opensim_{problem.moco_kind}.log"
    if not log.is_file():
        return None
    with open(log, errors="replace") as fh:
        m = re.match(r"\[(\d{4}-\d\d-\d\d \d\d:\d\d:\d\d)", fh.readline())
    return datetime.strptime(m.group(1), "%Y-%m-%d %H:%M:%S").timestamp() if m else None


def race_ratio(predgait: dict, moco: dict) -> dict:
    """Moco wall time / predgait wall time when both converged; cap / predgait time as a lower
    bound when Moco hit its cap and predgait converged."""
    out = {"ratio": None}
    if predgait["converged"] and moco["converged"]:
        out["ratio"] = moco["wall_time_s"] / predgait["wall_time_s"]
    elif predgait["converged"] and moco["cap_hit"]:
        out["ratio_lower_bound"] = moco["wall_time_cap_s"] / predgait["wall_time_s"]
    elif predgait["converged"] and moco.get("running_for_s"):   # Moco has not finished yet
        out["ratio_lower_bound"] = moco["running_for_s"] / predgait["wall_time_s"]
    return out


def machine_info(folders, problems: list[dict]) -> dict:
    """The machine, and each run folder's start time and load average at start (``machine.json``)."""
    starts, loads = {}, {}
    for tool, folder in folders.items():
        f = Path(folder) / "machine.json"
        if f.is_file():
            record = json.loads(f.read_text())
            starts[tool], loads[tool] = record["started"], record["load_average_at_start"]
    versions = [p["moco"].get("opensim_version") for p in problems if p["moco"].get("opensim_version")]
    return {"platform": platform.platform(), "machine": platform.machine(), "python": platform.python_version(),
            "cpu_count": os.cpu_count(), "started": starts, "load_average_at_start": loads,
            "load_average_at_collection": list(os.getloadavg()),
            "opensim_version": versions[0] if versions else None}


def collect(args) -> dict:
    window_s = tracked_window(PROBLEMS[0].config)
    facts = model_facts(args.data_dir / "subject_walk_scaled.osim")
    refs = load_references(args.data_dir, window_s, facts)
    problems = []
    for problem in PROBLEMS:
        predgait = predgait_entry(problem, args.predgait_dir, refs)
        moco = moco_entry(problem, args.moco_dir, refs, args.moco_cap_min * 60)
        problems.append({"name": problem.name, "predgait": predgait, "moco": moco} | race_ratio(predgait, moco))
    return {"command": " ".join([".venv/bin/python", relative(Path(__file__).resolve())] + sys.argv[1:]),
            "machine": machine_info({"predgait": args.predgait_dir, "moco": args.moco_dir}, problems),
            "data_dir": str(args.data_dir), "window_s": list(window_s), "body_weight_n": facts.body_weight_n,
            "moco_cap_min": args.moco_cap_min, "problems": problems}


# ---------------------------------------------------------------- writing

def number(value, fmt: str) -> str:
    return format(value, fmt) if isinstance(value, (int, float)) and not isinstance(value, bool) else "–"


def coordinate_cell(tracking: dict | None) -> str:
    c = (tracking or {}).get("coordinates") or {}
    if c.get("mean_rmse_deg") is None:
        return "–"
    return f"{c['mean_rmse_deg']:.2f} ({c['worst']['coordinate']} {c['worst']['rmse_deg']:.2f})"


def pelvis_cell(tracking: dict | None) -> str:
    t = ((tracking or {}).get("coordinates") or {}).get("translation_rmse_cm") or {}
    return " / ".join(f"{t[n]:.1f}" for n in ("pelvis_tx", "pelvis_ty", "pelvis_tz") if n in t) or "–"


def grf_cell(tracking: dict | None) -> str:
    g = (tracking or {}).get("grf") or {}
    if "mean_rmse_n" not in g:
        return "–"
    worst = g["worst"]
    return f"{g['mean_rmse_n']:.1f} ({100 * g['mean_rmse_bw']:.1f} % BW; worst {worst['column']} {worst['rmse_n']:.0f})"


def ratio_cell(problem: dict) -> str:
    if problem.get("ratio") is not None:
        return f"{problem['ratio']:.1f}×"
    if problem.get("ratio_lower_bound") is not None:
        return f"≥ {problem['ratio_lower_bound']:.1f}×"
    return "–"


def results_table(results: dict) -> str:
    rows = ["| problem | tool | status | iterations | wall time (s) | objective | coordinate RMSE, deg: mean (worst) "
            "| pelvis tx / ty / tz RMSE (cm) | GRF RMSE, N: mean over 6 (worst) | ratio Moco/predgait |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for p in results["problems"]:
        for tool in ("predgait", "moco"):
            x = p[tool]
            rows.append(f"| {p['name']} | {tool} | {x['status']} | {number(x['iterations'], 'd')} | "
                        f"{number(x['wall_time_s'], '.1f')} | {number(x['objective'], '.6g')} | "
                        f"{coordinate_cell(x['tracking'])} | {pelvis_cell(x['tracking'])} | "
                        f"{grf_cell(x['tracking'])} | "
                        f"{ratio_cell(p) if tool == 'moco' else ''} |")
    return "\n".join(rows)


def readme_section(results: dict, json_name: str) -> str:
    m = results["machine"]
    runs = "; ".join(f"{tool} started {m['started'][tool]}, load average {', '.join(f'{v:.1f}' for v in load)}"
                     for tool, load in m["load_average_at_start"].items()) or "start not recorded"
    return (f"{SECTION}\n\nRun: `.venv/bin/python benchmarks/moco_race_3d.py` (Moco in a background process while "
            f"predgait runs; `--phase table` rebuilds this section from the run folders). Machine: {m['machine']}, "
            f"{m['cpu_count']} CPUs, Python {m['python']}, OpenSim {m['opensim_version'] or '–'}; {runs}. "
            f"Moco's example3DWalking torque-driven tracking, then the muscle-driven one from the torque-driven "
            f"solution, by each tool; where Moco's torque-driven run reached its cap without a solution, its "
            f"muscle-driven run starts from predgait's converged torque-driven kinematics. Moco is killed at its wall-time cap of {results['moco_cap_min']:.0f} min "
            f"per problem. Wall time: predgait's IPOPT solve, Moco's `study.solve()`. Errors against "
            f"`coordinates.sto` and `grf_walk.mot` over {results['window_s'][0]}–{results['window_s'][1]} s: "
            f"rotational coordinates in deg (coupled knee_angle_*_beta left out), pelvis translations in cm, "
            f"GRF force components of both feet in N (body weight {results['body_weight_n']:.1f} N).\n\n"
            f"{results_table(results)}\n\nJSON: `{json_name}`.\n")


def replace_section(text: str, title: str, body: str) -> str:
    """``text`` with the section headed ``title`` (up to the next ``## `` heading) replaced by
    ``body``, or ``body`` appended when there is no such section."""
    lines = text.splitlines(keepends=True)
    start = next((i for i, line in enumerate(lines) if line.rstrip("\n") == title), None)
    if start is None:
        return text.rstrip("\n") + "\n\n" + body
    end = next((i for i in range(start + 1, len(lines)) if lines[i].startswith("## ")), len(lines))
    rest = "".join(lines[end:])
    return "".join(lines[:start]) + body + ("\n" + rest if rest else "")


def write_outputs(results: dict, json_path: Path, readme_path: Path) -> None:
    json_path.parent.mkdir(parents=True, exist_ok=True)
    json_path.write_text(json.dumps(results, indent=2, allow_nan=False) + "\n")
    text = readme_path.read_text() if readme_path.is_file() else "# Benchmarks\n"
    name = relative(json_path.resolve()) if json_path.resolve().is_relative_to(ROOT) else str(json_path)
    readme_path.write_text(replace_section(text, SECTION, readme_section(results, name)))


# ---------------------------------------------------------------- figures

FIGURE_COORDINATES = ("pelvis_tilt", "pelvis_list", "hip_flexion_r", "hip_adduction_r", "knee_angle_r",
                      "ankle_angle_r", "hip_flexion_l", "knee_angle_l", "ankle_angle_l")


def solution_motions(problem: Problem, args, refs: References) -> dict:
    """tool → (coordinates Motion, forces Motion) of each tool's solution files that exist, on the
    data's time axis (s)."""
    out = {}
    result = predgait_result_dir(args.predgait_dir / problem.name)
    if result is not None:
        out["predgait"] = (read_coordinates(result / "kinematics.mot", refs.facts.rotational, refs.window_s[0]),
                           read_forces(result / "grf.mot", refs.window_s[0]))
    files = moco_outputs(args.moco_dir, problem)
    if files["solution"].is_file() and files["ground_reactions"].is_file():
        out["Moco"] = (read_coordinates(files["solution"], refs.facts.rotational, 0.0, in_degrees=False),
                       read_forces(files["ground_reactions"]))
    return out


COLORS = {"data": "0.3", "predgait": "C3", "Moco": "C0"}


def _draw_column(ax, sources, column: str, window_s, scale: float = 1.0) -> None:
    """Column ``column`` of each (tool, Motion) in ``sources`` over the window, × ``scale``."""
    lo, hi = window_s
    for tool, motion in sources:
        if column not in motion.labels:
            continue
        keep = (motion.time >= lo - TIME_TOLERANCE_S) & (motion.time <= hi + TIME_TOLERANCE_S)
        ax.plot(motion.time[keep], scale * motion.column(column)[keep], color=COLORS[tool],
                lw=2.2 if tool == "data" else 1.3, label=tool)


def _panels(panels, sources, window_s, shape, ylabel: str, title: str, path: Path, scale: float = 1.0) -> Path:
    """One figure of ``panels`` ((column, panel title), …) on a grid of ``shape``, saved to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(*shape, figsize=(4 * shape[1], 2.7 * shape[0]), sharex=True, layout="constrained")
    for ax, (column, name) in zip(axes.ravel(), panels):
        _draw_column(ax, sources, column, window_s, scale)
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("time (s)")
        ax.set_ylabel(ylabel)
    axes.ravel()[0].legend(fontsize=8)
    fig.suptitle(title)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_figures(problem: Problem, args, refs: References, folder: Path) -> list[Path]:
    """``<problem>_grf.png`` (N, per foot and component) and ``<problem>_coordinates.png`` (deg)
    of the data and each tool's solution over the tracked window."""
    motions = solution_motions(problem, args, refs)
    if not motions:
        return []
    folder.mkdir(parents=True, exist_ok=True)
    forces = [("data", refs.grf)] + [(t, m[1]) for t, m in motions.items()]
    coords = [("data", refs.coordinates)] + [(t, m[0]) for t, m in motions.items()]
    grf_panels = [(f"ground_force_{s}_{c}", f"{'right' if s == 'r' else 'left'} foot, {c[1]}")
                  for s in SIDES for c in FORCE_COMPONENTS]
    return [_panels(grf_panels, forces, refs.window_s, (2, 3), "force (N)",
                    f"{problem.name}: ground reaction forces (ground frame, on the foot)",
                    folder / f"{problem.name}_grf.png"),
            _panels([(c, c) for c in FIGURE_COORDINATES], coords, refs.window_s, (3, 3), "angle (deg)",
                    f"{problem.name}: coordinates", folder / f"{problem.name}_coordinates.png", np.rad2deg(1.0))]


# ---------------------------------------------------------------- command line

def parse_args(argv=None):
    from predgait.paths import data_root

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--phase", choices=("moco", "predgait", "both", "table"), default="both")
    ap.add_argument("--moco-cap-min", type=float, default=120.0, help="Moco's wall-time cap per problem, min")
    ap.add_argument("--moco-problems", default=",".join(p.name for p in PROBLEMS),
                    help="the Moco problems to run, comma-separated (default: both, torque first)")
    ap.add_argument("--moco-dir", type=Path, default=ROOT / "results" / "moco_race_3d" / "moco")
    ap.add_argument("--predgait-dir", type=Path, default=ROOT / "results" / "moco_race_3d" / "predgait")
    ap.add_argument("--data-dir", type=Path, default=data_root() / EXAMPLE, help="Moco's example3DWalking folder")
    ap.add_argument("--json", type=Path, default=RESULTS_JSON, help="the race's JSON")
    ap.add_argument("--readme", type=Path, default=README, help="the markdown file whose section is rewritten")
    ap.add_argument("--no-collect", action="store_true", help=argparse.SUPPRESS)  # the background Moco of 'both'
    args = ap.parse_args(argv)
    for key in ("moco_dir", "predgait_dir", "data_dir", "json", "readme"):
        setattr(args, key, getattr(args, key).resolve())
    return args


def main(argv=None) -> None:
    args = parse_args(argv)
    if args.phase == "moco":
        run_moco(args.moco_dir, args.data_dir, args.moco_cap_min * 60, selected(args.moco_problems),
                 args.predgait_dir)
    elif args.phase == "predgait":
        run_predgait(args.predgait_dir)
    elif args.phase == "both":
        run_both(args)
    if not args.no_collect:
        results = collect(args)
        refs = load_references(args.data_dir, tuple(results["window_s"]),
                               model_facts(args.data_dir / "subject_walk_scaled.osim"))
        folder = args.json.with_suffix("")
        for problem, entry_ in zip(PROBLEMS, results["problems"]):
            entry_["figures"] = [relative(f.resolve()) for f in write_figures(problem, args, refs, folder)]
        write_outputs(results, args.json, args.readme)
        print(f"written {args.json}, figures in {folder} and the section '{SECTION[3:]}' of {args.readme}")


if __name__ == "__main__":
    main()
