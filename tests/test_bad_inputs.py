"""Bad input on the command line: each ends in one error line naming the file and field, exit code 2."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from predgait.cli import main
from predgait.study.spec import load_study

BASE = Path(__file__).resolve().parents[1] / "configs" / "gait2d_predictive.toml"

BODY = """<Body name="{n}"><mass>1</mass><mass_center>0 -0.1 0</mass_center>
<inertia>0.1 0.2 0.3 0 0 0</inertia></Body>"""
PIN = """<PinJoint name="{j}"><socket_parent_frame>{p}_offset</socket_parent_frame>
<socket_child_frame>{c}_offset</socket_child_frame>
<coordinates><Coordinate name="{q}"><default_value>0</default_value><range>-1 1</range></Coordinate></coordinates>
<frames><PhysicalOffsetFrame name="{p}_offset"><socket_parent>{pp}</socket_parent><translation>0 0.5 0</translation>
<orientation>0 0 0</orientation></PhysicalOffsetFrame>
<PhysicalOffsetFrame name="{c}_offset"><socket_parent>/bodyset/{c}</socket_parent><translation>0 0 0</translation>
<orientation>0 0 0</orientation></PhysicalOffsetFrame></frames></PinJoint>"""
MUSCLE = """<Thelen2003Muscle name="{n}"><max_isometric_force>100</max_isometric_force>
<optimal_fiber_length>0.1</optimal_fiber_length><tendon_slack_length>0.2</tendon_slack_length>
<GeometryPath><PathPointSet><objects>
<PathPoint name="{n}_1"><socket_parent_frame>/ground</socket_parent_frame><location>0 0 0</location></PathPoint>
<PathPoint name="{n}_2"><socket_parent_frame>/bodyset/b1</socket_parent_frame><location>0 0.1 0</location></PathPoint>
</objects></PathPointSet></GeometryPath></Thelen2003Muscle>"""


def _pin(j, p, c, q=None):
    return PIN.format(j=j, p=p, c=c, q=q or f"{j}_q", pp="/ground" if p == "ground" else f"/bodyset/{p}")


def _osim(bodies: str, joints: str, forces: str = "") -> str:
    """An OpenSim 4 document with these BodySet, JointSet and ForceSet objects."""
    return ('<?xml version="1.0"?><OpenSimDocument Version="40000"><Model name="t"><Ground name="ground"/>'
            f'<BodySet><objects>{bodies}</objects></BodySet><JointSet><objects>{joints}</objects></JointSet>'
            f'<ForceSet><objects>{forces}</objects></ForceSet></Model></OpenSimDocument>')


def _write(tmp_path: Path, text: str, name: str = "m.osim") -> Path:
    f = tmp_path / name
    f.write_text(text)
    return f


def _error_line(capsys, argv: list[str]) -> str:
    """Run the CLI on ``argv``; assert exit code 2 and one stderr line without a traceback; return it."""
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "Traceback" not in err and err.count("\n") == 1, err
    return err


def _summary(folder: Path, summary) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "summary.json").write_text(summary if isinstance(summary, str) else json.dumps(summary))
    return folder


# ---------------------------------------------------------------------- check-model
def test_check_model_json_into_a_directory_is_refused_before_the_work(gait2d_model_path, tmp_path, capsys):
    target = tmp_path / "reports"
    target.mkdir()
    rc = main(["check-model", str(gait2d_model_path), "--json", str(target)])
    out, err = capsys.readouterr()
    assert rc == 2 and "Traceback" not in err and err.count("\n") == 1, err
    assert str(target) in err and "--json" in err and "is a directory" in err
    assert out == ""   # refused before the model is read and summarized


def test_check_model_json_below_a_file_is_refused(gait2d_model_path, tmp_path, capsys):
    blocker = tmp_path / "file.txt"
    blocker.write_text("x")
    err = _error_line(capsys, ["check-model", str(gait2d_model_path), "--json", str(blocker / "r.json")])
    assert str(blocker / "r.json") in err and "--json" in err and "is a file" in err


def test_check_model_on_a_directory_says_so(tmp_path, capsys):
    err = _error_line(capsys, ["check-model", str(tmp_path)])
    assert str(tmp_path) in err and "is a directory, not an .osim file" in err and "not found" not in err


def test_duplicate_muscle_of_the_planar_model_is_named(gait2d_model_path, tmp_path, capsys):
    text = gait2d_model_path.read_text()
    tag = '<Millard2012EquilibriumMuscle name="bifemsh_r">'
    assert text.count(tag) == 1
    f = _write(tmp_path, text.replace(tag, '<Millard2012EquilibriumMuscle name="hamstrings_r">'))
    err = _error_line(capsys, ["check-model", str(f)])
    assert str(f) in err and "'hamstrings_r'" in err and "muscle defined 2 times" in err


def test_several_duplicate_muscles_are_all_named(tmp_path, capsys):
    forces = "".join(MUSCLE.format(n=n) for n in ("m1", "m2", "m1", "m2", "m3"))
    f = _write(tmp_path, _osim(BODY.format(n="b1"), _pin("j1", "ground", "b1"), forces))
    err = _error_line(capsys, ["check-model", str(f)])
    assert "Thelen2003Muscle 'm1'" in err and "also repeated: m2" in err and "m3" not in err


@pytest.mark.parametrize("bodies, joints, named", [
    ("b1 b2", [("j1", "ground", "b1", "q1"), ("j1", "b1", "b2", "q2")], "PinJoint 'j1': joint defined twice"),
    ("b1 b1", [("j1", "ground", "b1", "q1")], "Body 'b1': body defined twice"),
    ("b1 ground", [("j1", "ground", "b1", "q1")], "Body 'ground': body defined twice"),
    ("b1 b2", [("j1", "ground", "b1", "q"), ("j2", "b1", "b2", "q")], "PinJoint 'j2': coordinate 'q' defined twice"),
])
def test_duplicate_joint_body_or_coordinate_is_named(tmp_path, capsys, bodies, joints, named):
    f = _write(tmp_path, _osim("".join(BODY.format(n=b) for b in bodies.split()),
                               "".join(_pin(*j) for j in joints)))
    err = _error_line(capsys, ["check-model", str(f)])
    assert str(f) in err and named in err


def test_coordinate_repeated_inside_one_joint_is_named(tmp_path, capsys):
    joint = _pin("j1", "ground", "b1", "q")
    coord = '<Coordinate name="q"><default_value>0</default_value><range>-1 1</range></Coordinate>'
    f = _write(tmp_path, _osim(BODY.format(n="b1"), joint.replace(coord, coord + coord)))
    err = _error_line(capsys, ["check-model", str(f)])
    assert str(f) in err and "PinJoint 'j1': coordinate 'q' defined twice" in err


# ---------------------------------------------------------------------- study
def _study(tmp_path: Path, body: str = "") -> Path:
    p = tmp_path / "study.toml"
    p.write_text(f'scenario = "{BASE}"\n' + body)
    return p


def test_study_out_that_is_a_file_is_refused(tmp_path, capsys):
    out = tmp_path / "out.txt"
    out.write_text("not a folder")
    err = _error_line(capsys, ["study", str(_study(tmp_path)), "--out", str(out), "--quiet"])
    assert str(out) in err and "--out" in err and "is a file" in err
    assert out.read_text() == "not a folder"


def test_study_empty_grid_without_runs_is_refused(tmp_path, capsys):
    study = _study(tmp_path, "[grid]\n")
    err = _error_line(capsys, ["study", str(study), "--out", str(tmp_path / "o"), "--quiet"])
    assert str(study) in err and "field 'grid'" in err and "nothing to run" in err
    assert not (tmp_path / "o").exists()


def test_study_without_grid_or_runs_runs_the_base_scenario(tmp_path):
    s = load_study(_study(tmp_path))
    assert [(r.name, r.scenario_file, r.overrides) for r in s.runs] == [(BASE.stem, BASE, ())]
    assert [r.name for r in load_study(_study(tmp_path, '[grid]\n[[run]]\nname = "a"\n')).runs] == ["a"]


# ---------------------------------------------------------------------- compare
@pytest.mark.parametrize("text, fragment", [
    ('{"success": true, "cot_j_per_kg_m": 3.', "not a valid summary"),
    ("[1, 2]", "expected a JSON object, got list"),
    ('"done"', "expected a JSON object, got str"),
    ('{"cot_j_per_kg_m": "3.2"}', "[cot_j_per_kg_m]: expected a number, got '3.2'"),
    ('{"success": "yes"}', "[success]: expected true or false"),
    ('{"knee_rmse_deg": [4.0, 5.0]}', "[knee_rmse_deg]: expected an object"),
    ('{"knee_rmse_deg": {"right": null, "left": "x"}}', "[knee_rmse_deg.left]: expected a number"),
    ('{"scenario": "walk"}', "[scenario]: expected an object"),
])
def test_compare_bad_summary_names_the_file(tmp_path, capsys, text, fragment):
    good = _summary(tmp_path / "good", {"success": True})
    bad = _summary(tmp_path / "bad", text)
    err = _error_line(capsys, ["compare", str(good), str(bad)])
    assert str(bad / "summary.json") in err and fragment in err


def test_compare_shows_non_finite_numbers_as_dashes(tmp_path, capsys):
    s = {"success": False, "cot_j_per_kg_m": float("nan"), "stride_length_m": float("inf"),
         "gait_cycle_s": 1.05, "knee_rmse_deg": {"right": float("-inf"), "left": 4.25}}
    folder = _summary(tmp_path / "r", s)
    assert "NaN" in (folder / "summary.json").read_text()
    assert main(["compare", str(folder)]) == 0
    row = capsys.readouterr().out.splitlines()[-1]
    assert row == "| r | no | – | – | 1.050 | – | 4.2 | – | – |", row
    assert "nan" not in row.lower() and "inf" not in row.lower()


def test_compare_figures_on_a_truncated_trajectory_names_the_file(tmp_path, capsys):
    import xarray as xr

    folder = _summary(tmp_path / "r", {"success": True})
    nc = folder / "trajectories.nc"
    xr.Dataset({"q": (("time", "coordinate"), np.zeros((4, 2)))},
               coords={"time": np.arange(4.0), "coordinate": ["a", "b"]}).to_netcdf(nc, engine="h5netcdf")
    nc.write_bytes(nc.read_bytes()[:300])
    rc = main(["compare", str(folder), "--figures", str(tmp_path / "fig")])
    err = capsys.readouterr().err
    assert rc == 2 and "Traceback" not in err and err.count("\n") == 1, err
    assert str(nc) in err and "truncated or corrupt" in err


@pytest.mark.parametrize("mass, inertia, named", [
    ("1", "1 1 -0.5 0 0 0", "inertia is not positive semi-definite"),
    ("1", "0.1 0.1 0.5 0 0 0", "inertia breaks the triangle inequality"),
    ("1", "1 1 1 2 0 0", "inertia is not positive semi-definite"),
    ("0", "0 0 0 0 0 0", "total mass is zero"),
])
def test_physically_impossible_bodies_are_refused(tmp_path, capsys, mass, inertia, named):
    body = f'<Body name="b1"><mass>{mass}</mass><mass_center>0 0 0</mass_center><inertia>{inertia}</inertia></Body>'
    f = _write(tmp_path, _osim(body, _pin("j1", "ground", "b1")))
    err = _error_line(capsys, ["check-model", str(f)])
    assert str(f) in err and named in err and ("b1" in err or "mass" in named)


@pytest.mark.parametrize("head", [
    '<!DOCTYPE m [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;">]>',
    '<!DOCTYPE m [<!ENTITY x SYSTEM "file:///etc/passwd">]>',
])
def test_entity_declarations_are_never_expanded(tmp_path, capsys, head):
    body = BODY.format(n="b1")
    f = _write(tmp_path, _osim(body, _pin("j1", "ground", "b1")).replace('<?xml version="1.0"?>',
                                                                        '<?xml version="1.0"?>' + head))
    err = _error_line(capsys, ["check-model", str(f)])
    assert str(f) in err and "DOCTYPE or entities" in err


@pytest.mark.parametrize("value, named", [("inf", "infinite value in column 'pelvis_tx'"),
                                          ("nan", "NaN in column 'pelvis_tx'")])
def test_a_non_finite_guess_file_is_named(tmp_path, capsys, value, named):
    """The planar demo's data guess (a coordinates .mot) with a non-finite value."""
    from predgait import paths

    src = (paths.opensim_models_root() / "Pipelines" / "Gait10dof18musc" / "OutputReference" / "CMC" / "ResultsCMC"
           / "walk_subject_Kinematics_q.sto")
    lines = src.read_text().splitlines()
    head = next(i for i, l in enumerate(lines) if l.split() and l.split()[0] == "time")
    cols = lines[head].split()
    row = lines[head + 5].split()
    row[cols.index("pelvis_tx")] = value
    lines[head + 5] = "\t".join(row)
    lines[head] = "\t".join(cols)
    bad = _write(tmp_path, "\n".join(lines) + "\n", "walk.sto")
    cfg = Path(__file__).resolve().parents[1] / "configs" / "gait2d_predictive.toml"
    err = _error_line(capsys, ["simulate", str(cfg), "--out", str(tmp_path / "o"), "--set", f'guess.file="{bad}"',
                               "--set", 'guess.kinds=["data"]', "--set", "mesh_intervals=10"])
    assert "walk.sto" in err and named in err


