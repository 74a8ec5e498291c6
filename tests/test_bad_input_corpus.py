"""A counted corpus of bad inputs: each case is one ``predgait`` command on one broken input, run
in-process, and each must end in exit code 2 with a single stderr line, no traceback, naming the
file and the field at fault and the reason. ``pytest --collect-only -q`` on this file counts them.

Classes: ``.osim`` models, scenario TOML, ``--set`` overrides, data files (coordinates, .mat,
JSON), solver states, result folders, study files, write targets outside ``--out``. No case
builds an NLP larger than the child's at N = 4.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from predgait.cli import main

ROOT = Path(__file__).resolve().parents[1]
GAIT2D = ROOT / "configs" / "gait2d_predictive.toml"
CHILD = ROOT / "configs" / "cp_child_personalized.toml"
SMALL = ("mesh_intervals=4", "solver.guess_workers=1")   # the child's problem at N = 4, one process


@dataclass
class Bad:
    """One command on a broken input and what its error line must name."""

    argv: list
    file: object      # the file (or folder) at fault
    field: str        # the field, element, column or line at fault
    says: str         # the reason


CASES: list = []


def case(kind: str, name: str):
    """Register the decorated builder ``fn(tmp_path) -> Bad`` as case ``kind-name``."""
    def register(fn):
        CASES.append(pytest.param(fn, id=f"{kind}-{name}"))
        return fn
    return register


def _write(path: Path, text) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    return path


def _simulate(cfg, tmp: Path, *sets: str, extra=()) -> list:
    argv = ["simulate", str(cfg), "--out", str(tmp / "out"), "--quiet", *extra]
    for s in sets:
        argv += ["--set", s]
    return argv


def _edited(tmp: Path, base: Path, old: str, new: str, name: str = "scenario.toml") -> Path:
    text = base.read_text(encoding="utf-8")
    assert old in text, old
    return _write(tmp / name, text.replace(old, new, 1))


# ====================================================================== .osim models
from test_bad_inputs import MUSCLE, PIN, _pin  # noqa: E402 -- the minimal models of the bad-input tests

BODY = ('<Body name="{n}"><mass>1</mass><mass_center>0 -0.1 0</mass_center>'
        '<inertia>0.1 0.2 0.3 0 0 0</inertia></Body>')   # on one line: the malformed-XML case names its line



def _osim(bodies: str = BODY.format(n="b1"), joints: str = _pin("j1", "ground", "b1"), forces: str = "") -> str:
    return ('<?xml version="1.0"?><OpenSimDocument Version="40000"><Model name="t"><Ground name="ground"/>'
            f'<BodySet><objects>{bodies}</objects></BodySet><JointSet><objects>{joints}</objects></JointSet>'
            f'<ForceSet><objects>{forces}</objects></ForceSet></Model></OpenSimDocument>')


def _model_case(text, field: str, says: str):
    def build(tmp: Path) -> Bad:
        f = _write(tmp / "model.osim", text)
        return Bad(["check-model", str(f)], f, field, says)
    return build


_B1, _J1 = BODY.format(n="b1"), _pin("j1", "ground", "b1")
OSIM = {
    "malformed-xml": (_osim()[:-40], "line 7", "malformed XML"),
    "binary-garbage": (b"\x00\x01\x02 not xml", "line 1", "malformed XML"),
    "empty-file": ("", "line 1", "malformed XML"),
    "not-utf8": (_osim().encode().replace(b'name="t"', b'name="\xff"'), "line 1", "malformed XML"),
    "entity-expansion": (_osim().replace('<?xml version="1.0"?>', '<?xml version="1.0"?><!DOCTYPE m [<!ENTITY a '
                                         '"aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;">]>'),
                         "DOCTYPE", "entities"),
    "external-entity": (_osim().replace('<?xml version="1.0"?>', '<?xml version="1.0"?><!DOCTYPE m [<!ENTITY x '
                                        'SYSTEM "file:///etc/passwd">]>'), "DOCTYPE", "entities"),
    "wrong-root": ("<Model/>", "<Model>", "expected <OpenSimDocument>"),
    "no-model": ('<OpenSimDocument Version="40000"/>', "<Model>", "no <Model> element"),
    "version-not-integer": ('<OpenSimDocument Version="4.0"><Model/></OpenSimDocument>', "Version",
                            "is not an integer"),
    "missing-child-body": (_osim(_B1, _pin("j1", "ground", "nobody")), "PinJoint 'j1'", "unknown frame 'nobody'"),
    "body-without-joint": (_osim(_B1 + BODY.format(n="b2")), "Body 'b2'", "bodies without a joint"),
    "mass-not-a-number": (_osim(_B1.replace("<mass>1<", "<mass>heavy<")), "Body 'b1'", "<mass> is not a list"),
    "mass-nan": (_osim(_B1.replace("<mass>1<", "<mass>nan<")), "Body 'b1'", "non-finite"),
    "mass-missing": (_osim(_B1.replace("<mass>1</mass>", "")), "Body 'b1'", "missing required field <mass>"),
    "mass-negative": (_osim(_B1.replace("<mass>1<", "<mass>-1<")), "Body 'b1'", "mass"),
    "inertia-not-psd": (_osim(_B1.replace("0.1 0.2 0.3 0 0 0", "1 1 -0.5 0 0 0")), "b1", "not positive semi-definite"),
    "inertia-triangle": (_osim(_B1.replace("0.1 0.2 0.3 0 0 0", "0.1 0.1 0.5 0 0 0")), "b1", "triangle inequality"),
    "inertia-too-short": (_osim(_B1.replace("0.1 0.2 0.3 0 0 0", "1 2")), "Body 'b1'", "must hold 6 numbers"),
    "duplicate-body": (_osim(_B1 + _B1), "Body 'b1'", "body defined twice"),
    "duplicate-joint": (_osim(_B1 + BODY.format(n="b2"), _J1 + _pin("j1", "b1", "b2", "q2")), "PinJoint 'j1'",
                        "joint defined twice"),
    "duplicate-coordinate": (_osim(_B1 + BODY.format(n="b2"), _pin("j1", "ground", "b1", "q") + _pin("j2", "b1", "b2", "q")),
                             "PinJoint 'j2'", "coordinate 'q' defined twice"),
    "duplicate-muscle": (_osim(forces=MUSCLE.format(n="m1") * 2), "Thelen2003Muscle 'm1'", "muscle defined 2 times"),
    "unknown-joint-type": (_osim(joints=_J1.replace("PinJoint", "FancyJoint")), "FancyJoint 'j1'",
                           "unsupported joint type"),
    "range-reversed": (_osim(joints=_J1.replace("<range>-1 1<", "<range>1 -1<")), "Coordinate 'j1_q'",
                       "exceeds maximum"),
    "closed-loop": (_osim(_B1, _J1 + _pin("j2", "ground", "b1")), "PinJoint 'j2'", "closed loops are not supported"),
    "joint-cycle": (_osim(_B1 + BODY.format(n="b2"), _pin("j1", "b2", "b1") + _pin("j2", "b1", "b2")),
                    "PinJoint 'j1'", "tree rooted at ground"),
    "muscle-negative-force": (_osim(forces=MUSCLE.format(n="m1").replace(">100<", ">-100<")),
                              "Thelen2003Muscle 'm1'", "max_isometric_force must be positive"),
    "muscle-one-path-point": (_osim(forces=MUSCLE.format(n="m1").split('<PathPoint name="m1_2">')[0]
                                    + "</objects></PathPointSet></GeometryPath></Thelen2003Muscle>"),
                              "Thelen2003Muscle 'm1'", "at least 2"),
    "path-point-on-unknown-body": (_osim(forces=MUSCLE.format(n="m1").replace("/bodyset/b1", "/bodyset/zz")),
                                   "PathPoint 'm1_2'", "unknown body or frame 'zz'"),
    "frame-translation-nan": (_osim(joints=_J1.replace("<translation>0 0.5 0<", "<translation>0 nan 0<")),
                              "PhysicalOffsetFrame 'ground_offset'", "non-finite"),
}
for _name, (_text, _field, _says) in OSIM.items():
    case("osim", _name)(_model_case(_text, _field, _says))


@case("osim", "a-folder-given-as-model")
def _(tmp):
    return Bad(["check-model", str(tmp)], tmp, str(tmp), "is a directory, not an .osim file")


@case("osim", "missing-file")
def _(tmp):
    return Bad(["check-model", str(tmp / "nowhere.osim")], tmp / "nowhere.osim", "nowhere.osim", "file not found")


# ====================================================================== scenario TOML
def _scenario_case(base: Path, old: str, new: str, field: str, says: str):
    def build(tmp: Path) -> Bad:
        f = _edited(tmp, base, old, new)
        return Bad(_simulate(f, tmp), f, field, says)
    return build


SCENARIOS = {
    "syntax-error": (GAIT2D, "[solver]", "[solver", "(syntax)", "not valid TOML"),
    "unknown-top-key": (GAIT2D, "[model]", "colour = 3\n[model]", "colour", "unknown key"),
    "unknown-table-key": (CHILD, 'kind = "osim"\n', 'kind = "osim"\nfriction = "smooth"\n', "model.friction",
                          "Extra inputs are not permitted"),
    "wrong-type": (CHILD, "mesh_intervals = 150", 'mesh_intervals = "ten"', "problem.mesh_intervals",
                   "valid integer"),
    "out-of-range": (CHILD, "speed = 1.0", "speed = -1.0", "problem.speed", "greater than 0"),
    "bad-name": (CHILD, 'name = "cp_child_personalized"', 'name = 3', "'name'", "non-empty string"),
    "data-root-not-a-folder": (CHILD, 'name = "cp_child_personalized"', 'data_root = "no/such/folder"\nname = "x"',
                               "data_root", "is not a folder"),
    "muscle-parameters-missing": (CHILD, 'parameters = "personalized"', 'parameters = "x.mat"',
                                  "model.muscles.parameters", "is not a file"),
    "no-guesses": (CHILD, 'kinds = ["td", "cp"]', "kinds = []", "guess.kinds", "at least 1 item"),
    "unknown-guess": (CHILD, 'kinds = ["td", "cp"]', 'kinds = ["td", "xx"]', "guess.kinds[1]",
                      "a label of guess.trajectories"),
    "repeated-guess": (CHILD, 'kinds = ["td", "cp"]', 'kinds = ["td", "td"]', "guess.kinds", "listed twice"),
    "previous-not-a-result": (CHILD, 'kinds = ["td", "cp"]', 'kinds = [{previous = "."}]', "guess.kinds[0].previous",
                              "not a result folder"),
    "lab-emg-channel": (CHILD, 'soleus = "SOL"', 'soleus = "SOLX"', "analysis.lab.emg.soleus", "no EMG channel RSOLX"),
    "solver-tol-negative": (GAIT2D, "tol = 1e-4", "tol = -1e-4", "solver.tol", "must be > 0"),
    "unknown-ipopt-option": (GAIT2D, "tol = 1e-4", "tol = 1e-4\nextra = {no_such_option = 1}",
                             "solver.extra.no_such_option", "No such IPOPT option"),
    "bad-ipopt-value": (GAIT2D, "tol = 1e-4", 'tol = 1e-4\nextra = {mu_strategy = "sideways"}',
                        "solver.extra.mu_strategy", "not a valid setting"),
    "heel-strike-threshold": (CHILD, "[analysis.lab]", "[analysis]\nright_heel_strike_threshold = -5\n[analysis.lab]",
                              "analysis.right_heel_strike_threshold", "greater than 0"),
    "gait2d-model-file-missing": (GAIT2D, 'file = "opensim-models/Models', 'file = "/no/such/dir/Models', "model.file",
                                  "is not a file"),
    "gait2d-sphere-radius": (GAIT2D, "radius = 0.035", "radius = -0.035", "model.contact.spheres[0].radius",
                             "Input should be greater than 0"),
    "gait2d-final-time-order": (GAIT2D, "final_time = [0.4, 0.8, 0.6]", "final_time = [0.8, 0.4, 0.6]",
                                "problem.final_time", "lower <= guess <= upper"),
    "gait2d-unknown-guess-kind": (GAIT2D, 'kinds = ["data"]', 'kinds = ["dream"]', "guess.kinds[0]",
                                  "Input should be 'data' or 'quasi_random'"),
    "gait2d-unknown-coordinate": (GAIT2D, "knee_angle = [-80, 5]", "knee_angle = [-80, 5]\nelbow = [0, 1]",
                                  "problem.bounds.q.elbow", "no coordinate"),
    "gait2d-bounds-reversed": (GAIT2D, "knee_angle = [-80, 5]", "knee_angle = [5, -80]", "problem.bounds.q.knee_angle",
                               "must be below upper bound"),
}
for _name, (_base, _old, _new, _field, _says) in SCENARIOS.items():
    case("scenario", _name)(_scenario_case(_base, _old, _new, _field, _says))


@case("scenario", "missing-file")
def _(tmp):
    return Bad(_simulate(tmp / "none.toml", tmp), tmp / "none.toml", "(file)", "scenario file not found")


@case("scenario", "not-utf8")
def _(tmp):
    f = _write(tmp / "s.toml", b'name = "caf\xe9"\n')
    return Bad(_simulate(f, tmp), f, "(file)", "not UTF-8")


# ====================================================================== --set overrides
def _set_case(base: Path, text: str, field: str, says: str):
    def build(tmp: Path) -> Bad:
        return Bad(_simulate(base, tmp, text), base, field, says)
    return build


SETS = {
    "no-equals-sign": (CHILD, "mesh_intervals", "'mesh_intervals'", "must read key=value"),
    "empty-key": (CHILD, "=3", "'=3'", "empty key"),
    "unknown-key": (CHILD, "mesh_intervalz=3", "mesh_intervalz", "unknown field to override"),
    "empty-key-part": (CHILD, "solver..tol=1", "solver..tol", "empty part"),
    "bad-value": (CHILD, "mesh_intervals=abc", "problem.mesh_intervals", "valid integer"),
    "remove-required": (CHILD, "guess.kinds=none", "guess.file", "needs a coordinates file"),
    "unknown-gait2d-key": (GAIT2D, "model.contact.stifness=1", "model.contact.stifness", "unknown field to override"),
    "table-into-ipopt-option": (GAIT2D, "solver.extra.tol.x=1", "solver.extra.tol", "expected a string or a finite number"),
    "unknown-ipopt-option": (GAIT2D, "solver.extra.speedup=2", "solver.extra.speedup", "No such IPOPT option"),
    "negative-workers": (CHILD, "solver.guess_workers=0", "solver.guess_workers", "must be an integer >= 1"),
}
for _name, _text, _field, _says in (
        ("synergies-over-muscles", "problem.synergies=50", "problem.synergies", "a leg has 43 muscles"),
        ("edit-of-no-muscle", "model.muscles.edits={gas_medx = {fmax = 0.5}}", "model.muscles.edits.gas_medx",
         "no such muscle")):
    SETS[_name] = (CHILD, _text, _field, _says)
for _name, (_base, _text, _field, _says) in SETS.items():
    case("set", _name)(_set_case(_base, _text, _field, _says))


@case("set", "unknown-profile")
def _(tmp):
    return Bad(_simulate(GAIT2D, tmp, extra=["--profile", "turbo"]), "--profile", "'turbo'", "unknown solver profile")


# ====================================================================== data files
def _sto_lines() -> list[str]:
    from predgait import paths

    src = (paths.opensim_models_root() / "Pipelines" / "Gait10dof18musc" / "OutputReference" / "CMC" / "ResultsCMC"
           / "walk_subject_Kinematics_q.sto")
    return src.read_text().splitlines()


def _sto_case(edit, field: str, says: str):
    """The planar demo's data guess (a coordinates .sto) broken by ``edit(lines, head)``."""
    def build(tmp: Path) -> Bad:
        lines = _sto_lines()
        head = next(i for i, ln in enumerate(lines) if ln.split() and ln.split()[0] == "time")
        f = _write(tmp / "walk.sto", "\n".join(edit(lines, head)) + "\n")
        return Bad(_simulate(GAIT2D, tmp, f'guess.file="{f}"', 'guess.kinds=["data"]', "mesh_intervals=4"),
                   f, field, says)
    return build


