"""One builder for every gait problem (predgait.problem.gait): the rules on combining pieces hold
in one place, whatever the model, and the child's and the planar model's problems come out of it
with the pieces their formulations name."""
import tomllib
from dataclasses import replace
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from predgait.data.subject import SubjectFiles
from predgait.errors import ConfigError
from predgait.problem.cp_child import cp_child_system, data_guess, joint_bounds, spasticity_spec
from predgait.problem.gait import CostWeights, ProblemSpec, build_problem, check_spec
from predgait.problem.nlp import transcribe

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "gait2d_predictive.toml"


@pytest.fixture(scope="module")
def child():
    files = SubjectFiles.locate()
    system = cp_child_system(files)
    return files, system, joint_bounds(files, system, 6)


@pytest.fixture(scope="module")
def planar():
    from predgait.scenario_setup import problem_from_scenario

    _, system, spec, _ = problem_from_scenario(tomllib.loads(CONFIG.read_text()), mesh_intervals=6)
    return system, spec.bounds


def _child_spec(system, bounds, **kw):
    kw.setdefault("weights", CostWeights(acceleration=50.0, metabolic=0.25, activation=2500.0, rates=0.001,
                                         passive_torque=1000.0, actuator=0.1, actuator_mean=True))
    return ProblemSpec(bounds, mesh_intervals=6, exclude=(system.forward_coordinate,), **kw)


def test_the_drive_follows_the_tendon(child, planar):
    _, csys, cb = child
    psys, pb = planar
    compliant = build_problem(csys, _child_spec(csys, cb))
    rigid = build_problem(psys, ProblemSpec(pb, mesh_intervals=6, speed=1.2, final_time=(0.4, 0.8, 0.6),
                                            exclude=("pelvis_tx",), weights=CostWeights(excitation=10.0)))
    assert [p.name for p in compliant.ocp.pieces] == ["skeleton", "activations", "muscles", "joints",
                                                      "torque_actuators", "separations", "speed"]
    assert [p.name for p in rigid.ocp.pieces] == ["skeleton", "activations", "muscles", "coordinate_actuators",
                                                  "joints", "speed"]


@pytest.mark.parametrize("change, field", [
    ({"synergies": 3}, "problem.synergies"),
    ({"weights": CostWeights(excitation=1.0, rates=0.001)}, "weights.rates"),
    ({"weights": CostWeights(excitation=1.0, passive_torque=1000.0)}, "problem.passive_torque_weight"),
    ({"speed": None, "weights": CostWeights(excitation=1.0)}, "problem.speed"),
    ({"cycle": "half"}, "cycle"),
])
def test_a_rigid_tendon_model_refuses_what_it_cannot_carry(planar, change, field):
    system, bounds = planar
    spec = replace(ProblemSpec(bounds, mesh_intervals=6, speed=1.2, final_time=(0.4, 0.8, 0.6),
                               weights=CostWeights(excitation=10.0)), **change)
    with pytest.raises(ConfigError) as e:
        check_spec(system, spec)
    assert e.value.field == field


def test_spasticity_needs_compliant_tendons(child, planar):
    files, csys, _ = child
    psys, pb = planar
    spas = spasticity_spec(files, csys)
    with pytest.raises(ConfigError) as e:
        check_spec(psys, ProblemSpec(pb, mesh_intervals=6, spasticity=spas, weights=CostWeights(excitation=1.0)))
    assert e.value.field == "problem.spasticity"


@pytest.mark.parametrize("change, field", [
    ({"weights": CostWeights(excitation=1.0, actuator_mean=True)}, "problem.excitation_weight"),
    ({"weights": CostWeights(actuator=0.1)}, "problem.actuator_mean"),
    ({"weights": CostWeights(actuator_mean=True, per_distance=False)}, "per_distance"),
    ({"speed": None}, "problem.speed"),
])
def test_compliant_tendons_refuse_what_they_cannot_carry(child, change, field):
    _, system, bounds = child
    with pytest.raises(ConfigError) as e:
        check_spec(system, _child_spec(system, bounds, **change))
    assert e.value.field == field


