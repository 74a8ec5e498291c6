"""predgait.data.predictcpgait / neuro / subject on the real predictcpgait files (spec §1.14, §3.2, §4)."""
import math

import numpy as np
import pytest
import scipy.io as sio

from predgait.data.names import BODY_WEIGHT_N, DOF_NAMES, MUSCLE_NAMES, MUSCLES_43
from predgait.data.predictcpgait import (SubjectFiles, load_cp_ik, load_emg, load_experimental_data,
                                         load_mt_parameters, load_reference_tracking, load_spasticity_gains,
                                         load_synergies)
from predgait.errors import DataError


@pytest.fixture(scope="module")
def files():
    return SubjectFiles.locate()


@pytest.fixture(scope="module")
def mt(files):
    return {v: load_mt_parameters(files.mt_parameters(v)) for v in ("generic", "personalized")}


# ---------------------------------------------------------------- subject layout
def test_subject_files_exist(files):
    assert files.check() is files
    assert files.spasticity_knee.name == "output_knee_forceModel_6  7  8.mat"


def test_subject_files_check_lists_every_missing(tmp_path):
    (tmp_path / "OpenSimModel").mkdir()
    sf = SubjectFiles.locate(tmp_path)
    with pytest.raises(DataError) as ei:
        sf.check()
    msg = str(ei.value)
    assert f"{len(sf.all_files())} missing" in msg
    for key in ("model", "cp_ik", "spasticity_ankle", "experimental_l", "muscle_model_Fv"):
        assert key in ei.value.field.split(",")
    assert "output_ankle_forceModel_19  20  21.mat" in msg


# ---------------------------------------------------------------- MT parameters
def test_mt_parameters_layout(mt):
    g, p = mt["generic"], mt["personalized"]
    assert g.names == MUSCLE_NAMES and len(g.names) == 86
    assert g.names[0] == "glut_max1_l" and g.names[43] == "glut_max1_r"
    assert g.FMo[g.index("glut_max1_r")] == pytest.approx(331.66, abs=0.01)  # §4.1 (.osim has 349.837)
    np.testing.assert_allclose(g.vmax, 10 * g.lMo, rtol=1e-12)
    np.testing.assert_array_equal(g.FMo[:43], g.FMo[43:])  # generic FMo identical left/right
    np.testing.assert_array_equal(p.FMo, g.FMo)  # rows 1 and 4 not estimated
    np.testing.assert_array_equal(p.alpha0, g.alpha0)
    assert not np.allclose(p.lMo, g.lMo)
    assert np.all((g.alpha0 >= 0) & (g.alpha0 < 0.6))  # rad, not deg
    assert np.all((g.lMo > 0.01) & (g.lMo < 0.6)) and np.all((g.lTs > 0.001) & (g.lTs < 0.6))  # m
    r = g.side("r")
    assert r.names == tuple(m + "_r" for m in MUSCLES_43)
    np.testing.assert_array_equal(r.as_matrix(), g.as_matrix()[:, 43:])


def test_mt_parameters_to_muscle_parameters(mt):
    t = mt["personalized"]
    mp = t.to_muscle_parameters()
    try:
        from predgait.physics.muscle import MuscleParameters
    except ModuleNotFoundError:
        assert mp is t
        return
    assert isinstance(mp, MuscleParameters)
    assert tuple(mp.names) == t.names
    np.testing.assert_array_equal(mp.fmax, t.FMo)
    np.testing.assert_array_equal(mp.ltslack, t.lTs)
    np.testing.assert_array_equal(mp.vmax, t.vmax)


def test_mt_parameters_bad_file(tmp_path):
    p = tmp_path / "bad.mat"
    sio.savemat(p, {"MTParameters": np.ones((5, 85))})
    with pytest.raises(DataError, match=r"expected shape \(5, 86\)") as ei:
        load_mt_parameters(p)
    assert ei.value.field == "MTParameters" and ei.value.file == str(p)
    sio.savemat(p, {"Other": np.ones(3)})
    with pytest.raises(DataError, match="not in file"):
        load_mt_parameters(p)
    m = np.ones((5, 86))
    m[3] = 15.0  # pennation in degrees
    sio.savemat(p, {"MTParameters": m})
    with pytest.raises(DataError, match="alpha0"):
        load_mt_parameters(p)
    m = np.ones((5, 86))
    m[1, 5] = np.nan
    sio.savemat(p, {"MTParameters": m})
    with pytest.raises(DataError, match="NaN"):
        load_mt_parameters(p)
    with pytest.raises(DataError, match="not found"):
        load_mt_parameters(tmp_path / "nope.mat")


