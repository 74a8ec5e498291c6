"""Polynomial muscle geometry (§2.5): basis, reference data, CasADi evaluation, LS fit."""
from __future__ import annotations

from math import comb

import casadi as ca
import numpy as np
import pytest
import scipy.io as sio

from predgait.errors import DataError
from predgait.physics.geometry_fit import ConditionalPoint, fit_muscle
from predgait.physics.polynomials import (MusclePolynomial, MusclePolynomials, load_reference_polynomials,
                                          monomial_exponents)

# §2.5 sample ranges (deg): hip flex, add, rot, knee, ankle, subtalar
RANGES_DEG = np.array([[-11, 95], [-50, 40], [-40, 40], [-10, 120], [-30, 50], [-40, 20]], float)


def test_basis_nested_loop_order():
    ex = monomial_exponents(2, 2)
    assert ex.tolist() == [[0, 0], [0, 1], [0, 2], [1, 0], [1, 1], [2, 0]]
    for n in range(1, 5):
        for p in range(0, 10):
            ex = monomial_exponents(n, p)
            assert ex.shape == (comb(p + n, n), n)
            assert len({tuple(r) for r in ex}) == ex.shape[0]
            assert ex.sum(axis=1).max() == p
    with pytest.raises(ValueError):
        monomial_exponents(5, 3)


@pytest.fixture(scope="module", params=["l", "r"])
def ref(request):
    return request.param, load_reference_polynomials(request.param)


def test_reference_loads(ref):
    side, p = ref
    assert p.coordinates == tuple(f"{c}_{side}" for c in
                                  ("hip_flex", "hip_add", "hip_rot", "knee_flex", "ankle_flex", "subt_angle"))
    assert len(p) == 43
    assert p.muscle_names[0] == f"glut_max1_{side}" and p.muscle_names[-1] == f"per_tert_{side}"
    cm = p.crossing_matrix()
    # §2.0: hip DOFs crossed by muscles 1-25, 27, 28; knee 21-33; ankle & subtalar 32-43
    hip = [i for i in range(43) if cm[i, 0]]
    assert hip == list(range(25)) + [26, 27]
    assert [i for i in range(43) if cm[i, 3]] == list(range(20, 33))
    assert [i for i in range(43) if cm[i, 4]] == list(range(31, 43))
    assert p[f"rectus_fem_{side}"].order == 5 and p[f"rectus_fem_{side}"].coefficients.size == 126
    assert p[f"bi_fem_sh_{side}"].coefficients.size == 4
    assert all(m.lmt_rms < 3e-3 and max(m.ma_rms) < 3e-3 for m in p.muscles)


def test_reference_evaluation_casadi_matches_numpy_and_jacobian(ref):
    side, p = ref
    rng = np.random.default_rng(1)
    q = np.deg2rad(rng.uniform(RANGES_DEG[:, 0], RANGES_DEG[:, 1], (20, 6)))
    qd = rng.uniform(-10, 10, (20, 6))
    f = p.casadi_function()
    assert f.name_in() == ["q", "qd"] and f.name_out() == ["lMT", "vMT", "MA"]
    qs, qds = ca.SX.sym("q", 6), ca.SX.sym("qd", 6)
    lmt, vmt, ma = f(qs, qds)
    jac = ca.Function("j", [qs, qds], [-ca.jacobian(lmt, qs), ma, vmt, ca.mtimes(ca.jacobian(lmt, qs), qds)])
    lnp, manp = p.evaluate(q)
    cm = p.crossing_matrix()
    for s in range(q.shape[0]):
        mj, mf, v, v_chain = (np.array(x) for x in jac(q[s], qd[s]))
        np.testing.assert_allclose(mf, mj, atol=1e-12)         # MA = -dlMT/dq
        np.testing.assert_allclose(v, v_chain, atol=1e-12)     # vMT = dlMT/dt
        np.testing.assert_allclose(mf, manp[s], atol=1e-12)
        assert np.all(mf[~cm] == 0)
        np.testing.assert_allclose(np.array(f(q[s], qd[s])[0]).ravel(), lnp[s], atol=1e-12)
    # plausible physiology: lengths 5-70 cm; rectus femoris flexes the hip and extends the knee
    assert lnp.min() > 0.01 and lnp.max() < 0.7
    rf = p.muscle_names.index(f"rectus_fem_{side}")
    assert np.all(manp[:, rf, 0] > 0) and np.all(manp[:, rf, 3] < 0)