def test_the_child_on_a_symmetric_half_cycle(child):
    """A combination no front door offers yet: the compliant drive with synergies on the symmetric
    half cycle, composed by the same builder, transcribes and evaluates finite at the CP guess."""
    files, system, bounds = child
    gp = build_problem(system, _child_spec(system, bounds, synergies=3, cycle="symmetric_half",
                                           final_time=(0.05, 1.0, 0.5)))
    names = [p.name for p in gp.ocp.pieces]
    assert gp.extras["symmetric"] and names.index("symmetric_periodicity") == names.index("speed") - 1
    nlp = transcribe(gp.ocp, 6, parallelization="serial")
    w0 = nlp.initial_guess(data_guess(files, system, "cp", 6), tf=0.5)
    f, g = ca.Function("fg", [nlp.w], [nlp.f, nlp.g])(w0)
    assert np.isfinite(float(f)) and np.all(np.isfinite(np.asarray(g)))


FINGERPRINTS = Path(__file__).with_name("data") / "nlp_fingerprints_N6.json"


@pytest.mark.parametrize("name, config, mode", [
    ("gait2d_symmetric_half_cycle", "gait2d_predictive.toml", None),
    ("gait2d_full_cycle", "gait2d_predictive.toml", "full_cycle"),
])
def test_each_family_builds_the_nlp_it_was_solved_on(name, config, mode):
    """The planar predictive problems at N = 6 have the NLP fingerprint (structure, bounds, cost terms
    and constraints at a probe point) of the code before the one builder
    (``tests/data/nlp_fingerprints_N6.json``; the tracking problems' is in ``tests/test_tracking.py``,
    the child's in ``tests/test_child_regression.py``)."""
    import json

    from predgait.scenario import load_scenario
    from predgait.scenario_setup import problem_from_scenario
    from predgait.solve.state import nlp_fingerprint

    sc = load_scenario(CONFIG.with_name(config), [] if mode is None else [f'problem.mode="{mode}"'])
    _, _, _, gp = problem_from_scenario(sc.raw, sc.data_root, mesh_intervals=6)
    assert nlp_fingerprint(transcribe(gp.ocp, 6)) == json.loads(FINGERPRINTS.read_text())[name]


SUBJECT = "predictcpgait/OpenSimModel/subject1"


def _child_as_osim_scenario(problem=None, muscles=None):
    """The child posed as an OpenSim-model scenario at N = 6: the packaged description, the bounds
    and data guesses its problem file declares (paths from the data root) and the reference's
    terms and distance rule written out in ``[problem]``."""
    import copy

    from predgait.problem.cp_child import problem_data
    from predgait.scenario_osim import osim_scenario_from_dict

    d = problem_data()
    bounds = copy.deepcopy(d["bounds"])
    bounds["data"]["files"] = [{**f, "file": f"{SUBJECT}/{f['file']}"} for f in bounds["data"]["files"]]
    trajectories = {k: {**v, "file": f"{SUBJECT}/{v['file']}", "samples": d["guesses"]["samples"],
                        "zero": d["guesses"]["zero"]} for k, v in d["guesses"].items() if isinstance(v, dict)}
    raw = {"name": "child", "model": {"kind": "osim", "description": "cp_child", "muscles": muscles or {}},
           "problem": {"mode": "full_cycle", "mesh_intervals": 6, "speed": 1.0, "final_time": [0.1, 2.0, 1.0],
                       "speed_end_offset": 1, "excitation_weight": 0.0, "acceleration_weight": 50.0,
                       "metabolic_weight": 0.25, "activation_weight": 2500.0, "passive_torque_weight": 1000.0,
                       "rates_weight": 0.001, "actuator_weight": 0.1, "actuator_exponent": 2.0, "actuator_mean": True,
                       "bounds": bounds, **(problem or {})},
           "guess": {"kinds": ["td", "cp"], "trajectories": trajectories}}
    return osim_scenario_from_dict(raw)