# ---------------------------------------------------------------- experimental data
@pytest.mark.parametrize("side, n, stride, sw", [
    ("r", 4, [1.06806, 0.90825, 0.95543, 1.11072], (0.1684, 0.0226)),
    ("l", 3, [1.05389, 0.97671, 1.04700], (0.1907, 0.0275)),
])
def test_experimental_data(files, side, n, stride, sw):
    e = load_experimental_data(files.root, side)
    assert e.side == side and e.n_trials == n
    np.testing.assert_allclose(e.stride_length.all, stride, atol=1e-5)
    assert (e.step_width.mean, e.step_width.std) == pytest.approx(sw, abs=1e-4)
    assert e.Q.colheaders == DOF_NAMES and e.Q.mean.shape == (100, 21) and e.Q.all.shape == (100, 21, n)
    assert e.Q.units[3:6] == ("m", "m", "m") and e.Q.units[0] == "deg"
    assert e.Qdot.units[0] == "deg/s" and e.Qddot.units[4] == "m/s^2"
    assert e.torques.units[0] == "N*m" and e.torques.units[3] == "N"
    np.testing.assert_allclose(e.Q.all.mean(axis=2), e.Q.mean, atol=1e-9)
    np.testing.assert_allclose(e.Q.all.std(axis=2, ddof=1), e.Q.std, atol=1e-9)
    assert len(e.EMG.colheaders) == 16 and e.EMG.units[0] == "a.u."
    rad = e.Q.to_radians()
    assert rad.units[0] == "rad" and rad.units[3] == "m"
    np.testing.assert_allclose(rad.mean[:, 0], np.radians(e.Q.mean[:, 0]))
    np.testing.assert_array_equal(rad.all[:, 3], e.Q.all[:, 3])


def test_experimental_grf_converted_from_percent_bw(files):
    path = files.experimental("r")
    e = load_experimental_data(path)
    raw = sio.loadmat(path, squeeze_me=True, struct_as_record=False)["ExperimentalData"].GRFs.subject1
    assert BODY_WEIGHT_N == pytest.approx(33.01394 * 9.81)
    np.testing.assert_allclose(e.GRF.mean, raw.mean * BODY_WEIGHT_N / 100)
    np.testing.assert_allclose(e.GRF.all, raw.all * BODY_WEIGHT_N / 100)
    assert set(e.GRF.units) == {"N"} and "% body weight" in e.GRF.note
    vert = e.GRF.mean[:, e.GRF.index("Vertical-r")]
    assert vert.max() / BODY_WEIGHT_N * 100 == pytest.approx(120, abs=2)  # §4.2: ≈120 %BW
    knee = e.Q.mean[:, e.Q.index("knee_flex_r")]
    assert (knee.min(), knee.max()) == pytest.approx((37.0, 70.0), abs=0.05)


def test_experimental_side_inferred_from_file(files):
    assert load_experimental_data(files.experimental("l")).side == "l"
    knee = load_experimental_data(files.experimental("l")).Q
    assert knee.mean[:, knee.index("knee_flex_l")].max() == pytest.approx(81.4, abs=0.05)


# ---------------------------------------------------------------- TD reference
def test_reference_tracking(files):
    rt = load_reference_tracking(files.reference_tracking)
    assert rt.joint_names == DOF_NAMES and rt.q.shape == (100, 21) and rt.torques.shape == (100, 21)
    assert rt.time[0] == pytest.approx(1.61) and rt.time[-1] == pytest.approx(2.3822)
    assert np.all(rt.q[:, 18:] == 0) and np.all(rt.torques[:, 18:] == 0)
    tx = rt.q[:, 3]
    assert tx[0] == pytest.approx(-0.610, abs=1e-3) and tx[-1] == pytest.approx(0.617, abs=1e-3)
    # rotations converted deg → rad: the result sits close to the rad data it tracked
    assert np.max(np.abs(rt.q[:, :18] - rt.q_to_track)) < 0.2
    assert np.max(np.abs(rt.q)) < math.pi
    np.testing.assert_allclose(rt.q_degrees()[:, 13], np.degrees(rt.q[:, 13]))
    assert rt.grf[:, rt.grf_names.index("vertical_r")].max() == pytest.approx(435, abs=1)
    assert rt.grf[:, rt.grf_names.index("vertical_l")].max() == pytest.approx(398, abs=1)
    assert rt.muscle_names == MUSCLE_NAMES and rt.activations.shape == (100, 86)
    assert rt.objective == pytest.approx(0.0237082, abs=1e-7) and rt.return_status == "Solve_Succeeded"