def test_vmt_finite_difference(ref):
    _, p = ref
    q0 = np.deg2rad([30, -5, 10, 60, 10, -5])
    qd = np.array([2.0, -1.0, 0.5, -3.0, 4.0, 1.0])
    dt = 1e-6
    l1, _ = p.evaluate(q0 + dt * qd)
    l0, _ = p.evaluate(q0 - dt * qd)
    _, vmt, _ = p.lmt_vmt_moment_arms(q0, qd)
    np.testing.assert_allclose(np.array(vmt).ravel(), (l1 - l0) / (2 * dt), atol=1e-7)


def test_map_over_mesh_points_and_combined_legs():
    both = MusclePolynomials.combine([load_reference_polynomials("l"), load_reference_polynomials("r")])
    assert len(both) == 86 and len(both.coordinates) == 12
    f = both.casadi_function().map(150)
    rng = np.random.default_rng(2)
    q = np.deg2rad(rng.uniform(np.tile(RANGES_DEG[:, 0], 2), np.tile(RANGES_DEG[:, 1], 2), (150, 12)))
    lmt, vmt, ma = f(q.T, np.zeros((12, 150)))
    lnp, _ = both.evaluate(q)
    np.testing.assert_allclose(np.array(lmt).T, lnp, atol=1e-12)
    assert np.all(np.array(vmt) == 0)
    # left muscles never depend on right coordinates
    ma = np.array(ma).reshape(86, 150, 12)  # mapped M×K outputs are concatenated horizontally
    assert np.all(ma[:43, :, 6:] == 0) and np.all(ma[43:, :, :6] == 0)
    np.testing.assert_allclose(ma[:, 7, :], both.evaluate(q[7])[1], atol=1e-12)


def test_basis_change_equivalent():
    """A polynomial in z=(q-c)/s reproduces the same function as its expansion in q."""
    rng = np.random.default_rng(3)
    coeff_q = rng.normal(size=comb(3 + 2, 2))
    pq = MusclePolynomials(("a", "b"), [MusclePolynomial("m", ("a", "b"), 3, coeff_q)])
    q = rng.uniform(-1, 2, (300, 2))
    l, ma = pq.evaluate(q)
    c, s = np.array([0.5, 0.3]), np.array([1.5, 0.7])
    poly, rep = fit_muscle("m", ("a", "b"), c, s, (q[:200], l[:200, 0], ma[:200, 0]),
                           (q[200:], l[200:, 0], ma[200:, 0]), lmt_tol=1e-10, ma_tol=1e-10)
    assert rep.met and rep.order == 3
    pz = MusclePolynomials(("a", "b"), [poly], c, s)
    lz, maz = pz.evaluate(q)
    np.testing.assert_allclose(lz, l, atol=1e-9)
    np.testing.assert_allclose(maz, ma, atol=1e-9)
    fz = pz.casadi_function()
    np.testing.assert_allclose(np.array(fz(q[5], [0, 0])[2]), maz[5], atol=1e-12)


def test_fit_reports_conditional_point_kink():
    """A moment-arm jump at a ConditionalPathPoint switch is detected and named."""
    rng = np.random.default_rng(4)
    lo, hi = -0.2, 2.1
    knee = rng.uniform(lo, hi, 3000)[:, None]
    t = 1.4  # switching angle (rad)
    ma = np.where(knee[:, 0] < t, 0.04, 0.015)  # MA = -dlMT/dq
    lmt = 0.4 - 0.04 * knee[:, 0] + np.where(knee[:, 0] < t, 0.0, 0.025 * (knee[:, 0] - t))
    poly, rep = fit_muscle("vas", ("knee",), [0.95], [1.15], (knee[:2500], lmt[:2500], ma[:2500, None]),
                           (knee[2500:], lmt[2500:], ma[2500:, None]), ranges=np.array([[lo, hi]]),
                           conditional=[ConditionalPoint("vas-P3", "knee", (t, 2.6))])
    assert not rep.met and rep.order == 9
    assert "ConditionalPathPoint vas-P3" in rep.reason and "1.4000" in rep.reason
    assert rep.ma_rmse_held_out > 1.5e-3
    # a smooth muscle is not blamed on the conditional point
    poly, rep2 = fit_muscle("smooth", ("knee",), [0.95], [1.15],
                            (knee[:2500], np.sin(knee[:2500, 0]), -np.cos(knee[:2500])),
                            (knee[2500:], np.sin(knee[2500:, 0]), -np.cos(knee[2500:])))
    assert rep2.met and rep2.reason is None


def _struct(*muscles):
    """A MATLAB 1×n struct array of the given field dicts, as scipy.io.savemat writes it."""
    arr = np.zeros((1, len(muscles)), dtype=[(k, object) for k in muscles[0]])
    for i, m in enumerate(muscles):
        for k, v in m.items():
            arr[0, i][k] = v
    return arr