def _set_value(line: str, col: int, value: str) -> str:
    v = line.split()
    v[col] = value
    return "\t".join(v)


def _drop_column(lines, head, name="knee_angle_r"):
    j = lines[head].split().index(name)
    out = [ln.replace(f"nColumns={len(lines[head].split())}", f"nColumns={len(lines[head].split()) - 1}")
           for ln in lines[:head]]
    return out + ["\t".join(x for k, x in enumerate(ln.split()) if k != j) for ln in lines[head:]]


STO = {
    "header-only": (lambda ls, h: ls[:h + 1], "[data]", "no data rows"),
    "truncated-rows": (lambda ls, h: ls[:h + 4], "[nRows]", "file has 3"),
    "short-row": (lambda ls, h: ls[:h + 3] + [ls[h + 3].split()[0]] + ls[h + 4:], "line", "expected 11"),
    "nan-value": (lambda ls, h: ls[:h + 5] + [_set_value(ls[h + 5], 1, "nan")] + ls[h + 6:], "column",
                  "NaN"),
    "text-value": (lambda ls, h: ls[:h + 5] + [_set_value(ls[h + 5], 2, "abc")] + ls[h + 6:], "line",
                   "non-numeric value"),
    "time-backwards": (lambda ls, h: ls[:h + 3] + [ls[h + 1]] + ls[h + 4:], "line", "not strictly increasing"),
    "no-endheader": (lambda ls, h: [ln for ln in ls if ln.strip() != "endheader"], "[endheader]", "no 'endheader'"),
    "missing-column": (_drop_column, "[labels]", "no columns for ['knee_angle_r']"),
}
for _name, (_edit, _field, _says) in STO.items():
    case("data", f"coordinates-{_name}")(_sto_case(_edit, _field, _says))


