"""Polynomial geometry against OpenSim (through the bridge): reference polynomials and new fits.

Run with ``pytest -m opensim -s tests/test_polynomials_opensim.py`` to see the per-muscle tables.
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest

from predgait import bridge
from predgait.physics.geometry_fit import FALLBACK_TOL, LMT_TOL, MA_TOL
from predgait.physics.geometry_sampling import check_model_geometry, fit_polynomials
from predgait.physics.polynomials import load_reference_polynomials

pytestmark = [pytest.mark.opensim,
              pytest.mark.skipif(not bridge.available(), reason="opensim not importable by the bridge")]

RANGES_DEG = np.array([[-11, 95], [-50, 40], [-40, 40], [-10, 120], [-30, 50], [-40, 20]], float)  # §2.5
TRAIN, HELD_OUT = 2000, 500


def _table(rows, header):
    print("\n" + header)
    for r in rows:
        print("  " + r)


@pytest.mark.parametrize("side", ["l", "r"])
def test_reference_polynomials_match_opensim_on_child(cp_model_path, side):
    """The predictcpgait polynomials reproduce OpenSim 4 on subject1_MRI.osim within their stated RMS."""
    p = load_reference_polynomials(side)
    rng = np.random.default_rng(11)
    q = np.deg2rad(rng.uniform(RANGES_DEG[:, 0], RANGES_DEG[:, 1], (300, 6)))
    out = bridge.call("path_geometry", model=Path(cp_model_path), coordinates=list(p.coordinates), q=q,
                      muscles=p.muscle_names, moment_arm_coordinates=list(p.coordinates))
    lmt, ma = p.evaluate(q)
    e_l = np.sqrt(np.mean((lmt - out["length"]) ** 2, axis=0))
    e_ma = np.sqrt(np.mean((ma - out["moment_arm"]) ** 2, axis=0))
    cm = p.crossing_matrix()
    # OpenSim agrees on which coordinates each muscle crosses
    assert np.abs(out["moment_arm"][:, ~cm]).max() < 1e-10
    assert np.all(np.abs(out["moment_arm"]).max(axis=0)[cm] > 1e-4)
    rows = []
    for i, m in enumerate(p.muscles):
        worst = float(e_ma[i][cm[i]].max())
        rows.append(f"{m.name:14s} lMT {e_l[i] * 1e3:5.2f} mm (file {m.lmt_rms * 1e3:4.2f})  MA worst "
                    f"{worst * 1e3:5.2f} mm (file {max(m.ma_rms) * 1e3:4.2f})")
        # errors as small as the file states (they were computed on other random poses)
        assert e_l[i] <= m.lmt_rms + 0.3e-3, m.name
        assert np.all(e_ma[i][cm[i]] <= np.array(m.ma_rms) + 0.5e-3), m.name
        assert e_l[i] < 1e-3 and worst < 3.5e-3, m.name
    _table(rows, f"reference polynomials vs OpenSim, {side} leg, 300 poses")


@pytest.fixture(scope="module")
def gait2d_ranges():
    """The planar scenario's ranges_deg (hip -30..100°, ankle ±40°), given over the gait envelope."""
    d = np.deg2rad
    out = {}
    for s in "lr":
        out[f"hip_flexion_{s}"] = (d(-30.0), d(100.0))
        out[f"ankle_angle_{s}"] = (d(-40.0), d(40.0))
    return out


