"""A new subject is a TOML file: a model description written as a user would, with no code of the
subject's own, builds a system whose problem transcribes and evaluates at a guess
(docs/model-description.md). Moco's 3D walking model, stripped down to a torque-driven legs-and-
trunk model (arms and toes welded), with the contact spheres of its own contact sets."""
import math

import casadi as ca
import numpy as np
import pytest

from predgait.errors import ConfigError
from predgait.problem.model_description import load_description, packaged_description
from predgait.problem.nlp import transcribe
from predgait.problem.pieces import JointBounds
from predgait.problem.predictive import PredictiveSpec, predictive_problem
from predgait.problem.systems import build_system

MOCO = "opensim-core/OpenSim/Examples/Moco/example3DWalking"
DESCRIPTION = f'''
name = "walk3d_torque"
osim = "{MOCO}/subject_walk_scaled.osim"
extra_sets = ["{MOCO}/subject_walk_scaled_ContactGeometrySet.xml", "{MOCO}/subject_walk_scaled_ContactForceSet.xml"]
forward_coordinate = "pelvis_tx"

[actuators]   # N·m
hip_flexion_r = 200.0
hip_adduction_r = 200.0
hip_rotation_r = 100.0
knee_angle_r = 200.0
ankle_angle_r = 200.0
hip_flexion_l = 200.0
hip_adduction_l = 200.0
hip_rotation_l = 100.0
knee_angle_l = 200.0
ankle_angle_l = 200.0
lumbar_extension = 100.0
lumbar_bending = 100.0
lumbar_rotation = 100.0

[skeleton]
sides = ["r", "l"]
per_side = [{{ weld = "hand_{{s}}" }}, {{ weld = "radius_{{s}}" }}, {{ weld = "ulna_{{s}}" }}, {{ weld = "humerus_{{s}}" }},
            {{ weld = "toes_{{s}}" }}]

[muscles]
parameters = "none"

[geometry]
source = "none"

[contact]
from_model = true
'''


@pytest.fixture(scope="module")
def system(tmp_path_factory):
    f = tmp_path_factory.mktemp("subject") / "walk3d.toml"
    f.write_text(DESCRIPTION)
    return build_system(load_description(f))


def test_the_description_alone_builds_the_3d_system(system):
    assert len(system.coordinates) == 19 and system.muscles == ()
    assert system.residual_coordinates == ("pelvis_tilt", "pelvis_list", "pelvis_rotation", "pelvis_tx", "pelvis_ty",
                                           "pelvis_tz")
    spheres = system.extras["spheres"]
    assert len(spheres) == 12 and {s.body for s in spheres} == {"calcn_r", "calcn_l", "toes_r", "toes_l"}
    assert {s.side for s in spheres} == {"r", "l"}
    assert 60.0 < system.mass < 90.0   # kg, the scaled subject


def _at_a_guess(system):
    """The full-cycle excitation-driven problem of ``system`` (N = 6) at a gliding guess: the NLP
    and its objective and constraints there."""
    model = system.extras["model"]
    n = len(system.coordinates)
    rot = np.array([model.coordinates[c].motion_type == "rotational" for c in system.coordinates])
    q = (np.array([model.coordinates[c].range[0] for c in system.coordinates]),
         np.array([model.coordinates[c].range[1] for c in system.coordinates]))
    q[0][system.coordinates.index("pelvis_tx")], q[1][system.coordinates.index("pelvis_tx")] = -1.0, 3.0
    q[0][system.coordinates.index("pelvis_ty")], q[1][system.coordinates.index("pelvis_ty")] = 0.7, 1.2
    qd = (np.where(rot, -15.0, -3.0), np.where(rot, 15.0, 3.0))
    qdd = (np.where(rot, -500.0, -50.0), np.where(rot, 500.0, 50.0))
    spec = PredictiveSpec(JointBounds(q, qd, qdd), mesh_intervals=6, speed=1.2, final_time=(0.8, 1.4, 1.1),
                             symmetric=False, excitation_weight=1.0, excitation_exponent=2.0, acceleration_weight=1.0)
    nlp = transcribe(predictive_problem(system, spec).ocp, spec.mesh_intervals)
    glide = np.zeros((n, spec.mesh_intervals + 1))
    glide[system.coordinates.index("pelvis_ty")] = 0.95
    glide[system.coordinates.index("pelvis_tx")] = np.linspace(0.0, 1.2 * 1.1, spec.mesh_intervals + 1)   # the
    # costs are per distance walked
    w0 = np.asarray(nlp.initial_guess({"q": glide}, tf=1.1)).ravel()
    f, g = ca.Function("fg", [nlp.w], [nlp.f, nlp.g])(w0)
    return nlp, float(f), np.asarray(g).ravel()