def _mt_case(make, field: str, says: str):
    """``model.muscles.parameters`` an MTParameters .mat file made by ``make(path)``."""
    def build(tmp: Path) -> Bad:
        f = tmp / "MTParameters_x.mat"
        make(f)
        return Bad(_simulate(CHILD, tmp, f'model.muscles.parameters="{f}"'), f, field, says)
    return build


def _mt_real() -> Path:
    from predgait.data.subject import SubjectFiles

    return SubjectFiles.locate().mt_parameters("personalized")


def _savemat(path: Path, **arrays):
    import scipy.io as sio

    sio.savemat(str(path), arrays)


MATS = {
    "truncated": (lambda f: f.write_bytes(_mt_real().read_bytes()[:300]), "[MTParameters]",
                  "cannot read MATLAB file"),
    "not-a-mat-file": (lambda f: f.write_text("hello"), "[MTParameters]", "cannot read MATLAB file"),
    "variable-missing": (lambda f: _savemat(f, other=np.ones((5, 86))), "[MTParameters]", "not in file"),
    "wrong-shape": (lambda f: _savemat(f, MTParameters=np.ones((5, 10))), "[MTParameters]", "expected shape (5, 86)"),
    "nan": (lambda f: _savemat(f, MTParameters=np.where(np.arange(430).reshape(5, 86) == 7, np.nan, 1.0)),
            "[MTParameters]", "NaN at index (0, 7)"),
    "negative-force": (lambda f: _savemat(f, MTParameters=np.vstack([-np.ones((1, 86)), np.ones((3, 86)) * 0.1,
                                                                        np.zeros((1, 86))])),
                       "[MTParameters[FMo]]", "must be positive"),
}
for _name, (_make, _field, _says) in MATS.items():
    case("data", f"mt-parameters-{_name}")(_mt_case(_make, _field, _says))


