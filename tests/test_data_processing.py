"""predgait.data.processing: filters, splines, §1.10 bounds (against the spec's table), heel strike."""
import math

import numpy as np
import pytest

from predgait.data.names import DOF_NAMES
from predgait.data.predictcpgait import (SubjectFiles, load_cp_ik, load_experimental_data, load_gait_bounds,
                                         load_reference_tracking, reference_kinematics)
from predgait.data.processing import (bound_scale, gait_bounds, heel_strike_index, interp_to_grid, lowpass,
                                      preprocess_kinematics, resample_linear, rmse, rotate_cycle,
                                      spline_derivatives)

# Spec §1.10 table (independent recomputation): data min, data max, q lo, q hi, s_Q,
# qdot lo, qdot hi, s_Qdot, qddot lo, qddot hi, s_Qddot. None = "–" (overridden DOF).
SPEC_BOUNDS = {
    "lower_torso_RX": (-0.1980, 0.0777, -1.0252, 0.9049, 1.0252, -7.1097, 7.0448, 7.1097, -49.674, 43.028, 49.674),
    "lower_torso_RY": (-0.1632, 0.2478, -1.3959, 1.4806, 1.4806, -13.2406, 13.0852, 13.2406, -80.687, 83.612, 83.612),
    "lower_torso_RZ": (-0.2853, 0.1598, -1.6208, 1.4953, 1.6208, -5.0909, 5.1550, 5.1550, -34.932, 31.629, 34.932),
    "lower_torso_TX": (-0.6101, 1.0231, -2, 2, 2, -2.2024, 4.9473, 4.9473, -16.451, 14.404, 16.451),
    "lower_torso_TY": (0.7878, 0.9062, 0.55, 1.1, 1.1, -1.8243, 1.8015, 1.8243, -14.604, 14.459, 14.604),
    "lower_torso_TZ": (-0.0218, 0.4236, -5, 5, 5, -2.0647, 2.0742, 2.0742, -9.880, 10.574, 10.574),
    "hip_flex": (-0.0463, 0.7857, -2.5422, 3.2816, 3.2816, -25.2095, 27.1595, 27.1595, -164.226, 216.412, 216.412),
    "hip_add": (-0.3053, 0.2940, -2.1033, 2.0920, 2.1033, -13.9688, 13.7442, 13.9688, -77.234, 93.884, 93.884),
    "hip_rot": (-0.2603, 0.3444, -2.0743, 2.1584, 2.1584, -25.2457, 22.3543, 25.2457, -250.630, 248.666, 250.630),
    "knee_flex": (0.1884, 1.3745, -3.3701, 4.9330, 4.9330, -54.8906, 56.5895, 56.5895, -363.578, 361.986, 363.578),
    "ankle_flex": (-0.1952, 0.6025, -2.5884, 2.9957, 2.9957, -24.0802, 22.1005, 24.0802, -229.328, 240.286, 240.286),
    "subt_angle": (-0.6399, 0.2989, -3.4564, 3.1154, 3.4564, -21.8060, 21.9970, 21.9970, -176.996, 187.797, 187.797),
    "lumbar_pitch": (None, None, -0.7854, 0.7854, 0.7854, -1, 1, 1, -10, 10, 10),
    "lumbar_roll": (None, None, -0.7854, 0.7854, 0.7854, -1, 1, 1, -10, 10, 10),
    "lumbar_yaw": (None, None, -1.0472, 1.0472, 1.0472, -1, 1, 1, -10, 10, 10),
}
DECIMALS = (4, 4, 4, 4, 4, 4, 4, 4, 3, 3, 3)
FIELDS = ("data_min", "data_max", "q_lower", "q_upper", "q_scale", "qdot_lower", "qdot_upper", "qdot_scale",
          "qddot_lower", "qddot_upper", "qddot_scale")


@pytest.fixture(scope="module")
def files():
    return SubjectFiles.locate()


@pytest.fixture(scope="module")
def bounds(files):
    return load_gait_bounds(files)


def _spec_key(name):
    return name[:-2] if name.endswith(("_l", "_r")) else name


@pytest.mark.parametrize("name", DOF_NAMES)
def test_bounds_match_spec_table(bounds, name):
    row = SPEC_BOUNDS[_spec_key(name)]
    i = bounds.index(name)
    for fld, want, dec in zip(FIELDS, row, DECIMALS):
        if want is None:
            continue
        got = float(getattr(bounds, fld)[i])
        tol = max(0.51 * 10 ** -dec, 1e-3 * abs(want))
        assert abs(got - want) <= tol, f"{name}.{fld}: {got} vs spec {want}"


