"""Unfolding a symmetric half cycle into the full stride (left/right swap, forward shift)."""
import numpy as np
import pytest

from predgait.analysis.halfcycle import unfold_half_cycle
from predgait.analysis.trajectory import GaitTrajectory, Quantity

N = 4


def _half():
    coords = ("pelvis_tx", "hip_r", "hip_l", "lumbar")
    t = np.arange(N) * 0.1
    q = np.column_stack([1.2 * t, np.arange(N) + 10.0, np.arange(N) + 20.0, np.full(N, 0.5)])
    q_end = np.array([1.2 * 0.4, 20.0, 10.0, 0.5])
    grf_r = np.tile([1.0, 100.0, 0.0], (N, 1))
    grf_l = np.tile([2.0, 300.0, 0.0], (N, 1))
    pt_r = np.column_stack([np.full(N, 0.3), np.zeros(N), np.full(N, 0.08)])
    pt_l = np.column_stack([np.full(N, 0.1), np.zeros(N), np.full(N, -0.08)])
    qs = {"q": Quantity(q, "rad|m", "coordinate", end=q_end),
          "a": Quantity(np.column_stack([np.full(N, 0.1), np.full(N, 0.7)]), "1", "muscle", end=np.array([0.7, 0.1])),
          "grf_r": Quantity(grf_r, "N", "axis"), "grf_l": Quantity(grf_l, "N", "axis"),
          "grm_r": Quantity(np.zeros((N, 3)), "N*m", "axis"), "grm_l": Quantity(np.zeros((N, 3)), "N*m", "axis"),
          "point_calcn_r": Quantity(pt_r, "m", "axis", end=pt_l[0] + [0.48, 0, 0]),
          "point_calcn_l": Quantity(pt_l, "m", "axis", end=pt_r[0] + [0.48, 0, 0])}
    labels = {"coordinate": coords, "muscle": ("sol_r", "sol_l"), "axis": ("x", "y", "z")}
    return GaitTrajectory(time=t, tf=0.4, labels=labels, quantities=qs, mass=70.0, forward_coordinate="pelvis_tx")


def test_second_half_is_the_mirrored_first_half_shifted_by_the_half_stride():
    full = unfold_half_cycle(_half())
    d = 1.2 * 0.4
    assert full.n == 2 * N and full.tf == pytest.approx(0.8)
    assert np.allclose(np.diff(full.time), 0.1)
    q = full["q"]
    assert np.allclose(q[N:, 1], q[:N, 2]) and np.allclose(q[N:, 2], q[:N, 1])      # hips swap
    assert np.allclose(q[N:, 0], q[:N, 0] + d)                                       # forward shift
    assert np.allclose(q[N:, 3], 0.5)                                                # midline kept
    assert np.allclose(full.quantities["q"].end, [2 * d, 10.0, 20.0, 0.5])           # = start + stride
    assert np.allclose(full.forward_position()[[0, -1]], [0.0, 2 * d])
    assert np.allclose(full["a"][N:], [0.7, 0.1])
    assert np.allclose(full["grf_r"][N:], [2.0, 300.0, 0.0]) and np.allclose(full["grf_l"][N:], [1.0, 100.0, 0.0])
    assert np.allclose(full["point_calcn_r"][N:, 0], 0.1 + d)
    assert np.allclose(full.quantities["point_calcn_r"].end, [0.3 + 2 * d, 0.0, 0.08])
    # moment about the ground origin of the shifted force: (d e_x) × F_l
    assert np.allclose(full["grm_r"][N:], np.cross([d, 0, 0], [2.0, 300.0, 0.0]))
    assert full.attrs["half_cycle_s"] == pytest.approx(0.4)


def test_a_label_without_partner_is_refused():
    h = _half()
    h.labels["muscle"] = ("sol_r", "tib_l")
    with pytest.raises(ValueError, match="contralateral"):
        unfold_half_cycle(h)