@pytest.mark.parametrize("which", ["gait2d", "child"])
def test_fitted_polynomials_meet_thresholds(which, cp_model_path, gait2d_model_path, gait2d_ranges):
    model = Path(gait2d_model_path if which == "gait2d" else cp_model_path)
    kw = {"ranges": gait2d_ranges} if which == "gait2d" else {}
    t0 = time.perf_counter()
    summary = check_model_geometry(model, samples=TRAIN, held_out=HELD_OUT, seed=0, **kw)
    wall = time.perf_counter() - t0
    json.dumps(summary)  # JSON-able
    assert summary["n_muscles"] == (18 if which == "gait2d" else 86)
    assert not any(r["muscle"].startswith("pat_lig") for r in summary["muscles"])
    rows = []
    for r in summary["muscles"]:
        rows.append(f"{r['muscle']:14s} {len(r['coordinates'])} DOF order {r['order']} ({r['n_coefficients']:3d} c) "
                    f"lMT {r['lmt_rmse_held_out'] * 1e3:5.3f} mm  MA {r['ma_rmse_held_out'] * 1e3:5.3f} mm"
                    + ("" if r["met"] else f"  NOT MET: {r['reason']}"))
        if r["met"]:
            assert r["lmt_rmse_held_out"] <= LMT_TOL and r["ma_rmse_held_out"] <= MA_TOL
        else:
            assert r["reason"]
            assert r["order"] == 9 or "up to order" in r["reason"]
            assert max(r["lmt_rmse_held_out"], r["ma_rmse_held_out"]) <= FALLBACK_TOL, r["muscle"]
    _table(rows, f"{which}: fitted on {TRAIN} poses, held-out {HELD_OUT}; sampling "
                 f"{summary['sampling_s']:.1f} s, fitting {summary['fitting_s']:.1f} s, wall {wall:.1f} s; "
                 f"worst lMT {summary['lmt_rmse_max_m'] * 1e3:.3f} mm ({summary['worst_lmt_muscle']}), "
                 f"worst MA {summary['moment_arm_rmse_max_m'] * 1e3:.3f} mm "
                 f"({summary['worst_moment_arm_muscle']}); not met: {summary['not_met']}")
    assert summary["all_within_fallback"]
    assert summary["envelope"] == "gait"     # the child's coordinates within the gait envelope
    assert summary["all_met"], summary["not_met_reasons"]
    assert summary["lmt_rmse_max_m"] <= LMT_TOL


def test_fitted_function_reproduces_opensim_on_fresh_poses(cp_model_path):
    """The returned MusclePolynomials (basis change included) evaluate correctly on new poses."""
    model = Path(cp_model_path)
    muscles = ["rectus_fem_r", "gracilis_r", "vas_int_r", "gas_med_r", "soleus_r", "ext_dig_r"]
    polys, reports = fit_polynomials(model, samples=TRAIN, held_out=HELD_OUT, seed=3, muscles=muscles)
    assert polys.muscle_names == muscles
    assert polys.coordinates == ("hip_flex_r", "hip_add_r", "hip_rot_r", "knee_flex_r", "ankle_flex_r",
                                 "subt_angle_r")
    rng = np.random.default_rng(99)
    q = np.deg2rad(rng.uniform(RANGES_DEG[:, 0], RANGES_DEG[:, 1], (400, 6)))
    out = bridge.call("path_geometry", model=model, coordinates=list(polys.coordinates), q=q, muscles=muscles,
                      moment_arm_coordinates=list(polys.coordinates))
    f = polys.casadi_function()
    res = f.map(q.shape[0])(q.T, np.zeros_like(q.T))
    lmt = np.array(res[0]).T
    ma = np.array(res[2]).reshape(len(muscles), q.shape[0], 6).transpose(1, 0, 2)
    e_l = np.sqrt(np.mean((lmt - out["length"]) ** 2, axis=0))
    e_ma = np.sqrt(np.mean((ma - out["moment_arm"]) ** 2, axis=0)).max(axis=1)
    for i, r in enumerate(reports):
        # fresh-pose errors agree with the held-out estimates (which a wrong basis change or
        # coordinate order would wreck); ext_dig's error sits in ~9% of the poses (the path crosses
        # the ankle axis near 44° dorsiflexion), so its estimate from a few hundred poses scatters
        assert e_l[i] <= 1.3 * r.lmt_rmse_held_out + 0.1e-3, (r.muscle, e_l[i], r.lmt_rmse_held_out)
        assert e_ma[i] <= 1.35 * r.ma_rmse_held_out + 0.1e-3, (r.muscle, e_ma[i], r.ma_rmse_held_out)
        assert e_l[i] <= LMT_TOL and e_ma[i] <= (1.2 * MA_TOL if r.met else 1.2 * FALLBACK_TOL)
