"""Smoke solve of the quick demo at a reduced mesh (N = 20): a converged half cycle at 1.2 m/s whose
hips swap and whose feet carry the body weight, and the solver's phases. At N = 20 (40 ms intervals)
the optimum is not yet a plausible walk (its final time is at the upper bound); the plausible walk
is checked through the CLI at N = 40 (tests/test_cli_gait2d.py)."""
from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from predgait.problem.nlp import transcribe
from predgait.solve.ipopt import solve_nlp

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "gait2d_predictive.toml"
N = 20


@pytest.fixture(scope="module")
def solved():
    from predgait.scenario_setup import setup_from_scenario

    sc = tomllib.loads(CONFIG.read_text())
    sc["solver"]["max_wall_time_s"] = 150.0
    setup = setup_from_scenario(sc, mesh_intervals=N, guess="data")
    nlp = transcribe(setup.problem.ocp, N)
    res = solve_nlp(nlp, nlp.initial_guess(setup.guess.overrides(), tf=setup.guess.tf), setup.solver)
    return setup, nlp, res


def test_converged_walking_at_imposed_speed(solved):
    setup, nlp, res = solved
    assert res.success, res.status
    assert res.max_infeasibility < 1e-4
    u = nlp.unpack(res.w)
    s = setup.system
    q = u["states"]["q"]
    x = q[s.coordinates.index("pelvis_tx")]
    assert abs((x[-1] - x[0]) / u["tf"] - 1.2) < 1e-6
    assert 0.4 - 1e-8 <= u["tf"] <= 0.8 + 1e-8   # IPOPT relaxes bounds by 1e-8 (bound_relax_factor)
    # walking, not standing: the hips swap between the ends and move by > 15° over the half cycle
    ih, il = s.coordinates.index("hip_flexion_r"), s.coordinates.index("hip_flexion_l")
    assert abs(q[ih, -1] - q[il, 0]) < 1e-3
    assert np.ptp(q[ih]) > np.deg2rad(15)
    # the feet carry the body weight on average (vertical GRF impulse ≈ m g tf; pelvis_ty symmetric)
    out = nlp.outputs(res.w)
    fy = sum(out[f"grf_{side}"][1] for side in ("l", "r"))
    mg = s.mass * 9.80665
    assert 0.8 * mg < float(np.mean(fy)) < 1.2 * mg


def test_two_phase_solve_records_both_phases():
    """exact_hessian_after=60: 60 L-BFGS iterations, then the exact Hessian warm-started from
    that iterate (and its multipliers); iterations, wall time and history are the totals."""
    from dataclasses import replace

    from predgait.scenario_setup import setup_from_scenario

    sc = tomllib.loads(CONFIG.read_text())
    setup = setup_from_scenario(sc, mesh_intervals=10, guess="data")
    nlp = transcribe(setup.problem.ocp, 10)
    opts = replace(setup.solver, exact_hessian_after=60, max_iter=400, max_wall_time_s=120.0)
    res = solve_nlp(nlp, nlp.initial_guess(setup.guess.overrides(), tf=setup.guess.tf), opts)
    assert [p["hessian_approximation"] for p in res.phases] == ["limited-memory", "exact"]
    assert res.phases[0]["iterations"] == 60 and res.phases[0]["status"] == "Maximum_Iterations_Exceeded"
    assert res.iterations == sum(p["iterations"] for p in res.phases)
    assert res.wall_time_s == pytest.approx(sum(p["wall_time_s"] for p in res.phases))
    assert res.status == res.phases[1]["status"]
    its = [h["iteration"] for h in res.history]
    assert its == sorted(its) and its[-1] >= 60
    assert res.lam_g.shape == (nlp.n_constraints,) and res.lam_x.shape == (nlp.n_variables,)


