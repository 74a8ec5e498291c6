"""Muscle-parameter estimation: the child's gait cycles, recovery of known lengths from noisy
synthetic data, the written parameter file in the prediction, and bad inputs."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import scipy.io as sio
from scipy.interpolate import CubicSpline

from predgait.cli import main
from predgait.data.gait_trials import GaitTrial, load_gait_trials
from predgait.data.predictcpgait import load_mt_parameters, write_mt_parameters
from predgait.data.subject import SubjectFiles
from predgait.errors import ConfigError, DataError
from predgait.physics.polynomials import MusclePolynomial, MusclePolynomials, load_reference_polynomials, \
    monomial_exponents
from predgait.problem.model_description import packaged_description
from predgait.problem.systems import muscle_parameters_of


def mt_parameters(files, variant: str):
    """The child's MT parameters 'generic', 'personalized' or of a .mat file, as its model
    description reads them."""
    desc = packaged_description("cp_child").with_updates(muscles={"parameters": str(variant)})
    return muscle_parameters_of(desc, None, files.root)
from predgait.problem.parameter_estimation import (REFERENCE_WEIGHTS, EmgPair, LegData,
                                                   parameter_estimation_problem)
from predgait.study.muscle_parameters import load_parameter_config, solve_problem


@pytest.fixture(scope="module")
def files():
    return SubjectFiles.locate().check()


def test_cycles_have_their_recorded_durations(files):
    """The durations recovered from the angles and their rates are the cycle windows of the
    recordings (s): left 1.02, 1.07, 1.01; right 1.05, 1.05, 1.01, 0.99."""
    left, right = load_gait_trials(files.experimental("l"), "l"), load_gait_trials(files.experimental("r"), "r")
    assert [t.duration for t in left] == pytest.approx([1.02, 1.07, 1.01], abs=1e-9)
    assert [t.duration for t in right] == pytest.approx([1.05, 1.05, 1.01, 0.99], abs=1e-9)
    t = right[0]
    assert t.coordinates[3] == "knee_flex_r" and t.q.shape == t.torques.shape == (6, 100)
    assert t.channels == ("REF", "BIF", "MEH", "TIA", "GAS", "SOL", "GLU") and t.emg.shape == (7, 100)
    assert np.degrees(t.q[3]).min() == pytest.approx(37.0, abs=3.0)        # the crouch: knee never straight


# ------------------------------------------------------------------------------------ synthetic
COORDS = ("knee_flex_r", "ankle_flex_r")
MUSCLES = ("gas_med_r", "soleus_r")
CODES = ("GAS", "SOL")
TRUE_LMO = np.array([0.8, 1.25])      # ratios to generic
TRUE_LTS = np.array([0.97, 0.97])
WINDOW_S, SAMPLES = 0.6, 51           # stance phase of three right cycles, 85 Hz
EMG_PER_ACTIVATION = 0.05             # a.u. of the synthetic envelope per unit activation


def _on_knee_and_ankle(poly: MusclePolynomials) -> MusclePolynomials:
    """The polynomials with every other coordinate held at 0: the monomials without them."""
    out = []
    for m in poly.muscles:
        kept = tuple(c for c in m.coordinates if c in COORDS)
        cols = [m.coordinates.index(c) for c in kept]
        drop = [i for i, c in enumerate(m.coordinates) if c not in COORDS]
        basis = {tuple(e): i for i, e in enumerate(monomial_exponents(len(kept), m.order))}
        coef = np.zeros(len(basis))
        for c, e in zip(m.coefficients, m.exponents):
            if all(e[i] == 0 for i in drop):
                coef[basis[tuple(e[cols])]] += c
        out.append(MusclePolynomial(m.name, kept, m.order, coef))
    return MusclePolynomials(COORDS, out)


def _stance_trials(files) -> list[GaitTrial]:
    """The first 0.6 s of three right cycles, knee and ankle only, with activation patterns
    (smooth bursts over a baseline, shifted per cycle) in place of EMG."""
    out = []
    for k, c in enumerate(load_gait_trials(files.experimental("r"), "r")[:3]):
        idx = [c.coordinates.index(x) for x in COORDS]
        t = np.linspace(0.0, WINDOW_S, SAMPLES)
        at = lambda a: CubicSpline(c.time, a[idx], axis=1)(t)  # noqa: E731
        bursts = np.vstack([0.05 + amp * np.exp(-0.5 * ((t / WINDOW_S - centre - 0.1 * k) / 0.15) ** 2)
                            for centre, amp in ((0.2, 0.5), (0.35, 0.45))])
        out.append(GaitTrial(c.name, "r", WINDOW_S, COORDS, at(c.q), at(c.qdot), at(c.torques), CODES, bursts))
    return out


def _fixed(problem, values: dict):
    for name, v in values.items():
        sl = problem.blocks[name].slice
        problem.lbx[sl] = problem.ubx[sl] = problem.x0[sl] = v
    return problem


def _synthetic_data(files, seed: int = 0):
    """Cycles whose torques and EMG come from the EMG-informed muscle-redundancy solution with the
    true lengths (on one mesh interval per sample), plus noise: torque SD 0.5 N·m, EMG SD 2 % of
    a full activation's envelope. Returns (generic parameters, polynomials, cycles)."""
    poly = _on_knee_and_ankle(load_reference_polynomials("r", files.root).subset(MUSCLES))
    generic = mt_parameters(files, "generic").select(MUSCLES)
    trials = _stance_trials(files)
    pairs = tuple(EmgPair(c, m) for c, m in zip(CODES, MUSCLES))
    gen = parameter_estimation_problem([LegData("r", generic, poly, trials, pairs, "synthetic")], SAMPLES - 1)
    peaks = [max(t.channel(c).max() for t in trials) for c in CODES]
    res = solve_problem(_fixed(gen, {"r.lMo_ratio": TRUE_LMO, "r.lTs_ratio": TRUE_LTS, "r.emg_scale": peaks}))
    assert res["success"]
    u, rng, out = gen.unpack(res["x"]), np.random.default_rng(seed), []
    for k, t in enumerate(trials):
        F, a = u[f"r.trial{k}.FT"], u[f"r.trial{k}.a"]          # at the samples
        _, ma = poly.evaluate(t.q.T)
        tau = np.einsum("snk,ns->ks", generic.fmax[None, :, None] * ma, F)
        emg = np.clip(EMG_PER_ACTIVATION * (a + rng.normal(0.0, 0.02, a.shape)), 0.0, None)
        out.append(replace(t, torques=tau + rng.normal(0.0, 0.5, tau.shape), emg=emg))
    return generic, poly, out


