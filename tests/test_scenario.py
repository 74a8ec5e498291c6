"""Scenario files: parsing of the shipped configs, validation messages, --set overrides."""
from pathlib import Path

import pytest

from predgait.errors import ConfigError
from predgait.scenario import (TRAJECTORIES_FILE, GuessSpec, apply_overrides, load_scenario, parse_override,
                               scenario_from_dict)

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
PERSONALIZED = CONFIGS / "predictcpgait_personalized.toml"
GENERIC = CONFIGS / "predictcpgait_generic.toml"


def _write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


MINIMAL = 'name = "t"\nguesses = ["td"]\n'


@pytest.mark.parametrize("path, mt", [(PERSONALIZED, "personalized"), (GENERIC, "generic")])
def test_shipped_configs(path, mt):
    s = load_scenario(path)
    # the name the paper study's records were fingerprinted with (the file was cp_child_*.toml then)
    assert s.name == path.stem.replace("predictcpgait", "cp_child") and s.file == path.resolve()
    assert s.model.kind == "cp_child" and s.model.muscle_parameters == mt and s.model.contact_friction == "reference"
    p = s.problem
    assert (p.mesh_intervals, p.collocation_degree, p.speed, p.synergies, p.spasticity, p.track_td) == \
           (150, 3, 1.0, 0, False, False)
    w = p.weights
    assert (w.metabolic, w.activation, w.acceleration, w.passive_torque, w.trunk_excitation, w.rates,
            w.tracking, w.metabolic_exponent, w.activation_exponent) == (0.25, 2500, 50, 1000, 0.1, 0.001, 0, 2, 10)
    assert [g.kind for g in s.guesses] == ["td", "cp"]
    o = s.solver
    assert (o.tol, o.max_iter, o.hessian_approximation, o.mu_strategy, o.max_wall_time_s) == \
           (1e-4, 20000, "limited-memory", "adaptive", None)
    assert s.data_root.is_dir()


def test_round_trip_through_toml(tmp_path):
    s = load_scenario(PERSONALIZED, ["solver.max_wall_time_s=60", "solver.extra.acceptable_tol=1e-3",
                                     "final_time=[0.2, 1.5, 0.9]"])
    again = load_scenario(_write(tmp_path, s.to_toml()))
    assert again.to_dict() == s.to_dict()
    assert again.solver.extra == {"acceptable_tol": 1e-3} and again.problem.final_time == (0.2, 1.5, 0.9)
    s2 = load_scenario(PERSONALIZED, ["solver.exact_hessian_after=500", "solver.mesh_continuation=[30, 60]",
                                      "solver.compiled=true"])
    again = load_scenario(_write(tmp_path, s2.to_toml()))
    assert again.to_dict() == s2.to_dict()
    assert again.solver.exact_hessian_after == 500 and again.solver.mesh_continuation == (30, 60)
    def phases(o):
        return o.exact_hessian_after, o.lbfgs_restart_every, o.exact_hessian_on_stall, o.stall_infeasibility

    assert again.solver.compiled is True and phases(s.solver) == (900, None, 0.015, 0.02)
    def lbfgs(o):
        return o.lbfgs_mu_globalization, o.lbfgs_mu_oracle, o.lbfgs_aug_solver

    assert lbfgs(s.solver) == ("never-monotone-mode", "loqo", "extended")
    generic = load_scenario(PERSONALIZED.with_name("predictcpgait_generic.toml")).solver
    assert phases(generic) == (900, 300, 0.08, 0.05)
    assert lbfgs(generic) == ("never-monotone-mode", "loqo", "extended")
    # key=none removes a setting: the dataclass default, as if the file left it out
    off = load_scenario(PERSONALIZED, ["solver.exact_hessian_on_stall=none", "solver.lbfgs_restart_every=None",
                                       "solver.lbfgs_aug_solver=none"])
    assert phases(off.solver) == (900, None, None, 0.02) and off.solver.lbfgs_aug_solver is None


def test_no_option_decides_on_measured_time(tmp_path):
    """A restart on CPU time made the answer depend on the machine's load: the option does not
    exist, and a file that sets it gets the unknown-key error, which lists lbfgs_restart_every."""
    from predgait.solve.options import SolverOptions

    assert not [f for f in SolverOptions.__dataclass_fields__ if "slowdown" in f]
    text = PERSONALIZED.read_text().replace("[solver]\n", "[solver]\nlbfgs_restart_slowdown = 1.5\n", 1)
    with pytest.raises(ConfigError) as e:
        load_scenario(_write(tmp_path, text))
    assert e.value.field == "solver.lbfgs_restart_slowdown" and "lbfgs_restart_every" in str(e.value)


def test_defaults_of_a_minimal_file(tmp_path):
    s = load_scenario(_write(tmp_path, MINIMAL))
    assert s.problem.mesh_intervals == 150 and s.solver.tol == 1e-4 and s.model.muscle_parameters == "personalized"
    assert s.guesses == (GuessSpec("td"),)