# ---------------------------------------------------------------- CP IK
def test_cp_ik(files):
    m = load_cp_ik(files.cp_ik)
    assert m.in_degrees is True and m.labels == DOF_NAMES and m.values.shape == (100, 21)
    tx = m.column("lower_torso_TX")
    assert tx[0] == 0 and tx[-1] == pytest.approx(1.0223, abs=1e-4)
    # the mean experimental cycle of the right leg is the same data
    e = load_experimental_data(files.experimental("r"))
    np.testing.assert_allclose(m.values, e.Q.mean, atol=1e-7)


# ---------------------------------------------------------------- EMG, synergies
def test_emg(files):
    emg = load_emg(files.emg)
    assert list(emg) == ["gait_10", "gait_11", "gait_12", "gait_13", "gait_22"]
    assert [t.data.shape[0] for t in emg.values()] == [6650, 8690, 6780, 5950, 5050]
    tr = emg["gait_10"]
    assert tr.channels[:2] == ("RREF", "RVAL") and len(tr.channels) == 16
    assert tr.fs == pytest.approx(1000, rel=1e-6)
    assert 0.1 < max(t.data.max() for t in emg.values()) < 0.5


def test_synergies(files):
    s = load_synergies(files.synergies)
    for side in ("l", "r"):
        for n in range(1, 16):
            w, h = s.weights(side, n), s.activations(side, n)
            assert w.shape == (43, n) and h.shape == (n, 303)
            np.testing.assert_allclose(w.max(axis=0), 1.0, atol=1e-9)  # columns scaled to max 1
            assert np.all(w >= 0)


# ---------------------------------------------------------------- spasticity (§1.14 table, §3.2)
SPEC_GAINS = {  # muscle: (gFf, gdFf, θFf gait) from spec §1.14
    "bi_fem_lh": (0.3335317015, 0.0951384585, 0.0767260586),
    "semimem": (0.3122133173, 0.1038496237, 0.1004675035),
    "semiten": (0.0539109947, 0.0253261273, 0.0668228768),
    "gas_med": (0.2264930820, 0.0478162006, 0.0292421025),
    "gas_lat": (0.1317475831, 0.0318570276, 0.0327935037),
}


@pytest.fixture(scope="module")
def gains(files):
    return load_spasticity_gains(files.spasticity_dir)


def test_spasticity_gains_reproduce_spec_table(gains):
    assert gains.muscles == tuple(SPEC_GAINS)
    for i, (m, (g, gd, th)) in enumerate(SPEC_GAINS.items()):
        assert gains.gFf[i] == pytest.approx(g, abs=1e-10), m
        assert gains.gdFf[i] == pytest.approx(gd, abs=1e-10), m
        assert gains.threshold_Ff[i] == pytest.approx(th, abs=1e-10), m
    np.testing.assert_array_equal(gains.threshold_dFf, 0)


def test_spasticity_thresholds_are_minimum_of_trials(gains):
    # §3.2 per-trial thresholds (rows = segments 6/7/8 and 19/20/21)
    knee = [[0.122830, 0.141636, 0.097569], [0.076726, 0.100468, 0.066823], [0.113356, 0.132685, 0.089522]]
    ankle = [[0.029242, 0.032794], [0.045514, 0.051995], [0.042250, 0.047215]]
    np.testing.assert_allclose(gains.threshold_Ff_trials, np.hstack([knee, ankle]), atol=1e-6)
    np.testing.assert_array_equal(gains.threshold_Ff, gains.threshold_Ff_trials.min(axis=0))
    assert not np.allclose(gains.threshold_Ff, gains.threshold_Ff_trials.mean(axis=0))
    np.testing.assert_allclose(gains.baseline[0], [0.020656, 0.018734, 0.002714, 0.006988, 0.005342], atol=1e-6)


def test_spastic_muscle_names_match_their_parameters(gains, mt):
    # The estimation stored the MT parameters of its muscles; they must be the right-leg
    # personalized parameters of the muscles we named (independent check of the naming).
    p = mt["personalized"]
    for j, m in enumerate(gains.muscles):
        np.testing.assert_allclose(gains.mt_parameters[:, j], p.as_matrix()[:, p.index(m + "_r")], rtol=1e-12)


def test_spasticity_bilateral_order(gains):
    names, g, gd, th = gains.bilateral()
    assert names[:3] == ("bi_fem_lh_l", "semimem_l", "semiten_l") and names[5] == "bi_fem_lh_r"
    assert len(names) == 10
    np.testing.assert_array_equal(g[:5], g[5:])
    np.testing.assert_array_equal(th, np.tile(gains.threshold_Ff, 2))


def test_spasticity_missing_folder(tmp_path):
    with pytest.raises(DataError, match="expected one output_knee_forceModel"):
        load_spasticity_gains(tmp_path)
    with pytest.raises(DataError, match="folder not found"):
        load_spasticity_gains(tmp_path / "nope")
