"""predgait.data.motion and predgait.data.grf on real storage files and crafted bad ones."""
import os
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from predgait import paths
from predgait.data.grf import grf_labels, write_external_loads, write_grf_motion
from predgait.data.motion import Motion, read_motion, write_kinematics, write_motion
from predgait.data.names import DOF_NAMES, TRANSLATION_DOFS
from predgait.errors import DataError

ROT = [n for n in DOF_NAMES if n not in TRANSLATION_DOFS]


@pytest.fixture(scope="module")
def cp_ik_path(cp_root):
    return cp_root / "OpenSimModel" / "subject1" / "IK" / "Gait" / "KS_Gait_average_r.mot"


@pytest.fixture(scope="module")
def g10_dir():
    return paths.opensim_models_root() / "Pipelines" / "Gait10dof18musc"


def test_read_simm_style_header(cp_ik_path):
    m = read_motion(cp_ik_path)
    assert m.values.shape == (100, 21)
    assert m.labels == DOF_NAMES
    assert m.in_degrees is None  # the file does not say
    assert m.time[0] == 0.0 and m.time[-1] == pytest.approx(1.025)
    tx = m.column("lower_torso_TX")
    assert tx[0] == 0.0 and tx[-1] == pytest.approx(1.0223, abs=1e-4)
    with pytest.raises(DataError, match="inDegrees"):
        m.to_radians(ROT)


def test_to_radians_converts_only_rotations(cp_ik_path):
    m = read_motion(cp_ik_path, in_degrees=True)
    r = m.to_radians(ROT)
    assert r.in_degrees is False
    np.testing.assert_allclose(r.column("knee_flex_r"), np.radians(m.column("knee_flex_r")))
    np.testing.assert_array_equal(r.column("lower_torso_TY"), m.column("lower_torso_TY"))
    back = r.to_degrees(ROT)
    np.testing.assert_allclose(back.values, m.values, rtol=1e-13, atol=1e-12)
    with pytest.raises(DataError, match="no column 'nope'"):
        m.column("nope")


def test_read_header_with_trailing_tabs(cp_root):
    m = read_motion(cp_root / "OpenSimModel" / "subject1" / "Polynomials" / "dummy_motion.mot")
    assert m.values.shape == (5000, 23)
    assert m.time[0] == pytest.approx(0.01) and m.time[-1] == pytest.approx(50.0)


def test_read_version1_files(g10_dir):
    grf = read_motion(g10_dir / "ExperimentalData" / "subject01_walk_grf.mot")
    assert grf.in_degrees is True and grf.values.shape == (1501, 18)
    assert grf.labels[0] == "ground_force_vx"
    # comment lines between the header keys and endheader
    q = read_motion(g10_dir / "OutputReference" / "CMC" / "ResultsCMC" / "walk_subject_Kinematics_q.sto")
    assert q.in_degrees is True and q.values.shape == (4416, 10)
    assert q.name == "Coordinates"


def _write(tmp_path, text, name="bad.mot"):
    p = tmp_path / name
    p.write_text(text)
    return p


GOOD = "x\nversion=1\nnRows=2\nnColumns=3\ninDegrees=yes\nendheader\ntime\ta\tb\n0\t1\t2\n0.1\t3\t4\n"


def test_the_label_line_counts_the_columns_as_in_opensim(tmp_path):
    """A stale nColumns in the header is read past, as OpenSim's STOFileAdapter does; every row must
    still have one value per label."""
    m = read_motion(_write(tmp_path, GOOD.replace("nColumns=3", "nColumns=4")))
    assert m.labels == ("a", "b") and m.values.shape == (2, 2)
    with pytest.raises(DataError, match="2 values"):
        read_motion(_write(tmp_path, GOOD.replace("nColumns=3", "nColumns=4").replace("0.1\t3\t4", "0.1\t3")))


@pytest.mark.parametrize("text, field, msg", [
    (GOOD.replace("endheader\n", ""), "endheader", "endheader"),
    (GOOD.replace("nRows=2", "nRows=3"), "nRows", "3 rows"),
    (GOOD.replace("0.1\t3\t4", "0.1\t3"), "line 9", "2 values"),
    (GOOD.replace("0.1\t3\t4", "0.1\tnan\t4"), "line 9", "NaN in column 'a'"),
    (GOOD.replace("0.1\t3\t4", "0.1\t3\tx4"), "line 9", "non-numeric"),
    (GOOD.replace("time\ta", "t\ta"), "line 7", "time"),
    (GOOD.replace("inDegrees=yes", "inDegrees=maybe"), "indegrees", "bad header value"),
    (GOOD.replace("0.1\t3", "0\t3"), "line 9", "strictly increasing"),
])
def test_bad_files_name_file_and_field(tmp_path, text, field, msg):
    p = _write(tmp_path, text)
    with pytest.raises(DataError, match=msg) as ei:
        read_motion(p)
    assert ei.value.file == str(p)
    assert ei.value.field == field


def test_good_crafted_file_and_missing(tmp_path):
    m = read_motion(_write(tmp_path, GOOD))
    np.testing.assert_array_equal(m.values, [[1, 2], [3, 4]])
    assert read_motion(_write(tmp_path, GOOD.replace("0.1\t3\t4", "0.1\tnan\t4")), allow_nan=True).values.shape == (2, 2)
    with pytest.raises(DataError, match="not found") as ei:
        read_motion(tmp_path / "missing.mot")
    assert "missing.mot" in str(ei.value)


def test_motion_validates_shape():
    with pytest.raises(DataError, match="shape"):
        Motion(time=np.arange(3.0), labels=("a", "b"), values=np.zeros((3, 3)))
    with pytest.raises(DataError, match="duplicate"):
        Motion(time=np.arange(3.0), labels=("a", "a"), values=np.zeros((3, 2)))