def _child_as_described_model(problem=None, muscles=None) -> str:
    """The NLP fingerprint of :func:`_child_as_osim_scenario`."""
    from predgait.scenario_setup import problem_from_scenario
    from predgait.solve.state import nlp_fingerprint

    sc = _child_as_osim_scenario(problem, muscles)
    gp = problem_from_scenario(sc.raw, sc.data_root)[3]
    return nlp_fingerprint(transcribe(gp.ocp, 6))


def _td_tracking() -> dict:
    from predgait.problem.cp_child import problem_data

    d = problem_data()
    td = d["guesses"]["td"]
    return {"weight": 100.0, "file": f"{SUBJECT}/{td['file']}", "cutoff_hz": td["cutoff_hz"], "samples": 150,
            "zero": d["guesses"]["zero"], "coordinates": d["tracking"]["coordinates"]}


@pytest.mark.parametrize("variant", ["personalized", "generic_syn3", "spasticity", "track_td"])
def test_the_child_posed_as_an_opensim_model_scenario_is_the_same_nlp(variant):
    """The general scenario schema poses each impairment of the child's problem exactly as the
    child's own scenario kind does: same variables, bounds, constraints, cost terms and values."""
    from predgait.problem.cp_child import cp_child_problem
    from predgait.problem.settings import ProblemSettings, Weights
    from predgait.solve.state import nlp_fingerprint

    files = SubjectFiles.locate()
    spastic = f"{SUBJECT}/Spasticity/SpasticGainEstimation/forceModel"
    settings, mt, problem, muscles = {
        "personalized": ({}, "personalized", {}, {}),
        "generic_syn3": ({"synergies": 3}, "generic", {"synergies": 3}, {"parameters": "generic"}),
        "spasticity": ({"spasticity": True}, "personalized", {"spasticity": {"gains": spastic}}, {}),
        "track_td": ({"track_td": True, "weights": Weights(tracking=100.0)}, "personalized",
                     {"kinematics_tracking": _td_tracking()}, {}),
    }[variant]
    own = cp_child_problem(files, ProblemSettings(mesh_intervals=6, **settings), mt)
    assert _child_as_described_model(problem, muscles) == nlp_fingerprint(transcribe(own.ocp, 6))


@pytest.mark.parametrize("variant", ["personalized", "generic"])
def test_the_childs_configs_pose_through_the_general_path_the_nlp_of_its_own_kind(variant):
    """configs/cp_child_<variant>.toml (an OpenSim-model scenario of the packaged description) and
    configs/predictcpgait_<variant>.toml (the child's own kind): the same NLP, the same objective and
    constraint values at each initial guess (1e-9 relative), and the same report data."""
    from predgait.scenario import load_scenario
    from predgait.scenario_osim import OsimScenario
    from predgait.solve.state import nlp_fingerprint
    from predgait.study.prepare import prepare

    general_sc = load_scenario(CONFIG.with_name(f"cp_child_{variant}.toml"), ["mesh_intervals=6"])
    assert isinstance(general_sc, OsimScenario)
    own = prepare(load_scenario(CONFIG.with_name(f"predictcpgait_{variant}.toml"), ["mesh_intervals=6"]))
    general = prepare(general_sc)
    assert nlp_fingerprint(general.nlp) == nlp_fingerprint(own.nlp)
    fg = [ca.Function("fg", [r.nlp.w], [r.nlp.f, r.nlp.g]) for r in (own, general)]
    assert [g[0] for g in own.guesses] == [g[0] for g in general.guesses] == ["td", "cp"]
    for (label, o1, tf1), (_, o2, tf2) in zip(own.guesses, general.guesses):
        f1, g1 = (np.asarray(x, float).ravel() for x in fg[0](own.nlp.initial_guess(o1, tf=tf1)))
        f2, g2 = (np.asarray(x, float).ravel() for x in fg[1](general.nlp.initial_guess(o2, tf=tf2)))
        np.testing.assert_allclose(f2, f1, rtol=1e-9, err_msg=label)
        np.testing.assert_allclose(g2, g1, rtol=1e-9, atol=1e-12, err_msg=label)
    a, b = own.report, general.report
    for field in ("contact_bodies", "knee", "knee_flexion_sign", "joints", "muscles", "emg", "half_cycle"):
        assert getattr(b, field) == getattr(a, field), field
    assert b.mass_kg == pytest.approx(33.01394) and b.forward_coordinate == "lower_torso_TX"
    assert set(b.translations) == {"lower_torso_TX", "lower_torso_TY", "lower_torso_TZ"}
    for side in ("r", "l"):   # the same measured bands, the same reference synergies
        np.testing.assert_array_equal(b.experimental[side].Q.mean, a.experimental[side].Q.mean)
    np.testing.assert_array_equal(b.synergies.W["r"][4], a.synergies.W["r"][4])


