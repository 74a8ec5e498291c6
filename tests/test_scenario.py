"""Scenario files: the child's shipped configs, validation messages naming file and field, --set
overrides."""
from pathlib import Path

import pytest

from predgait.errors import ConfigError
from predgait.scenario import GuessSpec, apply_overrides, load_scenario, parse_override

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
PERSONALIZED = CONFIGS / "cp_child_personalized.toml"
GENERIC = CONFIGS / "cp_child_generic.toml"


def _write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def _child_with(tmp_path, old: str, new: str) -> Path:
    """The personalized config with the line ``old`` replaced by ``new``."""
    text = PERSONALIZED.read_text()
    assert old in text, old
    return _write(tmp_path, text.replace(old, new, 1))


@pytest.mark.parametrize("path, mt", [(PERSONALIZED, "personalized"), (GENERIC, "generic")])
def test_shipped_configs(path, mt):
    s = load_scenario(path)
    assert s.name == path.stem and s.file == path.resolve() and s.data_root.is_dir()
    m, p = s.raw["model"], s.raw["problem"]
    assert m["kind"] == "osim" and m["muscles"]["parameters"] == mt and m["description"].endswith("cp_child.toml")
    assert (p["mode"], p["mesh_intervals"], p["speed"], p.get("synergies", 0)) == ("full_cycle", 150, 1.0, 0)
    assert (p["metabolic_weight"], p["activation_weight"], p["acceleration_weight"], p["passive_torque_weight"],
            p["actuator_weight"], p["rates_weight"]) == (0.25, 2500.0, 50.0, 1000.0, 0.1, 0.001)
    assert p["kinematics_tracking"]["weight"] == 0.0 and "spasticity" not in p
    assert [g.kind for g in s.guesses] == ["td", "cp"]
    o = s.solver
    assert (o.tol, o.max_iter, o.hessian_approximation, o.mu_strategy, o.max_wall_time_s) == \
           (1e-4, 20000, "limited-memory", "adaptive", None)


def test_round_trip_through_toml(tmp_path):
    s = load_scenario(PERSONALIZED, ["solver.max_wall_time_s=60", "solver.extra.acceptable_tol=1e-3",
                                     "final_time=[0.2, 1.5, 0.9]"])
    again = load_scenario(_write(tmp_path, s.to_toml()))
    assert again.to_dict() == s.to_dict()
    assert again.solver.extra == {"acceptable_tol": 1e-3} and again.raw["problem"]["final_time"] == [0.2, 1.5, 0.9]

    def phases(o):
        return o.exact_hessian_after, o.lbfgs_restart_every, o.exact_hessian_on_stall, o.stall_infeasibility

    def lbfgs(o):
        return o.lbfgs_mu_globalization, o.lbfgs_mu_oracle, o.lbfgs_aug_solver

    assert phases(s.solver) == (900, None, 0.015, 0.02) and lbfgs(s.solver) == ("never-monotone-mode", "loqo", "extended")
    generic = load_scenario(GENERIC).solver
    assert phases(generic) == (900, 300, 0.08, 0.05) and lbfgs(generic) == ("never-monotone-mode", "loqo", "extended")
    s2 = load_scenario(PERSONALIZED, ["solver.exact_hessian_after=500", "solver.mesh_continuation=[30, 60]",
                                      "solver.compiled=true"])
    again = load_scenario(_write(tmp_path, s2.to_toml()))
    assert again.to_dict() == s2.to_dict() and again.solver.mesh_continuation == (30, 60) and again.solver.compiled
    # key=none removes a setting: the dataclass default, as if the file left it out
    off = load_scenario(PERSONALIZED, ["solver.exact_hessian_on_stall=none", "solver.lbfgs_restart_every=None",
                                       "solver.lbfgs_aug_solver=none"])
    assert phases(off.solver) == (900, None, None, 0.02) and off.solver.lbfgs_aug_solver is None


