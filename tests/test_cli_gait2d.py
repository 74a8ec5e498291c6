"""The quick demo (configs/gait2d_predictive.toml): config errors name the field; a reduced-mesh
solve through ``predgait simulate`` converges to a walk at the imposed speed that passes every
plausibility check, and writes every file."""
from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from predgait.cli import main
from predgait.errors import ConfigError
from predgait.scenario import GuessSpec, load_scenario
from predgait.scenario_osim import OsimScenario

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "gait2d_predictive.toml"
SMOKE_N = 40          # mesh of the smoke solve: 285 iterations, 28 s of IPOPT on a busy 2-core machine
SMOKE_CAP_S = 120.0   # IPOPT wall-time cap of the smoke solve (s)


def _folder(out: Path) -> Path:
    """Where a run into ``out`` left its files: ``out`` when it converged, else ``out.partial``."""
    return out if (out / "summary.json").is_file() else out.with_name(out.name + ".partial")


def _edited(tmp_path, old: str, new: str) -> Path:
    text = CONFIG.read_text()
    assert old in text, old
    p = tmp_path / "g.toml"
    p.write_text(text.replace(old, new, 1))
    return p


def test_config_loads_with_both_guesses_and_overrides():
    sc = load_scenario(CONFIG, ["mesh_intervals=20", "solver.max_iter=123", 'guess.kinds=["quasi_random"]'])
    assert isinstance(sc, OsimScenario) and sc.kind == "gait2d"
    assert sc.mesh_intervals == 20 and sc.solver.max_iter == 123 and sc.guesses == (GuessSpec("quasi_random"),)
    assert load_scenario(CONFIG).guesses == (GuessSpec("data"),)  # the quick demo: one data-informed start
    both = load_scenario(CONFIG, ['guess.kinds=["data", "quasi_random"]'])
    assert [g.label for g in both.guesses] == ["data", "quasi_random"]
    assert "mesh_intervals = 20" in sc.to_toml()
    assert sc.right_heel_strike_threshold is None   # the default 30 N; the seed's case 34 cuts at 28 N:
    assert load_scenario(CONFIG, ["analysis.right_heel_strike_threshold=28.0"]).right_heel_strike_threshold == 28.0


@pytest.mark.parametrize("old,new,field", [
    ("final_time = [0.4, 0.8, 0.6]", "final_time = [0.8, 0.4, 0.6]", "problem.final_time"),
    ("speed = 1.2 ", "speed = -1.0 ", "problem.speed"),
    ("mesh_intervals = 50", "mesh_intervals = 50.5", "problem.mesh_intervals"),
    ('kinds = ["data"]', 'kinds = ["data", "random"]', "guess.kinds[1]"),
    ('kinds = ["data"]', 'kinds = ["data", 3]', "guess.kinds[1]"),
    ('kinds = ["data"]', 'kinds = [{previous = "nowhere"}]', "guess.kinds[0].previous"),
    ("radius = 0.015", "radius = -0.015", "model.contact.spheres[1].radius"),
    ("stiffness = 3067776.0", "stifness = 3067776.0", "model.contact.stifness"),
    ("pelvis_tilt = [-30, 30]", "pelvis_tilt = [30, -30]", "problem.bounds.q.pelvis_tilt"),
    ('file = "opensim-models/Models', 'file = "nowhere/Models', "model.file"),
    ('tendon = "rigid"', 'tendon = "compliant"', "model.muscles.tendon"),
    ("max_iter = 20000", "max_iter = -1", "solver.max_iter"),
    ("max_iter = 20000", "max_itr = 20000", "solver.max_itr"),
])
def test_bad_value_names_field_and_file(tmp_path, old, new, field):
    p = _edited(tmp_path, old, new)
    with pytest.raises(ConfigError) as e:
        load_scenario(p)
    assert e.value.field == field, str(e.value)
    assert str(p) in str(e.value)


def test_bad_override_names_field():
    with pytest.raises(ConfigError) as e:
        load_scenario(CONFIG, ["mesh_intervals=1"])
    assert e.value.field == "problem.mesh_intervals"
    with pytest.raises(ConfigError, match="unknown field"):
        load_scenario(CONFIG, ["mesh_intervalz=20"])
    with pytest.raises(ConfigError, match="ambiguous"):
        load_scenario(CONFIG, ["file=x.osim"])


