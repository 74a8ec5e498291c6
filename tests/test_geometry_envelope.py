"""Path-polynomial fitting over the gait envelope: envelope clipping, order selection, check-model."""
from __future__ import annotations

import json
import math
import re
import time
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from predgait import bridge
from predgait.physics.geometry_envelope import (GAIT_ENVELOPE, EnvelopeKind, coordinate_kind, fit_range, fit_ranges,
                                                side_free)
from predgait.physics.geometry_fit import LMT_TOL, MA_TOL, fit_muscle, select_order
from predgait.physics.polynomials import MusclePolynomial, MusclePolynomials

DOCS = Path(__file__).resolve().parents[1] / "docs" / "geometry.md"
d = math.radians


# ------------------------------------------------------------------ envelope clipping
@pytest.mark.parametrize("name, stem", [("hip_flexion_r", "hip_flexion"), ("knee_angle_l", "knee_angle"),
                                        ("r_knee_angle", "knee_angle"), ("lumbar_roll", "lumbar_roll"),
                                        ("Hip_Flex_R", "hip_flex"), ("pelvis_tilt", "pelvis_tilt")])
def test_side_free_names(name, stem):
    assert side_free(name) == stem


@pytest.mark.parametrize("name, kind", [
    ("hip_flexion_r", "hip_flexion"), ("hip_flex_l", "hip_flexion"), ("hip_adduction_r", "hip_adduction"),
    ("hip_add_l", "hip_adduction"), ("hip_rot_r", "hip_rotation"), ("knee_angle_r", "knee_flexion"),
    ("knee_flex_l", "knee_flexion"), ("ankle_angle_r", "ankle_dorsiflexion"), ("ankle_flex_l", "ankle_dorsiflexion"),
    ("subtalar_angle_r", "subtalar_inversion"), ("subt_angle_l", "subtalar_inversion"),
    ("mtp_angle_r", "mtp_extension"), ("toe_angle_l", "mtp_extension"), ("lumbar_extension", "lumbar_extension"),
    ("lumbar_pitch", "lumbar_extension"), ("lumbar_bending", "lumbar_bending"), ("lumbar_yaw", "lumbar_rotation"),
    ("knee_angle_r_beta", None), ("pelvis_tilt", None), ("elbow_flex_r", None), ("hip_flexion_r_extra", None)])
def test_coordinate_kinds(name, kind):
    row = coordinate_kind(name)
    assert (row.kind if row else None) == kind


def _deg(r):
    return round(math.degrees(r.lo), 6), round(math.degrees(r.hi), 6)


def test_knee_sign_convention_by_interval_intersection():
    # gait10dof18musc flexes the knee negatively (-120..10 deg): the mirrored envelope applies
    neg = fit_range("knee_angle_r", (d(-120), d(10)))
    assert neg.source == "envelope_mirrored" and _deg(neg) == (-90.0, 5.0)
    # the child's model flexes it positively (-10..120 deg)
    pos = fit_range("knee_flex_r", (d(-10), d(120)))
    assert pos.source == "envelope" and _deg(pos) == (-5.0, 90.0)
    # a symmetric model range keeps the table's sign
    sym = fit_range("knee_angle_r", (d(-150), d(150)))
    assert sym.source == "envelope" and _deg(sym) == (-5.0, 90.0)


def test_envelope_clips_to_the_model_range():
    hip = fit_range("hip_flexion_r", (d(-120), d(120)))
    assert hip.source == "envelope" and hip.kind == "hip_flexion" and _deg(hip) == (-30.0, 60.0)
    narrow = fit_range("hip_flex_r", (d(-11), d(95)))
    assert _deg(narrow) == (-11.0, 60.0)       # the model's -11 deg limit is kept
    assert narrow.model_range == pytest.approx((d(-11), d(95)))


