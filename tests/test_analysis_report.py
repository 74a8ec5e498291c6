"""Results folder of a short (unconverged) child solve at N = 10: files, summary, NetCDF,
figures, OpenSim exports; plus the centre-of-pressure algebra and the comparison table."""
import json
import math

import numpy as np
import pytest

from predgait.analysis.compare import compare_summaries
from predgait.analysis.export import centre_of_pressure, grf_tables
from predgait.analysis.metrics import cost_of_transport
from predgait.analysis.report import write_results
from predgait.analysis.trajectory import GaitTrajectory, read_netcdf
from predgait.data.motion import read_motion
from predgait.data.subject import SubjectFiles

N = 10


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    from child import child_run
    from predgait.solve.ipopt import SolverOptions, solve_nlp

    files = SubjectFiles.locate()
    run = child_run(N=N, sets=['guess.kinds=["cp"]'])
    gp, nlp = run.gp, run.nlp
    _, over, tf = run.guesses[0]
    w0 = nlp.initial_guess(over, tf=tf)
    res = solve_nlp(nlp, w0, SolverOptions(max_iter=5))
    guesses = [{"name": "cp", "objective": res.objective, "status": res.status}]
    out = tmp_path_factory.mktemp("results") / "case_cp"
    summary = write_results(out, gp, nlp, res, guesses, extra={"name": "cp_short", "mt": "personalized"},
                            report=run.report)
    return {"files": files, "gp": gp, "nlp": nlp, "res": res, "out": out, "summary": summary}


