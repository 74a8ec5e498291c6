"""Moco side of the race (runs in its own process: it imports opensim, never casadi-built predgait).

Usage: ``python -m predgait.bridge.moco_worker problem.json result.json`` (used by
``benchmarks/moco_race.py``; it lives in the bridge package because every opensim import does)

``problem.json`` (written by ``moco_race.py``) holds the model path, contact spheres and
parameters, the lumbar actuator, muscle options, bounds (SI, rad), speed, final-time bounds,
cost weight/exponent, the joint-acceleration weight and per-coordinate scales (the q̈ bounds:
w/n·Σ∫(q̈/s)² dt / distance, one MocoOutputGoal per coordinate), mesh intervals, tolerance and
the initial guess (time (s), q, q̇ (per
coordinate), activations and excitations (per muscle), actuator controls) on a time grid.
The result holds status, success, iterations, solver and wall time (s), half-cycle duration
(s), distance (m), speed (m/s), and the objective.
"""
from __future__ import annotations

import json
import math
import sys
import time

import numpy as np
import opensim as osim


def build_model(p: dict) -> osim.ModelProcessor:
    """The .osim model with contact and the lumbar actuator, muscles replaced (ModelProcessor)."""
    model = osim.Model(p["model"])
    model.initSystem()
    floor = osim.ContactHalfSpace(osim.Vec3(0), osim.Vec3(0, 0, -math.pi / 2), model.getGround(), "floor")
    model.addContactGeometry(floor)
    c = p["contact"]
    for s in p["spheres"]:
        body = model.getBodySet().get(s["body"])
        geom = osim.ContactSphere(s["radius"], osim.Vec3(*s["center"]), body, s["name"])
        model.addContactGeometry(geom)
        f = osim.SmoothSphereHalfSpaceForce(f"contact_{s['name']}", geom, floor)
        f.set_stiffness(c["stiffness"])
        f.set_dissipation(c["dissipation"])
        f.set_static_friction(c["static_friction"])
        f.set_dynamic_friction(c["dynamic_friction"])
        f.set_viscous_friction(c["viscous_friction"])
        f.set_transition_velocity(c["transition_velocity"])
        f.set_hertz_smoothing(c["hertz_smoothing"])
        f.set_hunt_crossley_smoothing(c["hunt_crossley_smoothing"])
        f.set_constant_contact_force(c["constant_contact_force"])
        model.addForce(f)
    for coord, topt in p["actuators"].items():
        act = osim.CoordinateActuator(coord)
        act.setName(f"{coord}_act")
        act.setOptimalForce(topt)
        act.setMinControl(-1.0)
        act.setMaxControl(1.0)
        model.addForce(act)
    model.finalizeConnections()
    mp = osim.ModelProcessor(model)
    mp.append(osim.ModOpReplaceMusclesWithDeGrooteFregly2016())
    mp.append(osim.ModOpIgnoreTendonCompliance())
    mp.append(osim.ModOpIgnorePassiveFiberForcesDGF())
    mp.append(osim.ModOpScaleActiveFiberForceCurveWidthDGF(p["active_force_width_scale"]))
    return mp


def _mirror(name: str) -> str:
    if name.endswith("_r"):
        return name[:-2] + "_l"
    if name.endswith("_l"):
        return name[:-2] + "_r"
    return name