def test_unknown_and_disjoint_coordinates_keep_the_model_range():
    r = fit_range("elbow_flex_r", (d(0), d(150)))
    assert r.source == "model" and r.kind is None and _deg(r) == (0.0, 150.0)
    far = fit_range("hip_flexion_r", (d(80), d(120)))   # neither the envelope nor its mirror overlaps
    assert far.source == "no_overlap" and far.kind == "hip_flexion" and _deg(far) == (80.0, 120.0)
    touching = fit_range("ankle_angle_r", (d(30), d(60)))   # one common point only
    assert touching.source == "no_overlap"
    full = fit_range("hip_flexion_r", (d(-120), d(120)), envelope=None)
    assert full.source == "model" and _deg(full) == (-120.0, 120.0)


def test_given_ranges_override_and_are_checked():
    model = {"hip_flexion_r": (d(-120), d(120)), "knee_angle_r": (d(-120), d(10))}
    out = fit_ranges(model, {"hip_flexion_r": (d(-30), d(100))})
    assert out["hip_flexion_r"].source == "given" and _deg(out["hip_flexion_r"]) == (-30.0, 100.0)
    assert out["knee_angle_r"].source == "envelope_mirrored"
    with pytest.raises(ValueError, match="not in the model.*hip_flexion_x"):
        fit_ranges(model, {"hip_flexion_x": (0.0, 1.0)})
    with pytest.raises(ValueError, match="knee_angle_r.*min < max"):
        fit_ranges(model, {"knee_angle_r": (0.5, 0.1)})


def test_custom_envelope_rows():
    env = (EnvelopeKind("elbow", r"elbow_flex(ion)?", (0.0, 90.0)),)
    assert _deg(fit_range("elbow_flex_r", (d(0), d(150)), envelope=env)) == (0.0, 90.0)
    assert fit_range("hip_flexion_r", (d(-120), d(120)), envelope=env).source == "model"


def test_fit_range_to_dict_in_degrees():
    row = fit_range("knee_angle_r", (d(-120), d(10))).to_dict()
    assert row["lo_deg"] == pytest.approx(-90.0) and row["hi_deg"] == pytest.approx(5.0)
    assert row["model_range_deg"] == pytest.approx([-120.0, 10.0]) and row["kind"] == "knee_flexion"
    json.dumps(row)


def test_docs_table_matches_the_envelope():
    """docs/geometry.md states the envelope the code uses (one row per kind, in order)."""
    rows = re.findall(r"^\| `(\w+)` \| (.+?) \| (-?[\d.]+) \| (-?[\d.]+) \|", DOCS.read_text(), flags=re.M)
    assert [(k, float(lo), float(hi)) for k, _, lo, hi in rows] == \
        [(e.kind, *e.range_deg) for e in GAIT_ENVELOPE]


# ------------------------------------------------------------------ order selection
def _split(q, l, ma, n_train):
    return (q[:n_train], l[:n_train], ma[:n_train]), (q[n_train:], l[n_train:], ma[n_train:])


def _quintic(q):
    """lMT = 0.3 + 0.01 q + 0.03 q^5 (m, q rad) and its moment arm -dlMT/dq."""
    return 0.3 + 0.01 * q + 0.03 * q ** 5, -(0.01 + 0.15 * q ** 4)


def test_select_order_picks_the_lowest_order_meeting_tolerance():
    rng = np.random.default_rng(0)
    q = rng.uniform(-1.0, 1.0, (800, 1))
    l, ma = _quintic(q[:, 0])
    z = q  # center 0, scale 1
    p, met, tried = select_order((z[:600], l[:600], ma[:600, None]), (z[600:], l[600:], ma[600:, None]), np.ones(1))
    assert p == 5 and met
    assert sorted(tried) == [3, 4, 5]              # the search stops at the first order that meets
    assert max(tried[3][0] / LMT_TOL, tried[3][1] / MA_TOL) > 1 and tried[5][1] < 1e-9


