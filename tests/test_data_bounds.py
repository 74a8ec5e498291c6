"""Joint bounds derived from measured coordinates by the rule of docs/formulation.md, "Bounds"
(``[problem.bounds.data]``), on Moco's 3D model stripped to a torque-driven legs-and-trunk model."""
import math

import numpy as np
import pytest

from predgait.data.motion import Motion, write_motion
from predgait.errors import ConfigError, DataError
from predgait.scenario_setup import joint_bounds
from predgait.scenario import load_scenario
from predgait.scenario_tables import DataBounds

from test_tracking import CONFIG, system  # noqa: F401  (the torque-driven model)

AMPLITUDE = {"hip_flexion_r": 0.5, "hip_flexion_l": 0.3, "knee_angle_r": 0.6, "pelvis_ty": 0.02}   # rad, m
FREQUENCY = 1.0   # Hz: two cycles in the file (each extreme also away from its ends), well below the 6 Hz filter


@pytest.fixture(scope="module")
def measured(tmp_path_factory):
    """Two seconds of sinusoids at 1 kHz (OpenSim absolute state names, radians)."""
    t = np.arange(0.0, 2.0 + 1e-9, 1e-3)
    labels = [f"/jointset/x/{c}/value" for c in AMPLITUDE]
    values = np.column_stack([a * np.sin(2 * math.pi * FREQUENCY * t) + (0.9 if c == "pelvis_ty" else 0.0)
                              for c, a in AMPLITUDE.items()])
    f = tmp_path_factory.mktemp("data") / "coordinates.sto"
    write_motion(f, Motion(t, tuple(labels), values, in_degrees=False))
    return f


def _section(measured, **kw):
    data = DataBounds.model_validate({"files": [str(measured)], **kw}).model_dump(exclude_none=True)
    return {"data": data, "q": {"pelvis_ty": [0.7, 1.1]}, "qd": {"rotational": [-100.0, 100.0]}}


def test_each_range_is_widened_by_the_rule_and_the_sides_are_pooled(system, measured):  # noqa: F811
    """A sinusoid of amplitude A: q in ±A widened by 3 widths on each side (±7A). q̇ and q̈ are the
    extremes of the preprocessed data (filtered, resampled, splined) widened by 3 and 1 widths; the
    left hip takes the right's wider range."""
    from predgait.data.motion import read_motion
    from predgait.data.processing import preprocess_kinematics

    jb = joint_bounds(_section(measured), system)
    mot = read_motion(measured).with_coordinate_labels()
    kin = preprocess_kinematics(mot.time, mot.values, mot.labels, 6.0, 150)
    for c in ("hip_flexion_r", "hip_flexion_l", "knee_angle_r"):
        i = system.coordinates.index(c)
        group = [j for j, n in enumerate(kin.names) if n[:-2] == c[:-2]]
        a = max(AMPLITUDE[kin.names[j]] for j in group)
        assert jb.q[0][i] == pytest.approx(-7 * a, rel=0.01) and jb.q[1][i] == pytest.approx(7 * a, rel=0.01)
        for (lo, up), x, widen in ((jb.qd, kin.qdot, 3), (jb.qdd, kin.qddot, 1)):
            low, high = x[:, group].min(), x[:, group].max()
            assert lo[i] == pytest.approx(low - widen * (high - low), rel=1e-12)
            assert up[i] == pytest.approx(high + widen * (high - low), rel=1e-12)
    r, l_ = system.coordinates.index("knee_angle_r"), system.coordinates.index("knee_angle_l")
    assert jb.q[0][l_] == jb.q[0][r] and jb.qdd[1][l_] == jb.qdd[1][r]


