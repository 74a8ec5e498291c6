"""Spasticity-gain estimation: the stored trials, a synthetic stretch with known gains, the gains
file in the prediction, and bad inputs."""
from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline

from predgait.cli import main
from predgait.data.neuro import load_gains_json
from predgait.data.stretch import load_stretch_trials, write_stretch_json
from predgait.data.subject import SubjectFiles
from predgait.errors import DataError
from predgait.problem.gain_estimation import STEEPNESS, TAU, radau_matrices
from predgait.study.estimate import estimate_joint


@pytest.fixture(scope="module")
def knee():
    return load_stretch_trials(SubjectFiles.locate().check().spasticity_dir, "knee")


def test_trials_and_their_bounds_come_from_the_samples(knee):
    assert [t.window for t in knee] == [(5.89, 6.74), (6.155, 7.005), (5.275, 6.125)]
    assert knee[0].muscles == ("bi_fem_lh", "semimem", "semiten") and knee[0].emg.shape == (3, 171)
    assert knee[0].emg_max == pytest.approx([0.34224783, 0.31040597, 0.04496592], abs=1e-8)   # stored path bounds
    ini, fin = knee[0].endpoint_bounds()
    assert ini == pytest.approx([0.06623865, 0.06007597, 0.00870271], abs=1e-8)   # stored event bounds
    tau, C, B = radau_matrices(3)
    assert B.sum() == pytest.approx(1.0) and B[1:] == pytest.approx([(16 - 6 ** 0.5) / 36, (16 + 6 ** 0.5) / 36, 1 / 9])


def _synthetic(trial, gF, gdF, noise, seed):
    """The trial with its EMG replaced by b0 + the feedback of known gains, plus Gaussian noise."""
    f = CubicSpline(trial.time, trial.ftilde, axis=1)
    df = CubicSpline(trial.time, trial.dftilde, axis=1)
    sig = lambda s, th: 0.5 * np.tanh(STEEPNESS * (s - th)) + 0.5  # noqa: E731
    n = len(trial.muscles)

    def rhs(t, e):
        a, b = f(t), df(t)
        return (-e + np.concatenate([gF * a * sig(a, trial.threshold), gdF * b * sig(b, 0.0)])) / TAU

    e = solve_ivp(rhs, trial.window, np.zeros(2 * n), t_eval=trial.time, rtol=1e-10, atol=1e-12, max_step=1e-3).y
    emg = trial.baseline[:, None] + e[:n] + e[n:]
    emg = np.clip(emg + np.random.default_rng(seed).normal(0.0, noise, emg.shape), 0.0, None)
    return replace(trial, emg=emg)


def test_known_gains_are_recovered_from_noisy_synthetic_emg(knee):
    """Gains of the order of the child's, EMG noise of SD 0.005 (about 2 % of the hamstrings'
    peak): force gains within 3 %, force-rate gains within 15 % (the objective is flatter in them)."""
    gF, gdF = np.array([0.25, 0.35, 0.1]), np.array([0.08, 0.12, 0.04])
    trials = [_synthetic(t, gF, gdF, 0.005, seed=i) for i, t in enumerate(knee)]
    est = estimate_joint(trials, intervals_per_s=100.0)
    assert est["success"]
    assert np.max(np.abs(est["gains"]["force"] / gF - 1)) < 0.03
    assert np.max(np.abs(est["gains"]["force_rate"] / gdF - 1)) < 0.15
    noiseless = estimate_joint([_synthetic(t, gF, gdF, 0.0, seed=0) for t in knee], intervals_per_s=100.0)
    assert np.max(np.abs(noiseless["gains"]["force"] / gF - 1)) < 0.005   # only the transcription's error