def test_select_order_without_success_keeps_the_best_validation_order():
    rng = np.random.default_rng(1)
    q = rng.uniform(-1.0, 1.0, (800, 1))
    l, ma = 0.3 + 0.02 * np.abs(q[:, 0]), -0.02 * np.sign(q[:, 0])   # a kink at 0: no polynomial meets
    p, met, tried = select_order((q[:600], l[:600], ma[:600, None]), (q[600:], l[600:], ma[600:, None]), np.ones(1),
                                 max_order=7)
    assert not met and sorted(tried) == [3, 4, 5, 6, 7]
    assert p == min(tried, key=lambda k: max(tried[k][0] / LMT_TOL, tried[k][1] / MA_TOL))


def test_select_order_stops_when_coefficients_exceed_equations():
    rng = np.random.default_rng(2)
    q = rng.uniform(-1, 1, (14, 3))           # 14 poses x 4 rows = 56 equations: order 3 has 20, 4 has 35, 5 has 56
    l = np.sin(q).sum(axis=1)
    ma = -np.cos(q)
    _, _, tried = select_order((q[:10], l[:10], ma[:10]), (q[10:], l[10:], ma[10:]), np.ones(3),
                               lmt_tol=1e-12, ma_tol=1e-12)
    assert sorted(tried) == [3, 4]            # order 5 (56 coefficients) > 40 equations of the fit part
    with pytest.raises(ValueError, match="too few poses"):
        select_order((q[:3], l[:3], ma[:3]), (q[3:], l[3:], ma[3:]), np.ones(3))


def test_fit_muscle_selects_on_validation_and_reports_held_out():
    """Two coordinates, a smooth non-polynomial path: the selected order is the lowest that meets
    the thresholds on the validation poses; the reported errors are those on the held-out poses."""
    rng = np.random.default_rng(3)
    lo, hi = np.array([-0.5, -1.6]), np.array([1.0, 0.1])
    q = rng.uniform(lo, hi, (3000, 2))
    l = 0.35 + 0.04 * np.sin(1.8 * q[:, 0]) * np.cos(0.7 * q[:, 1])
    ma = -np.stack([0.072 * np.cos(1.8 * q[:, 0]) * np.cos(0.7 * q[:, 1]),
                    -0.028 * np.sin(1.8 * q[:, 0]) * np.sin(0.7 * q[:, 1])], axis=1)
    center, scale = (lo + hi) / 2, (hi - lo) / 2
    train, held = _split(q, l, ma, 2400)
    poly, rep = fit_muscle("m", ("a", "b"), center, scale, train, held)
    assert rep.met and rep.reason is None
    assert (rep.n_fit, rep.n_validation, rep.n_held_out) == (1920, 480, 600)
    assert rep.order == min(rep.orders_tried) + len(rep.orders_tried) - 1   # stopped at the first success
    assert all(max(v[0] / LMT_TOL, v[1] / MA_TOL) > 0.9 for p, v in rep.orders_tried.items() if p < rep.order)
    # the held-out errors are those of the returned polynomial, fitted on all training poses
    pz = MusclePolynomials(("a", "b"), [poly], center, scale)
    lz, maz = pz.evaluate(held[0])
    assert rep.lmt_rmse_held_out == pytest.approx(np.sqrt(np.mean((lz[:, 0] - held[1]) ** 2)))
    assert rep.ma_rmse_held_out == pytest.approx(np.sqrt(np.mean((maz[:, 0] - held[2]) ** 2, axis=0)).max())
    assert rep.ma_rmse_held_out <= MA_TOL and rep.lmt_rmse_held_out <= LMT_TOL