def test_write_round_trip_kinematics_in_degrees(tmp_path, cp_ik_path):
    rad = read_motion(cp_ik_path, in_degrees=True).to_radians(ROT)
    out = write_motion(tmp_path / "ik.mot", rad.to_degrees(ROT))
    lines = out.read_text().splitlines()
    assert lines[1:6] == ["version=1", "nRows=100", "nColumns=22", "inDegrees=yes", "endheader"]
    back = read_motion(out)
    assert back.in_degrees is True and back.labels == DOF_NAMES
    np.testing.assert_allclose(back.to_radians(ROT).values, rad.values, atol=1e-8)
    np.testing.assert_allclose(back.time, rad.time, atol=1e-8)
    assert [f for f in os.listdir(tmp_path) if f != "ik.mot"] == []


def test_write_refuses_unknown_units_and_nan(tmp_path):
    m = Motion(time=[0.0, 1.0], labels=("a",), values=[[1.0], [2.0]])
    with pytest.raises(DataError, match="unknown angle units"):
        write_motion(tmp_path / "x.mot", m)
    m = Motion(time=[0.0, 1.0], labels=("a",), values=[[1.0], [np.nan]], in_degrees=False)
    with pytest.raises(DataError, match="non-finite"):
        write_motion(tmp_path / "x.mot", m)
    assert not (tmp_path / "x.mot").exists()


def test_atomic_write_keeps_old_file_on_failure(tmp_path, monkeypatch):
    target = tmp_path / "k.mot"
    target.write_text("old")
    m = Motion(time=[0.0, 1.0], labels=("a",), values=[[1.0], [2.0]], in_degrees=True)

    def boom(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError):
        write_motion(target, m)
    assert target.read_text() == "old"
    assert os.listdir(tmp_path) == ["k.mot"]


def test_grf_motion_and_external_loads(tmp_path, g10_dir):
    t = np.linspace(0, 1, 11)
    f_r = np.column_stack([np.sin(t), 300 + 10 * t, np.cos(t)])
    p_r = np.column_stack([t, np.zeros_like(t), 0.1 + 0 * t])
    tq_l = np.column_stack([0 * t, 2 * t, 0 * t])
    mot = write_grf_motion(tmp_path / "grf.mot", t, {"r": f_r, "l": -f_r}, {"r": p_r, "l": -p_r}, {"l": tq_l})
    back = read_motion(mot)
    assert back.labels == grf_labels("r") + grf_labels("l")
    assert back.labels[:3] == ("ground_force_r_vx", "ground_force_r_vy", "ground_force_r_vz")
    assert back.labels[6:9] == ("ground_torque_r_x", "ground_torque_r_y", "ground_torque_r_z")
    np.testing.assert_allclose(back.columns(grf_labels("r")[:3]), f_r, atol=1e-8)
    np.testing.assert_allclose(back.columns(grf_labels("l")[3:6]), -p_r, atol=1e-8)
    np.testing.assert_allclose(back.columns(grf_labels("l")[6:]), tq_l, atol=1e-8)
    assert np.all(back.columns(grf_labels("r")[6:]) == 0)

    xml = write_external_loads(tmp_path / "loads.xml", mot, {"r": "foot_r", "l": "foot_l"})
    root = ET.parse(xml).getroot()
    assert root.tag == "OpenSimDocument"
    loads = root.find("ExternalLoads")
    assert loads.findtext("datafile") == "grf.mot"
    forces = loads.findall("objects/ExternalForce")
    assert [f.get("name") for f in forces] == ["right", "left"]
    # the same element vocabulary as OpenSim's own example file
    example = ET.parse(g10_dir / "ExperimentalData" / "subject01_walk_grf.xml").getroot()
    ex_tags = {c.tag for c in example.find("ExternalLoads/objects/ExternalForce")}
    for f in forces:
        assert {c.tag for c in f} <= ex_tags
        assert f.findtext("applied_to_body") in ("foot_r", "foot_l")
        for tag in ("force_identifier", "point_identifier", "torque_identifier"):
            ident = f.findtext(tag)
            for ax in "xyz":
                assert ident + ax in back.labels, (tag, ident)


def test_grf_motion_rejects_bad_shapes(tmp_path):
    t = np.linspace(0, 1, 5)
    with pytest.raises(DataError, match="shape"):
        write_grf_motion(tmp_path / "g.mot", t, {"r": np.zeros((5, 2))}, {"r": np.zeros((5, 3))})
    with pytest.raises(DataError, match="sides differ"):
        write_grf_motion(tmp_path / "g.mot", t, {"r": np.zeros((5, 3))}, {"l": np.zeros((5, 3))})
    assert not (tmp_path / "g.mot").exists()


def test_write_kinematics_from_radians(tmp_path):
    t = np.linspace(0, 1, 6)
    q = np.column_stack([0.1 * t, 0.9 + 0 * t, -0.5 * t])
    out = write_kinematics(tmp_path / "IK.mot", t, q, ("hip_flex_r", "lower_torso_TY", "knee_flex_r"),
                           extra={"soleus_r": 0.2 + 0 * t})
    back = read_motion(out)
    assert back.in_degrees is True
    assert back.labels == ("hip_flex_r", "lower_torso_TY", "knee_flex_r", "soleus_r")
    np.testing.assert_allclose(back.column("hip_flex_r"), np.degrees(0.1 * t), atol=1e-8)
    np.testing.assert_allclose(back.column("lower_torso_TY"), 0.9, atol=1e-12)
    np.testing.assert_allclose(back.column("soleus_r"), 0.2, atol=1e-12)
