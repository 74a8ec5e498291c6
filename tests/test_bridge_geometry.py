"""Bridge handlers path_geometry (lengths, moment arms incl. patella couplers) and file readers."""
from __future__ import annotations

import numpy as np
import pytest

from predgait import bridge, paths

pytestmark = [pytest.mark.opensim,
              pytest.mark.skipif(not bridge.available(), reason="opensim not available to the bridge python")]

LEG_R = ["hip_flex_r", "hip_add_r", "hip_rot_r", "knee_flex_r", "ankle_flex_r", "subt_angle_r"]


@pytest.fixture(scope="module")
def cp_poses(cp_model_path):
    info = bridge.call("model_info", model=cp_model_path)
    names = info["coordinates"]
    indep = [n for n, d in zip(names, info["dependent"]) if not d]
    rng = np.random.default_rng(11)
    Q = np.zeros((8, len(indep)))
    for c in LEG_R:
        lo, hi = info["range"][names.index(c)]
        Q[:, indep.index(c)] = rng.uniform(lo, hi, len(Q))
    return info, indep, Q


def test_moment_arm_speed_equals_solver(cp_model_path, cp_poses):
    info, indep, Q = cp_poses
    muscles = ["rectus_fem_r", "vas_lat_r", "gas_med_r", "bi_fem_lh_r", "glut_max1_r", "pat_lig_r"]
    muscles = [m for m in muscles if m in info["muscles"]]
    assert len(muscles) == 6
    kw = dict(model=cp_model_path, coordinates=indep, q=Q, muscles=muscles, moment_arm_coordinates=LEG_R)
    fast = bridge.call("path_geometry", **kw)
    slow = bridge.call("path_geometry", method="solver", **kw)
    assert fast["moment_arm"].shape == (8, len(muscles), 6) and fast["length"].shape == (8, len(muscles))
    assert np.allclose(fast["moment_arm"], slow["moment_arm"], atol=1e-10)
    assert np.array_equal(fast["length"], slow["length"])
    # knee extensors have a knee moment arm (sign as OpenSim: knee_flex axis (0,0,-1))
    if "vas_lat_r" in muscles:
        assert np.all(np.abs(fast["moment_arm"][:, muscles.index("vas_lat_r"), LEG_R.index("knee_flex_r")]) > 0.005)


def test_path_geometry_constraints_modes(cp_model_path, cp_poses):
    info, indep, Q = cp_poses
    kw = dict(model=cp_model_path, coordinates=indep, q=Q[:4], muscles=["vas_med_r", "rectus_fem_r"])
    a = bridge.call("path_geometry", **kw)
    b = bridge.call("path_geometry", constraints="assemble", **kw)
    assert np.abs(a["q_all"] - b["q_all"]).max() < 1e-6
    assert np.abs(a["length"] - b["length"]).max() < 1e-6
    # lengths depend on the patella pose: ignoring the couplers changes them
    c = bridge.call("path_geometry", constraints="none", **kw)
    assert np.abs(c["length"] - a["length"]).max() > 1e-4
    # fd check of the knee moment arm: r = -dl/dq (on the constraint manifold)
    j = indep.index("knee_flex_r")
    h = 1e-6
    Qp, Qm = Q[:4].copy(), Q[:4].copy()
    Qp[:, j] += h
    Qm[:, j] -= h
    lp = bridge.call("path_geometry", **{**kw, "q": Qp})["length"]
    lm = bridge.call("path_geometry", **{**kw, "q": Qm})["length"]
    r = bridge.call("path_geometry", moment_arm_coordinates=["knee_flex_r"], **kw)["moment_arm"][..., 0]
    assert np.allclose(r, -(lp - lm) / (2 * h), atol=1e-6)


def test_path_geometry_gait2d(gait2d_model_path):
    out = bridge.call("path_geometry", model=gait2d_model_path, coordinates=["knee_angle_r"],
                      q=np.deg2rad([[-10.0], [-60.0]]), moment_arm_coordinates=["knee_angle_r", "hip_flexion_l"])
    assert out["length"].shape == (2, 18) and out["moment_arm"].shape == (2, 18, 2)
    assert np.all(out["moment_arm"][:, out["muscles"].index("vasti_r"), 0] != 0)
    assert np.all(out["moment_arm"][:, out["muscles"].index("vasti_r"), 1] == 0)


def test_load_motion(cp_model_path, cp_root):
    mot = cp_root / "OpenSimModel" / "subject1" / "IK" / "Gait" / "KS_Gait_average_r.mot"
    out = bridge.call("load_motion", model=cp_model_path, mot_path=mot)
    assert out["n_rows"] == 100 and out["unmatched"] == []
    assert len(out["coordinates"]) == 21 and out["in_degrees"]
    assert out["time_range"] == pytest.approx([0.0, 1.025])
    k = out["coordinates"].index("knee_flex_r")
    assert np.allclose(out["values_si"][:, k], np.deg2rad(out["values"][:, k]))
    t = out["coordinates"].index("lower_torso_TY")
    assert np.array_equal(out["values_si"][:, t], out["values"][:, t])


def test_load_grf_with_external_loads(gait2d_model_path):
    d = paths.opensim_models_root() / "Pipelines" / "Gait10dof18musc" / "ExperimentalData"
    out = bridge.call("load_grf", model=gait2d_model_path, mot_path=d / "subject01_walk_grf.mot",
                      xml=d / "subject01_walk_grf.xml", times=[1.0])
    assert [f["name"] for f in out["external_forces"]] == ["right", "left"]
    assert "ground_force_v" in out["vec3_groups"]
    row = np.flatnonzero(np.isclose(out["time"], 1.0))[0]
    cols = [out["labels"].index("1_ground_force_v" + a) for a in "xyz"]
    assert out["force_at"][1, 0] == pytest.approx(out["data"][row, cols], rel=1e-9, abs=1e-9)
