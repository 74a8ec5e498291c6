"""Studies whose runs start from other runs: load-time checks, the dependency graph on Dask
(order, skip on failure, resume of a half-finished chain), both warm-start kinds, the solver
profiles and the selection of the reported conditions."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from predgait.cli import main
from predgait.data.motion import write_kinematics
from child import child_setup, child_trajectory
from predgait.errors import ConfigError
from predgait.problem.guesses import solution_kinematics_guess
from predgait.solve.profiles import PROFILES
from predgait.study.conditions import select_conditions
from predgait.study.findings import changes, comparison_findings
from predgait.study.runner import RUN_RECORD, report_from_index, run_study
from predgait.study.spec import Comparison, Condition, StudyRun, dependency_order, fingerprint, load_study

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
CHILD = CONFIGS / "cp_child_personalized.toml"
#: a child solve that converges in seconds (4 mesh intervals, loose tolerance): the runs'
#: gaits mean nothing, their order, records and warm starts are what is tested
TINY = ["mesh_intervals=4", "solver.tol=1e-2", "solver.max_iter=2000", "solver.guess_workers=1"]


def _study(tmp_path: Path, runs: str, head: str = "") -> Path:
    p = tmp_path / "study.toml"
    sets = ", ".join(json.dumps(s) for s in TINY)
    p.write_text(f'name = "chain"\nscenario = "{CHILD}"\nset = [{sets}]\n{head}\n{runs}')
    return p


def _run(name, *sets):
    return f'[[run]]\nname = "{name}"\nset = [{", ".join(json.dumps(s) for s in sets)}]\n'


def test_paper_study_holds_the_34_cases_and_11_conditions():
    s = load_study(CONFIGS / "predictcpgait_paper.toml")
    cases = [r for r in s.runs if r.name[5:].isdigit()]
    assert sorted(int(r.name[5:]) for r in cases) == list(range(1, 35))
    assert {r.name: r.after for r in s.runs if r not in cases} == {"case_22_full_warm_start": ("case_01",),
                                                                    "case_26_full_warm_start": ("case_08",)}
    assert len(s.conditions) == 11
    after = {r.name: r.after for r in cases if r.after}
    assert after == {"case_13": ("case_01",), "case_22": ("case_01",), "case_30": ("case_01",),
                     "case_14": ("case_03",), "case_23": ("case_03",), "case_15": ("case_05",),
                     "case_24": ("case_05",), "case_25": ("case_07",), "case_33": ("case_07",),
                     "case_26": ("case_08",), "case_27": ("case_15",), "case_34": ("case_30",)}
    order = [r.name for r in dependency_order(s.runs)]
    assert all(order.index(a) < order.index(r) for r, deps in after.items() for a in deps)
    syn3 = next(c for c in s.conditions if c.name == "personalized_syn3")
    assert syn3.candidates == ("case_16", "case_19", "case_22", "case_25")
    assert all(g.warm == "kinematics" for r in cases for g in r.load().guesses if g.kind == "run")


def test_profile_names_settings_only(tmp_path):
    """A study's profile gives the same effective scenario (fingerprint) as its settings spelled out."""
    named = load_study(_study(tmp_path, _run("a", 'guess.kinds=["td"]'), head='profile = "reference"'))
    spelled = StudyRun("a", CHILD, PROFILES["reference"] + tuple(TINY) + ('guess.kinds=["td"]',))
    assert fingerprint(named.runs[0].load()) == fingerprint(spelled.load())
    sv = named.runs[0].load().solver
    assert sv.exact_hessian_on_stall is None and sv.lbfgs_restart_every is None and sv.lbfgs_aug_solver is None
    fast = StudyRun("b", CHILD, PROFILES["fast"]).load().solver
    assert fast.lbfgs_restart_every == 100 and fast.exact_hessian_on_stall == 0.015
    with pytest.raises(ConfigError) as e:
        load_study(_study(tmp_path, _run("a"), head='profile = "quickest"'))
    assert e.value.field == "profile"


@pytest.mark.parametrize("runs, field, text", [
    (_run("a", 'guess.kinds=[{run = "b"}]'), "run 'a'.guesses", "unknown run"),
    (_run("a", 'guess.kinds=[{run = "b"}]') + _run("b", 'guess.kinds=[{run = "c"}]') + _run("c", 'guess.kinds=[{run = "a"}]'),
     "run 'a'.guesses", "cycle: a -> b -> c -> a"),
    (_run("a", 'guess.kinds=[{run = "a"}]'), "run 'a'.guesses", "cycle: a -> a"),
    (_run("a", 'guess.kinds=[{run = "b", warm = "some"}]') + _run("b"), "guess.kinds[0].warm", "kinematics"),
    (_run("a") + '[[condition]]\nname = "x"\ncandidates = ["a", "z"]\n', "condition[0].candidates", "unknown"),
    (_run("a") + '[[condition]]\nname = "x"\ncandidates = ["a"]\n[[comparison]]\ntitle = "t"\nbaseline = "y"\n'
                 'variants = ["x"]\n', "comparison[0].baseline", "conditions"),
])
def test_bad_dependencies_are_load_time_errors(tmp_path, runs, field, text):
    with pytest.raises(ConfigError) as e:
        load_study(_study(tmp_path, runs))
    assert field in e.value.field and text in str(e.value) and "study.toml" in str(e.value)


