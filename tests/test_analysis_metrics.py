"""Gait metrics on synthetic arrays with known answers (spec §1.16, §5.3)."""
import math

import numpy as np
import pytest

from predgait.analysis import metrics as M
from predgait.data.processing import heel_strike_index, rotate_cycle


def test_cot_constant_rate_matches_hand_value():
    N, tf, mass = 10, 1.0, 30.0
    t = np.arange(N) * tf / N
    x = np.linspace(0.0, 1.0, N + 1)  # 1 m per cycle; D = x[N-1] - x[0] = 0.9 m
    rate = np.full((N, 4), 25.0)  # 100 W from muscles
    cot = M.cost_of_transport(rate, mass, t, x)
    expected = (1.2 * mass + 100.0) * (N - 1) * tf / N / mass / 0.9
    assert cot == pytest.approx(expected, rel=1e-12)
    # basal is included: with zero muscle rate COT = 1.2 * T / D
    assert M.cost_of_transport(np.zeros(N), mass, t, x) == pytest.approx(1.2 * 0.9 / 0.9)


def test_cot_trapezoid_not_rectangle():
    # linear ramp of muscle power: trapezoid is exact, left rectangle would not be
    N, mass = 4, 10.0
    t = np.array([0.0, 0.25, 0.5, 0.75])
    e = np.array([0.0, 10.0, 20.0, 30.0])
    x = np.array([0.0, 0.1, 0.2, 0.3, 0.4])
    cot = M.cost_of_transport(e, mass, t, x)
    energy = 1.2 * mass * 0.75 + 0.5 * 30.0 * 0.75
    assert cot == pytest.approx(energy / mass / 0.3)


def test_cot_rejects_bad_input():
    with pytest.raises(ValueError):
        M.cost_of_transport(np.ones(5), 30.0, np.arange(4), np.arange(6))
    with pytest.raises(ValueError):
        M.cost_of_transport(np.ones(4), 30.0, np.arange(4), np.zeros(5))


def test_forward_distance_uses_row_n_minus_1():
    x = np.array([0.0, 1.0, 2.0, 3.0, 10.0])  # row 4 is the end point N (not used)
    assert M.forward_distance(x[:4]) == 3.0
    assert M.forward_distance(x, n=4) == 3.0


def test_stride_length_right_calcaneus_xz():
    N = 6
    p = np.zeros((N, 3))
    p[:, 0] = np.linspace(0.2, 1.0, N)   # x
    p[:, 1] = np.linspace(0.0, 0.5, N)   # y is ignored
    p[:, 2] = np.linspace(0.0, 0.6, N)   # z
    assert M.stride_length(p) == pytest.approx(math.hypot(0.8, 0.6))


def test_step_width_mean_std():
    r = np.zeros((4, 3))
    l = np.zeros((4, 3))
    r[:, 2] = [0.1, 0.1, 0.1, 0.1]
    l[:, 2] = [-0.05, -0.07, -0.05, -0.07]
    mean, std = M.step_width(r, l)
    w = np.array([0.15, 0.17, 0.15, 0.17])
    assert mean == pytest.approx(0.16)
    assert std == pytest.approx(np.std(w, ddof=1))
    assert M.step_width(r, l, ddof=0)[1] == pytest.approx(0.01)


def test_gait_cycle_duration_and_speed():
    t = np.arange(8) * 0.125
    assert M.gait_cycle_duration(t) == pytest.approx(1.0)
    with pytest.raises(ValueError):
        M.gait_cycle_duration([0.0, 0.1, 0.3])
    x = np.linspace(0.0, 1.6, 9)  # N = 8 intervals, 1.6 m
    assert M.average_speed(x, 1.6) == pytest.approx(1.0)
    assert M.average_speed(x, 1.6, full_cycle=False) == pytest.approx(1.4 / 1.6)


def _synthetic_cycle(N=20, stance=(5, 14), load=400.0):
    v = np.zeros(N)
    v[stance[0]:stance[1]] = load
    x = np.linspace(0.0, 1.0, N + 1) + 0.3
    return v, x


def test_reconstruct_cycle_right_heel_strike_and_pelvis_continuity():
    v, x = _synthetic_cycle()
    cyc = M.reconstruct_cycle(v, x, "r")
    assert cyc.found and cyc.start == 5
    tx = cyc.rotate_forward(x[:-1])
    # starts at zero, increases steadily through the wrap (step 1/N everywhere)
    assert tx[0] == 0.0
    assert np.allclose(np.diff(tx), 1.0 / 20)
    # same answer as the data layer's rotate_cycle
    ref = rotate_cycle(x[:-1], 5, translation_columns=[0], final_row=[x[-1]])
    assert np.allclose(tx, ref)
    # other channels are just rotated
    q = np.arange(20.0)
    assert list(cyc.rotate(q)[:3]) == [5.0, 6.0, 7.0]
    assert cyc.percent[0] == 0.0 and cyc.percent[-1] == pytest.approx(95.0)


def test_reconstruct_cycle_wraparound_and_left_side():
    # stance spans the end of the array: last below-threshold sample is the final one
    N = 10
    v = np.zeros(N)
    v[[0, 1, 2]] = 300.0
    v[9] = 10.0  # below 30 N
    x = np.linspace(0, 1, N + 1)
    cyc = M.reconstruct_cycle(v, x, "l")
    assert cyc.start == heel_strike_index(v) == 0 and cyc.side == "l"
    v2 = np.zeros(N)
    v2[[8, 9, 0, 1]] = 300.0
    assert M.reconstruct_cycle(v2, x).start == 8


def test_reconstruct_cycle_threshold_and_not_found():
    N = 10
    v = np.full(N, 29.0)
    v[3:6] = 31.0
    x = np.linspace(0, 1, N + 1)
    assert M.reconstruct_cycle(v, x).start == 3
    assert M.reconstruct_cycle(v, x, threshold=28.0).found is False
    nf = M.reconstruct_cycle(np.zeros(N), x)
    assert not nf.found and nf.start == 0
    assert np.allclose(nf.rotate_forward(x[:-1]), x[:-1] - x[0])


def test_knee_rmse_against_interpolated_mean():
    N = 150
    exp = np.linspace(40.0, 70.0, 100)
    sim = np.linspace(40.0, 70.0, N)  # same line on the 150 grid with coinciding ends
    assert M.knee_rmse_deg(sim, exp) == pytest.approx(0.0, abs=1e-12)
    assert M.knee_rmse_deg(sim + 5.0, exp) == pytest.approx(5.0)
    alt = sim + np.where(np.arange(N) % 2 == 0, 3.0, -3.0)
    assert M.knee_rmse_deg(alt, exp) == pytest.approx(3.0)


def test_stance_knee_flexion_detects_crouch():
    N = 20
    v = np.zeros(N)
    v[:12] = 350.0
    knee = np.full(N, 60.0)
    knee[:12] = np.linspace(25.0, 47.0, 12)
    assert M.stance_knee_flexion(knee, v) == pytest.approx(36.0)
    assert M.stance_knee_flexion(knee, v, statistic="min") == pytest.approx(25.0)
    assert math.isnan(M.stance_knee_flexion(knee, np.zeros(N)))
    with pytest.raises(ValueError):
        M.stance_knee_flexion(knee, v, statistic="median")
    assert M.stance_mask(v).sum() == 12