def test_its_problem_transcribes_and_evaluates_at_a_guess(system):
    nlp, f, g = _at_a_guess(system)
    assert math.isfinite(f) and np.all(np.isfinite(g))
    names = [b for b, _ in nlp.constraint_blocks]
    assert "joint_equilibrium" in " ".join(names) and "residual_forces" in " ".join(names)
    # 95 cm up, gliding, the feet off the ground: the pelvis residuals carry the weight
    res = dict(nlp.constraint_blocks)[[b for b in names if "residual_forces" in b][0]]
    assert np.max(np.abs(g[res])) * 150.0 > 0.5 * system.mass * 9.8


MUSCLES = f'''
name = "walk3d_muscles"
osim = "{MOCO}/subject_walk_scaled.osim"
extra_sets = ["{MOCO}/subject_walk_scaled_ContactGeometrySet.xml", "{MOCO}/subject_walk_scaled_ContactForceSet.xml",
              "{MOCO}/subject_walk_scaled_ExpressionBasedCoordinateForceSet.xml",
              "{MOCO}/subject_walk_scaled_FunctionBasedPathSet.xml"]
forward_coordinate = "pelvis_tx"

[actuators]   # reserves, N·m
lumbar_extension = 100.0
lumbar_bending = 100.0
lumbar_rotation = 100.0

[skeleton]
sides = ["r", "l"]
per_side = [{{ weld = "hand_{{s}}" }}, {{ weld = "radius_{{s}}" }}, {{ weld = "ulna_{{s}}" }}, {{ weld = "humerus_{{s}}" }}]

[muscles]   # as Moco's example3DWalking: DeGrooteFregly2016, rigid tendon, no passive fiber force, width 1.5
parameters = "osim"
tendon = "rigid"
curves = "opensim"
ignore_passive_fiber_force = true
active_force_width_scale = 1.5
fiber_damping = 0.0

[geometry]
source = "model_paths"

[passive]
table = "model"

[contact]
from_model = true
'''


def test_a_muscle_driven_3d_model_from_its_own_sets(tmp_path):
    """80 muscles on the model's FunctionBasedPaths, its expression-based joint torques: the moment
    arms are −∂lMT/∂q and the toe torque is the file's expression."""
    f = tmp_path / "walk3d_muscles.toml"
    f.write_text(MUSCLES)
    system = build_system(load_description(f))
    assert len(system.muscles) == 80 and set(system.legs) == {"r", "l"}
    legs = {f"{c}_{s}" for c in ("hip_flexion", "hip_adduction", "hip_rotation", "knee_angle", "ankle_angle",
                                 "mtp_angle") for s in "rl"}
    assert set(system.passive_coordinates) == legs   # the arms' forces went with their welded joints
    geo = system.extras["polynomials"]
    n = len(geo.coordinates)
    q = np.full(n, 0.1)
    lmt, vmt, ma = (np.asarray(x) for x in geo.casadi_function()(q, np.zeros(n)))
    assert np.all((lmt > 0.05) & (lmt < 0.8)) and np.allclose(vmt, 0.0)
    i, k = geo.muscle_names.index("soleus_r"), geo.coordinates.index("ankle_angle_r")
    dq = np.zeros(n)
    dq[k] = 1e-6
    l2 = np.asarray(geo.casadi_function()(q + dq, np.zeros(n))[0])
    assert ma[i, k] == pytest.approx(-(l2[i, 0] - lmt[i, 0]) / 1e-6, rel=1e-4)
    model = system.extras["model"]
    mtp = [c for c in model.coordinate_forces if c.coordinate == "mtp_angle_r"][0]
    qv = np.zeros(len(system.coordinates))
    qv[system.coordinates.index("mtp_angle_r")] = 0.2
    tau = np.asarray(ca.Function("p", [], [system.passive_torques(ca.DM(qv), ca.DM.zeros(len(qv)))])()["o0"]).ravel()
    assert tau[system.passive_coordinates.index("mtp_angle_r")] == pytest.approx(float(mtp.value(0.2, 0.0)))
    nlp, f, g = _at_a_guess(system)
    assert math.isfinite(f) and np.all(np.isfinite(g)) and "muscle_excitation" in nlp.cost_names


