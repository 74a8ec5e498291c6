"""One builder for every gait problem (predgait.problem.gait): the rules on combining pieces hold
in one place, whatever the model, and the child's and the planar model's problems come out of it
with the pieces their formulations name."""
import tomllib
from dataclasses import replace
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from child import VARIANTS, child_run, child_scenario
from predgait.data.subject import SubjectFiles
from predgait.errors import ConfigError
from predgait.problem.gait import CostWeights, ProblemSpec, build_problem, check_spec, spasticity_of
from predgait.problem.nlp import transcribe

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "gait2d_predictive.toml"


@pytest.fixture(scope="module")
def child():
    """(setup, system, bounds) of configs/cp_child_personalized.toml at N = 6."""
    from predgait.scenario_setup import setup_from_scenario

    sc = child_scenario()
    setup = setup_from_scenario(sc.raw, sc.data_root)
    return setup, setup.system, setup.spec.bounds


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
    ({"weights": CostWeights(excitation=1.0, rates=0.001)}, "problem.rates_weight"),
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
    _, csys, _ = child
    psys, pb = planar
    spas = spasticity_of(csys, SubjectFiles.locate().spasticity_dir)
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
    setup, system, bounds = child
    gp = build_problem(system, _child_spec(system, bounds, synergies=3, cycle="symmetric_half",
                                           final_time=(0.05, 1.0, 0.5)))
    names = [p.name for p in gp.ocp.pieces]
    assert gp.extras["symmetric"] and names.index("symmetric_periodicity") == names.index("speed") - 1
    nlp = transcribe(gp.ocp, 6, parallelization="serial")
    w0 = nlp.initial_guess(setup.make_guess("cp").overrides(), tf=0.5)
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


CHILD_NLPS = Path(__file__).with_name("data") / "child_nlp_N6.json"


def _digest(v) -> str:
    import hashlib

    return hashlib.sha256(np.char.mod("%.9e", np.asarray(v, float).ravel()).tobytes()).hexdigest()


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_the_childs_variants_are_the_nlps_the_seed_study_was_solved_on(variant):
    """configs/cp_child_<variant>.toml with each impairment or treatment as overrides: the NLP
    (variables, bounds, constraints, cost terms and their values at a probe point) and the objective
    and constraint values at each initial guess that the child's records were solved with
    (tests/data/child_nlp_N6.json)."""
    import json

    from predgait.solve.state import nlp_fingerprint

    ref = json.loads(CHILD_NLPS.read_text())[variant]
    run = child_run(variant)
    assert nlp_fingerprint(run.nlp) == ref["nlp"]
    assert [g[0] for g in run.guesses] == list(ref["guesses"]) == ["td", "cp"]
    fg = ca.Function("fg", [run.nlp.w], [run.nlp.f, run.nlp.g])
    for label, over, tf in run.guesses:
        f, g = fg(run.nlp.initial_guess(over, tf=tf))
        assert float(f) == pytest.approx(ref["guesses"][label]["f"], rel=1e-12), label
        assert _digest(g) == ref["guesses"][label]["g"], label


def test_the_childs_report_data_come_from_its_model_and_lab():
    """The report data of the child's config: its mass, forward coordinate, translations, the
    lab's bands, EMG channels and reference synergies."""
    rep = child_run().report
    assert rep.mass_kg == pytest.approx(33.01394) and rep.forward_coordinate == "lower_torso_TX"
    assert set(rep.translations) == {"lower_torso_TX", "lower_torso_TY", "lower_torso_TZ"}
    assert rep.contact_bodies == {"r": "foot_r", "l": "foot_l"}
    assert rep.knee == {"r": "knee_flex_r", "l": "knee_flex_l"} and rep.emg["soleus"] == "SOL"
    assert rep.experimental["r"].Q.mean.shape[0] == 100 and rep.synergies is not None


@pytest.mark.parametrize("run,variant", [
    ("personalized__spasticity", "spasticity"),
    ("personalized__track_td", "track_td"),
    ("personalized__gastrocnemius_lengthening", "gastrocnemius_lengthening"),
    ("parameters-generic__kinds-cp", "generic"),
])
def test_the_childs_study_poses_each_variant_as_the_seed_did(run, variant):
    """configs/cp_child_study.toml's runs are the NLPs of the same impairment or treatment
    (tests/data/child_nlp_N6.json)."""
    import json

    from predgait.solve.state import nlp_fingerprint
    from predgait.study.spec import load_study

    runs = {r.name: r for r in load_study(CONFIG.with_name("cp_child_study.toml")).runs}
    assert run in runs, sorted(runs)
    from predgait.study.prepare import prepare

    general = prepare(runs[run].load().with_mesh(6))
    assert nlp_fingerprint(general.nlp) == json.loads(CHILD_NLPS.read_text())[variant]["nlp"]
    assert [g[0] for g in general.guesses] == (["cp"] if run.endswith("kinds-cp") else ["td", "cp"])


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


def test_the_childs_config_writes_its_gait_measures_against_the_lab(tmp_path):
    """5 iterations at N = 10 from the TD guess: summary.json holds the gait measures against the
    lab's data (stride, knee RMSE, stance knee flexion, cost terms), and the measured reference
    carries the subject's muscle-tendon lengths."""
    import json

    from predgait.cli import main
    from predgait.study.report import measured_reference

    sets = ["--set", "mesh_intervals=10", "--set", "solver.max_iter=5", "--set", "solver.guess_workers=1",
            "--set", "solver.exact_hessian_after=none", "--set", 'guess.kinds=["td"]']
    out = tmp_path / "child"
    main(["simulate", str(CONFIG.with_name("cp_child_personalized.toml")), "--out", str(out), "--quiet", *sets])
    found = _measures(json.loads((tmp_path / "child.partial" / "summary.json").read_text()))
    assert found["stride_length_m"] > 0 and found["knee_rmse_deg.right"] > 0
    assert found["stance_knee_flexion_deg.left"] > 0 and found["cost_terms.metabolic_energy"] > 0
    m = measured_reference(tmp_path / "child.partial")[1]
    assert m is not None and sorted(m.geometry) == ["l", "r"] and len(m.geometry["r"].muscle_names) == 43