def _gains_case(text: str, field: str, says: str):
    def build(tmp: Path) -> Bad:
        f = _write(tmp / "gains.json", text)
        return Bad(_simulate(CHILD, tmp, f'problem.spasticity.gains="{f}"'), f, field, says)
    return build


GAINS = {
    "truncated": ('{"muscles": {"bifemlh_r": {"force_gain"', "line 1", "not a gains file"),
    "no-table": ('{"gains": []}', "[muscles]", "expected a table"),
    "missing-muscle": ('{"muscles": {}}', "[muscles.", "no gains for"),
}
for _name, (_text, _field, _says) in GAINS.items():
    case("data", f"gains-{_name}")(_gains_case(_text, _field, _says))


def _trials_case(trials: dict, field: str, says: str):
    """``predgait estimate spasticity`` on a stretch-trials JSON of the knee."""
    def build(tmp: Path) -> Bad:
        f = _write(tmp / "knee.json", json.dumps(trials))
        cfg = _write(tmp / "estimate.toml", f'[spasticity]\njoints = ["knee"]\ntrials = {{knee = "{f}"}}\n')
        return Bad(["estimate", "spasticity", str(cfg), "--out", str(tmp / "out")], f, field, says)
    return build


_TRIAL = {"time": [0.01 * k for k in range(12)], "ftilde": [[0.1] * 12], "dftilde": [[0.0] * 12],
          "emg": [[0.0] * 12], "threshold": [0.1], "baseline": [0.0]}
