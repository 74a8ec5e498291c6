"""Moco's own example3DWalking tracking problems, solved by Moco (runs in its own process: it
imports opensim, never casadi-built predgait).

Usage: ``python -m predgait.bridge.moco_walk3d_worker DATA_DIR OUT_DIR {torque,muscle} [GUESS.mot]``
(used by ``benchmarks/moco_race_3d.py``). ``GUESS.mot``: coordinates (in degrees, its first row
at the window's start, whatever its time origin) whose values and derivatives the muscle-driven
problem starts from when the torque-driven solution is not in ``OUT_DIR``.

The problem is the one that Moco's ``example3DWalking.py`` poses (described in
docs/moco-walk3d.md): the model with its expression-based joint forces, the contact spheres
raised by 2 cm and the 12 smooth sphere–half-space forces; MocoTrack of the coordinates and
their derivatives (global weight 0.05; pelvis_ty value 0 and speed 0.1), control effort 0.1,
GRF tracking of both feet (weight 5e-3), 0.48–1.61 s, mesh interval 0.02 s, initial states within ±0.05
(values) and ±0.1 (speeds) of the data, Legendre–Gauss–Radau 3, Bordalba 2023 kinematic
constraints, tolerances 1e-2 (optimality) and 1e-4 (constraints). The torque-driven problem
removes the muscles and adds reserves (500 N·m, bound 1) and weak toe actuators (10 N·m); the
muscle-driven one uses rigid-tendon DeGrooteFregly2016 muscles without passive fiber force,
active force width ×1.5, the FunctionBasedPathSet, periodicity of states and controls, and
starts from the torque-driven solution (or ``GUESS.mot``) with zero controls.

Writes ``OUT_DIR/<name>_solution.sto``, ``<name>_ground_reactions.sto`` and
``<name>_result.json`` (status, success, iterations, wall time of ``study.solve()`` in s,
objective).
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import opensim as osim

#: s: the tracked window of Moco's example
WINDOW_S = (0.48, 1.61)
FOOT_SPHERES = ("Heel", "LateralRearfoot", "LateralMidfoot", "MedialMidfoot", "LateralToe", "MedialToe")


def contact_paths(side: str) -> osim.StdVectorString:
    out = osim.StdVectorString()
    for s in FOOT_SPHERES:
        out.append(f"/contact{s}_{side}")
    return out


def base_model(data: Path) -> osim.Model:
    """The example's model: zero minimum activation and control, the expression-based forces,
    contact spheres raised by 2 cm, the contact forces."""
    model = osim.Model(str(data / "subject_walk_scaled.osim"))
    model.initSystem()
    muscles = model.updMuscles()
    for i in range(muscles.getSize()):
        m = osim.Millard2012EquilibriumMuscle.safeDownCast(muscles.get(i))
        m.setMinimumActivation(0.0)
        m.setMinControl(0.0)
    forces = osim.ForceSet(str(data / "subject_walk_scaled_ExpressionBasedCoordinateForceSet.xml"))
    for i in range(forces.getSize()):
        model.addComponent(forces.get(i).clone())
    geometry = osim.ContactGeometrySet(str(data / "subject_walk_scaled_ContactGeometrySet.xml"))
    for i in range(geometry.getSize()):
        g = geometry.get(i).clone()
        if "floor" not in g.getName():
            loc = g.upd_location()
            loc.set(1, loc.get(1) + 0.02)
        model.addContactGeometry(g)
    contact = osim.ForceSet(str(data / "subject_walk_scaled_ContactForceSet.xml"))
    for i in range(contact.getSize()):
        model.addComponent(contact.get(i).clone())
    model.finalizeConnections()
    return model


def toe_actuators(model: osim.Model) -> None:
    for side in ("l", "r"):
        a = osim.CoordinateActuator(f"mtp_angle_{side}")
        a.setName(f"mtp_angle_{side}_actuator")
        a.setOptimalForce(10)
        a.setMinControl(-1.0)
        a.setMaxControl(1.0)
        model.addForce(a)


def processor(model: osim.Model, data: Path, muscle: bool) -> osim.ModelProcessor:
    model.initSystem()
    mp = osim.ModelProcessor(model)
    if muscle:
        mp.append(osim.ModOpIgnoreTendonCompliance())
        mp.append(osim.ModOpReplaceMusclesWithDeGrooteFregly2016())
        mp.append(osim.ModOpIgnorePassiveFiberForcesDGF())
        mp.append(osim.ModOpScaleActiveFiberForceCurveWidthDGF(1.5))
        mp.append(osim.ModOpReplacePathsWithFunctionBasedPaths(
            str(data / "subject_walk_scaled_FunctionBasedPathSet.xml")))
    else:
        mp.append(osim.ModOpRemoveMuscles())
        mp.append(osim.ModOpAddReserves(500, 1.0, True, True))
    return mp


def periodicity(model: osim.Model) -> osim.MocoPeriodicityGoal:
    goal = osim.MocoPeriodicityGoal("periodicity")
    coords = model.getCoordinateSet()
    for i in range(coords.getSize()):
        c = coords.get(i)
        if "beta" in c.getName():
            continue
        names = c.getStateVariableNames()
        if "_tx" not in c.getName():
            goal.addStatePair(osim.MocoPeriodicityGoalPair(names.get(0)))
        goal.addStatePair(osim.MocoPeriodicityGoalPair(names.get(1)))
    muscles = model.getMuscles()
    for i in range(muscles.getSize()):
        m = muscles.get(i)
        goal.addStatePair(osim.MocoPeriodicityGoalPair(m.getStateVariableNames().get(0)))
        goal.addControlPair(osim.MocoPeriodicityGoalPair(m.getAbsolutePathString()))
    acts = model.getActuators()
    for i in range(acts.getSize()):
        a = osim.CoordinateActuator.safeDownCast(acts.get(i))
        if a is not None:
            goal.addControlPair(osim.MocoPeriodicityGoalPair(a.getAbsolutePathString()))
    return goal


def kinematics_states(path: Path, model: osim.Model, t0: float, tf: float) -> osim.TimeSeriesTable:
    """The states table of a coordinates file (degrees): shifted so that its first row is at
    ``t0`` (s), one row extrapolated linearly to ``tf`` when it ends before, values converted to
    radians and coupled coordinates and speeds appended as Moco does for a tracking reference."""
    table = osim.TimeSeriesTable(str(path))
    times = list(table.getIndependentColumn())
    shift = t0 - times[0]
    order = range(len(times)) if shift < 0 else reversed(range(len(times)))   # the times stay increasing
    for i in order:
        table.setIndependentValueAtIndex(i, times[i] + shift)
    end = times[-1] + shift
    if end < tf - 1e-9:
        a, b = table.getRowAtIndex(len(times) - 2), table.getRowAtIndex(len(times) - 1)
        w = (tf - end) / (times[-1] - times[-2])
        row = osim.RowVector(b.size())
        for j in range(b.size()):
            row[j] = b[j] + w * (b[j] - a[j])
        table.appendRow(tf, row)
    processor = osim.TableProcessor(table)
    processor.append(osim.TabOpUseAbsoluteStateNames())
    processor.append(osim.TabOpAppendCoupledCoordinateValues())
    processor.append(osim.TabOpAppendCoordinateValueDerivativesAsSpeeds())
    return processor.processAndConvertToRadians(model)


def solve(data: Path, out: Path, muscle: bool, guess_kinematics: Path | None = None) -> dict:
    name = "muscle_driven_tracking" if muscle else "torque_driven_tracking"
    model = base_model(data)
    if not muscle:
        toe_actuators(model)
    mp = processor(model, data, muscle)
    table = osim.TableProcessor(str(data / "coordinates.sto"))
    table.append(osim.TabOpUseAbsoluteStateNames())
    table.append(osim.TabOpAppendCoupledCoordinateValues())
    table.append(osim.TabOpAppendCoordinateValueDerivativesAsSpeeds())

    track = osim.MocoTrack()
    track.setName(name)
    track.setModel(mp)
    track.setStatesReference(table)
    track.set_states_global_tracking_weight(0.05)
    track.set_control_effort_weight(0.1)
    track.set_allow_unused_references(True)
    track.set_track_reference_position_derivatives(True)
    track.set_initial_time(WINDOW_S[0])
    track.set_final_time(WINDOW_S[1])
    track.set_mesh_interval(0.02)
    weights = osim.MocoWeightSet()
    weights.cloneAndAppend(osim.MocoWeight("/jointset/ground_pelvis/pelvis_ty/value", 0.0))
    weights.cloneAndAppend(osim.MocoWeight("/jointset/ground_pelvis/pelvis_ty/speed", 0.1))
    track.set_states_weight_set(weights)
    study = track.initialize()
    problem = study.updProblem()
    problem.setStateInfoPattern("/jointset/mtp_.*/value", [-1.0, 1.0])
    problem.setStateInfoPattern("/jointset/mtp_.*/speed", [-20.0, 20.0])

    grf = osim.MocoContactTrackingGoal("grf_tracking", 5e-3)
    grf.setExternalLoadsFile(str(data / "grf_walk.xml"))
    for side, label in (("r", "Right_GRF"), ("l", "Left_GRF")):
        toes = osim.StdVectorString()
        toes.append(f"/bodyset/toes_{side}")
        grf.addContactGroup(osim.MocoContactTrackingGoalGroup(contact_paths(side), label, toes))
    problem.addGoal(grf)

    coords = table.process(model)
    row = coords.getNearestRowIndexForTime(WINDOW_S[0])
    for label in coords.getColumnLabels():
        v = coords.getDependentColumn(label).to_numpy()[row]
        d = 0.1 if "/speed" in label else 0.05
        problem.setStateInfo(label, [], [v - d, v + d])
    if muscle:
        problem.addGoal(periodicity(model))

    solver = osim.MocoCasADiSolver.safeDownCast(study.updSolver())
    solver.set_transcription_scheme("legendre-gauss-radau-3")
    solver.set_kinematic_constraint_method("Bordalba2023")
    solver.set_optim_convergence_tolerance(1e-2)
    solver.set_optim_constraint_tolerance(1e-4)
    solver.resetProblem(problem)
    guess = solver.createGuess()
    processed = mp.process()   # the model as solved: the guess's state names and the GRFs of the solution
    processed.initSystem()
    torque_solution = out / "torque_driven_tracking_solution.sto"
    states, started_from = None, "Moco's default guess"
    if muscle and torque_solution.is_file():
        states, started_from = osim.MocoTrajectory(str(torque_solution)).exportToStatesTable(), torque_solution.name
    elif muscle and guess_kinematics is not None:
        states, started_from = kinematics_states(guess_kinematics, processed, *WINDOW_S), str(guess_kinematics)
    if states is not None:
        guess.insertStatesTrajectory(states, True)
        controls = guess.exportToControlsTable()
        controls.updMatrix().setToZero()
        guess.insertControlsTrajectory(controls, True)
    solver.setGuess(guess)

    t0 = time.perf_counter()
    solution = study.solve()
    wall = time.perf_counter() - t0
    success = bool(solution.success())
    if not success:
        solution.unseal()
    solution.write(str(out / f"{name}_solution.sto"))
    loads = osim.createExternalLoadsTableForGait(processed, solution, contact_paths("r"), contact_paths("l"))
    osim.STOFileAdapter.write(loads, str(out / f"{name}_ground_reactions.sto"))
    res = {"name": name, "status": solution.getStatus(), "success": success,
           "iterations": int(solution.getNumIterations()), "wall_time_s": wall,
           "solver_duration_s": float(solution.getSolverDuration()), "objective": float(solution.getObjective()),
           "guess": started_from,
           "solution_file": f"{name}_solution.sto", "ground_reactions_file": f"{name}_ground_reactions.sto",
           "opensim_version": osim.GetVersionAndDate()}
    (out / f"{name}_result.json").write_text(json.dumps(res, indent=2))
    return res


USAGE = "usage: python -m predgait.bridge.moco_walk3d_worker DATA_DIR OUT_DIR {torque,muscle} [GUESS.mot]"


def main(argv: list[str]) -> None:
    if len(argv) not in (3, 4) or argv[2] not in ("torque", "muscle"):
        raise SystemExit(USAGE)
    data, out, which = Path(argv[0]).resolve(), Path(argv[1]).resolve(), argv[2]
    out.mkdir(parents=True, exist_ok=True)
    osim.Logger.addFileSink(str(out / f"opensim_{which}.log"))
    solve(data, out, which == "muscle", Path(argv[3]).resolve() if len(argv) > 3 else None)


if __name__ == "__main__":
    main(sys.argv[1:])