def test_a_run_guess_outside_a_study_is_refused(tmp_path, capsys):
    rc = main(["simulate", str(CHILD), "--out", str(tmp_path / "o"), "--set", 'guess.kinds=[{run = "case_01"}]',
               "--set", "mesh_intervals=4"])
    assert rc == 2 and "only in a study" in capsys.readouterr().err


@pytest.fixture(scope="module")
def chain(tmp_path_factory):
    """a → b → c (full warm starts) converge; f stops at its iteration limit, so g, which
    starts from it, is skipped. Two workers of a local cluster."""
    tmp = tmp_path_factory.mktemp("chain")
    runs = (_run("a", 'guess.kinds=["td"]') + _run("b", 'guess.kinds=[{run = "a", warm = "full"}]', "problem.speed=1.05")
            + _run("c", 'guess.kinds=[{run = "b", warm = "full"}]', "problem.speed=1.1")
            + _run("f", 'guess.kinds=["td"]', "solver.max_iter=3")
            + _run("g", 'guess.kinds=[{run = "f", warm = "full"}]'))
    path = _study(tmp, runs)
    logs: list[str] = []
    records = run_study(load_study(path), tmp / "out", workers=2, log=logs.append)
    return path, tmp / "out", {r["run"]: r for r in records}, logs


def _times(out: Path, name: str) -> tuple[float, float]:
    rec = json.loads((out / "runs" / name / RUN_RECORD).read_text())
    t0 = float(np.datetime64(rec["started"]).astype("datetime64[s]").astype(float))
    return t0, t0 + rec["elapsed_s"]


def test_chain_runs_in_dependency_order_and_skips_after_a_failure(chain):
    _, out, recs, _ = chain
    assert [recs[n]["state"] for n in "abcfg"] == ["converged"] * 3 + ["not_converged", "skipped"]
    assert _times(out, "b")[0] >= _times(out, "a")[1] - 1 and _times(out, "c")[0] >= _times(out, "b")[1] - 1
    assert "f is not_converged" in recs["g"]["message"]
    index = {r["run"]: r for r in json.loads((out / "study.json").read_text())["runs"]}
    assert index["g"]["state"] == "skipped" and "f is not_converged" in index["g"]["message"]
    assert not (out / "runs" / "g" / RUN_RECORD).exists()
    b = json.loads((out / "runs" / "b" / "summary.json").read_text())
    assert b["guesses"][0]["guess"] == "previous:a"
    a = json.loads((out / "runs" / "a" / "summary.json").read_text())
    first = b["guesses"][0]["trace"][0]   # [iteration, objective, constraint violation] at b's start
    a_start = a["guesses"][0]["trace"][0]  # a from the TD data guess
    assert first[0] == 0 and first[2] < 0.2 * a_start[2] and a["success"]   # b starts near a's solution
    assert b["constrained_speed_m_per_s"] == pytest.approx(1.05, abs=1e-3)


def test_rerun_resumes_a_half_finished_chain(chain):
    """After b and c are interrupted (no result folders), a rerun skips a, then runs b before c;
    the skipped g is decided again (f is still not converged)."""
    path, out, recs, _ = chain
    stamp_a = (out / "runs" / "a" / RUN_RECORD).stat().st_mtime_ns
    import shutil

    for n in ("b", "c"):   # interrupted: no result folder (a result without its record would be adopted)
        shutil.rmtree(out / "runs" / n)
    logs: list[str] = []
    again = {r["run"]: r for r in run_study(load_study(path), out, workers=2, log=logs.append)}
    assert (out / "runs" / "a" / RUN_RECORD).stat().st_mtime_ns == stamp_a
    assert any(m.startswith("a: already converged") for m in logs)
    assert [again[n]["state"] for n in "abcfg"] == ["converged"] * 3 + ["not_converged", "skipped"]
    assert _times(out, "c")[0] >= _times(out, "b")[1] - 1
    assert any("3 run(s) to do" in m for m in logs)   # b, c and the skipped g