TRIALS = {
    "other-joint": ({"joint": "ankle", "muscles": ["m"], "trials": [_TRIAL]}, "[joint]", "expected 'knee'"),
    "no-trials": ({"joint": "knee", "muscles": ["m"], "trials": []}, "[trials]", "non-empty list"),
    "missing-channel": ({"joint": "knee", "muscles": ["m"], "trials": [{k: v for k, v in _TRIAL.items() if k != "emg"}]},
                        "[trials[0].emg]", "missing"),
    "wrong-shape": ({"joint": "knee", "muscles": ["m"], "trials": [{**_TRIAL, "ftilde": [[0.1] * 11]}]},
                    "[trials[0].ftilde]", "expected shape"),
    "nan": ({"joint": "knee", "muscles": ["m"], "trials": [{**_TRIAL, "emg": [[0.0, float("nan")] + [0.0] * 10]}]},
            "[trials[0].emg]", "NaN"),
}
for _name, (_trials, _field, _says) in TRIALS.items():
    case("data", f"stretch-trials-{_name}")(_trials_case(_trials, _field, _says))


# ====================================================================== solver states
def _states(tmp: Path, files: dict) -> Path:
    """A result folder ``tmp/r`` with these solver states (label -> bytes or arrays)."""
    folder = tmp / "r"
    d = folder / "solver_states"
    d.mkdir(parents=True)
    for label, content in files.items():
        if isinstance(content, bytes):
            (d / f"{label}.npz").write_bytes(content)
        else:
            np.savez(d / f"{label}.npz", **content)
    return folder


@case("state", "truncated-under-resume")
def _(tmp):
    stage = tmp / "out.partial" / "solver_states"
    stage.mkdir(parents=True)
    (stage / "td.npz").write_bytes(b"PK\x03\x04 truncated")
    return Bad(_simulate(CHILD, tmp, 'guess.kinds=["td"]', extra=["--resume"]), stage / "td.npz", "td.npz",
               "cannot read the solver state")


@case("state", "without-status-under-resume")
def _(tmp):
    stage = tmp / "out.partial" / "solver_states"
    stage.mkdir(parents=True)
    np.savez(stage / "td.npz", w=np.zeros(3))
    return Bad(_simulate(CHILD, tmp, 'guess.kinds=["td"]', extra=["--resume"]), stage / "td.npz", "status",
               "cannot read the solver state")