def test_no_option_decides_on_measured_time(tmp_path):
    """A restart on CPU time made the answer depend on the machine's load: the option does not
    exist, and a file that sets it gets the unknown-key error, which lists lbfgs_restart_every."""
    from predgait.solve.options import SolverOptions

    assert not [f for f in SolverOptions.__dataclass_fields__ if "slowdown" in f]
    p = _child_with(tmp_path, "[solver]\n", "[solver]\nlbfgs_restart_slowdown = 1.5\n")
    with pytest.raises(ConfigError) as e:
        load_scenario(p)
    assert e.value.field == "solver.lbfgs_restart_slowdown" and "lbfgs_restart_every" in str(e.value)


@pytest.mark.parametrize("old, new, field", [
    ('name = "cp_child_personalized"\n', 'name = "cp_child_personalized"\ncolour = 1\n', "colour"),
    ("mesh_intervals = 150", "mesh_interval = 30", "problem.mesh_interval"),
    ("tol = 1e-4", "tolerance = 1e-3", "solver.tolerance"),
    ('kind = "osim"\n', 'kind = "osim"\nfriction = "smooth"\n', "model.friction"),
    ("cutoff_hz = 6.0", "cutoff = 6.0", "problem.bounds.data.files[1].cutoff"),   # an inline table in a list
    ("cutoff_hz = 6.0\nin_degrees = true\nsamples = 150", "cutoff_hz = 6.0\nsmooth = true\nin_degrees = true\nsamples = 150",
     "guess.trajectories.cp.smooth"),
])
def test_unknown_key_names_field_and_file(tmp_path, old, new, field):
    p = _child_with(tmp_path, old, new)
    with pytest.raises(ConfigError) as e:
        load_scenario(p)
    assert e.value.field == field, str(e.value)
    assert e.value.file == str(p.resolve()) and str(p.resolve()) in str(e.value)


@pytest.mark.parametrize("override, field", [
    ("problem.mesh_intervals='ten'", "problem.mesh_intervals"),
    ("problem.mesh_intervals=1", "problem.mesh_intervals"),
    ("problem.speed=-1.0", "problem.speed"),
    ("problem.final_time=[0.1, 2.0]", "problem.final_time"),
    ("problem.final_time=[1.0, 2.0, 3.0]", "problem.final_time"),
    ("problem.metabolic_weight=-0.25", "problem.metabolic_weight"),
    ("solver.max_iter='3'", "solver.max_iter"),
    ("solver.tol=0.0", "solver.tol"),
    ("solver.hessian_approximation='bfgs'", "solver.hessian_approximation"),
    ("solver.n_threads=0", "solver.n_threads"),
    ("solver.extra.acceptable_tol=[1]", "solver.extra.acceptable_tol"),
    ("model.kind='gait3d'", "model.kind"),
    ('guess.kinds=["td", "ik"]', "guess.kinds"),
    ('guess.kinds=[{previous = "no_such_result"}]', "guess.kinds[0].previous"),
    ('guess.kinds=[{resume = "no_such_result"}]', "guess.kinds[0].resume"),
])
def test_bad_value_names_field_and_file(override, field):
    with pytest.raises(ConfigError) as e:
        load_scenario(PERSONALIZED, [override])
    assert e.value.field == field or e.value.field.startswith(f"{field}["), str(e.value)
    assert str(PERSONALIZED) in str(e.value)


def test_what_the_model_decides_is_checked_when_the_problem_is_built():
    """A parameter file the data root lacks, more synergies per leg than the leg's 43 muscles, an
    edit of a muscle the model lacks: refused naming the scenario file and the field before any
    transcription."""
    from child import child_run

    for sets, field, words in ((["model.muscles.parameters='missing.mat'"], "model.muscles.parameters", "not a file"),
                               (["problem.synergies=50"], "problem.synergies", "43 muscles"),
                               (["model.muscles.edits={soleux = {fmax = 0.5}}"], "model.muscles.edits.soleux",
                                "no such muscle")):
        with pytest.raises(ConfigError) as e:
            child_run(sets=sets)
        assert e.value.field == field and words in str(e.value) and e.value.file == str(PERSONALIZED), str(e.value)


def test_the_childs_own_kind_points_to_its_config(tmp_path):
    """A scenario of the retired ``kind = "cp_child"`` is refused with the config to use."""
    p = _write(tmp_path, 'name = "t"\nguesses = ["td"]\n[model]\nkind = "cp_child"\n')
    with pytest.raises(ConfigError) as e:
        load_scenario(p)
    assert e.value.field == "model.kind" and "configs/cp_child_personalized.toml" in str(e.value)