def test_known_lengths_are_recovered_from_noisy_synthetic_data(files):
    """Gastrocnemius medialis and soleus of the child's right leg over its knee and ankle motion,
    lengths 20–25 % (lMo) and 3 % (lTs) from generic; the estimate, on half the generating mesh,
    from the generic guess. With the program's data terms (torques through the reserves, EMG
    misfit, rate terms): lMo within 15 %, lTs within 1.5 %, the EMG scale factors within 15 %
    (over noise seeds 0–7 the largest errors were 12 %, 1.0 % and 13 %). The reference's
    regularization (W_a·∫a², W_lMo·Σ lMo) pulls the lengths off the data's optimum by design:
    with it, both lMo are lower."""
    generic, poly, data = _synthetic_data(files)
    pairs = tuple(EmgPair(c, m) for c, m in zip(CODES, MUSCLES))
    leg = LegData("r", generic, poly, data, pairs, "synthetic")
    data_terms = replace(REFERENCE_WEIGHTS, activation=0.0, optimal_fiber_length=0.0)
    est = parameter_estimation_problem([leg], 25, weights=data_terms)
    res = solve_problem(est)
    assert res["success"]
    u = est.unpack(res["x"])
    lmo, lts = u["r.lMo_ratio"].ravel(), u["r.lTs_ratio"].ravel()
    assert np.max(np.abs(lmo / TRUE_LMO - 1)) < 0.15
    assert np.max(np.abs(lts / TRUE_LTS - 1)) < 0.015
    true_scale = [max(t.channel(c).max() for t in data) / EMG_PER_ACTIVATION for c in CODES]
    assert np.max(np.abs(u["r.emg_scale"].ravel() / true_scale - 1)) < 0.15
    ref = parameter_estimation_problem([leg], 25)
    r2 = solve_problem(ref)
    assert r2["success"] and np.all(ref.unpack(r2["x"])["r.lMo_ratio"].ravel() < lmo)


# ------------------------------------------------------------------------------------ outputs
def test_a_written_parameter_file_reads_back_and_feeds_the_prediction(files, tmp_path):
    from pathlib import Path

    from predgait.scenario import load_scenario

    table = load_mt_parameters(files.mt_parameters("generic"))
    table = replace(table, lMo=table.lMo * 0.9, vmax=table.lMo * 9.0)
    p = write_mt_parameters(tmp_path / "MTParameters_estimated.mat", table)
    back = load_mt_parameters(p)
    assert np.array_equal(back.as_matrix(), table.as_matrix())
    assert mt_parameters(files, str(p)).lopt == pytest.approx(table.lMo)
    child = Path(__file__).resolve().parents[1] / "configs" / "cp_child_personalized.toml"
    sc = load_scenario(child, [f'model.muscles.parameters="{p}"'])
    assert sc.raw["model"]["muscles"]["parameters"] == str(p)