def _fake_root(tmp_path, side="l", muscle_info=None, crossing=None):
    folder = tmp_path / "OpenSimModel" / "subject1" / "Polynomials"
    folder.mkdir(parents=True, exist_ok=True)
    if muscle_info is not None:
        sio.savemat(folder / f"MuscleInfo_subject1_{side}.mat", muscle_info)
    if crossing is not None:
        sio.savemat(folder / f"muscle_spanning_joint_INFO_subject1_{side}.mat", crossing)
    return tmp_path


def test_reference_errors(tmp_path):
    root = _fake_root(tmp_path)
    with pytest.raises(DataError, match="MuscleInfo_subject1_l.mat.*file not found"):
        load_reference_polynomials("l", root=root)
    _fake_root(tmp_path, muscle_info={"something_else": np.ones(3)})
    with pytest.raises(DataError, match=r"\[MuscleInfo_l\].*not found"):
        load_reference_polynomials("l", root=root)
    m = {"DOF": np.array([["hip_flex_l"]], dtype=object), "m_name": "x_l", "coeff": np.ones((3, 1)),
         "order": 3, "lMT_error_rms": 0.0, "dm_error_rms": 0.0}
    _fake_root(tmp_path, muscle_info={"MuscleInfo_l": {"muscle": _struct(m)}})
    with pytest.raises(DataError, match=r"muscle\(1\)\.coeff.*needs 4 coefficients"):
        load_reference_polynomials("l", root=root)
    m["coeff"] = np.ones((4, 1))
    m2 = dict(m, DOF=np.array([["hip_flexion_l"]], dtype=object))
    _fake_root(tmp_path, muscle_info={"MuscleInfo_l": {"muscle": _struct(m2)}})
    with pytest.raises(DataError, match=r"muscle\(1\)\.DOF"):
        load_reference_polynomials("l", root=root)
    m3 = {k: v for k, v in m.items() if k != "order"}
    _fake_root(tmp_path, muscle_info={"MuscleInfo_l": {"muscle": _struct(m3)}})
    with pytest.raises(DataError, match=r"\[order\].*no field 'order'"):
        load_reference_polynomials("l", root=root)
    _fake_root(tmp_path, muscle_info={"MuscleInfo_l": {"muscle": _struct(m)}})
    with pytest.raises(DataError, match="muscle_spanning_joint_INFO_subject1_l.mat.*file not found"):
        load_reference_polynomials("l", root=root)
    _fake_root(tmp_path, crossing={"muscle_spanning_joint_INFO_l": np.array([[0, 1, 0, 0, 0, 0]])})
    with pytest.raises(DataError, match="disagree.*x_l"):
        load_reference_polynomials("l", root=root)
    _fake_root(tmp_path, crossing={"muscle_spanning_joint_INFO_l": np.array([[1, 0, 0, 0, 0, 0]])})
    p = load_reference_polynomials("l", root=root)
    assert p.muscle_names == ["x_l"]
    # renaming to another model's coordinate names
    p2 = load_reference_polynomials("l", root=root, coordinate_map={"hip_flex_l": "hip_flexion_l"})
    assert p2.coordinates[0] == "hip_flexion_l" and p2["x_l"].coordinates == ("hip_flexion_l",)
    # a cell array of structs (as MATLAB writes {struct, ...}) loads the same
    _fake_root(tmp_path, muscle_info={"MuscleInfo_l": {"muscle": [m]}})
    assert load_reference_polynomials("l", root=root)["x_l"].order == 3


def test_fit_reports_moment_arm_sign_change():
    """A path crossing a joint axis (abrupt sign change of the moment arm) is located and named."""
    rng = np.random.default_rng(5)
    lo, hi = -0.52, 0.87
    q = rng.uniform(lo, hi, (3000, 2))
    k, t = 60.0, 0.77  # switch within a few degrees around 44°
    lmt = 0.35 + (0.035 / k) * np.log(np.cosh(k * (q[:, 0] - t))) + 0.01 * q[:, 1]
    ma = np.stack([-0.035 * np.tanh(k * (q[:, 0] - t)), np.full(q.shape[0], -0.01)], axis=1)  # +35 → -35 mm
    c, s = np.array([(lo + hi) / 2] * 2), np.array([(hi - lo) / 2] * 2)
    _, rep = fit_muscle("ext", ("ankle", "subt"), c, s, (q[:2500], lmt[:2500], ma[:2500]),
                        (q[2500:], lmt[2500:], ma[2500:]), ranges=np.array([[lo, hi]] * 2))
    assert not rep.met and rep.order == 9
    assert "concentrated at ankle" in rep.reason and "changes sign" in rep.reason
    assert rep.ma_rmse_held_out_per_dof["ankle"] > 1.5e-3 > rep.ma_rmse_held_out_per_dof["subt"]