def test_bounds_left_right_identical_and_rule(bounds, files):
    for key in ("hip_flex", "hip_add", "hip_rot", "knee_flex", "ankle_flex", "subt_angle"):
        i, j = bounds.index(key + "_l"), bounds.index(key + "_r")
        for fld in FIELDS:
            assert getattr(bounds, fld)[i] == getattr(bounds, fld)[j]
    # without pooling, the sides differ (the CP child is asymmetric)
    td, cp = reference_kinematics("td", files), reference_kinematics("cp", files)
    unpooled = gait_bounds(td, cp, pool_sides=False)
    assert unpooled.q_upper[unpooled.index("knee_flex_l")] != unpooled.q_upper[unpooled.index("knee_flex_r")]
    # 3x widening of the pooled range for an un-overridden DOF
    k = bounds.index("knee_flex_r")
    rng = bounds.data_max[k] - bounds.data_min[k]
    assert bounds.q_lower[k] == pytest.approx(bounds.data_min[k] - 3 * rng)
    # widening factors are parameters
    narrow = gait_bounds(td, cp, widen_q=0.0, overrides={})
    assert narrow.q_lower[k] == pytest.approx(bounds.data_min[k])
    assert narrow.q_upper[bounds.index("lumbar_yaw")] == pytest.approx(bounds.data_max[bounds.index("lumbar_yaw")])


def test_bound_scale():
    np.testing.assert_array_equal(bound_scale([-2, 0.55, -3], [1, 1.1, 3]), [2, 1.1, 3])


def test_lowpass_zero_phase_and_attenuation():
    fs = 100.0
    t = np.arange(0, 4, 1 / fs)
    slow = np.sin(2 * np.pi * 1.0 * t)
    fast = 0.5 * np.sin(2 * np.pi * 30.0 * t)
    y = lowpass(slow + fast, fs, 6.0)
    mid = slice(50, -50)
    assert np.max(np.abs(y[mid] - slow[mid])) < 0.02  # no phase lag, fast part removed
    np.testing.assert_allclose(lowpass(np.full(50, 3.2), fs, 6.0), 3.2, atol=1e-12)
    # columns are filtered independently along time
    two = lowpass(np.column_stack([slow, 2 * slow]), fs, 6.0)
    np.testing.assert_allclose(two[:, 1], 2 * two[:, 0], atol=1e-12)
    with pytest.raises(ValueError):
        lowpass(slow, fs, 60.0)


def test_lowpass_matlab_padding_length():
    # MATLAB filtfilt needs > 3*(nfilt-1) = 6 samples for a 2nd-order design; 7 works, scipy's
    # default padlen (9) would fail on it.
    x = np.arange(7.0) ** 2
    assert lowpass(x, 100.0, 10.0).shape == (7,)


def test_spline_derivatives_reproduce_cubic():
    t = np.linspace(0.2, 1.7, 23)
    x = t ** 3 - 2 * t
    q, qd, qdd = spline_derivatives(t, np.column_stack([x, -x]))
    np.testing.assert_allclose(q[:, 0], x, atol=1e-12)
    np.testing.assert_allclose(qd[:, 0], 3 * t ** 2 - 2, atol=1e-9)  # not-a-knot is exact for cubics
    np.testing.assert_allclose(qdd[:, 0], 6 * t, atol=1e-8)
    np.testing.assert_allclose(qdd[:, 1], -6 * t, atol=1e-8)


def test_resample_linear():
    t = np.array([0.0, 1.0, 3.0])
    grid, y = resample_linear(t, np.column_stack([2 * t, t + 1]), 7)
    np.testing.assert_allclose(grid, np.linspace(0, 3, 7))
    np.testing.assert_allclose(y, np.column_stack([2 * grid, grid + 1]))


def test_preprocess_kinematics_units_and_grid(files):
    rt = load_reference_tracking(files.reference_tracking)
    k = preprocess_kinematics(rt.time, rt.q, rt.joint_names, 20.0, n_points=150)
    assert k.q.shape == k.qdot.shape == k.qddot.shape == (150, 21)
    assert k.time[0] == pytest.approx(1.61) and k.time[-1] == pytest.approx(2.3822)
    tx = k.q[:, DOF_NAMES.index("lower_torso_TX")]
    assert tx[0] == pytest.approx(-0.610, abs=2e-3) and tx[-1] == pytest.approx(0.617, abs=2e-3)
    assert np.mean(k.qdot[:, DOF_NAMES.index("lower_torso_TX")]) == pytest.approx(1.59, abs=0.03)