def test_syntax_error_and_missing_file(tmp_path):
    p = _write(tmp_path, 'name = "t\n')
    with pytest.raises(ConfigError, match="not valid TOML") as e:
        load_scenario(p)
    assert e.value.file == str(p)
    with pytest.raises(ConfigError, match="not found"):
        load_scenario(tmp_path / "absent.toml")


def test_a_muscle_parameter_file_is_read_when_the_scenario_is(tmp_path):
    import shutil

    from predgait.data.subject import SubjectFiles

    mat = tmp_path / "MTParameters_mine.mat"
    shutil.copy(SubjectFiles.locate().mt_parameters("personalized"), mat)
    s = load_scenario(PERSONALIZED, [f'model.muscles.parameters="{mat}"'])
    assert s.raw["model"]["muscles"]["parameters"] == str(mat)


def test_an_earlier_result_guess_is_labelled_by_its_folder(tmp_path):
    from predgait.scenario import TRAJECTORIES_FILE

    res = tmp_path / "results" / "run1"
    res.mkdir(parents=True)
    (res / TRAJECTORIES_FILE).write_bytes(b"")
    s = load_scenario(PERSONALIZED, [f'guess.kinds=["cp", {{previous = "{res}"}}]'])
    assert s.guesses[1] == GuessSpec("previous", res.resolve()) and s.guesses[1].label == "previous:run1"


# ------------------------------------------------------------------------- overrides
@pytest.mark.parametrize("text, key, value", [
    ("problem.mesh_intervals=30", "problem.mesh_intervals", 30),
    ("tol = 1e-6", "tol", 1e-6),
    ('guess.kinds=["cp"]', "guess.kinds", ["cp"]),
    ("parameters=generic", "parameters", "generic"),   # not TOML: plain string
    ('parameters="generic"', "parameters", "generic"),
    ("description=a=b", "description", "a=b"),
])
def test_parse_override(text, key, value):
    assert parse_override(text) == (key, value)


def test_overrides_dotted_and_leaf():
    s = load_scenario(PERSONALIZED, ["problem.mesh_intervals=30", "max_iter=5", "activation_weight=100",
                                     "model.muscles.parameters=generic", 'guess.kinds=["cp"]', "problem.synergies=4",
                                     "max_wall_time_s=10"])
    p = s.raw["problem"]
    assert p["mesh_intervals"] == 30 and s.solver.max_iter == 5 and p["activation_weight"] == 100
    assert s.raw["model"]["muscles"]["parameters"] == "generic" and s.guesses == (GuessSpec("cp"),)
    assert p["synergies"] == 4 and s.solver.max_wall_time_s == 10.0 and s.overrides[0] == "problem.mesh_intervals=30"
    assert load_scenario(PERSONALIZED).mesh_intervals == 150   # the file is not changed


@pytest.mark.parametrize("text, field, words", [
    ("mesh=3", "mesh", "unknown field"),
    ("synergies=4", "synergies", "ambiguous override, use one of problem.synergies, analysis.lab.synergies"),
    ("problem.nope=3", "problem.nope", "unknown field"),
    ("mesh_intervals", "mesh_intervals", "key=value"),
])
def test_override_errors(text, field, words):
    with pytest.raises(ConfigError) as e:
        load_scenario(PERSONALIZED, [text])
    assert e.value.field == field and words in str(e.value), str(e.value)


def test_override_creates_tables_and_rejects_scalars_in_path():
    known = ["problem.weights.tracking", "problem.speed"]
    raw = apply_overrides({"name": "t"}, ["problem.weights.tracking=100", "solver.extra.acceptable_iter=5"],
                          known=known)
    assert raw == {"name": "t", "problem": {"weights": {"tracking": 100}}, "solver": {"extra": {"acceptable_iter": 5}}}
    with pytest.raises(ConfigError, match="not a table"):
        apply_overrides({"problem": 3}, ["problem.speed=1.0"], known=known)