def test_kinematics_warm_start_reads_the_earlier_runs_heel_strike_cycle(chain):
    """The seed's warm start of a 4-interval result: the kinematics file's angles (rad) on the
    mesh (no filter at this sampling rate), trunk at zero, every other variable left default."""
    from predgait.data.motion import read_motion

    _, out, _, _ = chain
    setup = child_setup(N=4)
    system, zero = setup.system, child_trajectory(setup, "td")[1]
    g = solution_kinematics_guess(system, out / "runs" / "a" / "kinematics.mot", 4, zero)
    assert set(g) == {"q", "qd", "qdd"} and g["q"].shape == (len(system.coordinates), 5)
    m = read_motion(out / "runs" / "a" / "kinematics.mot", in_degrees=True)
    knee = system.coordinates.index("knee_flex_r")
    assert np.allclose(g["q"][knee, :4], np.radians(m.column("knee_flex_r")), atol=1e-9)
    assert g["q"][system.coordinates.index("lumbar_pitch")].tolist() == [0.0] * 5


def test_kinematics_warm_start_of_a_150_sample_cycle_matches_the_data_pipeline(tmp_path):
    """Written as a result's kinematics file, the CP guess comes back through the seed's warm
    start: filtered at 6 Hz once more, so within 1° (q; 0.25° RMS) of the CP guess itself."""
    setup = child_setup(N=150)
    system = setup.system
    kin, zero = child_trajectory(setup, "cp")
    write_kinematics(tmp_path / "kinematics.mot", kin.time - kin.time[0], kin.q, kin.names,
                     translations=[c for c in kin.names if "_T" in c])
    g = solution_kinematics_guess(system, tmp_path / "kinematics.mot", 150, zero)
    ref = setup.make_guess("cp").overrides()   # the config's own CP guess
    rot = [i for i, c in enumerate(system.coordinates) if "_T" not in c]
    err = g["q"][rot] - ref["q"][rot]
    assert np.max(np.abs(err)) < np.radians(1.0) and np.sqrt(np.mean(err ** 2)) < np.radians(0.25)
    assert np.max(np.abs(g["q"] - ref["q"])) > 1e-6   # it was filtered again, not copied


def _rec(state, objective, knee=(30.0, 30.0), **kw):
    return {"state": state, "summary": {"status": "Solve_Succeeded" if state == "converged" else "Maximum_Iterations_Exceeded",
                                        "objective": objective, "cot_j_per_kg_m": kw.get("cot", 3.0),
                                        "stance_knee_flexion_deg": {"right": knee[0], "left": knee[1]},
                                        "knee_rmse_deg": {"right": 10.0, "left": 12.0}, "stride_length_m": 1.0,
                                        "gait_cycle_s": 1.0, "iterations": 100, "wall_time_s": 60.0,
                                        "cost_terms": kw.get("terms", {"metabolic_energy": 0.1})}}


def test_conditions_select_the_lowest_converged_objective_and_say_where_candidates_disagree():
    recs = {"case_01": _rec("converged", 0.16), "case_02": _rec("converged", 0.155, knee=(20.0, 31.0)),
            "case_03": _rec("not_converged", 0.05), "case_04": _rec("converged", 0.1), "case_05": _rec("error", None)}
    conds = select_conditions([Condition("p", ("case_01", "case_02")), Condition("g", ("case_03", "case_04")),
                               Condition("t", ("case_05",))], recs)
    p, g, t = conds
    assert (p["case"], p["objective"]) == (2, 0.155) and [c["case"] for c in p["candidates"]] == [1, 2]
    assert len(p["disagreement"]) == 1 and "right mean stance knee flexion 30.0° against 20.0°" in p["disagreement"][0]
    assert "objective 3.2 % higher" in p["disagreement"][0]   # above the 2 % of DISAGREEMENT: named
    assert g["case"] == 4 and g["disagreement"] == []      # the lower, unconverged case 3 is never chosen
    assert t["case"] is None and t["status"] is None and t["candidates"][0]["state"] == "error"


def test_findings_state_the_changes_from_the_numbers():
    base = {"condition": "personalized", "case": 1, **_rec("converged", 0.15, cot=3.5,
                                                          terms={"metabolic_energy": 0.04})["summary"]}
    var = {"condition": "track_td", "case": 5, **_rec("converged", 0.30, knee=(10.0, 12.0), cot=4.2,
                                                      terms={"metabolic_energy": 0.05})["summary"]}
    c = changes(base, var)
    assert c["COT"] == pytest.approx((3.5, 4.2, 0.7)) and c["cost_terms"]["metabolic_energy"][2] == pytest.approx(25.0)
    text = "\n".join(comparison_findings([Comparison("TD", "personalized", ("track_td", "missing"))],
                                         [base, var]))
    assert "stance knee flexion right 30.0 → 10.0 ° (−20.0)" in text and "COT 3.50 → 4.20 J/kg/m (+0.70, +20 %)" in text
    assert "metabolic energy +25 %" in text and "optimal cost 0.1500 → 0.3000 (+100.0 %)" in text
    assert "missing against personalized: not yet comparable" in text