def test_names_missing_from_the_model_are_config_errors(tmp_path, capsys):
    p = _edited(tmp_path, "knee_angle = [-80, 5]", "knee_angel = [-80, 5]")
    assert main(["simulate", str(p), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "problem.bounds.q.knee_angel" in err and str(p) in err and "Traceback" not in err
    p = _edited(tmp_path, 'body = "calcn_l"', 'body = "foot_l"')
    assert main(["simulate", str(p), "--out", str(tmp_path / "out")]) == 2
    assert "model.contact.spheres[2].body" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("gait2d") / "demo"
    rc = main(["simulate", str(CONFIG), "--out", str(out), "--quiet", "--set", f"mesh_intervals={SMOKE_N}",
               "--set", 'guess.kinds=["data"]', "--set", f"solver.max_wall_time_s={SMOKE_CAP_S}"])
    return out, rc


def test_quick_demo_converges_to_a_plausible_walk_at_the_imposed_speed(demo):
    out, rc = demo
    s = json.loads((_folder(out) / "summary.json").read_text())
    assert rc == 0 and s["success"] is True, s["status"]
    assert s["max_constraint_violation"] < 1e-4
    assert s["imposed_speed_m_per_s"] == 1.2
    assert s["speed_m_per_s"] == pytest.approx(1.2, abs=1e-6)
    assert 0.4 - 1e-9 <= s["half_cycle_s"] <= 0.8 + 1e-9
    assert s["gait_cycle_s"] == pytest.approx(2 * s["half_cycle_s"])
    assert s["stride_length_m"] == pytest.approx(1.2 * s["gait_cycle_s"], rel=0.05)   # the calcaneus keeps up
    assert all(h["found"] for h in s["heel_strike"].values()), s["heel_strike"]        # both feet strike
    assert s["cot_j_per_kg_m"] is None and "metabolic" in s["metric_errors"]["cot_j_per_kg_m"]
    assert s["contact_bodies"] == {"r": "calcn_r", "l": "calcn_l"}
    assert s["nlp"]["mesh_intervals"] == SMOKE_N and [g["guess"] for g in s["guesses"]] == ["data"]
    # a walk, not only a converged optimum: no GRF spike above 3 BW, one stance phase per foot,
    # no sliding foot, the cycle duration inside its bounds (predgait.analysis.plausibility)
    assert s["warnings"] == [], s["warnings"]
    # against the trial's measured cycle ([analysis.measured]): the knee's flexion is negative in this model
    for side in ("right", "left"):
        assert 0.0 < s["knee_rmse_deg"][side] < 30.0, s["knee_rmse_deg"]
        assert 0.0 < s["measured_stance_knee_flexion_deg"][side] < 30.0, s["measured_stance_knee_flexion_deg"]
    for side in ("right", "left"):
        assert 45 <= s["stance_percent"][side] <= 70, s["stance_percent"]
        assert 1.0 <= s["peak_vertical_grf_bw"][side] <= 3.0, s["peak_vertical_grf_bw"]


def test_quick_demo_writes_every_output(demo):
    out, _ = demo
    s = json.loads((_folder(out) / "summary.json").read_text())
    for name in list(s["files"].values())[:4] + s["files"]["figures"] + ["scenario.toml"]:
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    assert sorted(p.name for p in (out / "figures").glob("*.png")) == [
        "activations.png", "grf.png", "joint_angles.png", "joint_torques.png"]
    head = (out / "kinematics.mot").read_text().splitlines()
    cols = head[head.index("endheader") + 1].split("\t")
    assert cols[1:] == ["pelvis_tilt", "pelvis_tx", "pelvis_ty", "hip_flexion_r", "knee_angle_r", "ankle_angle_r",
                        "hip_flexion_l", "knee_angle_l", "ankle_angle_l", "lumbar_extension"]
    assert int(re.search(r"nRows=(\d+)", "\n".join(head)).group(1)) == 2 * SMOKE_N   # the full stride, 2N rows
    xml = (out / "external_loads.xml").read_text()
    assert "<applied_to_body>calcn_r</applied_to_body>" in xml and "<applied_to_body>calcn_l</applied_to_body>" in xml
    assert load_scenario(out / "scenario.toml").mesh_intervals == SMOKE_N
    viewer, report = (out / "viewer.html").read_text(), (out / "report.html").read_text()
    assert "<canvas" in viewer or "three" in viewer.lower()   # the 3D viewer of the converged result
    assert '<iframe class="viewer" src="viewer.html"' in report   # and the report embeds it


def test_mesh_continuation_solves_coarse_then_fine(tmp_path):
    """solver.mesh_continuation=[10]: the data guess is solved at N = 10 (it converges in about 100
    iterations), its solution resampled onto N = 20 and solved again, here capped at 400
    iterations. The summary lists both stages, totals their iterations, and the capped fine stage
    makes the run a failure (exit 3) whose partial result is still written."""
    out = tmp_path / "cont"
    rc = main(["simulate", str(CONFIG), "--out", str(out), "--quiet", "--set", "mesh_intervals=20",
               "--set", 'guess.kinds=["data"]', "--set", "solver.mesh_continuation=[10]",
               "--set", "solver.max_iter=400"])
    s = json.loads((_folder(out) / "summary.json").read_text())
    st = s["guesses"][0]["stages"]
    assert [x["mesh_intervals"] for x in st] == [10, 20]
    assert st[0]["success"] and st[0]["iterations"] < 400
    assert s["guesses"][0]["iterations"] == sum(x["iterations"] for x in st)
    assert s["guesses"][0]["wall_time_s"] == pytest.approx(sum(x["wall_time_s"] for x in st))
    assert s["nlp"]["mesh_intervals"] == 20
    if st[1]["success"]:
        assert rc == 0 and s["success"]
    else:
        assert rc == 3 and st[1]["iterations"] == 400 and s["status"] == st[1]["status"]


@pytest.mark.parametrize("value", ["[30]", "[10, 5]", "[1]", "[10.5]"])
def test_bad_mesh_continuation_is_a_config_error(tmp_path, capsys, value):
    rc = main(["simulate", str(CONFIG), "--out", str(tmp_path / "o"), "--quiet", "--set", "mesh_intervals=20",
               "--set", 'guess.kinds=["data"]', "--set", f"solver.mesh_continuation={value}"])
    assert rc == 2
    assert "solver.mesh_continuation" in capsys.readouterr().err


def _signal_during_solve(out, sets, sig, timeout=120):
    """Run ``predgait simulate`` on the demo with ``sets`` in a subprocess, send ``sig`` once
    IPOPT has reached iteration 20, and return (exit code, stderr)."""
    import os
    import subprocess
    import sys
    import time

    env = {**os.environ, "PREDGAIT_MALLOC_TUNING": "0"}
    cmd = [sys.executable, "-m", "predgait.cli", "simulate", str(CONFIG), "--out", str(out)]
    proc = subprocess.Popen(cmd + [a for x in sets for a in ("--set", x)], stderr=subprocess.PIPE, text=True, env=env)
    t0 = time.time()
    for line in proc.stderr:            # wait until IPOPT iterates
        if "iter    20" in line or time.time() - t0 > 120:
            break
    proc.send_signal(sig)
    err = proc.communicate(timeout=timeout)[1]
    return proc.returncode, err


def test_sigint_stops_ipopt_and_writes_the_partial_result(tmp_path):
    """Ctrl-C (SIGINT) during a solve: IPOPT stops at its next iteration, the last iterate is
    written as a partial result with status User_Requested_Stop, and the exit code is 130."""
    import signal

    out = tmp_path / "stopped"
    rc, err = _signal_during_solve(out, ['guess.kinds=["quasi_random"]', "solver.max_iter=100000"], signal.SIGINT)
    assert rc == 130, err[-2000:]
    s = json.loads((_folder(out) / "summary.json").read_text())
    assert s["status"] == "User_Requested_Stop" and s["success"] is False
    assert 20 <= s["iterations"] < 100000 and (_folder(out) / "trajectories.nc").is_file()


def test_sigusr1_switches_a_limited_memory_solve_to_the_exact_hessian(tmp_path):
    """SIGUSR1 during an L-BFGS solve (no exact_hessian_after set): the limited-memory phase ends
    at its next iteration and the solve continues with the exact Hessian, warm-started; the
    summary lists both phases and the iterations add up."""
    import signal

    out = tmp_path / "switched"
    rc, err = _signal_during_solve(out, ["mesh_intervals=10", 'guess.kinds=["data"]', "solver.max_iter=3000"],
                                   signal.SIGUSR1, timeout=300)
    assert rc in (0, 3), err[-2000:]
    assert "switching to the exact Hessian" in err
    s = json.loads((_folder(out) / "summary.json").read_text())
    ph = s["solver_phases"]
    assert [p["hessian_approximation"] for p in ph] == ["limited-memory", "exact"]
    assert ph[0]["status"] == "User_Requested_Stop" and 20 <= ph[0]["iterations"] < 3000
    assert s["iterations"] == ph[0]["iterations"] + ph[1]["iterations"]
    assert s["status"] == ph[1]["status"]


def test_resume_continues_a_stopped_solve_where_it_was(tmp_path, capsys):
    """A solve stopped by its iteration limit leaves its state in the partial folder; ``--resume``
    continues it from that iterate (not from the guess): iterations count on, and max_iter bounds
    the total."""
    out = tmp_path / "stopped"
    sets = ["--set", "mesh_intervals=10", "--set", 'guess.kinds=["data"]']
    rc = main(["simulate", str(CONFIG), "--out", str(out), "--quiet", *sets, "--set", "solver.max_iter=5"])
    first = json.loads((_folder(out) / "summary.json").read_text())["guesses"][0]
    assert rc == 3 and first["iterations"] == 5
    rc = main(["simulate", str(CONFIG), "--out", str(out), "--quiet", "--resume", *sets, "--set", "solver.max_iter=7"])
    second = json.loads((_folder(out) / "summary.json").read_text())["guesses"][0]
    earlier, now = second["phases"]
    assert earlier["resumed_from"].endswith("data.npz") and earlier["iterations"] == 5
    assert now["iterations"] == 2 and second["iterations"] == 7
    assert second["trace"][0][1] == pytest.approx(first["objective"], rel=1e-12)   # the stopped iterate
    assert "no interrupted solve" not in capsys.readouterr().err


def test_an_opensim_model_scenario_starts_from_an_earlier_result(demo, tmp_path):
    """``guess.kinds`` takes an earlier result folder as a guess, as the child's scenarios do: every
    variable of its solution on the same mesh (the NLP starts at that optimum's objective), or the
    seed's kinematics warm start on a full cycle; a half cycle refuses the full stride's kinematics."""
    import casadi as ca
    import numpy as np

    from predgait.study.prepare import prepare

    out, rc = demo
    assert rc == 0
    objective = json.loads((out / "summary.json").read_text())["objective"]
    sc = load_scenario(CONFIG, [f"mesh_intervals={SMOKE_N}", f'guess.kinds=[{{previous = "{out}"}}]'])
    assert [g.label for g in sc.guesses] == ["previous:demo"]
    run = prepare(sc)
    label, blocks, tf = run.guesses[0]
    f0 = float(ca.Function("f", [run.nlp.w], [run.nlp.f])(run.nlp.initial_guess(blocks, tf=tf)))
    assert f0 == pytest.approx(objective, rel=2e-2)
    warm = load_scenario(CONFIG, ["mesh_intervals=12", 'problem.mode="full_cycle"', "problem.exclude=[]",
                                  f'guess.kinds=[{{previous = "{out}", warm = "kinematics"}}]'])
    run = prepare(warm)
    label, blocks, tf = run.guesses[0]
    assert label == "previous:demo:kinematics" and tf is None
    knee = run.gp.system.coordinates.index("knee_angle_r")
    assert np.ptp(blocks["q"][knee]) > np.radians(20)   # the solution's knee swings, not the default guess
    half = load_scenario(CONFIG, ["mesh_intervals=12", f'guess.kinds=[{{previous = "{out}", warm = "kinematics"}}]'])
    with pytest.raises(ConfigError, match="full stride"):
        prepare(half)