def test_json_trials_give_the_same_estimate_and_feed_the_prediction(knee, tmp_path):
    from child import child_scenario
    from predgait.scenario_setup import problem_from_scenario

    write_stretch_json(tmp_path / "knee.json", knee)
    back = load_stretch_trials(tmp_path / "knee.json", "knee")
    assert np.array_equal(back[1].emg, knee[1].emg) and back[2].window == knee[2].window
    files = SubjectFiles.locate().check()
    cfg = tmp_path / "est.toml"
    cfg.write_text(f'[spasticity]\ntrials = {{knee = "knee.json", ankle = "{files.spasticity_dir}"}}\n'
                   'intervals_per_s = 60\n')
    assert main(["estimate", "spasticity", str(cfg), "--out", str(tmp_path / "out")]) == 0
    gains = json.loads((tmp_path / "out" / "gains.json").read_text())
    assert gains["units"]["force_rate_gain_s"] == "s" and set(gains["muscles"]) == {
        "bi_fem_lh", "semimem", "semiten", "gas_med", "gas_lat"}
    comp = json.loads((tmp_path / "out" / "comparison.json").read_text())
    assert set(comp) == {"ankle"}   # the JSON trials carry no stored estimate
    sc = child_scenario(sets=[f'problem.spasticity.gains="{tmp_path / "out" / "gains.json"}"'])
    spec = problem_from_scenario(sc.raw, sc.data_root)[2].spasticity
    assert spec.muscles[:5] == ("bi_fem_lh_l", "semimem_l", "semiten_l", "gas_med_l", "gas_lat_l")
    assert spec.g_force[0] == pytest.approx(gains["muscles"]["bi_fem_lh"]["force_gain"])


@pytest.mark.parametrize("edit, field", [
    (lambda d: d["trials"][0].pop("emg"), "trials[0].emg"),
    (lambda d: d["trials"][1].update(ftilde=d["trials"][1]["ftilde"][:2]), "trials[1].ftilde"),
    (lambda d: d["trials"][0].update(time=d["trials"][0]["time"][:-5]), "trials[0].ftilde"),
    (lambda d: d.update(joint="hip"), "joint"),
])
def test_bad_trials_name_the_file_and_field(knee, tmp_path, edit, field):
    p = write_stretch_json(tmp_path / "k.json", knee)
    d = json.loads(p.read_text())
    edit(d)
    p.write_text(json.dumps(d))
    with pytest.raises(DataError) as e:
        load_stretch_trials(p, "knee")
    assert e.value.field == field and "k.json" in str(e.value)


def test_a_gains_file_without_a_muscle_is_refused(tmp_path):
    p = tmp_path / "gains.json"
    p.write_text(json.dumps({"muscles": {"bi_fem_lh": {"force_gain": 0.1}}}))
    with pytest.raises(DataError) as e:
        load_gains_json(p)
    assert e.value.field == "muscles.semimem"


def test_scenario_names_a_gains_file(tmp_path):
    from predgait.errors import ConfigError
    from predgait.scenario import load_scenario

    from pathlib import Path
    child = Path(__file__).resolve().parents[1] / "configs" / "cp_child_personalized.toml"
    with pytest.raises(ConfigError) as e:
        load_scenario(child, [f'problem.spasticity.gains="{tmp_path / "none.json"}"'])
    assert e.value.field == "problem.spasticity.gains"
    (tmp_path / "g.json").write_text("{}")
    with pytest.raises(DataError) as e:   # checked when the scenario is read, not at solve time
        load_scenario(child, [f'problem.spasticity.gains="{tmp_path / "g.json"}"'])
    assert e.value.field == "muscles"
    one = {"force_gain": 0.1, "force_rate_gain_s": 0.02, "force_threshold": 0.05, "force_rate_threshold_per_s": 0.0}
    names = ("bi_fem_lh", "semimem", "semiten", "gas_med", "gas_lat")
    (tmp_path / "g.json").write_text(json.dumps({"muscles": {m: one for m in names}}))
    sc = load_scenario(child, [f'problem.spasticity.gains="{tmp_path / "g.json"}"'])
    assert sc.raw["problem"]["spasticity"]["gains"] == str(tmp_path / "g.json") and "[problem.spasticity]" in sc.to_toml()
    bad = {"muscles": {**{m: one for m in names}, "semiten": {**one, "force_gain": "high"}}}
    (tmp_path / "g.json").write_text(json.dumps(bad))
    with pytest.raises(DataError) as e:
        load_gains_json(tmp_path / "g.json")
    assert e.value.field == "muscles.semiten.force_gain"