def test_cost_term_changes_figure_and_synergy_table(tmp_path):
    from predgait.study.findings import plot_cost_term_changes, synergy_table

    base = {"condition": "p", "case": 1, "run": "case_01", **_rec("converged", 0.15, terms={"a": 1.0, "b": 2.0})["summary"]}
    var = {"condition": "t", "case": 5, "run": "case_05", **_rec("converged", 0.3, terms={"a": 1.5, "b": 1.0})["summary"]}
    path = plot_cost_term_changes([Comparison("TD", "p", ("t",))], [base, var], tmp_path / "c.png")
    assert path.stat().st_size > 5_000
    assert plot_cost_term_changes([Comparison("TD", "p", ("t",))], [base], tmp_path / "d.png") is None
    sim = {"n": 4, "vaf": 0.9, "mean_weights_r": 0.3, "mean_weights_r2": -1.0, "mean_activations_r": 0.5}
    rows = synergy_table([base, var], {"case_01": {"synergy_similarity": {"r": sim}}})
    assert rows == [["p", "right", "4", "0.900", "0.30", "-1.00", "0.50"]]


def test_report_is_rebuilt_from_the_study_folder_alone(chain, tmp_path):
    _, out, _, _ = chain
    index = json.loads((out / "study.json").read_text())
    index["conditions"] = [{"name": "slow", "candidates": ["a", "f"], "description": ""},
                           {"name": "fast", "candidates": ["c"], "description": ""}]
    index["comparisons"] = [{"title": "Speed", "baseline": "slow", "variants": ["fast"]}]
    (out / "study.json").write_text(json.dumps(index))
    assert main(["report", str(out)]) == 0
    report = (out / "report.md").read_text()
    assert "## Findings" in report and "**fast** (case c) against **slow** (case a)" in report
    conds = json.loads((out / "conditions.json").read_text())
    assert [c["run"] for c in conds] == ["a", "c"]
    assert (out / "figures" / "speed" / "comparison_kinematics.png").is_file()
    assert main(["report", str(tmp_path)]) == 2


def test_right_heel_strike_threshold_is_an_analysis_setting(tmp_path):
    """Case 34's 28 N: a scenario field that changes the fingerprint only when set, and survives
    the written scenario.toml."""
    from predgait.scenario import load_scenario, scenario_from_dict
    import tomllib

    plain = load_scenario(CHILD)
    set28 = load_scenario(CHILD, ["analysis.right_heel_strike_threshold=28.0"])
    assert plain.right_heel_strike_threshold is None
    assert "right_heel_strike_threshold" not in plain.to_dict().get("analysis", {})
    assert set28.right_heel_strike_threshold == 28.0 and fingerprint(set28) != fingerprint(plain)
    back = scenario_from_dict(tomllib.loads(set28.to_toml()))
    assert back.right_heel_strike_threshold == 28.0 and fingerprint(back) == fingerprint(set28)
    with pytest.raises(ConfigError) as e:
        load_scenario(CHILD, ["analysis.right_heel_strike_threshold=-3"])
    assert e.value.field == "analysis.right_heel_strike_threshold"


def test_only_runs_the_named_runs(chain, tmp_path):
    """--only: the named runs run (here c again after its result is removed), the others are
    left as they are; an unknown name is refused."""
    path, out, _, _ = chain
    import shutil

    shutil.rmtree(out / "runs" / "c")
    logs: list[str] = []
    recs = {r["run"]: r for r in run_study(load_study(path), out, workers=1, log=logs.append, only=("c",))}
    assert recs["c"]["state"] == "converged" and any("1 run(s) to do" in m for m in logs)
    assert recs["f"]["state"] == "not_converged"   # not named: its last record, from its partial folder
    assert recs["g"]["state"] == "pending"         # skipped runs leave no record
    with pytest.raises(ConfigError) as e:
        run_study(load_study(path), out, only=("zz",))
    assert e.value.field == "--only"


def test_a_result_without_its_record_is_adopted(chain):
    """A converged result whose run.json was lost (the run ended between moving its result into
    place and writing its record): its scenario.toml is the run's scenario, so it is adopted,
    not solved again."""
    path, out, _, _ = chain
    (out / "runs" / "a" / RUN_RECORD).unlink()
    logs: list[str] = []
    recs = {r["run"]: r for r in run_study(load_study(path), out, workers=1, log=logs.append)}
    assert recs["a"]["state"] == "converged" and recs["a"]["adopted"] is True
    assert any(m.startswith("a: already converged") for m in logs)
    assert [recs[n]["state"] for n in "bc"] == ["converged"] * 2