@case("state", "resume-of-a-missing-folder")
def _(tmp):
    return Bad(_simulate(CHILD, tmp, f'guess.kinds=[{{resume = "{tmp / "gone"}", guess = "td"}}]'), CHILD,
               "guess.kinds[0].resume", "is not a result folder")


@case("state", "resume-of-an-unknown-guess")
def _(tmp):
    folder = _states(tmp, {"cp": {"w": np.zeros(2)}})
    return Bad(_simulate(CHILD, tmp, f'guess.kinds=[{{resume = "{folder}", guess = "td"}}]', *SMALL),
               folder / "solver_states" / "td.npz", "td.npz", "no solver state")


@case("state", "resume-without-naming-the-guess")
def _(tmp):
    folder = _states(tmp, {"cp": {"w": np.zeros(2)}, "td": {"w": np.zeros(2)}})
    return Bad(_simulate(CHILD, tmp, f'guess.kinds=[{{resume = "{folder}"}}]', *SMALL),
               folder / "solver_states", "guess", "name the guess to resume")


@case("state", "of-another-problem")
def _(tmp):
    folder = _states(tmp, {"td": {"w": np.zeros(2), "lam_g": np.zeros(1), "lam_x": np.zeros(2),
                                  "fingerprint": np.array("another"), "status": np.array("checkpoint")}})
    return Bad(_simulate(CHILD, tmp, f'guess.kinds=[{{resume = "{folder}", guess = "td"}}]', *SMALL),
               folder / "solver_states" / "td.npz", "[fingerprint]", "of another problem")


@case("state", "resume-folder-summary-corrupt")
def _(tmp):
    folder = _states(tmp, {"td": {"w": np.zeros(2)}, "cp": {"w": np.zeros(2)}})
    _write(folder / "summary.json", '{"scenario": ')
    return Bad(_simulate(CHILD, tmp, f'guess.kinds=[{{resume = "{folder}"}}]', *SMALL),
               folder / "summary.json", "summary.json", "cannot read it")


# ====================================================================== result folders
def _summary(folder: Path, summary) -> Path:
    _write(folder / "summary.json", summary if isinstance(summary, str) else json.dumps(summary))
    return folder


def _trajectory(folder: Path, truncate: bool = False) -> Path:
    import xarray as xr

    folder.mkdir(parents=True, exist_ok=True)
    nc = folder / "trajectories.nc"
    xr.Dataset({"q": (("time", "coordinate"), np.zeros((4, 2)))},
               coords={"time": np.arange(4.0), "coordinate": ["a", "b"]}).to_netcdf(nc, engine="h5netcdf")
    if truncate:
        nc.write_bytes(nc.read_bytes()[:300])
    return nc


@case("result", "partial-folder")
def _(tmp):
    folder = _summary(tmp / "walk.partial", {"success": False})
    return Bad(["compare", str(folder)], folder, "walk.partial", "is a partial result")


@case("result", "truncated-summary")
def _(tmp):
    folder = _summary(tmp / "r", '{"success": true, "cot_j_per_kg_m": 3.')
    return Bad(["compare", str(folder)], folder / "summary.json", "summary.json", "not a valid summary")


@case("result", "mistyped-summary")
def _(tmp):
    folder = _summary(tmp / "r", {"stride_length_m": "long"})
    return Bad(["compare", str(folder)], folder / "summary.json", "[stride_length_m]", "expected a number")


@case("result", "no-summary")
def _(tmp):
    (tmp / "r").mkdir()
    return Bad(["compare", str(tmp / "r")], tmp / "r", "summary.json", "not a results folder")


@case("result", "no-trajectories-to-draw")
def _(tmp):
    folder = _summary(tmp / "r", {"success": True})
    return Bad(["compare", str(folder), "--figures", str(tmp / "fig")], folder, "trajectories.nc",
               "has no trajectories.nc")


@case("result", "truncated-trajectories")
def _(tmp):
    folder = _summary(tmp / "r", {"success": True})
    nc = _trajectory(folder, truncate=True)
    return Bad(["compare", str(folder), "--figures", str(tmp / "fig")], nc, "trajectories.nc", "truncated or corrupt")


@case("result", "files-of-two-runs")
def _(tmp):
    folder = _summary(tmp / "r", {"success": True, "fingerprint": "0" * 64})
    _trajectory(folder)
    return Bad(["compare", str(folder)], folder / "summary.json", "[fingerprint]", "mixes files of different runs")


@case("result", "previous-guess-truncated-trajectories")
def _(tmp):
    nc = _trajectory(tmp / "r", truncate=True)
    return Bad(_simulate(CHILD, tmp, f'guess.kinds=[{{previous = "{tmp / "r"}"}}]', *SMALL), nc,
               "trajectories.nc", "truncated or corrupt")


@case("result", "study-folder-without-index")
def _(tmp):
    return Bad(["report", str(tmp)], tmp / "study.json", "study.json", "not a study folder")