@pytest.mark.parametrize("run,own", [
    ("personalized__spasticity", ["problem.spasticity=true"]),
    ("personalized__track_td", ["problem.track_td=true", "problem.weights.tracking=100.0"]),
    ("personalized__gastrocnemius_lengthening",
     ["model.muscle_edits={gas_med = {ltslack = 1.05}, gas_lat = {ltslack = 1.05}}"]),
    ("parameters-generic__kinds-cp", ['model.muscle_parameters="generic"', 'guesses=["cp"]']),
])
def test_the_childs_study_poses_each_variant_as_the_childs_own_kind(run, own):
    """configs/cp_child_study.toml's runs, on the general path, are the NLPs of the child's own kind
    with the same impairment or treatment."""
    from predgait.scenario import load_scenario
    from predgait.solve.state import nlp_fingerprint
    from predgait.study.prepare import prepare
    from predgait.study.spec import load_study

    runs = {r.name: r for r in load_study(CONFIG.with_name("cp_child_study.toml")).runs}
    assert run in runs, sorted(runs)
    general = prepare(runs[run].load().with_mesh(6))
    mine = prepare(load_scenario(CONFIG.with_name("predictcpgait_personalized.toml"), own + ["mesh_intervals=6"]))
    assert nlp_fingerprint(general.nlp) == nlp_fingerprint(mine.nlp)
    assert [g[0] for g in general.guesses] == [g[0] for g in mine.guesses]


def _measures(summary: dict, prefix: str = "") -> dict:
    """The summary's values by dotted key, without timings, fingerprints and the scenario's record."""
    out = {}
    for k, v in summary.items():
        key = f"{prefix}{k}"
        if any(s in key for s in ("time", "timing", "_s", "fingerprint", "scenario", "files", "rss", "phases")):
            continue
        if isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            v = {str(i): x for i, x in enumerate(v)}
        out.update(_measures(v, f"{key}.") if isinstance(v, dict) else {key: v})
    return out


def test_the_childs_general_config_writes_the_results_of_its_own_kind(tmp_path):
    """The same iterates and the same gait measures in summary.json (stride, step width, knee RMSE
    against the lab's data, stance knee flexion, cost terms) from both kinds, 5 iterations
    at N = 10 from the TD guess."""
    import json

    from predgait.cli import main

    sets = ["--set", "mesh_intervals=10", "--set", "solver.max_iter=5", "--set", "solver.guess_workers=1",
            "--set", "solver.exact_hessian_after=none"]
    found = {}
    for name, guess in (("cp_child_personalized", "guess.kinds"), ("predictcpgait_personalized", "guesses")):
        out = tmp_path / name
        main(["simulate", str(CONFIG.with_name(f"{name}.toml")), "--out", str(out), "--quiet", *sets,
              "--set", f'{guess}=["td"]'])
        found[name] = _measures(json.loads((tmp_path / f"{name}.partial" / "summary.json").read_text()))
    general, own = found["cp_child_personalized"], found["predictcpgait_personalized"]
    assert general.keys() == own.keys()
    assert sorted(k for k, v in general.items() if v != own[k]) == []
    assert own["stride_length_m"] > 0 and own["knee_rmse_deg.right"] > 0
    from predgait.study.report import measured_reference   # the lab's bands, muscle-tendon lengths too

    mg = {n: measured_reference(tmp_path / f"{n}.partial")[1] for n in found}
    assert all(m is not None and sorted(m.geometry) == ["l", "r"] for m in mg.values())
    assert mg["cp_child_personalized"].geometry["r"].muscle_names == mg["predictcpgait_personalized"].geometry["r"].muscle_names
