"""analysis.plausibility: the warnings a converged but implausible gait carries."""
from types import SimpleNamespace

import numpy as np

from predgait.analysis.plausibility import plausibility_warnings, stance_phases


def test_stance_phases_count_around_the_periodic_cycle():
    v = np.array([100, 100, 0, 0, 0, 100, 100, 100.0])   # one phase across the cycle's end
    assert [p.tolist() for p in stance_phases(v)] == [[5, 6, 7, 0, 1]]
    assert len(stance_phases(np.array([100, 0, 100, 0, 0.0]))) == 2
    assert stance_phases(np.zeros(4)) == [] and len(stance_phases(np.full(4, 50.0))) == 1


class _Traj(SimpleNamespace):
    def __getitem__(self, name):
        return self.quantities[name].values


def _traj(grf_r, calcn_x_r, mass=30.0, tf=1.0):
    n = len(grf_r)
    grf = lambda v: SimpleNamespace(values=np.column_stack([np.zeros(n), v, np.zeros(n)]), end=None)
    pts = lambda x: SimpleNamespace(values=np.column_stack([x, np.zeros(n), np.zeros(n)]), end=np.array([x[-1], 0, 0]))
    left = np.roll(grf_r, n // 2)
    return _Traj(mass=mass, tf=tf, quantities={"grf_r": grf(np.asarray(grf_r, float)), "grf_l": grf(left),
                                               "point_calcn_r": pts(np.asarray(calcn_x_r, float)),
                                               "point_calcn_l": pts(np.zeros(n))})


def test_a_clean_walk_has_no_warnings():
    n = 20
    v = np.where(np.arange(n) < 12, 300.0, 0.0)                 # one stance phase, 1 BW
    x = np.where(np.arange(n) < 12, 0.0, np.linspace(0, 1, n))   # the heel rests in stance
    assert plausibility_warnings(_traj(v, x), {"max_constraint_violation": 1e-6}, (0.1, 2.0)) == []


def test_spikes_extra_contacts_sliding_bounds_violation_and_guess_spread_are_named():
    n = 20
    v = np.where((np.arange(n) < 5) | ((np.arange(n) > 8) & (np.arange(n) < 12)), 300.0, 0.0)
    v[2] = 1200.0                                                # 4 body weights of 30 kg
    x = np.linspace(0.0, 1.0, n)                                 # heel moving at 1 m/s throughout
    summary = {"max_constraint_violation": 0.02,
               "guesses": [{"guess": "td", "success": True, "objective": 1.0},
                           {"guess": "cp", "success": True, "objective": 1.05}]}
    w = plausibility_warnings(_traj(v, x, tf=2.0), summary, (0.1, 2.0))
    text = "\n".join(w)
    assert "right foot peaks at 4.1 body weights" in text and "2 stance phases of the right foot" in text
    assert "right calcaneus slides in stance" in text and "final time 2 s is at its upper bound" in text
    assert "constraint violation 0.02" in text and "differ by 5.0 % in objective" in text


def test_a_flight_phase_is_named():
    """Stance over 40 % of the cycle on each foot, half a cycle apart: both feet are off the
    ground for 20 % of it (a run)."""
    n = 20
    v = np.where(np.arange(n) < 8, 300.0, 0.0)
    x = np.where(np.arange(n) < 8, 0.0, np.linspace(0, 1, n))
    w = plausibility_warnings(_traj(v, x), {"max_constraint_violation": 1e-6}, (0.1, 2.0))
    assert w == ["both feet off the ground in 20 % of the cycle (a flight phase)"]