@pytest.mark.parametrize("text, field", [
    (MINIMAL + "colour = 1\n", "colour"),
    (MINIMAL + "[problem]\nmesh_interval = 30\n", "problem.mesh_interval"),
    (MINIMAL + "[problem.weights]\nactivations = 1.0\n", "problem.weights.activations"),
    (MINIMAL + "[solver]\ntolerance = 1e-3\n", "solver.tolerance"),
    (MINIMAL + "[model]\nfriction = 'smooth'\n", "model.friction"),
    (MINIMAL + "[problem]\nmin_separation_toes = 0.1\n", "problem.min_separation_toes"),
    ('name = "t"\nguesses = [{previous = "x", weight = 2}]\n', "guesses[0].weight"),
])
def test_unknown_key_names_field_and_file(tmp_path, text, field):
    p = _write(tmp_path, text)
    with pytest.raises(ConfigError) as e:
        load_scenario(p)
    assert e.value.field == field and e.value.file == str(p.resolve())
    assert f"'{field}'" in str(e.value) and str(p.resolve()) in str(e.value) and "unknown key" in str(e.value)


@pytest.mark.parametrize("text, field, words", [
    ("[problem]\nmin_separation_calcn = -0.1\n", "problem.min_separation_calcn", "distance"),
    ("[problem]\nmesh_intervals = 'ten'\n", "problem.mesh_intervals", "integer"),
    ("[problem]\nmesh_intervals = 30.0\n", "problem.mesh_intervals", "integer"),
    ("[problem]\nspasticity = 1\n", "problem.spasticity", "valid boolean"),
    ("[problem.weights]\nactivation = true\n", "problem.weights.activation", "number"),
    ("[problem]\nfinal_time = [0.1, 2.0]\n", "problem.final_time", "array of 3"),
    ("[problem]\nfinal_time = [0.1, 'a', 1.0]\n", "problem.final_time[1]", "number"),
    ("[solver]\nmax_iter = '3'\n", "solver.max_iter", "integer"),
    ("[solver]\nextra = {acceptable_tol = [1]}\n", "solver.extra.acceptable_tol", "string or a finite number"),
    ("[model]\nmuscle_parameters = 2\n", "model.muscle_parameters", "personalized"),
    ("problem = 3\n", "problem", "table"),
])
def test_wrong_type_names_field(tmp_path, text, field, words):
    p = _write(tmp_path, MINIMAL + text)
    with pytest.raises(ConfigError) as e:
        load_scenario(p)
    assert e.value.field == field, str(e.value)
    assert words in str(e.value) and str(p.resolve()) in str(e.value)


@pytest.mark.parametrize("text, field", [
    ("[problem]\nmesh_intervals = 1\n", "problem.mesh_intervals"),
    ("[problem]\nspeed = -1.0\n", "problem.speed"),
    ("[problem]\nspeed = nan\n", "problem.speed"),
    ("[problem]\nfinal_time = [1.0, 2.0, 3.0]\n", "problem.final_time"),
    ("[problem]\nsynergies = 50\n", "problem.synergies"),
    ("[problem]\ntrack_td = true\n", "problem.weights.tracking"),
    ("[problem.weights]\nmetabolic = -0.25\n", "problem.weights.metabolic"),
    ("[solver]\ntol = 0.0\n", "solver.tol"),
    ("[solver]\nmax_iter = -1\n", "solver.max_iter"),
    ("[solver]\nhessian_approximation = 'bfgs'\n", "solver.hessian_approximation"),
    ("[solver]\nmu_strategy = 'fast'\n", "solver.mu_strategy"),
    ("[solver]\nn_threads = 0\n", "solver.n_threads"),
    ("[solver]\nmax_wall_time_s = 0.0\n", "solver.max_wall_time_s"),
    ("[model]\nkind = 'gait3d'\n", "model.kind"),
    ("[model]\ncontact_friction = 'sticky'\n", "model.contact_friction"),
    ("[model]\nmuscle_parameters = 'missing.mat'\n", "model.muscle_parameters"),
])
def test_bad_value_names_field(tmp_path, text, field):
    p = _write(tmp_path, MINIMAL + text)
    with pytest.raises(ConfigError) as e:
        load_scenario(p)
    assert e.value.field == field, str(e.value)
    assert str(p.resolve()) in str(e.value)