def test_the_written_scenario_is_valid_toml_whatever_the_description(tmp_path):
    """A description over several lines, with quotes and backslashes, survives scenario.toml."""
    import tomllib

    from predgait.scenario import load_scenario, scenario_from_dict

    cfg = Path(__file__).resolve().parents[1] / "configs" / "cp_child_personalized.toml"
    text = cfg.read_text().replace('description = "Case 1:', 'description = """Two\nlines, a "quote" and \\\\ a backslash.\nCase 1:', 1)
    text = text.replace('guesses TD and CP."', 'guesses TD and CP."""', 1)
    f = _write(tmp_path, text, "multi.toml")
    sc = load_scenario(f)
    assert "\n" in sc.description
    back = scenario_from_dict(tomllib.loads(sc.to_toml()))
    assert back.description == sc.description and back.to_dict() == sc.to_dict()


@pytest.mark.parametrize("line, wrong, field, fragment", [
    ('soleus = "SOL"', 'soleus = "SOLX"', "analysis.lab.emg.soleus", "no EMG channel RSOLX"),
    ('soleus = "SOL"', 'solius = "SOL"', "analysis.lab.emg.solius", "no muscles solius_r and solius_l"),
    ('knee_flex = "knee flexion"', 'knee_flexion = "knee"', "analysis.lab.joints.knee_flexion",
     "no coordinates knee_flexion_r"),
])
def test_lab_names_the_model_or_data_lack_are_named(tmp_path, line, wrong, field, fragment):
    from predgait.errors import ConfigError
    from predgait.scenario import load_scenario
    from predgait.study.prepare import osim_report

    child = Path(__file__).resolve().parents[1] / "configs" / "cp_child_personalized.toml"
    assert line in child.read_text()
    text = child.read_text().replace(line, wrong, 1)
    cfg = tmp_path / "lab.toml"
    cfg.write_text(text)
    with pytest.raises(ConfigError) as e:
        osim_report(load_scenario(cfg, ["mesh_intervals=6"]))
    assert e.value.field == field and fragment in str(e.value) and str(cfg) in str(e.value)


def test_the_child_lab_names_hold():
    from predgait.scenario import load_scenario
    from predgait.study.prepare import osim_report

    cfg = Path(__file__).resolve().parents[1] / "configs" / "cp_child_personalized.toml"
    spec = osim_report(load_scenario(cfg, ["mesh_intervals=6"]))
    assert spec.muscles == ("rectus_fem", "vas_lat", "bi_fem_lh", "semiten", "tib_ant", "gas_med", "soleus", "glut_med2")
    assert [j for j, _ in spec.joints][:4] == ["hip_flex", "hip_add", "hip_rot", "knee_flex"]