@case("result", "study-index-corrupt")
def _(tmp):
    f = _write(tmp / "study.json", '{"runs": [')
    return Bad(["report", str(tmp)], f, "study.json", "cannot read the study index")


@case("result", "study-index-without-runs")
def _(tmp):
    f = _write(tmp / "study.json", '{"study": "s"}')
    return Bad(["report", str(tmp)], f, "runs", "cannot read the study index")


# ====================================================================== study files
def _study_case(body: str, field: str, says: str, extra=(), base: Path = GAIT2D):
    def build(tmp: Path) -> Bad:
        f = _write(tmp / "study.toml", (f'scenario = "{base}"\n' if base else "") + body)
        return Bad(["study", str(f), "--out", str(tmp / "out"), "--quiet", *extra], f, field, says)
    return build


_RUNS = '[[run]]\nname = "a"\n[[run]]\nname = "b"\n'
STUDIES = {   # name: (body, field, reason[, extra arguments, base scenario])
    "syntax-error": ("[grid\n", "(syntax)", "not valid TOML"),
    "unknown-key": ("runs = 3\n", "runs", "unknown key"),
    "no-base-scenario": ('scenario = "none.toml"\n', "scenario", "not found", (), None),
    "grid-value-not-a-list": ('[grid]\n"problem.speed" = 1.2\n', "grid.problem.speed", "non-empty array"),
    "empty-grid": ("[grid]\n", "grid", "nothing to run"),
    "duplicate-run-names": ('[[run]]\nname = "a"\n[[run]]\nname = "a"\n', "run", "must be unique"),
    "run-without-name": ('[[run]]\nset = ["mesh_intervals=10"]\n', "run[0].name", "needs a name"),
    "run-set-not-key-value": ('[[run]]\nname = "a"\nset = ["mesh_intervals"]\n', "run[0].set", "'key=value'"),
    "run-with-a-bad-override": ('[[run]]\nname = "a"\nset = ["mesh_intervals=0"]\n', "problem.mesh_intervals",
                                "in run 'a'"),
    "unknown-run-in-guesses": ('[[run]]\nname = "a"\nset = [\'guess.kinds=[{run = "zz"}]\']\n', "run 'a'.guesses",
                               "names unknown run", (), CHILD),
    "dependency-cycle": ('[[run]]\nname = "a"\nset = [\'guess.kinds=[{run = "b"}]\']\n'
                         '[[run]]\nname = "b"\nset = [\'guess.kinds=[{run = "a"}]\']\n', ".guesses", "dependency cycle",
                         (), CHILD),
    "unknown-profile": ('profile = "turbo"\n', "profile", "turbo"),
    "condition-unknown-run": (_RUNS + '[[condition]]\nname = "c"\ncandidates = ["zz"]\n', "condition[0].candidates",
                              "unknown run"),
    "condition-repeated": (_RUNS + '[[condition]]\nname = "c"\ncandidates = ["a"]\n'
                           '[[condition]]\nname = "c"\ncandidates = ["b"]\n', "condition", "must be unique"),
    "comparison-unknown-baseline": (_RUNS + '[[condition]]\nname = "c"\ncandidates = ["a"]\n'
                                    '[[comparison]]\ntitle = "t"\nbaseline = "zz"\nvariants = ["c"]\n',
                                    "comparison[0].baseline", "expected one of the conditions"),
    "comparison-no-variants": (_RUNS + '[[condition]]\nname = "c"\ncandidates = ["a"]\n'
                               '[[comparison]]\ntitle = "t"\nbaseline = "c"\nvariants = []\n',
                               "comparison[0].variants", "non-empty array"),
    "only-an-unknown-run": (_RUNS, "--only", "unknown run(s) ['zz']", ("--only", "zz")),
}
for _name, _spec in STUDIES.items():
    case("study", _name)(_study_case(*_spec))


# ====================================================================== write targets outside --out
WRITES = {
    "run-name-climbs-out": ('[[run]]\nname = "../../x"\n', "run[0].name", "cannot name the run's folder"),
    "run-name-with-slash": ('[[run]]\nname = "a/b"\n', "run[0].name", "cannot name the run's folder"),
    "run-name-of-a-staging-folder": ('[[run]]\nname = "a.partial"\n', "run[0].name", "staging folder"),
    "grid-names-a-run-dot-dot": ('[grid]\n"solver.extra." = [".."]\n', "grid", "cannot name the run's folder"),
    "comparison-title-names-no-folder": (_RUNS + '[[condition]]\nname = "c"\ncandidates = ["a"]\n'
                                         '[[condition]]\nname = "d"\ncandidates = ["b"]\n'
                                         '[[comparison]]\ntitle = "../.."\nbaseline = "c"\nvariants = ["d"]\n',
                                         "comparison[0].title", "names no figures folder"),
    "comparison-titles-share-a-folder": (_RUNS + '[[condition]]\nname = "c"\ncandidates = ["a"]\n'
                                         '[[condition]]\nname = "d"\ncandidates = ["b"]\n'
                                         '[[comparison]]\ntitle = "Speed"\nbaseline = "c"\nvariants = ["d"]\n'
                                         '[[comparison]]\ntitle = "speed!"\nbaseline = "d"\nvariants = ["c"]\n',
                                         "comparison[1].title", "shares its figures folder OUT/figures/speed"),
    "study-set-ipopt-log-absolute": ('set = ["solver.extra.output_file=/tmp/ipopt.out"]\n',
                                     "solver.extra.output_file", "leaves the result folder"),
}
for _name, (_body, _field, _says) in WRITES.items():
    case("write", _name)(_study_case(_body, _field, _says))