def test_lbfgs_restarts_continue_from_the_iterate():
    """lbfgs_restart_every=25 with exact_hessian_after=60: L-BFGS runs of 25, 25 and 10
    iterations, each warm-started where the previous one stopped, then the exact Hessian."""
    from dataclasses import replace

    from predgait.scenario_setup import setup_from_scenario

    sc = tomllib.loads(CONFIG.read_text())
    setup = setup_from_scenario(sc, mesh_intervals=10, guess="data")
    nlp = transcribe(setup.problem.ocp, 10)
    opts = replace(setup.solver, lbfgs_restart_every=25, exact_hessian_after=60, max_iter=400, max_wall_time_s=120.0)
    res = solve_nlp(nlp, nlp.initial_guess(setup.guess.overrides(), tf=setup.guess.tf), opts)
    assert [(p["hessian_approximation"], p["iterations"]) for p in res.phases[:3]] == \
        [("limited-memory", 25), ("limited-memory", 25), ("limited-memory", 10)]
    assert res.phases[-1]["hessian_approximation"] == "exact" and res.status == res.phases[-1]["status"]
    assert res.iterations == sum(p["iterations"] for p in res.phases)
    its = [h["iteration"] for h in res.history]
    assert its == sorted(its) and len(set(its)) == len(its)
    # a restart starts at the iterate it was given: iteration 25 is the first run's last iterate,
    # 26 the second run's first step from it (from the data guess, objective 0.05, it would jump)
    f = {h["iteration"]: h["objective"] for h in res.history}
    assert f[25] == res.phases[0]["objective"]
    assert f[26] == pytest.approx(f[25], rel=0.2)


def test_lbfgs_stall_measures_the_objective_decrease_over_the_window():
    from predgait.solve.ipopt import STALL_MIN_ITERATIONS, STALL_WINDOW, lbfgs_stall

    n = STALL_MIN_ITERATIONS + 20
    creeping = [(1.0 + 1e-4 * (n - i), 1e-3) for i in range(n + 1)]   # 0.5 % over the window
    assert lbfgs_stall(creeping, 0.01, 0.02) == pytest.approx(1e-4 * STALL_WINDOW, rel=1e-9)
    assert lbfgs_stall(creeping, 0.001, 0.02) is None            # still decreasing fast enough
    infeasible = creeping[:-1] + [(1.0, 0.5)]
    assert lbfgs_stall(infeasible, 0.01, 0.02) is None           # not near feasibility yet
    rising = creeping[:-1] + [(1.2, 1e-3)]                         # an increase is a stall too
    assert lbfgs_stall(rising, 0.01, 0.02) < 0
    assert lbfgs_stall(creeping[:STALL_MIN_ITERATIONS], 0.01, 0.02) is None   # too early to judge


def test_stall_switches_to_the_exact_hessian_across_restarts(monkeypatch):
    """exact_hessian_on_stall: the stall test sees the L-BFGS iterations of all runs (here it
    reports a stall at the solve's iteration 30, inside the second run of 20), and the solve
    continues with the exact Hessian from that iterate. lbfgs_mu_globalization reaches IPOPT in
    the L-BFGS runs only."""
    from dataclasses import replace

    from predgait.scenario_setup import setup_from_scenario
    from predgait.solve import ipopt

    seen = []

    def fake_stall(trace, fraction, infeasibility):
        seen.append((len(trace), fraction, infeasibility))
        return 0.001 if len(trace) > 30 else None

    monkeypatch.setattr(ipopt, "lbfgs_stall", fake_stall)
    real_ipopt, globalization = ipopt._ipopt, []

    def spy(nlp, w0, options, *args, **kwargs):
        d = options.ipopt_dict()
        globalization.append((d.get("adaptive_mu_globalization"), d.get("mu_oracle"),
                              d.get("limited_memory_aug_solver")))
        return real_ipopt(nlp, w0, options, *args, **kwargs)

    monkeypatch.setattr(ipopt, "_ipopt", spy)
    sc = tomllib.loads(CONFIG.read_text())
    setup = setup_from_scenario(sc, mesh_intervals=10, guess="data")
    nlp = transcribe(setup.problem.ocp, 10)
    opts = replace(setup.solver, lbfgs_restart_every=20, exact_hessian_on_stall=0.01, stall_infeasibility=0.5,
                   max_iter=60, max_wall_time_s=120.0, mu_strategy="adaptive",
                   lbfgs_mu_globalization="never-monotone-mode", lbfgs_mu_oracle="loqo",
                   lbfgs_aug_solver="extended")
    res = solve_nlp(nlp, nlp.initial_guess(setup.guess.overrides(), tf=setup.guess.tf), opts)
    assert [(p["hessian_approximation"], p["iterations"], p["stall"]) for p in res.phases[:2]] == \
        [("limited-memory", 20, None), ("limited-memory", 10, 0.001)]
    assert res.phases[2]["hessian_approximation"] == "exact" and len(res.phases) == 3
    assert [n for n, _, _ in seen] == list(range(1, 32))   # one entry per L-BFGS iterate, none twice
    assert seen[0][1:] == (0.01, 0.5)
    assert globalization == [("never-monotone-mode", "loqo", "extended")] * 2 + [(None, None, None)]