def test_every_file_is_written(solved):
    out = solved["out"]
    for name in ("trajectories.nc", "kinematics.mot", "grf.mot", "external_loads.xml", "summary.json"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    figs = sorted((out / "figures").glob("*.png"))
    assert [p.name for p in figs] == ["activations.png", "grf.png", "joint_angles.png", "joint_torques.png"]
    for p in figs:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(out.rglob("*.tmp")), "temporary files left behind"


def test_summary_keys_and_types(solved):
    s = json.loads((solved["out"] / "summary.json").read_text())
    assert s == solved["summary"]
    res, nlp = solved["res"], solved["nlp"]
    assert s["success"] is False and s["status"] == res.status
    assert s["iterations"] == res.iterations <= 5
    assert isinstance(s["wall_time_s"], float) and s["objective"] == pytest.approx(res.objective)
    assert set(s["cost_terms"]) == set(nlp.cost_names)
    assert sum(s["cost_terms"].values()) == pytest.approx(res.objective, rel=1e-6)
    for k in ("cot_j_per_kg_m", "stride_length_m", "gait_cycle_s", "speed_m_per_s"):
        assert isinstance(s[k], float) and math.isfinite(s[k]), k
    assert set(s["step_width_m"]) == {"mean", "std"}
    assert set(s["knee_rmse_deg"]) == {"left", "right"}
    assert set(s["stance_knee_flexion_deg"]) == {"left", "right"}
    for side in ("left", "right"):
        found = s["heel_strike"][side]["found"]
        v = s["knee_rmse_deg"][side]
        assert (isinstance(v, float) and v >= 0) if found else (v is None and f"knee_rmse_deg.{side}" in s["metric_errors"])
    assert s["guesses"] == [{"name": "cp", "objective": pytest.approx(res.objective), "status": res.status}]
    assert s["nlp"]["n_variables"] == nlp.n_variables and s["nlp"]["n_constraints"] == nlp.n_constraints
    assert s["max_constraint_violation"] == pytest.approx(max(nlp.constraint_violation(res.w).values()))
    assert s["timing"] == pytest.approx(res.timing)
    assert s["scenario"] == {"name": "cp_short", "mt": "personalized"}
    assert s["gait_cycle_s"] == pytest.approx(float(res.w[0]))
    assert s["peak_rss_mib"] > 50
    syn = s["synergy_similarity"]       # 4 synergies per leg vs the child's experimental ones
    for side in ("r", "l"):
        assert syn[side]["n"] == 4 and sorted(syn[side]["pairs"]) == [0, 1, 2, 3]
        assert 0 < syn[side]["vaf"] <= 1 and -1 <= syn[side]["mean_weights_r"] <= 1
        assert len(syn[side]["activations_r"]) == 4


def test_summary_metrics_match_raw_outputs(solved):
    nlp, res, gp, s = solved["nlp"], solved["res"], solved["gp"], solved["summary"]
    u, o = nlp.unpack(res.w), nlp.outputs(res.w)
    ix = gp.system.coordinates.index(gp.system.forward_coordinate)
    tx = u["states"]["q"][ix]
    cot = cost_of_transport(o["metabolic_rate"].T, gp.system.mass, u["t_mesh"][:N], tx)
    assert s["cot_j_per_kg_m"] == pytest.approx(cot, rel=1e-12)
    c = o["point_calcn_r"]
    assert s["stride_length_m"] == pytest.approx(math.hypot(c[0, N - 1] - c[0, 0], c[2, N - 1] - c[2, 0]))
    assert s["speed_m_per_s"] == pytest.approx((tx[N] - tx[0]) / u["tf"])
    w = np.abs(o["point_calcn_r"][2] - o["point_calcn_l"][2])
    assert s["step_width_m"]["mean"] == pytest.approx(w.mean())


def test_summary_explains_itself(solved):
    """summary_schema.json beside the summary documents every key; the solver section and the
    gait events in % of the cycle are added next to the older keys."""
    from predgait.analysis.summary_schema import undocumented_keys

    out, s = solved["out"], solved["summary"]
    schema = json.loads((out / "summary_schema.json").read_text())
    assert undocumented_keys(s) == [] and set(schema["properties"]["cost_terms"]["properties"]) == set(s["cost_terms"])
    sv = s["solver"]
    for k in ("status", "success", "iterations", "wall_time_s", "objective", "max_constraint_violation"):
        assert sv[k] == s[k], k
    assert sv["n_variables"] == s["nlp"]["n_variables"] and sv["function_evaluations_s"] == s["timing"].get(
        "function_evaluations_s")
    assert s["cadence_steps_per_min"] == pytest.approx(120.0 / s["gait_cycle_s"])
    for side in ("right", "left"):
        hs = s["heel_strike"][side]
        assert s["heel_strike_percent"][side] == (pytest.approx(100.0 * hs["mesh_index"] / N) if hs["found"] else None)
        v = s["stance_percent"][side]
        assert (v is None and f"stance_percent.{side}" in s["metric_errors"]) or 0.0 <= v <= 100.0


def test_netcdf_reopens_with_dims_and_units(solved):
    import xarray as xr

    with xr.open_dataset(solved["out"] / "trajectories.nc", engine="h5netcdf") as ds:
        assert ds.sizes["time"] == N and ds.sizes["coordinate"] == 21 and ds.sizes["muscle"] == 86
        assert ds.sizes["axis"] == 3
        assert ds["q"].dims == ("time", "coordinate") and ds["a"].dims == ("time", "muscle")
        assert ds["grf_r"].dims == ("time", "axis") and ds["q_end"].dims == ("coordinate",)
        assert ds["passive_torque"].dims == ("time", "passive_coordinate")
        assert ds["grf_r"].attrs["units"] == "N" and ds["metabolic_rate"].attrs["units"] == "W"
        assert ds["time"].attrs["units"] == "s"
        assert all("units" in ds[v].attrs for v in ds.data_vars)
        assert list(ds["coordinate"].values) == list(solved["gp"].system.coordinates)
        q = solved["nlp"].unpack(solved["res"].w)["states"]["q"]
        assert np.allclose(ds["q"].values, q[:, :N].T) and np.allclose(ds["q_end"].values, q[:, N])
    back = read_netcdf(solved["out"] / "trajectories.nc")
    assert back.labels["muscle"] == tuple(solved["gp"].system.muscles)
    assert np.allclose(back.forward_position(), q[solved["gp"].system.coordinates.index("lower_torso_TX")])


def test_kinematics_mot_is_the_right_heel_strike_cycle_in_degrees(solved):
    traj = GaitTrajectory.from_solution(solved["gp"], solved["nlp"], solved["res"].w)
    mot = read_motion(solved["out"] / "kinematics.mot")
    assert mot.in_degrees is True and mot.labels == traj.coordinates
    cyc = traj.cycle("r")
    assert cyc.start == solved["summary"]["heel_strike"]["right"]["mesh_index"]
    knee = mot.column("knee_flex_r")
    assert np.allclose(knee, np.degrees(cyc.rotate(traj.column("q", "knee_flex_r"))), atol=1e-6)
    tx = mot.column("lower_torso_TX")
    assert tx[0] == pytest.approx(0.0, abs=1e-9)
    assert np.allclose(mot.time, traj.time)


def test_grf_mot_reproduces_the_ground_moment(solved):
    traj = GaitTrajectory.from_solution(solved["gp"], solved["nlp"], solved["res"].w)
    mot = read_motion(solved["out"] / "grf.mot")
    cyc = traj.cycle("r")
    for s in ("r", "l"):
        F = mot.columns([f"ground_force_{s}_v{a}" for a in "xyz"])
        p = mot.columns([f"ground_force_{s}_p{a}" for a in "xyz"])
        T = mot.columns([f"ground_torque_{s}_{a}" for a in "xyz"])
        assert np.allclose(F, cyc.rotate(traj[f"grf_{s}"]), atol=1e-6)
        # undo the forward shift of the rotated cycle, then M = p x F + T about the ground origin
        p0 = p.copy()
        p0[:, 0] -= cyc.offsets
        assert np.allclose(np.cross(p0, F) + T, cyc.rotate(traj[f"grm_{s}"]), atol=1e-4)
        assert np.allclose(p[:, 1], 0.0)
    xml = (solved["out"] / "external_loads.xml").read_text()
    assert "<applied_to_body>foot_r</applied_to_body>" in xml and "<applied_to_body>foot_l</applied_to_body>" in xml
    assert "<datafile>grf.mot</datafile>" in xml


def test_centre_of_pressure_recovers_point_and_free_torque():
    rng = np.random.default_rng(0)
    n = 6
    F = np.column_stack([rng.normal(0, 50, n), rng.uniform(100, 400, n), rng.normal(0, 20, n)])
    p = np.column_stack([rng.uniform(-1, 1, n), np.zeros(n), rng.uniform(-0.2, 0.2, n)])
    T = np.column_stack([np.zeros(n), rng.normal(0, 2, n), np.zeros(n)])
    M = np.cross(p, F) + T
    cop, tq = centre_of_pressure(F, M)
    assert np.allclose(cop, p) and np.allclose(tq, T)
    # raised plane
    p2 = p.copy()
    p2[:, 1] = 0.01
    cop2, tq2 = centre_of_pressure(F, np.cross(p2, F) + T, plane_height=0.01)
    assert np.allclose(cop2, p2) and np.allclose(tq2, T)
    # swing: ~zero force -> fallback point projected on the plane, torque still exact
    F[2] = [0.0, 1e-9, 0.0]
    M = np.cross(p, F) + T
    fb = np.tile([0.3, 0.5, 0.1], (n, 1))
    cop3, tq3 = centre_of_pressure(F, M, fallback=fb)
    assert np.allclose(cop3[2], [0.3, 0.0, 0.1]) and np.all(np.isfinite(cop3))
    assert np.allclose(np.cross(cop3, F) + tq3, M)


def test_compare_summaries_table(solved, tmp_path):
    other = dict(solved["summary"])
    other.update({"scenario": {"name": "crouch"}, "success": True, "cot_j_per_kg_m": 3.25,
                  "stance_knee_flexion_deg": {"right": 41.26, "left": None}})
    d = tmp_path / "b"
    d.mkdir()
    (d / "summary.json").write_text(json.dumps(other))
    table = compare_summaries([solved["out"], d / "summary.json"])
    lines = table.strip().splitlines()
    assert len(lines) == 4 and lines[0].startswith("| scenario | converged | COT (J/kg/m)")
    assert lines[2].startswith("| cp_short | no |")
    row = [c.strip() for c in lines[3].strip("|").split("|")]
    assert row[:3] == ["crouch", "yes", "3.250"] and row[-2:] == ["41.3", "–"]


@pytest.mark.opensim
def test_exports_load_in_opensim_with_the_child_model(solved):
    from predgait import bridge

    files, out, gp = solved["files"], solved["out"], solved["gp"]
    info = bridge.call("model_info", model=files.model)
    kin = bridge.call("load_motion", model=files.model, mot_path=out / "kinematics.mot", cache=False)
    assert kin["unmatched"] == []
    assert sorted(kin["coordinates"]) == sorted(gp.system.coordinates)
    passive = {c for c, lk, dep in zip(info["coordinates"], info["locked"], info["dependent"]) if lk or dep}
    assert set(kin["missing"]) <= passive
    traj = GaitTrajectory.from_solution(gp, solved["nlp"], solved["res"].w)
    j = kin["coordinates"].index("knee_flex_r")
    assert np.allclose(kin["values_si"][:, j], traj.cycle("r").rotate(traj.column("q", "knee_flex_r")), atol=1e-7)

    grf = bridge.call("load_grf", model=files.model, mot_path=out / "grf.mot", xml=out / "external_loads.xml",
                      times=traj.time, cache=False)
    assert [f["applied_to_body"] for f in grf["external_forces"]] == ["foot_r", "foot_l"]
    forces, points, torques = grf_tables(traj, traj.cycle("r"))
    for i, s in enumerate(("r", "l")):
        assert np.allclose(grf["force_at"][i], forces[s], atol=1e-5)
        assert np.allclose(grf["point_at"][i], points[s], atol=1e-6)
        assert np.allclose(grf["torque_at"][i], torques[s], atol=1e-5)