def test_own_entries_win_over_the_data_and_the_data_over_kinds_and_model_ranges(system, measured):  # noqa: F811
    jb = joint_bounds(_section(measured), system)
    model = system.extras["model"]
    ty, ankle = system.coordinates.index("pelvis_ty"), system.coordinates.index("ankle_angle_r")
    hip = system.coordinates.index("hip_flexion_r")
    assert (jb.q[0][ty], jb.q[1][ty]) == (0.7, 1.1)                                  # its own entry
    assert jb.qd[1][ty] == pytest.approx(7 * 0.02 * 2 * math.pi, rel=0.05)          # from the data
    assert jb.q[0][ankle] == model.coordinates["ankle_angle_r"].range[0]            # not in the data
    assert jb.qd[1][ankle] == pytest.approx(math.radians(100.0))                   # by kind
    assert jb.qd[1][hip] != pytest.approx(math.radians(100.0))                      # the data, not the kind


def test_a_window_cuts_the_data(system, measured):  # noqa: F811
    """The first quarter period (0 to 0.25 s, rising from 0 to A) alone makes the knee's range."""
    from predgait.data.motion import read_motion
    from predgait.data.processing import preprocess_kinematics

    jb = joint_bounds(_section(measured, start_time=0.0, end_time=0.25), system)
    mot = read_motion(measured).with_coordinate_labels()
    keep = mot.time <= 0.25 + 1e-9
    kin = preprocess_kinematics(mot.time[keep], mot.column("knee_angle_r")[keep, None], ["knee_angle_r"], 6.0, 150)
    low, high = kin.q.min(), kin.q.max()
    i = system.coordinates.index("knee_angle_r")
    assert 0.0 <= low < 0.05 and 0.4 < high <= AMPLITUDE["knee_angle_r"]
    assert (jb.q[0][i], jb.q[1][i]) == pytest.approx((low - 3 * (high - low), high + 3 * (high - low)), rel=1e-12)


def test_a_window_without_samples_names_the_file(system, measured):  # noqa: F811
    with pytest.raises(DataError, match="at least 7") as e:
        joint_bounds(_section(measured, start_time=0.5, end_time=0.505), system)
    assert str(measured) in str(e.value)


@pytest.mark.parametrize("override, field, words", [
    ("problem.bounds.data.files=['no/such/file.sto']", "problem.bounds.data.files", "is not a file"),
    ("problem.bounds.data.widen=[3, 3]", "problem.bounds.data.widen", "at least 3"),
    ("problem.bounds.data.cutoff_hz=0", "problem.bounds.data.cutoff_hz", "greater than 0"),
    ("problem.bounds.data.samples=6", "problem.bounds.data.samples", "greater than or equal to 7"),
])
def test_bad_data_bounds_are_named(override, field, words):
    """In the predictive 3D scenario, which derives its bounds from Moco's coordinates; every
    field of the data table can be overridden."""
    config = CONFIG.parent / "moco_walk3d_predictive.toml"
    with pytest.raises(ConfigError) as e:
        load_scenario(config, [override])
    assert e.value.field.startswith(field) and e.value.file == str(config) and words in str(e.value)


def test_a_window_beyond_the_file_and_a_file_without_units_are_named(system, measured, tmp_path):  # noqa: F811
    with pytest.raises(DataError, match=r"not the window 1.500-2.500 s of problem.bounds.data.files\[0\]"):
        joint_bounds(_section(measured, start_time=1.5, end_time=2.5), system)
    bare = tmp_path / "no_units.sto"
    bare.write_text("\n".join(l for l in measured.read_text().splitlines() if not l.startswith("inDegrees")) + "\n")
    with pytest.raises(DataError, match="inDegrees"):
        joint_bounds(_section(bare), system)


def test_the_kind_defaults_of_speeds_and_accelerations_differ(system):  # noqa: F811
    """No entry: 15 rad/s and 500 rad/s² for a rotational coordinate, 3 m/s and 50 m/s² for a translation."""
    jb = joint_bounds({}, system)
    hip, ty = system.coordinates.index("hip_flexion_r"), system.coordinates.index("pelvis_ty")
    assert jb.qd[1][hip] == pytest.approx(math.radians(860.0)) and jb.qdd[1][hip] == pytest.approx(math.radians(28650.0))
    assert (jb.qd[1][ty], jb.qdd[1][ty]) == (3.0, 50.0)


def test_a_window_that_ends_before_it_starts_is_named():
    with pytest.raises(ValueError, match="must lie after start_time"):
        DataBounds.model_validate({"files": [str(CONFIG)], "start_time": 1.0, "end_time": 0.5})


