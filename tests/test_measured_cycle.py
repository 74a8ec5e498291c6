"""The measured gait cycle of each leg from a coordinates file and an ExternalLoads file
(docs/moco-walk3d.md, "The measured gait"), on Moco's 3D walking data."""
import math
from pathlib import Path

import numpy as np
import pytest

from predgait.data.grf import read_external_forces
from predgait.data.measured_cycle import SAMPLES, measured_cycles
from predgait.data.motion import read_motion
from predgait.errors import ConfigError, DataError
from predgait.paths import data_root
from predgait.scenario import load_scenario

from test_model_description import MOCO

T0, T1 = 0.48, 1.61
NAMES = ["pelvis_tx", "pelvis_ty", "hip_flexion_r", "knee_angle_r", "knee_angle_l"]
ROTATIONAL = ["hip_flexion_r", "knee_angle_r", "knee_angle_l"]
FEET = {"r": "calcn_r", "l": "calcn_l"}


@pytest.fixture(scope="module")
def files():
    return data_root() / MOCO / "coordinates.sto", data_root() / MOCO / "grf_walk.xml"


@pytest.fixture(scope="module")
def cycles(files):
    return measured_cycles(*files, NAMES, ROTATIONAL, "pelvis_tx", T0, T1, FEET)


def _heel_strike_time(loads, body):
    """The first time in the window at which the body's vertical GRF rises through 30 N."""
    for _name, (b, t, f) in read_external_forces(loads).items():
        if b == body:
            inside = (t >= T0) & (t <= T1)
            t, v = t[inside], f[inside, 1]
            k = int(np.flatnonzero((v[1:] >= 30.0) & (v[:-1] < 30.0))[0]) + 1
            return float(t[k])
    raise AssertionError(body)


def test_each_leg_starts_at_its_heel_strike(files, cycles):
    coords, loads = files
    mot = read_motion(coords).with_coordinate_labels()
    for s in ("r", "l"):
        e = cycles[s]
        assert e.Q.mean.shape == (SAMPLES, len(NAMES)) and e.n_trials == 1 and not e.Q.std.any()
        v = e.GRF.mean[:, e.GRF.index(f"Vertical-{s}")]
        assert 30.0 <= v[0] < 60.0 and v[5] > 200.0 and v[10] > 500.0   # just struck, then loading (N)
        t_hs = _heel_strike_time(loads, f"calcn_{s}")
        knee = math.degrees(np.interp(t_hs, mot.time, mot.column(f"knee_angle_{s}")))
        assert e.Q.mean[0, e.Q.index(f"knee_angle_{s}")] == pytest.approx(knee, abs=0.5)   # deg


def test_the_cycle_closes_and_progresses_by_the_window_displacement(files, cycles):
    mot = read_motion(files[0]).with_coordinate_labels()
    disp = float(np.interp(T1, mot.time, mot.column("pelvis_tx")) - np.interp(T0, mot.time, mot.column("pelvis_tx")))
    for e in cycles.values():
        x = e.Q.mean[:, e.Q.index("pelvis_tx")]
        assert x[0] == 0.0 and x[-1] == pytest.approx(disp, rel=1e-6) and np.all(np.diff(x) > 0)
        assert e.stride_length.mean == pytest.approx(disp, rel=1e-6)
        assert e.Q.mean[-1, e.Q.index("pelvis_ty")] == pytest.approx(e.Q.mean[0, e.Q.index("pelvis_ty")])
        assert e.Q.units[e.Q.index("knee_angle_r")] == "deg" and e.Q.units[e.Q.index("pelvis_ty")] == "m"


@pytest.mark.parametrize("start, end, words", [
    (0.2, 1.2, "not analysis.measured's window"),         # outside the coordinates
    (0.48, 1.05, "is not one periodic gait cycle"),        # half a cycle
    (0.6, 1.4, "is not one periodic gait cycle"),          # both feet strike once, but the ends disagree
])
def test_a_window_that_is_not_one_measured_cycle_is_named(files, start, end, words):
    with pytest.raises(DataError, match=words) as e:
        measured_cycles(*files, NAMES, ROTATIONAL, "pelvis_tx", start, end, FEET)
    assert str(files[0]) in str(e.value) or str(files[1]) in str(e.value)


def test_a_foot_that_never_strikes_is_named(files):
    with pytest.raises(DataError, match="strikes the ground 0 times"):
        measured_cycles(*files, NAMES, ROTATIONAL, "pelvis_tx", T0, T1, FEET, threshold=5000.0)


def test_loads_without_a_foot_are_named(files):
    with pytest.raises(DataError, match="no ExternalForce applied to") as e:
        measured_cycles(*files, NAMES, ROTATIONAL, "pelvis_tx", T0, T1, {"r": "calcn_r", "l": "toes_l"})
    assert e.value.field == "applied_to_body"


def test_whole_cycle_measures_of_one_window_count_once(cycles):
    """Both legs' cycles come from one window: its stride length is one value, not two."""
    from predgait.analysis.measures import MeasuredGait, measured_measures

    m = measured_measures(MeasuredGait(cycles, mass_kg=85.27, knee={"r": "knee_angle_r", "l": "knee_angle_l"},
                                       forward_coordinate="pelvis_tx"))
    assert m["stride_length_m"].n == 1 and m["gait_cycle_s"].n == 1
    assert m["gait_cycle_s"].mean == pytest.approx(T1 - T0, rel=1e-3)


def test_a_bad_measured_window_is_named():
    config = Path(__file__).resolve().parents[1] / "configs" / "moco_walk3d_predictive.toml"
    with pytest.raises(ConfigError) as e:
        load_scenario(config, ["analysis.measured.end_time=0.3"])
    assert e.value.field.startswith("analysis.measured") and "after start_time" in str(e.value)