def test_a_bad_description_names_the_file_and_field(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text(DESCRIPTION.replace("from_model = true", "from_model = true\nradius = -0.01"))
    with pytest.raises(ConfigError) as e:
        load_description(f)
    assert e.value.field == "contact.radius" and str(f) in str(e.value)
    f.write_text(DESCRIPTION.replace('weld = "toes_{s}"', 'weld = "toes_{s}", merge_welded = "x"'))
    with pytest.raises(ConfigError) as e:
        load_description(f)
    assert e.value.field.startswith("skeleton.per_side[4]")


def test_the_child_is_a_packaged_description():
    d = packaged_description("cp_child")
    assert d.muscles.tendon == "compliant" and d.geometry.source == "subject_polynomials"
    assert len(d.contact.spheres) == 8 and [s.min_distance for s in d.separations] == [0.09, 0.11]


@pytest.mark.parametrize("edit, field", [
    (("from_model = true", "from_model = true\nstiffness = 1e6"), "contact"),   # the model's spheres keep theirs
    (('osim = "', 'osim = "" #'), "osim"),
    (("[muscles]\nparameters = \"none\"", "[muscles]\nparameters = \"none\"\nactive_force_width_scale = 0.5"),
     "muscles.active_force_width_scale"),
])
def test_bad_values_are_named(tmp_path, edit, field):
    f = tmp_path / "bad.toml"
    f.write_text(DESCRIPTION.replace(*edit))
    with pytest.raises(ConfigError) as e:
        load_description(f)
    assert e.value.field == field and str(f) in str(e.value)


def test_check_model_refuses_a_toml_that_is_no_model(tmp_path, capsys):
    from predgait.cli import main

    f = tmp_path / "study.toml"
    f.write_text('name = "s"\n[[runs]]\nname = "a"\n')
    assert main(["check-model", str(f)]) == 2
    err = capsys.readouterr().err
    assert "neither a model description" in err and str(f) in err and "Traceback" not in err


def test_the_3d_prediction_config_builds_at_the_data_guess():
    """configs/moco_walk3d_predictive.toml names only a description and the data: its problem is
    built, the measured coordinates (OpenSim's absolute state names) give the guess, and the NLP
    evaluates there."""
    from pathlib import Path

    from predgait.scenario import load_scenario
    from predgait.study.prepare import prepare

    cfg = Path(__file__).resolve().parents[1] / "configs" / "moco_walk3d_predictive.toml"
    run = prepare(load_scenario(cfg, ["mesh_intervals=6"]))
    assert len(run.gp.system.muscles) == 80 and len(run.gp.system.coordinates) == 31
    label, overrides, tf = run.guesses[0]
    assert label == "data" and tf == pytest.approx(1.13)
    w0 = np.asarray(run.nlp.initial_guess(overrides, tf=tf)).ravel()
    f, g = ca.Function("fg", [run.nlp.w], [run.nlp.f, run.nlp.g])(w0)
    assert math.isfinite(float(f)) and np.all(np.isfinite(np.asarray(g)))
    # the results are drawn against the measured cycle of [analysis.measured], the model's own mass
    rep = run.report
    assert set(rep.experimental) == {"r", "l"} and "knee_angle_r" in rep.experimental["r"].Q.colheaders
    assert rep.mass_kg == pytest.approx(85.27, abs=0.01) and rep.forward_coordinate == "pelvis_tx"


def test_a_name_the_model_lacks_names_the_description_file(tmp_path):
    f = tmp_path / "walk3d_typo.toml"
    f.write_text(DESCRIPTION.replace("knee_angle_l = 200.0", "knee_angle_x = 200.0"))
    with pytest.raises(ConfigError, match="knee_angle_x") as e:
        build_system(load_description(f))
    assert e.value.file == str(f) and e.value.field == "model.actuators"


def test_a_scenario_keeps_the_feet_apart_on_a_shared_description(tmp_path):
    """A predictive scenario adds the reference's segment separations to Moco's model description,
    which its tracking problems share without them; a point on a body the model lacks is named."""
    from pathlib import Path

    from predgait.scenario import load_scenario
    from predgait.scenario_osim import check_against_model
    from predgait.scenario_setup import model_description

    config = Path(__file__).resolve().parents[1] / "configs" / "moco_walk3d_predictive.toml"
    sc = load_scenario(config)
    desc = model_description(sc.raw["model"], sc.data_root)
    assert [(s.point_a, s.point_b, s.min_distance) for s in desc.separations] == [
        ("calcn_r", "calcn_l", 0.09), ("tibia_r", "tibia_l", 0.11)]
    assert desc.contact.from_model   # the rest of the description is the file's
    shared = load_scenario(config.with_name("moco_walk3d_tracking.toml"))
    assert model_description(shared.raw["model"], shared.data_root).separations == ()
    bad = load_scenario(config, ['model.points.calcn_r.body="heel"'])
    with pytest.raises(ConfigError) as e:
        check_against_model(bad, ("pelvis_tx",), ("calcn_r", "calcn_l", "tibia_r", "tibia_l"))
    assert e.value.field == "model.points.calcn_r.body"


def test_a_separation_of_undeclared_points_is_refused_where_it_is_declared():
    """Every description checks its separations against its points, whether the file declares
    them or a scenario adds them: one line naming the description file."""
    import copy
    from pathlib import Path

    from predgait.scenario import load_scenario
    from predgait.scenario_setup import model_description

    sc = load_scenario(Path(__file__).resolve().parents[1] / "configs" / "moco_walk3d_predictive.toml")
    for extra in ({"point_a": "calcn_r", "point_b": "toe", "min_distance": 0.1},
                  {"point_a": "calcn_l", "point_b": "calcn_r", "min_distance": 0.1}):
        m = copy.deepcopy(sc.raw["model"])
        m["separations"].append(extra)
        with pytest.raises(ConfigError) as e:
            model_description(m, sc.data_root)
        assert e.value.file.endswith("moco_walk3d.toml") and ("'toe'" in str(e.value) or "twice" in str(e.value))


def test_the_passive_torque_cost_of_a_rigid_tendon_model():
    """Moco's model in the reference's passive-torque term: the elastic part (q̇ = 0) of its own
    expression-based torques on the muscle-driven joints, then the reference's trunk torques,
    which enter the cost only; the 3D prediction's problem carries the term."""
    from pathlib import Path

    from predgait.physics.passive import PASSIVE_TORQUE_TABLE, passive_torque
    from predgait.scenario import load_scenario
    from predgait.study.prepare import prepare

    cfg = Path(__file__).resolve().parents[1] / "configs" / "moco_walk3d_predictive.toml"
    run = prepare(load_scenario(cfg, ["mesh_intervals=4"]))
    system = run.gp.system
    muscle_driven = [c for c in system.passive_coordinates if c in system.muscle_coordinates]
    assert system.passive_cost_coordinates == (*muscle_driven, "lumbar_extension", "lumbar_bending",
                                               "lumbar_rotation")
    rng = np.random.default_rng(3)
    q = rng.uniform(-0.6, 0.6, len(system.coordinates))
    qs = ca.SX.sym("q", len(system.coordinates))
    qdot = ca.SX.sym("qd", len(system.coordinates))
    got = np.asarray(ca.Function("c", [qs, qdot], [system.passive_cost_torques(qs, qdot)])(q, q)).ravel()
    own = ca.Function("p", [qs, qdot], [system.passive_torques(qs, qdot)])(q, np.zeros(len(q)))
    own = np.asarray(own).ravel()
    np.testing.assert_allclose(got[:len(muscle_driven)],
                               [own[system.passive_coordinates.index(c)] for c in muscle_driven], rtol=1e-12)
    for k, (c, jt) in enumerate((("lumbar_extension", "trunk_extension"), ("lumbar_bending", "trunk_bending"),
                                 ("lumbar_rotation", "trunk_rotation"))):
        expected = passive_torque(q[system.coordinates.index(c)], 0.0, PASSIVE_TORQUE_TABLE[jt])
        assert got[len(muscle_driven) + k] == pytest.approx(expected, rel=1e-12)
    assert "passive_torque_cost" in [p.name for p in run.gp.ocp.pieces]


@pytest.mark.parametrize("passive, field", [
    ('[passive]\ntable = "model"\n[passive.cost_only]\nlumbar_extension = "trunk"', "passive.cost_only"),
    ('[passive]\ntable = "model"\n[passive.cost_only]\nlumbar_twist = "trunk_rotation"',
     "model.passive.cost_only.lumbar_twist"),
])
def test_a_cost_only_torque_is_checked(tmp_path, passive, field):
    f = tmp_path / "walk3d_cost.toml"
    f.write_text(DESCRIPTION + "\n" + passive + "\n")
    with pytest.raises(ConfigError) as e:
        build_system(load_description(f))
    assert e.value.field == field and e.value.file == str(f)


@pytest.fixture(scope="module")
def compliant_3d():
    """Moco's 3D model with the seed's compliant-tendon muscles on its own paths, 3 synergies per
    leg (the study's compliant run, configs/moco_walk3d_study.toml), at N = 4."""
    from pathlib import Path

    from predgait.study.prepare import prepare
    from predgait.scenario import load_scenario
    from predgait.study.spec import load_study

    study = load_study(Path(__file__).resolve().parents[1] / "configs" / "moco_walk3d_study.toml")
    run = next(r for r in study.runs if r.name == "compliant")
    return prepare(load_scenario(run.scenario_file, [*run.overrides, "mesh_intervals=4", "problem.synergies=3"]))


def test_compliant_tendons_on_a_models_own_paths(compliant_3d):
    """The seed's muscle model on any model's geometry: Hill equilibrium on the FunctionBasedPaths,
    synergies per leg, the arms' and toes' passive torques in the dynamics, and an NLP that
    evaluates at the measured-cycle guess."""
    run = compliant_3d
    system = run.gp.system
    assert system.tendon == "compliant" and len(system.muscles) == 80
    names = [p.name for p in run.gp.ocp.pieces]
    assert names[:6] == ["skeleton", "synergies", "muscles", "joints", "torque_actuators", "passive_joints"]
    free = next(p for p in run.gp.ocp.pieces if p.name == "passive_joints")
    assert free.coords == ("mtp_angle_r", "mtp_angle_l")
    assert {"arm_flex_r", "elbow_flex_l"} <= set(system.passive_acting) and "lumbar_rotation" not in system.passive_acting
    blocks = run.nlp.layout.blocks
    assert blocks["W_r"].size == blocks["W_l"].size == 40 * 3 and blocks["ft"].size == 80
    label, overrides, tf = run.guesses[0]
    w0 = np.asarray(run.nlp.initial_guess(overrides, tf=tf)).ravel()
    f, g = ca.Function("fg", [run.nlp.w], [run.nlp.f, run.nlp.g])(w0)
    assert math.isfinite(float(f)) and np.all(np.isfinite(np.asarray(g)))
    terms = dict(zip(run.nlp.cost_names, np.asarray(run.nlp.cost_function(w0)).ravel()))
    assert {"metabolic_energy", "tendon_force_rate", "passive_torque"} <= set(terms)


def test_a_passive_joint_carries_only_its_passive_torque(compliant_3d):
    """The toes of the compliant drive: the skeleton's generalized force equals the model's toe
    spring and damper (−25·q − 2·q̇ N·m), nothing else."""
    system = compliant_3d.gp.system
    n = len(system.coordinates)
    rng = np.random.default_rng(5)
    q, qd, qdd = (rng.uniform(-0.3, 0.3, n) for _ in range(3))
    free = next(p for p in compliant_3d.gp.ocp.pieces if p.name == "passive_joints")
    Q, QD, QDD = (ca.SX.sym(k, n) for k in ("q", "qd", "qdd"))
    node = {"q": Q, "qd": QD, "skeleton": system.skeleton(Q, QD, QDD)}   # what the piece reads of a node
    residual = ca.Function("r", [Q, QD, QDD], [free.path(node)[0].expr])(q, qd, qdd)
    tau = np.asarray(ca.Function("t", [Q, QD, QDD], [system.skeleton(Q, QD, QDD).tau])(q, qd, qdd)).ravel()
    for k, c in enumerate(("mtp_angle_r", "mtp_angle_l")):
        i = system.coordinates.index(c)
        assert float(residual[k]) == pytest.approx(tau[i] - (-25.0 * q[i] - 2.0 * qd[i]), rel=1e-10, abs=1e-10)


@pytest.mark.parametrize("override, field", [
    ('problem.spasticity.gains="nowhere/gains.json"', "problem.spasticity.gains"),
    ('problem.spasticity.gains="predictcpgait/OpenSimModel/subject1/Spasticity/SpasticGainEstimation/forceModel"',
     "problem.spasticity"),   # the child's spastic muscles are not Moco's
    ("problem.synergies=3", "problem.synergies"),
    ("problem.speed_end_offset=-1", "problem.speed_end_offset"),
])
def test_the_impairments_of_a_scenario_are_checked(override, field):
    """Impairments in an OpenSim-model scenario: a path that does not exist is named at load time;
    gains of muscles the model lacks, and synergies on Moco's rigid-tendon muscles, are refused
    where the problem is built, each with its field."""
    from pathlib import Path

    from predgait.scenario import load_scenario
    from predgait.study.prepare import prepare

    cfg = Path(__file__).resolve().parents[1] / "configs" / "moco_walk3d_predictive.toml"
    with pytest.raises(ConfigError) as e:
        prepare(load_scenario(cfg, ["mesh_intervals=4", override]))
    assert e.value.field == field, str(e.value)


def test_the_compliant_drive_squares_the_elastic_passive_torques(compliant_3d):
    """With a model's own passive forces the compliant drive's passive-torque term squares what the
    rigid drive's does (the elastic part and the cost-only torques), not the damped torques of the
    dynamics."""
    system = compliant_3d.gp.system
    joints = next(p for p in compliant_3d.gp.ocp.pieces if p.name == "joints")
    n = len(system.coordinates)
    Q, QD = ca.SX.sym("q", n), ca.SX.sym("qd", n)
    term = joints.cost({"q": Q, "qd": QD, "passive": system.passive_torques(Q, QD)})[0]
    rng = np.random.default_rng(7)
    q, qd = rng.uniform(-0.5, 0.5, n), rng.uniform(-3.0, 3.0, n)
    got = float(ca.Function("c", [Q, QD], [term.value])(q, qd))
    elastic = np.asarray(ca.Function("e", [Q, QD], [system.passive_cost_torques(Q, QD)])(q, qd)).ravel()
    assert term.name == "passive_torque" and got == pytest.approx(np.mean(elastic ** 2), rel=1e-12)


def test_a_joint_with_two_drives_is_refused(compliant_3d):
    from dataclasses import replace

    from predgait.problem.gait import ProblemSpec, check_spec

    system = compliant_3d.gp.system
    both = replace(system, torque_actuators={**system.torque_actuators, "knee_angle_r": 100.0})
    with pytest.raises(ConfigError) as e:
        check_spec(both, ProblemSpec(compliant_3d.gp.bounds, mesh_intervals=4))
    assert e.value.field == "model.actuators" and "knee_angle_r" in str(e.value)


def test_cost_only_torques_belong_to_a_models_own_table(tmp_path):
    from predgait.problem.model_description import PACKAGED

    text = (PACKAGED / "cp_child.toml").read_text().replace(
        "[contact]", '[passive.cost_only]\nlumbar_pitch = "trunk_extension"\n\n[contact]', 1)
    f = tmp_path / "child_cost_only.toml"
    f.write_text(text)
    with pytest.raises(ConfigError) as e:
        build_system(load_description(f))
    assert e.value.field == "model.passive.cost_only" and e.value.file == str(f)
