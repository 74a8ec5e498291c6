"""benchmarks/moco_race_3d.py: tracking errors of Moco- and predgait-style files against known
offsets, the ratio rule, the run records and the JSON/README writing (tiny files in tmp_path; no
OpenSim, no solve)."""
import importlib.util
import json
import math
import os
import sys
from pathlib import Path

import numpy as np
import pytest

from predgait.data.grf import grf_motion
from predgait.data.motion import Motion, write_motion

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "moco_race_3d.py"
WINDOW_S = (0.48, 1.61)
BODY_WEIGHT_N = 1000.0
JOINT = {"pelvis_tilt": "ground_pelvis", "pelvis_tx": "ground_pelvis", "knee_angle_r": "walker_knee_r",
         "knee_angle_r_beta": "patellofemoral_r"}


@pytest.fixture(scope="module")
def race():
    spec = importlib.util.spec_from_file_location("moco_race_3d", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module   # dataclasses look their module up
    spec.loader.exec_module(module)
    yield module
    del sys.modules[spec.name]


def reference_coordinates(t):
    """rad and m; the beta column in deg, as Moco's coordinates.sto holds it."""
    knee = 0.6 + 0.5 * np.sin(2 * np.pi * t)
    return {"pelvis_tilt": 0.1 * np.sin(2 * np.pi * t), "pelvis_tx": 1.3 * t, "knee_angle_r": knee,
            "knee_angle_r_beta": np.degrees(knee)}


def reference_forces(t):
    n = t.size
    phase = 2 * np.pi * t
    forces = {"r": np.column_stack([50 * np.cos(phase), 400 * (1 + np.sin(phase)), np.zeros(n)]),
              "l": np.column_stack([-40 * np.sin(phase), 400 * (1 - np.sin(phase)), 5 * np.ones(n)])}
    points = {s: np.zeros((n, 3)) for s in forces}
    return forces, points


def moco_storage(path: Path, t, columns: dict, extra_nan_column: bool = False) -> None:
    """A file in the layout of a MocoTrajectory: absolute state names, value and speed columns."""
    labels, data = [], []
    for name, v in columns.items():
        for kind in ("value", "speed"):
            labels.append(f"/jointset/{JOINT[name]}/{name}/{kind}")
            data.append(v if kind == "value" else np.gradient(v, t))
    if extra_nan_column:
        labels.append("lambda_cid0_p0")
        data.append(np.where(np.arange(t.size) % 2 == 0, np.nan, 0.0))
    header = ["torque_driven_tracking", "inDegrees=no", "num_controls=0", "num_states=8", "objective=1.5",
              "status=Solve_Succeeded", "success=true", "DataType=double", "version=3",
              "OpenSimVersion=4.5.1", "endheader", "\t".join(["time"] + labels)]
    rows = ["\t".join(["%.10f" % x for x in (t[i], *[c[i] for c in data])]).replace("nan", "NaN")
            for i in range(t.size)]
    path.write_text("\n".join(header + rows) + "\n")


@pytest.fixture()
def data_dir(tmp_path):
    d = tmp_path / "data"
    d.mkdir()
    t = np.round(np.arange(0.40, 1.7001, 0.01), 6)
    moco_storage(d / "coordinates.sto", t, reference_coordinates(t))
    tg = np.round(np.arange(0.0, 2.0001, 0.005), 6)
    write_motion(d / "grf_walk.mot", grf_motion(tg, *reference_forces(tg)))
    return d


@pytest.fixture()
def refs(race, data_dir):
    facts = race.ModelFacts(body_weight_n=BODY_WEIGHT_N,
                            rotational=frozenset({"pelvis_tilt", "knee_angle_r", "knee_angle_r_beta"}),
                            coupled=frozenset({"knee_angle_r_beta"}))
    return race.load_references(data_dir, WINDOW_S, facts)


def solution_times():
    """Inside the window, not on the reference's grid (so the solution is interpolated)."""
    return np.linspace(0.48, 1.61, 400)


def offset_coordinates(t):
    """The reference plus 1 deg on pelvis_tilt, 2 deg on the knee (and its beta, in rad), 3 cm on pelvis_tx."""
    c = reference_coordinates(t)
    knee = c["knee_angle_r"] + math.radians(2.0)
    return {"pelvis_tilt": c["pelvis_tilt"] + math.radians(1.0), "pelvis_tx": c["pelvis_tx"] + 0.03,
            "knee_angle_r": knee, "knee_angle_r_beta": knee}


def offset_forces(t):
    forces, points = reference_forces(t)
    forces["r"][:, 1] += 50.0
    forces["l"][:, 0] -= 10.0
    return forces, points


def write_moco_files(folder: Path, name: str) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    t = solution_times()
    moco_storage(folder / f"{name}_solution.sto", t, offset_coordinates(t), extra_nan_column=True)
    write_motion(folder / f"{name}_ground_reactions.sto", grf_motion(t, *offset_forces(t)))


def write_predgait_files(folder: Path) -> None:
    """predgait's layout: times from 0, plain coordinate names, angles in deg, no coupled coordinate."""
    folder.mkdir(parents=True, exist_ok=True)
    t = solution_times()
    c = offset_coordinates(t)
    names = ("pelvis_tilt", "pelvis_tx", "knee_angle_r")
    values = np.column_stack([np.degrees(c[n]) if n != "pelvis_tx" else c[n] for n in names])
    write_motion(folder / "kinematics.mot", Motion(time=t - 0.48, labels=names, values=values, in_degrees=True))
    write_motion(folder / "grf.mot", grf_motion(t - 0.48, *offset_forces(t)))


def check_known_offsets(tracking: dict) -> None:
    c, g = tracking["coordinates"], tracking["grf"]
    assert c["rmse_deg"] == pytest.approx({"pelvis_tilt": 1.0, "knee_angle_r": 2.0}, abs=2e-3)
    assert c["mean_rmse_deg"] == pytest.approx(1.5, abs=2e-3)
    assert c["worst"]["coordinate"] == "knee_angle_r"
    assert c["translation_rmse_cm"] == pytest.approx({"pelvis_tx": 3.0}, abs=1e-3)
    assert c["excluded_coupled"] == ["knee_angle_r_beta"] and c["missing"] == []
    assert c["times_s"] == pytest.approx([0.48, 1.61], abs=1e-9)
    assert g["per_foot"]["r"]["vy"]["rmse_n"] == pytest.approx(50.0, abs=1e-3)
    assert g["per_foot"]["r"]["vy"]["rmse_bw"] == pytest.approx(0.05, abs=1e-6)
    assert g["per_foot"]["l"]["vx"]["rmse_n"] == pytest.approx(10.0, abs=1e-3)
    # interpolating between the solution's samples costs far below 1 N
    assert g["per_foot"]["r"]["vx"]["rmse_n"] < 0.01 and g["per_foot"]["l"]["vz"]["rmse_n"] < 1e-6
    assert g["worst"]["column"] == "ground_force_r_vy"
    assert g["mean_rmse_n"] == pytest.approx(10.0, abs=1e-2)


def test_moco_solution_errors_match_known_offsets(race, refs, tmp_path):
    write_moco_files(tmp_path / "moco", "torque_driven_tracking")
    tracking = race.tracking_errors(tmp_path / "moco" / "torque_driven_tracking_solution.sto",
                                    tmp_path / "moco" / "torque_driven_tracking_ground_reactions.sto",
                                    refs, time_offset_s=0.0, in_degrees=False)
    check_known_offsets(tracking)


def test_predgait_files_are_shifted_and_converted_to_the_same_errors(race, refs, tmp_path):
    write_predgait_files(tmp_path / "p")
    shifted = race.tracking_errors(tmp_path / "p" / "kinematics.mot", tmp_path / "p" / "grf.mot", refs, 0.48)
    check_known_offsets(shifted)
    unshifted = race.tracking_errors(tmp_path / "p" / "kinematics.mot", tmp_path / "p" / "grf.mot", refs, 0.0)
    assert unshifted["coordinates"]["mean_rmse_deg"] > 5.0
    assert race.tracking_errors(tmp_path / "p" / "none.mot", None, refs, 0.48)["coordinates"]["error"]


def test_ratio_rule(race):
    def tool(converged, wall, cap_hit=False, cap=None):
        return {"converged": converged, "wall_time_s": wall, "cap_hit": cap_hit, "wall_time_cap_s": cap}

    assert race.race_ratio(tool(True, 60.0), tool(True, 600.0)) == {"ratio": pytest.approx(10.0)}
    assert race.race_ratio(tool(True, 100.0), tool(False, 7201.0, True, 7200.0)) == {
        "ratio": None, "ratio_lower_bound": pytest.approx(72.0)}
    assert race.race_ratio(tool(False, 900.0), tool(False, 7201.0, True, 7200.0)) == {"ratio": None}
    assert race.race_ratio(tool(False, 900.0), tool(True, 600.0)) == {"ratio": None}


def test_capped_moco_run_from_walls_and_log(race, refs, tmp_path):
    moco = tmp_path / "moco"
    moco.mkdir()
    (moco / "walls.txt").write_text("torque rc=124 wall=7200\n")
    (moco / "torque.out").write_text(
        "iter    objective    inf_pr   inf_du lg(mu)  ||d||  lg(rg) alpha_du alpha_pr  ls\n"
        "   0  3.5e+03 6.69e+00 1.0e+00  -1.0 0.00e+00    -  0.00e+00 0.00e+00   0\n"
        "  41  6.4542715e+00 1.07e+03 1.84e+01  -2.0 5.46e+00    -  1.00e+00 5.00e-01h  2\n"
        "  42r 6.1e+00 1.0e+03 1.8e+01  -2.0 5.46e+00    -  1.00e+00 5.00e-01h  2\n")
    torque = race.PROBLEMS[0]
    entry = race.moco_entry(torque, moco, refs, default_cap_s=7200.0)
    assert entry["cap_hit"] and not entry["converged"]
    assert entry["status"] == "wall-time cap (120 min) reached"
    assert entry["iterations"] == 42 and entry["wall_time_s"] == 7200.0 and entry["tracking"] is None
    assert race.moco_entry(race.PROBLEMS[1], moco, refs, 7200.0)["status"] == "not run"
    race.append_wall(moco / "walls.txt", "muscle", -9, 3600.4, 3600.0, True)
    assert race.read_walls(moco / "walls.txt")["muscle"] == {"rc": "-9", "wall": "3600.4", "cap": "3600",
                                                              "capped": "1"}
    assert race.moco_entry(race.PROBLEMS[1], moco, refs, 7200.0)["wall_time_cap_s"] == 3600.0


def test_newer_predgait_folder_is_collected(race, tmp_path):
    out = tmp_path / "torque_tracking"
    partial = tmp_path / "torque_tracking.partial"
    for d, mtime in ((out, 1000), (partial, 2000)):
        d.mkdir()
        (d / "summary.json").write_text("{}")
        os.utime(d / "summary.json", (mtime, mtime))
    assert race.predgait_result_dir(out) == partial
    os.utime(out / "summary.json", (3000, 3000))
    assert race.predgait_result_dir(out) == out
    assert race.predgait_result_dir(tmp_path / "other") is None


def test_command_points_the_muscle_run_at_the_torque_kinematics(race, tmp_path):
    guess = tmp_path / "torque_tracking" / "kinematics.mot"
    guess.parent.mkdir()
    command = race.predgait_command(race.PROBLEMS[1], tmp_path / "muscle_tracking", guess)
    assert command[-4:] == ["--set", f'guess.file="{guess}"', "--set", "guess.start_time=0"]   # time from 0
    (guess.parent / "summary.json").write_text('{"time_origin_s": 0.48}')
    command = race.predgait_command(race.PROBLEMS[1], tmp_path / "muscle_tracking", guess)
    assert command[-2:] == ["--set", f'guess.file="{guess}"']   # in the data's time: as it is
    assert "--set" not in race.predgait_command(race.PROBLEMS[0], tmp_path / "t", None)


def race_results(race, refs, tmp_path) -> dict:
    """A collected race from a converged predgait and a converged Moco torque run (1.5 and 30 s)."""
    moco, predgait = tmp_path / "moco", tmp_path / "predgait"
    write_moco_files(moco, "torque_driven_tracking")
    (moco / "torque_driven_tracking_result.json").write_text(json.dumps(
        {"status": "Solve_Succeeded", "success": True, "iterations": 300, "wall_time_s": 30.0, "objective": 2.5,
         "opensim_version": "4.5.1"}))
    write_predgait_files(predgait / "torque_tracking")
    (predgait / "torque_tracking" / "summary.json").write_text(json.dumps(
        {"status": "Solve_Succeeded", "success": True, "iterations": 200, "wall_time_s": 1.5, "objective": 2.4,
         "files": {"kinematics": "kinematics.mot", "grf": "grf.mot"}, "scenario": {"solver": {}, "guess": {}}}))
    problems = []
    for problem in race.PROBLEMS:
        p = race.predgait_entry(problem, predgait, refs)
        m = race.moco_entry(problem, moco, refs, 7200.0)
        problems.append({"name": problem.name, "predgait": p, "moco": m} | race.race_ratio(p, m))
    return {"command": "race", "machine": race.machine_info({"moco": moco}, problems), "window_s": list(WINDOW_S),
            "body_weight_n": BODY_WEIGHT_N, "moco_cap_min": 120.0, "problems": problems}


def test_collected_entries_and_written_outputs(race, refs, tmp_path):
    results = race_results(race, refs, tmp_path)
    torque, muscle = results["problems"]
    assert torque["ratio"] == pytest.approx(20.0) and muscle["ratio"] is None
    for tool in ("predgait", "moco"):
        check_known_offsets(torque[tool]["tracking"])
    assert torque["moco"]["files"]["solution"].endswith("moco/torque_driven_tracking_solution.sto")
    assert results["machine"]["opensim_version"] == "4.5.1"

    readme = tmp_path / "README.md"
    readme.write_text("# Benchmarks\n\n## First\n\nkept 1\n\n## Moco race: example3DWalking (3D)\n\nold table\n\n"
                      "## Last\n\nkept 2\n")
    race.write_outputs(results, tmp_path / "out" / "race.json", readme)
    assert json.loads((tmp_path / "out" / "race.json").read_text()) == json.loads(json.dumps(results))
    text = readme.read_text()
    assert "old table" not in text and text.count("## Moco race: example3DWalking (3D)") == 1
    assert text.startswith("# Benchmarks\n\n## First\n\nkept 1\n\n## Moco race")
    assert text.endswith("\n\n## Last\n\nkept 2\n")
    assert "| torque_tracking | moco | Solve_Succeeded | 300 | 30.0 | 2.5 | 1.50 (knee_angle_r 2.00) | 3.0 |" in text
    assert "| 20.0× |" in text and "| muscle_tracking | predgait | not run |" in text
    race.write_outputs(results, tmp_path / "out" / "race.json", readme)
    assert readme.read_text() == text


def test_section_is_appended_and_replaced_in_place(race):
    body = "## Moco race: example3DWalking (3D)\n\nnew\n"
    assert race.replace_section("# B\n\n## A\n\na\n", race.SECTION, body) == "# B\n\n## A\n\na\n\n" + body
    last = "# B\n\n## Moco race: example3DWalking (3D)\n\nold\n"
    assert race.replace_section(last, race.SECTION, body) == "# B\n\n" + body
    similar = "# B\n\n## Moco race: example3DWalking (3D) notes\n\nkeep\n"
    assert race.replace_section(similar, race.SECTION, body) == similar + "\n" + body


def test_moco_problems_are_chosen_by_name_in_the_race_order(race):
    assert race.selected("muscle_tracking") == (race.PROBLEMS[1],)
    assert race.selected(" muscle_tracking,torque_tracking ") == race.PROBLEMS
    with pytest.raises(SystemExit, match="--moco-problems: unknown problem"):
        race.selected("walking")


def test_moco_muscle_problem_falls_back_on_predgaits_torque_kinematics(race, tmp_path, monkeypatch):
    """Without Moco's torque solution the muscle-driven worker is given predgait's torque-tracking
    kinematics; the torque-driven worker never is."""
    kin = tmp_path / "predgait" / "torque_tracking"
    kin.mkdir(parents=True)
    (kin / "summary.json").write_text('{"success": false}')
    (kin / "kinematics.mot").write_text("")
    commands = []
    monkeypatch.setattr(race, "run_capped", lambda command, log, cwd, cap: (commands.append(command), (0, 1.0, False))[1])
    race.run_moco(tmp_path / "moco", tmp_path, 60.0, race.PROBLEMS, tmp_path / "predgait")
    assert commands[1][-1] == "muscle"   # an unconverged predgait solution is no guess
    (kin / "summary.json").write_text('{"success": true}')
    race.run_moco(tmp_path / "moco", tmp_path, 60.0, race.PROBLEMS, tmp_path / "predgait")
    assert commands[2][-1] == "torque" and commands[3][-2:] == ["muscle", str(kin / "kinematics.mot")]
    assert race.read_walls(tmp_path / "moco" / "walls.txt")["muscle"]["guess"] == str(kin / "kinematics.mot")
    (tmp_path / "moco" / "torque_driven_tracking_solution.sto").write_text("")   # Moco's own solution
    race.run_moco(tmp_path / "moco", tmp_path, 60.0, race.PROBLEMS[1:], tmp_path / "predgait")
    assert commands[4][-1] == "muscle"


def test_a_moco_run_ended_by_a_signal_is_no_measurement(race, refs, tmp_path):
    moco = tmp_path / "moco"
    moco.mkdir()
    race.append_wall(moco / "walls.txt", "muscle", 143, 414.0, 7200.0, False, "/x/kinematics.mot")
    entry = race.moco_entry(race.PROBLEMS[1], moco, refs, 7200.0)
    assert entry["status"].startswith("killed by signal SIGTERM") and not entry["converged"]
    assert entry["guess_file"] == "/x/kinematics.mot"