def test_fitted_polynomial_in_casadi_has_moment_arms_minus_dlmt_dq():
    rng = np.random.default_rng(4)
    lo, hi = np.array([-0.5, -1.6]), np.array([1.0, 0.1])
    q = rng.uniform(lo, hi, (1500, 2))
    l = 0.35 + 0.03 * np.exp(0.5 * q[:, 0]) * np.cos(q[:, 1])
    e = np.exp(0.5 * q[:, 0])
    ma = -np.stack([0.015 * e * np.cos(q[:, 1]), -0.03 * e * np.sin(q[:, 1])], 1)
    center, scale = (lo + hi) / 2, (hi - lo) / 2
    poly, rep = fit_muscle("m", ("a", "b"), center, scale, *_split(q, l, ma, 1200))
    polys = MusclePolynomials(("x", "a", "b"), [poly, MusclePolynomial("n", ("x",), 3, [0.2, 0.01, 0, 0])],
                              np.r_[0.0, center], np.r_[1.0, scale])
    f = polys.casadi_function()
    qs = ca.SX.sym("q", 3)
    lmt, _, mas = f(qs, ca.SX.zeros(3))
    jac = ca.Function("j", [qs], [-ca.jacobian(lmt, qs), mas])
    for x in rng.uniform(-1, 1, (5, 3)):
        minus_dl, arms = (np.array(v) for v in jac(x))
        np.testing.assert_allclose(arms, minus_dl, atol=1e-12)
    x0 = np.r_[0.0, q[0]]
    np.testing.assert_allclose(np.array(f(x0, np.zeros(3))[0])[0, 0], polys.evaluate(x0)[0][0])


def test_fit_muscle_names_a_held_out_miss_after_validation_success():
    rng = np.random.default_rng(5)
    q = rng.uniform(-1, 1, (1000, 1))
    l, ma = 0.3 + 0.02 * q[:, 0] ** 3, -0.06 * q[:, :1] ** 2
    train = (q[:800], l[:800], ma[:800])
    held = (q[800:], l[800:] + 3e-3, ma[800:])          # an offset only the held-out poses have
    _, rep = fit_muscle("m", ("a",), [0.0], [1.0], train, held)
    assert not rep.met and rep.order == 3
    assert "validation poses but not on the 200 held-out poses" in rep.reason
    with pytest.raises(ValueError, match="muscle m: validation fraction"):
        fit_muscle("m", ("a",), [0.0], [1.0], train, held, validation=1.0)


# ------------------------------------------------------------------ check-model on a real model
@pytest.mark.opensim
@pytest.mark.skipif(not bridge.available(), reason="opensim not importable by the bridge")
def test_check_model_gait10dof18musc_meets_tolerance_in_the_envelope(gait2d_model_path, tmp_path, capsys,
                                                                     monkeypatch):
    from predgait.cli import main

    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)   # check-model sets it; restored afterwards
    out = tmp_path / "geometry.json"
    t0 = time.perf_counter()
    assert main(["check-model", str(gait2d_model_path), "--samples", "400", "--json", str(out)]) == 0
    wall = time.perf_counter() - t0
    text = capsys.readouterr().out
    geo = json.loads(out.read_text())["geometry"]
    assert geo["envelope"] == "gait" and geo["n_muscles"] == 18
    ranges = {r["coordinate"]: r for r in geo["ranges"]}
    assert ranges["knee_angle_r"]["source"] == "envelope_mirrored"
    assert (ranges["knee_angle_r"]["lo_deg"], ranges["knee_angle_r"]["hi_deg"]) == pytest.approx((-90, 5))
    assert (ranges["hip_flexion_l"]["lo_deg"], ranges["hip_flexion_l"]["hi_deg"]) == pytest.approx((-30, 60))
    assert geo["all_met"] and geo["n_not_met"] == 0, geo["not_met_reasons"]
    assert geo["lmt_rmse_max_m"] <= LMT_TOL and geo["moment_arm_rmse_max_m"] <= MA_TOL
    assert "knee_angle_r -90..5 (gait envelope, sign mirrored)" in text and "0 of 18 muscles over tolerance" in text
    assert wall < 60.0