def test_the_command_writes_parameters_report_and_comparison(files, tmp_path):
    """One leg on a coarse mesh: the files of docs/muscle-parameter-estimation.md, "Outputs"."""
    import json

    cfg = tmp_path / "mp.toml"
    cfg.write_text(f'[muscle_parameters]\ntrials = {{r = "{files.experimental("r")}"}}\nmesh_intervals = 5\n')
    out = tmp_path / "out"
    assert main(["estimate", "muscle-parameters", str(cfg), "--out", str(out)]) == 0
    est, gen = load_mt_parameters(out / "MTParameters_estimated.mat"), load_mt_parameters(files.mt_parameters("generic"))
    assert np.array_equal(est.lMo[:43], gen.lMo[:43]) and not np.array_equal(est.lMo[43:], gen.lMo[43:])
    assert est.vmax == pytest.approx(10 * est.lMo) and np.array_equal(est.FMo, gen.FMo)
    rep = json.loads((out / "fit_report.json").read_text())
    assert rep["solver"]["status"] == "Solve_Succeeded" and list(rep["legs"]) == ["r"]
    cycle = rep["legs"]["r"]["cycles"][0]
    assert cycle["duration_s"] == pytest.approx(1.05) and set(cycle["torques"]) == set(load_gait_trials(
        files.experimental("r"), "r")[0].coordinates)
    assert [e["channel"] for e in rep["legs"]["r"]["emg"]][:3] == ["RREF", "RBIF", "RMEH"]
    comp = json.loads((out / "comparison.json").read_text())
    assert len(comp["muscles"]) == 43 and (out / "parameter_ratios.png").stat().st_size > 10_000
    assert "## Leg r" in (out / "fit_report.md").read_text()


# ------------------------------------------------------------------------------------ bad inputs
def _edited_experimental(files, tmp_path, edit) -> str:
    """A copy of ExperimentalData_r.mat with ``edit`` applied to its struct."""
    d = sio.loadmat(files.experimental("r"))
    edit(d["ExperimentalData"][0, 0])
    out = tmp_path / "ExperimentalData_r.mat"
    sio.savemat(out, {"ExperimentalData": d["ExperimentalData"]})
    return str(out)


def _rename_channel(ed):
    heads = ed["EMG"][0, 0]["subject1"][0, 0]["colheaders"]
    j = [str(np.ravel(h)[0]) for h in heads.ravel()].index("RSOL")
    heads.ravel()[j] = np.array(["RXXX"])


def _shorter_torques(ed):
    node = ed["Torques"][0, 0]["subject1"]
    new = np.empty_like(node)
    new[0, 0] = tuple(node[0, 0][f][:99] if f in ("all", "mean", "std") else node[0, 0][f]
                      for f in node.dtype.names)
    ed["Torques"][0, 0]["subject1"] = new


def _velocities_of_another_cycle(ed):
    qd = ed["Q"][0, 0]["subject1"][0, 0]["Qdots"][0, 0]["all"]
    qd[:, :, 1] = qd[:, :, 2]


@pytest.mark.parametrize("edit, field, words", [
    (_rename_channel, "ExperimentalData.EMG.subject1.colheaders", "no EMG channel 'RSOL'"),
    (_shorter_torques, "ExperimentalData.Torques.subject1.all", "99 samples per cycle, Q.subject1.Qs has 100"),
    (_velocities_of_another_cycle, "ExperimentalData.Q.subject1.Qdots.all", "cycle 2: the velocities"),
])
def test_bad_cycles_name_the_file_and_field(files, tmp_path, edit, field, words):
    path = _edited_experimental(files, tmp_path, edit)
    with pytest.raises(DataError) as e:
        load_gait_trials(path, "r")
    assert e.value.field == field and words in str(e.value) and "ExperimentalData_r.mat" in str(e.value)
    assert "\n" not in str(e.value)


def test_the_command_refuses_bad_inputs_in_one_line(files, tmp_path, capsys):
    bad = tmp_path / "MTParameters_80.mat"
    sio.savemat(bad, {"MTParameters": sio.loadmat(files.mt_parameters("generic"))["MTParameters"][:, :80]})
    cfg = tmp_path / "mp.toml"
    cfg.write_text(f'[muscle_parameters]\ngeneric = "{bad}"\nmesh_intervals = 10\n')
    assert main(["estimate", "muscle-parameters", str(cfg), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert "MTParameters_80.mat [MTParameters]: expected shape (5, 86), got (5, 80)" in err and "\n" not in err
    path = _edited_experimental(files, tmp_path, _rename_channel)
    cfg.write_text(f'[muscle_parameters]\ntrials = {{r = "{path}"}}\n')
    assert main(["estimate", "muscle-parameters", str(cfg), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert "ExperimentalData_r.mat [ExperimentalData.EMG.subject1.colheaders]" in err and "\n" not in err
    assert not (tmp_path / "out" / "MTParameters_estimated.mat").exists()


@pytest.mark.parametrize("body, field", [
    ("mesh = 3", "muscle_parameters.mesh"),
    ("mesh_intervals = 1", "muscle_parameters.mesh_intervals"),
    ('trials = {x = "a.mat"}', "muscle_parameters.trials"),
    ('generic = "nowhere.mat"', "muscle_parameters.generic"),
])
def test_config_errors_name_the_field(tmp_path, body, field):
    cfg = tmp_path / "mp.toml"
    cfg.write_text(f"[muscle_parameters]\n{body}\n")
    with pytest.raises(ConfigError) as e:
        load_parameter_config(cfg)
    assert e.value.field == field