def test_stall_settings_are_validated():
    from predgait.errors import ConfigError
    from predgait.solve.ipopt import SolverOptions

    for bad in (0.0, 1.0, -0.1, True, "0.01"):
        with pytest.raises(ConfigError, match="exact_hessian_on_stall"):
            SolverOptions(exact_hessian_on_stall=bad)
    for bad in (0.0, -1.0, False):
        with pytest.raises(ConfigError, match="stall_infeasibility"):
            SolverOptions(stall_infeasibility=bad)


def test_lbfgs_phase_options_are_validated_and_kept_to_the_lbfgs_runs():
    from predgait.errors import ConfigError
    from predgait.solve.ipopt import WARM_START, SolverOptions

    with pytest.raises(ConfigError, match="lbfgs_mu_globalization.*one of"):
        SolverOptions(lbfgs_mu_globalization="never")
    with pytest.raises(ConfigError, match="lbfgs_mu_globalization.*adaptive"):
        SolverOptions(lbfgs_mu_globalization="never-monotone-mode", mu_strategy="monotone")
    with pytest.raises(ConfigError, match="lbfgs_mu_oracle.*one of"):
        SolverOptions(lbfgs_mu_oracle="mehrotra")
    with pytest.raises(ConfigError, match="lbfgs_aug_solver.*one of"):
        SolverOptions(lbfgs_aug_solver="woodbury")
    SolverOptions(lbfgs_aug_solver="extended", mu_strategy="monotone")   # not a barrier setting
    o = SolverOptions(lbfgs_mu_globalization="never-monotone-mode", lbfgs_mu_oracle="loqo",
                      lbfgs_aug_solver="extended", extra={"mu_init": 0.01})
    phase = {"adaptive_mu_globalization": "never-monotone-mode", "mu_oracle": "loqo",
             "limited_memory_aug_solver": "extended"}
    assert o.lbfgs_extra(warm=False) == {**phase, "mu_init": 0.01}
    assert o.lbfgs_extra(warm=True) == {**WARM_START, **phase, "mu_init": 0.01}
    assert not set(phase) & set(o.ipopt_dict())
    assert SolverOptions().lbfgs_extra(warm=False) == {}


def test_interrupt_in_a_coarse_stage_returns_a_fine_mesh_partial_result(monkeypatch):
    """Mesh continuation stopped (SIGINT) in its coarse stage: no fine solve is started, and the
    partial result is the coarse iterate carried onto the fine mesh (so it can be written)."""
    from dataclasses import replace

    from predgait.scenario_setup import setup_from_scenario
    from predgait.study import solving

    sc = tomllib.loads(CONFIG.read_text())
    coarse, fine = (setup_from_scenario(sc, mesh_intervals=n, guess="data") for n in (6, 12))
    nlp6, nlp12 = transcribe(coarse.problem.ocp, 6), transcribe(fine.problem.ocp, 12)
    calls = []

    def fake(label, nlp, w0, opts, progress):
        calls.append(nlp.layout.N)
        return solving.SolveResult("User_Requested_Stop", False, 7, 1.0, w0, 2.0, 0.1, {}, 1.0, interrupted=True)

    monkeypatch.setattr(solving, "_solve_logged", fake)
    g6 = ("data", coarse.guess.overrides(), coarse.guess.tf)
    res, stages = solving._solve_from("data", nlp12, fine.guess.overrides(), fine.guess.tf, replace(fine.solver),
                                      [(6, nlp6, g6)], progress=False)
    assert calls == [6] and res.interrupted and res.status == "User_Requested_Stop"
    assert res.w.shape == (nlp12.n_variables,) and res.iterations == 7 and len(stages) == 1