@pytest.mark.parametrize("text, field", [
    ('guesses = ["td"]\n', "name"),
    ('name = "t"\n', "guesses"),
    ('name = "a b"\nguesses = ["td"]\n', "name"),
    ('name = "t"\nguesses = []\n', "guesses"),
    ('name = "t"\nguesses = ["td", "ik"]\n', "guesses[1]"),
    ('name = "t"\nguesses = ["td", "td"]\n', "guesses[1]"),
    ('name = "t"\nguesses = [3]\n', "guesses[0]"),
    ('name = "t"\nguesses = [{previous = "no_such_result"}]\n', "guesses[0].previous"),
    ('name = "t"\nguesses = [{resume = "no_such_result"}]\n', "guesses[0].resume"),
    ('name = "t"\nguesses = [{resume = ".", guess = 3}]\n', "guesses[0].guess"),
    ('name = "t"\nguesses = [{resume = ".", previous = "."}]\n', "guesses[0]"),
    ('name = "t"\nguesses = ["td"]\ndata_root = "no_such_folder"\n', "data_root"),
])
def test_top_level_errors(tmp_path, text, field):
    with pytest.raises(ConfigError) as e:
        load_scenario(_write(tmp_path, text))
    assert e.value.field == field, str(e.value)


def test_syntax_error_and_missing_file(tmp_path):
    p = _write(tmp_path, 'name = "t\n')
    with pytest.raises(ConfigError, match="not valid TOML") as e:
        load_scenario(p)
    assert e.value.file == str(p)
    with pytest.raises(ConfigError, match="not found"):
        load_scenario(tmp_path / "absent.toml")


def test_relative_paths_resolve_against_the_file(tmp_path):
    res = tmp_path / "results" / "run1"
    res.mkdir(parents=True)
    (res / TRAJECTORIES_FILE).write_bytes(b"")
    (tmp_path / "data").mkdir()
    sub = tmp_path / "cfg"
    sub.mkdir()
    p = _write(sub, 'name = "t"\ndata_root = "../data"\nguesses = ["cp", {previous = "../results/run1"}]\n')
    s = load_scenario(p)
    assert s.data_root == (tmp_path / "data").resolve()
    assert s.guesses[1] == GuessSpec("previous", res.resolve()) and s.guesses[1].label == "previous:run1"
    assert s.to_dict()["guesses"] == ["cp", {"previous": str(res.resolve())}]


def test_muscle_parameter_file(tmp_path):
    import shutil

    from predgait.data.subject import SubjectFiles

    mat = tmp_path / "MTParameters_mine.mat"
    shutil.copy(SubjectFiles.locate().mt_parameters("personalized"), mat)   # read at load time
    s = scenario_from_dict({"name": "t", "guesses": ["td"], "model": {"muscle_parameters": mat.name}},
                           base_dir=tmp_path)
    assert s.model.muscle_parameters == str(mat.resolve())


# ------------------------------------------------------------------------- overrides
@pytest.mark.parametrize("text, key, value", [
    ("problem.mesh_intervals=30", "problem.mesh_intervals", 30),
    ("tol = 1e-6", "tol", 1e-6),
    ("spasticity=true", "spasticity", True),
    ('guesses=["cp"]', "guesses", ["cp"]),
    ("muscle_parameters=generic", "muscle_parameters", "generic"),   # not TOML: plain string
    ('muscle_parameters="generic"', "muscle_parameters", "generic"),
    ("description=a=b", "description", "a=b"),
])
def test_parse_override(text, key, value):
    assert parse_override(text) == (key, value)


def test_overrides_dotted_and_leaf():
    s = load_scenario(PERSONALIZED, ["problem.mesh_intervals=30", "max_iter=5", "activation=100",
                                     "muscle_parameters=generic", 'guesses=["cp"]', "synergies=4",
                                     "max_wall_time_s=10"])
    assert s.problem.mesh_intervals == 30 and s.solver.max_iter == 5 and s.problem.weights.activation == 100.0
    assert s.model.muscle_parameters == "generic" and s.guesses == (GuessSpec("cp"),) and s.problem.synergies == 4
    assert s.solver.max_wall_time_s == 10.0
    assert s.overrides[0] == "problem.mesh_intervals=30"
    base = load_scenario(PERSONALIZED)
    assert base.problem.mesh_intervals == 150   # the file is not changed


@pytest.mark.parametrize("text, field, words", [
    ("mesh_intervals=thirty", "problem.mesh_intervals", "integer"),
    ("problem.weights.activation=-1", "problem.weights.activation", "non-negative"),
    ("mesh=3", "mesh", "unknown field"),
    ("problem.nope=3", "problem.nope", "unknown field"),
    ("mesh_intervals", "mesh_intervals", "key=value"),
])
def test_override_errors(text, field, words):
    with pytest.raises(ConfigError) as e:
        load_scenario(PERSONALIZED, [text])
    assert e.value.field == field and words in str(e.value), str(e.value)


def test_override_creates_tables_and_rejects_scalars_in_path():
    raw = apply_overrides({"name": "t"}, ["problem.weights.tracking=100", "solver.extra.acceptable_iter=5"])
    assert raw == {"name": "t", "problem": {"weights": {"tracking": 100}}, "solver": {"extra": {"acceptable_iter": 5}}}
    with pytest.raises(ConfigError, match="not a table"):
        apply_overrides({"problem": 3}, ["problem.speed=1.0"])