def build_study(p: dict):
    mp = build_model(p)
    model = mp.process()
    model.initSystem()
    study = osim.MocoStudy()
    study.setName("gait2d_half_cycle")
    prob = study.updProblem()
    prob.setModelProcessor(mp)
    lo, up = p["final_time"][:2]
    prob.setTimeBounds(osim.MocoInitialBounds(0.0), osim.MocoFinalBounds(lo, up))
    cpath = {}
    for i in range(model.getCoordinateSet().getSize()):
        c = model.getCoordinateSet().get(i)
        cpath[c.getName()] = c.getAbsolutePathString()
    for name, (ql, qu, vl, vu) in p["bounds"].items():
        prob.setStateInfo(f"{cpath[name]}/value", [ql, qu])
        prob.setStateInfo(f"{cpath[name]}/speed", [vl, vu])
    prob.setStateInfoPattern("/forceset/.*/activation", [0.0, 1.0])
    sym = osim.MocoPeriodicityGoal("symmetry")
    for name in p["coordinates"]:
        if name not in p["exclude"]:
            sym.addStatePair(osim.MocoPeriodicityGoalPair(f"{cpath[name]}/value", f"{cpath[_mirror(name)]}/value"))
        sym.addStatePair(osim.MocoPeriodicityGoalPair(f"{cpath[name]}/speed", f"{cpath[_mirror(name)]}/speed"))
    for m in p["muscles"]:
        sym.addStatePair(osim.MocoPeriodicityGoalPair(f"/forceset/{m}/activation", f"/forceset/{_mirror(m)}/activation"))
    prob.addGoal(sym)
    speed = osim.MocoAverageSpeedGoal("speed")
    speed.set_desired_average_speed(p["speed"])
    prob.addGoal(speed)
    effort = osim.MocoControlGoal("effort", p["weight"])
    effort.setExponent(int(p["exponent"]))
    effort.setDivideByDisplacement(True)
    prob.addGoal(effort)
    add_acceleration_goals(prob, p, cpath)
    solver = study.initCasADiSolver()
    solver.set_num_mesh_intervals(p["mesh_intervals"])
    solver.set_optim_convergence_tolerance(p["tol"])
    solver.set_optim_constraint_tolerance(p["tol"])
    solver.set_optim_max_iterations(p.get("max_iterations", 20000))
    return study, solver, model, cpath


def add_acceleration_goals(prob, p: dict, cpath: dict) -> None:
    """predgait's joint-acceleration term w·mean_i((q̈_i/s_i)²) integrated and divided by the
    distance: per coordinate a MocoOutputGoal on its ``acceleration`` output, exponent 2, weight
    w/(n·s_i²), divided by the centre-of-mass displacement (= the pelvis's over a periodic cycle)."""
    w = float(p.get("acceleration_weight", 0.0))
    if w <= 0.0:
        return
    scale = p["acceleration_scale"]
    n = len(p["coordinates"])
    for name in p["coordinates"]:
        g = osim.MocoOutputGoal(f"acceleration_{name}", w / (n * scale[name] ** 2))
        g.setOutputPath(f"{cpath[name]}|acceleration")
        g.setExponent(2)
        g.setDivideByDisplacement(True)
        prob.addGoal(g)


def set_guess(solver, p: dict, cpath: dict):
    g = p["guess"]
    guess = solver.createGuess()
    n = guess.getNumTimes()
    t_src = np.asarray(g["time"])
    t = np.linspace(0.0, t_src[-1], n)
    guess.setTime(osim.Vector(t.tolist()))

    def put(setter, path, values):
        setter(path, osim.Vector(np.interp(t, t_src, np.asarray(values)).tolist()))

    for name in p["coordinates"]:
        put(guess.setState, f"{cpath[name]}/value", g["q"][name])
        put(guess.setState, f"{cpath[name]}/speed", g["qd"][name])
    for m in p["muscles"]:
        put(guess.setState, f"/forceset/{m}/activation", g["a"][m])
        put(guess.setControl, f"/forceset/{m}", g["e"][m])
    for coord in p["actuators"]:
        put(guess.setControl, f"/forceset/{coord}_act", g["e_act"][coord])
    solver.setGuess(guess)


def main(problem_json: str, result_json: str) -> None:
    p = json.loads(open(problem_json).read())
    t0 = time.perf_counter()
    study, solver, model, cpath = build_study(p)
    set_guess(solver, p, cpath)
    t1 = time.perf_counter()
    sol = study.solve()
    wall = time.perf_counter() - t1
    ok = bool(sol.success())
    if not ok:
        sol.unseal()
    times = np.asarray(sol.getTimeMat()).reshape(-1)
    tx = np.asarray(sol.getStateMat(f"{cpath[p['forward_coordinate']]}/value")).reshape(-1)
    res = {"status": sol.getStatus(), "success": ok, "iterations": int(sol.getNumIterations()),
           "solver_duration_s": float(sol.getSolverDuration()), "wall_time_s": wall, "setup_time_s": t1 - t0,
           "objective": float(sol.getObjective()), "duration_s": float(times[-1] - times[0]),
           "distance_m": float(tx[-1] - tx[0])}
    res["speed_m_s"] = res["distance_m"] / res["duration_s"]
    res["stride_length_m"] = 2.0 * res["distance_m"]
    if p.get("solution_file"):
        sol.write(p["solution_file"])
    with open(result_json, "w") as fh:
        json.dump(res, fh, indent=2)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