def test_the_childs_bounds_are_declared_data():
    """The child's bounds are the [problem.bounds] table of configs/cp_child_personalized.toml,
    bit-identical to the reference's rule computed from its two trajectories."""
    from child import child_setup
    from predgait.data.predictcpgait import load_gait_bounds
    from predgait.data.subject import SubjectFiles

    files = SubjectFiles.locate()
    setup = child_setup(N=150)
    system, declared = setup.system, setup.spec.bounds
    rule = load_gait_bounds(files)
    idx = [rule.names.index(c) for c in system.coordinates]
    for got, lo, up in ((declared.q, rule.q_lower, rule.q_upper), (declared.qd, rule.qdot_lower, rule.qdot_upper),
                        (declared.qdd, rule.qddot_lower, rule.qddot_upper)):
        assert np.array_equal(got[0], lo[idx]) and np.array_equal(got[1], up[idx])


def test_a_data_file_may_carry_its_own_cutoff_window_and_unit(tmp_path):
    src = {"files": [{"file": "a.sto", "cutoff_hz": 20.0, "in_degrees": True}, "b.sto"], "cutoff_hz": 6.0}
    for name in ("a.sto", "b.sto"):
        (tmp_path / name).write_text("x")
    sec = DataBounds.model_validate(src, context={"root": tmp_path})
    assert sec.files[0].cutoff_hz == 20.0 and sec.files[0].in_degrees is True and sec.files[1] == str(tmp_path / "b.sto")
    with pytest.raises(Exception, match="end_time"):
        DataBounds.model_validate({"files": [{"file": "a.sto", "start_time": 1.0, "end_time": 0.5}]},
                                  context={"root": tmp_path})


def test_the_childs_guesses_and_tracking_reference_are_the_references_trajectories():
    """The declared data guesses and TD-tracking reference equal, bit for bit, the reference's
    preprocessing of the two trajectories (data.predictcpgait.reference_kinematics), resampled to the mesh."""
    from child import child_setup
    from predgait.data.names import DOF_NAMES, TRUNK_DOFS
    from predgait.data.predictcpgait import reference_kinematics
    from predgait.data.subject import SubjectFiles
    from predgait.problem.guesses import resampled

    files = SubjectFiles.locate()
    setup = child_setup("track_td", N=50)
    system = setup.system
    for which in ("td", "cp"):
        ref = resampled(reference_kinematics(which, files, 150), 50)
        g = setup.make_guess(which).overrides()
        for key, attr in (("q", "q"), ("qd", "qdot"), ("qdd", "qddot")):
            for i, c in enumerate(system.coordinates):
                want = np.zeros(50) if c in TRUNK_DOFS else getattr(ref, attr)[:, ref.names.index(c)]
                assert np.array_equal(g[key][i, :50], want), (which, key, c)
    tr = setup.spec.kinematics_tracking
    td = resampled(reference_kinematics("td", files, 150), 50)
    assert tr.coordinates == tuple(c for c in DOF_NAMES if c != "lower_torso_TY")
    assert np.array_equal(tr.q, np.vstack([td.q[:, td.names.index(c)] for c in tr.coordinates]))


def test_each_data_file_filters_at_its_own_cutoff(system, measured):  # noqa: F811
    """A file's own cut-off overrides the section's: the same as the section at that cut-off, and
    not the section's own result."""
    from predgait.problem.bounds import data_ranges

    six = data_ranges({"files": [str(measured)], "cutoff_hz": 6.0}, system)
    own = data_ranges({"files": [{"file": str(measured), "cutoff_hz": 2.0}], "cutoff_hz": 6.0}, system)
    two = data_ranges({"files": [str(measured)], "cutoff_hz": 2.0}, system)
    held = np.isfinite(six["qdd"][0])
    for k in ("q", "qd", "qdd"):
        assert np.array_equal(own[k][0][held], two[k][0][held]) and np.array_equal(own[k][1][held], two[k][1][held])
    assert not np.array_equal(own["qdd"][1][held], six["qdd"][1][held])