@case("write", "base-scenario-file-names-no-folder")
def _(tmp):
    base = _write(tmp / "...toml", GAIT2D.read_text(encoding="utf-8"))   # its stem, the run's name, is '..'
    f = _write(tmp / "study.toml", f'scenario = "{base}"\n')
    return Bad(["study", str(f), "--out", str(tmp / "out"), "--quiet"], f, "scenario", "run name '..'")


@case("write", "ipopt-log-absolute-in-toml")
def _(tmp):
    f = _edited(tmp, GAIT2D, "tol = 1e-4", 'tol = 1e-4\nextra = {output_file = "/tmp/ipopt.out"}')
    return Bad(_simulate(f, tmp), f, "solver.extra.output_file", "leaves the result folder")


@case("write", "ipopt-log-climbs-out-by-set")
def _(tmp):
    return Bad(_simulate(CHILD, tmp, "solver.extra.output_file=logs/../../ipopt.out"), CHILD,
               "solver.extra.output_file", "leaves the result folder")


@case("write", "ipopt-log-in-home-by-set")
def _(tmp):
    return Bad(_simulate(GAIT2D, tmp, "solver.extra.output_file=~/ipopt.out"), GAIT2D, "solver.extra.output_file",
               "leaves the result folder")


@case("write", "ipopt-log-through-a-link")
def _(tmp):
    (tmp / "elsewhere").mkdir()
    (tmp / "out.partial").mkdir()
    os.symlink(tmp / "elsewhere", tmp / "out.partial" / "logs")
    return Bad(_simulate(GAIT2D, tmp, "solver.extra.output_file=logs/ipopt.out"), GAIT2D,
               "solver.extra.output_file", "outside the result folder")


@case("write", "staging-folder-is-a-link")
def _(tmp):
    (tmp / "elsewhere").mkdir()
    os.symlink(tmp / "elsewhere", tmp / "out.partial")
    return Bad(_simulate(GAIT2D, tmp), tmp / "out.partial", "--out", "is a symbolic link")


@case("write", "solver-states-through-a-link")
def _(tmp):
    (tmp / "elsewhere").mkdir()
    (tmp / "out.partial").mkdir()
    os.symlink(tmp / "elsewhere", tmp / "out.partial" / "solver_states")
    return Bad(_simulate(GAIT2D, tmp), "solver_states", "--out", "outside the run's staging folder")


@case("write", "study-run-folder-is-a-link")
def _(tmp):
    f = _write(tmp / "study.toml", f'scenario = "{GAIT2D}"\n{_RUNS}')
    (tmp / "elsewhere").mkdir()
    (tmp / "out" / "runs").mkdir(parents=True)
    os.symlink(tmp / "elsewhere", tmp / "out" / "runs" / "b")
    return Bad(["study", str(f), "--out", str(tmp / "out"), "--quiet"], f, "run 'b'", "outside the study folder")


# ====================================================================== the corpus
KINDS = ("osim", "scenario", "set", "data", "state", "result", "study", "write")


def test_the_corpus_counts_at_least_60_cases_in_every_class():
    ids = [p.id for p in CASES]
    assert len(ids) == len(set(ids)) and len(ids) >= 60, len(ids)
    per_kind = {k: sum(i.startswith(f"{k}-") for i in ids) for k in KINDS}
    assert all(n >= 5 for n in per_kind.values()), per_kind


@pytest.mark.parametrize("make", CASES)
def test_a_bad_input_ends_in_one_line_naming_the_file_and_the_field(make, tmp_path, capsys):
    bad = make(tmp_path)
    rc = main(bad.argv)
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "Traceback" not in err and err.count("\n") == 1 and err.endswith("\n"), err
    assert str(bad.file) in err, f"file {bad.file} not named: {err}"
    assert bad.field in err, f"field {bad.field!r} not named: {err}"
    assert bad.says in err, f"reason {bad.says!r} not given: {err}"
    assert not list(tmp_path.glob("out*/**/summary.json")), "the bad input wrote a result"