def test_interp_to_grid_and_knee_rmse(files):
    np.testing.assert_allclose(interp_to_grid(np.arange(100.0)), np.arange(150) * 99 / 149)
    exp = load_experimental_data(files.root, "r")
    knee = exp.Q.mean[:, exp.Q.index("knee_flex_r")]
    on_grid = interp_to_grid(knee, 150)
    assert on_grid[0] == knee[0] and on_grid[-1] == knee[-1]
    # The CP IK file is the same mean cycle on a uniform time grid: its 150-point linear resampling
    # is the same curve, so the §5.3 knee RMSE between them is ~0 deg.
    ik = load_cp_ik(files.cp_ik)
    _, ik150 = resample_linear(ik.time, ik.column("knee_flex_r"), 150)
    assert rmse(on_grid, ik150) < 1e-5
    assert rmse(on_grid, ik150 + 2.0) == pytest.approx(2.0, abs=1e-5)


def test_heel_strike_index_cases():
    v = np.array([0, 0, 50, 400, 300, 40, 10, 0.0])
    assert heel_strike_index(v) == 2
    # ends in swing: contact wraps around
    w = np.array([300, 200, 20, 0, 0, 10, 0, 5.0])
    assert heel_strike_index(w) == 0
    assert heel_strike_index(np.roll(w, 3)) == 3
    # a dip below threshold within stance moves heel strike to the last rise
    assert heel_strike_index(np.array([0, 100, 20, 100, 0, 0, 40, 60.0])) == 6
    assert heel_strike_index(np.array([0, 29, 31, 29.0]), threshold=28) == 1
    for bad in (np.full(5, 100.0), np.zeros(5)):
        with pytest.raises(ValueError):
            heel_strike_index(bad)


def test_heel_strike_on_td_reference(files):
    rt = load_reference_tracking(files.reference_tracking)
    for col in (rt.grf_names.index("vertical_r"), rt.grf_names.index("vertical_l")):
        v = rt.grf[:, col]
        i = heel_strike_index(v)
        assert v[i] >= 30 and v[i - 1] < 30
        assert np.all(v[i:][: np.argmax(v[i:] < 30)] >= 30)


def test_rotate_cycle_translation_offset():
    n = 10
    tx = np.linspace(0, 0.9, n)  # mesh points 0..N-1; end point N at 1.0
    other = np.sin(2 * np.pi * np.arange(n) / n)
    arr = np.column_stack([other, tx])
    out = rotate_cycle(arr, 4, translation_columns=[1], final_row=[other[0], 1.0])
    np.testing.assert_allclose(out[:, 0], np.roll(other, -4))
    np.testing.assert_allclose(out[:, 1], np.linspace(0, 0.9, n), atol=1e-12)  # continuous, re-zeroed
    kept = rotate_cycle(arr, 4, translation_columns=[1], final_row=[0, 1.0], rezero=False)
    assert kept[0, 1] == pytest.approx(0.4) and kept[-1, 1] == pytest.approx(1.3)
    np.testing.assert_array_equal(rotate_cycle(other, 0), other)
    np.testing.assert_allclose(rotate_cycle(tx, 3, [0], final_row=1.0), np.linspace(0, 0.9, n), atol=1e-12)
    with pytest.raises(ValueError):
        rotate_cycle(arr, 4, translation_columns=[1])
    with pytest.raises(ValueError):
        rotate_cycle(arr, n)


def test_trunk_columns_of_td_are_zero(files):
    td = reference_kinematics("td", files)
    trunk = [DOF_NAMES.index(n) for n in ("lumbar_pitch", "lumbar_roll", "lumbar_yaw")]
    assert np.all(td.q[:, trunk] == 0) and np.all(td.qddot[:, trunk] == 0)
    cp = reference_kinematics("cp", files)
    assert cp.time[-1] == pytest.approx(1.025)
    assert math.degrees(cp.q[:, DOF_NAMES.index("lumbar_pitch")].min()) == pytest.approx(-41.16, abs=0.3)
