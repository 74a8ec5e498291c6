"""The collocation transcription and the IPOPT wrapper on problems with known solutions."""
import casadi as ca
import numpy as np
import pytest

from predgait.problem.ocp import (CONTROL, STATE, Constraint, CostTerm, FinalTime, OptimalControlProblem,
                                  Piece, Var)
from predgait.problem.nlp import transcribe
from predgait.problem.transcription import radau
from predgait.solve.ipopt import SolverOptions, solve_nlp


def test_radau_coefficients_match_reference_values():
    # Values printed in the spec (§1.4), computed there independently with numpy.
    col = radau(3)
    assert col.tau[1:] == pytest.approx([0.155051025721682, 0.644948974278318, 1.0], abs=1e-14)
    assert col.B == pytest.approx([0, 0.376403062700466, 0.512485826188421, 0.111111111111111], abs=1e-12)
    assert col.D == pytest.approx([0, 0, 0, 1], abs=1e-12)
    assert col.C[0] == pytest.approx([-9.0, -4.139387691339813, 1.739387691339815, -3.0], abs=1e-9)
    assert col.C[3] == pytest.approx([0.333333333333333, -0.253197264742181, 1.053197264742181, 5.0], abs=1e-9)


class PointMass(Piece):
    """x'' = u from rest at 0 to rest at 1 in 1 s, minimizing ∫u² (analytic optimum 12)."""

    name = "point_mass"

    def variables(self):
        return [Var("x", STATE, ("pos", "vel"), [-5, -5], [5, 5], [2.0, 3.0], [0.5, 0.0]),
                Var("u", CONTROL, ("acc",), -50, 50, 10.0, 0.0)]

    def dynamics(self, ctx):
        x = ctx["x"]
        return {"x": ca.vertcat(x[1], ctx["u"][0])}

    def cost(self, ctx):
        return [CostTerm("effort", ctx["u"][0] ** 2, 1.0, per_distance=False)]

    def boundary(self, b):
        X = b.mesh("x")
        return [Constraint("start", X[:, 0]), Constraint("end", X[:, -1] - ca.DM([1.0, 0.0]))]


def test_point_mass_minimum_effort_matches_analytic_optimum():
    prob = OptimalControlProblem([PointMass()], FinalTime(1.0, 1.0, 1.0))
    nlp = transcribe(prob, N=40, parallelization="serial")
    res = solve_nlp(nlp, nlp.initial_guess(), SolverOptions(tol=1e-10, hessian_approximation="exact"))
    assert res.success, res.status
    assert res.objective == pytest.approx(12.0, rel=2e-3)
    out = nlp.unpack(res.w)
    # optimal control is a(t) = 6 - 12 t; piecewise constant per interval
    t_mid = out["t_mesh"][:-1] + 0.5 / 40
    assert out["controls"]["u"][0] == pytest.approx(6 - 12 * t_mid, abs=0.2)
    assert nlp.cost_contributions(res.w)["effort"] == pytest.approx(res.objective, rel=1e-12)
    assert max(nlp.constraint_violation(res.w).values()) < 1e-8


def test_guess_and_unpack_round_trip():
    prob = OptimalControlProblem([PointMass()], FinalTime(0.5, 2.0, 1.0))
    nlp = transcribe(prob, N=5, parallelization="serial")
    traj = np.vstack([np.linspace(0, 1, 6), np.ones(6)])
    w0 = nlp.initial_guess({"x": traj}, tf=1.5)
    out = nlp.unpack(w0)
    assert out["tf"] == 1.5
    assert out["states"]["x"] == pytest.approx(traj)
    # collocation points of interval k take mesh point k's guess
    assert out["states_col"]["x"][0, :3] == pytest.approx([0, 0, 0])
    assert out["states_col"]["x"][0, 3:6] == pytest.approx([0.2] * 3)


def test_failed_solve_reports_status():
    prob = OptimalControlProblem([PointMass()], FinalTime(1.0, 1.0, 1.0))
    nlp = transcribe(prob, N=10, parallelization="serial")
    res = solve_nlp(nlp, nlp.initial_guess(), SolverOptions(max_iter=2))
    assert not res.success
    assert res.status == "Maximum_Iterations_Exceeded"
    assert res.iterations == 2


class IntegratedPointMass(PointMass):
    """The same problem with q → q̇ → q̈ declared as derivative blocks (integrated exactly)."""

    def variables(self):
        return [Var("pos", STATE, ("pos",), -5, 5, 2.0, 0.5, derivative="vel"),
                Var("vel", STATE, ("vel",), -5, 5, 3.0, 0.0, derivative="u"),
                Var("u", CONTROL, ("acc",), -50, 50, 10.0, 0.0)]

    def dynamics(self, ctx):
        return {}

    def boundary(self, b):
        X = ca.vertcat(b.mesh("pos"), b.mesh("vel"))
        return [Constraint("start", X[:, 0]), Constraint("end", X[:, -1] - ca.DM([1.0, 0.0]))]


def test_integrated_states_need_no_collocation_and_give_the_same_optimum():
    N = 40
    ref = transcribe(OptimalControlProblem([PointMass()], FinalTime(1.0, 1.0, 1.0)), N=N, parallelization="serial")
    nlp = transcribe(OptimalControlProblem([IntegratedPointMass()], FinalTime(1.0, 1.0, 1.0)), N=N,
                     parallelization="serial")
    assert nlp.n_variables == ref.n_variables - 2 * 3 * N  # no collocation variables for pos, vel
    assert nlp.n_constraints == ref.n_constraints - 2 * 3 * N
    opts = SolverOptions(tol=1e-10, hessian_approximation="exact")
    a = solve_nlp(ref, ref.initial_guess(), opts)
    b = solve_nlp(nlp, nlp.initial_guess(), opts)
    assert a.success and b.success
    assert b.objective == pytest.approx(a.objective, rel=1e-8)
    ua = ref.unpack(a.w)["controls"]["u"]
    ub = nlp.unpack(b.w)["controls"]["u"]
    assert ub == pytest.approx(ua, abs=1e-6)
    # collocation-point values reconstructed exactly from the polynomial
    xa = ref.unpack(a.w)["states_col"]["x"]
    out = nlp.unpack(b.w)["states_col"]
    assert out["pos"][0] == pytest.approx(xa[0], abs=1e-7)
    assert out["vel"][0] == pytest.approx(xa[1], abs=1e-7)


def test_derivative_chain_must_end_in_a_control():
    class Bad(IntegratedPointMass):
        def variables(self):
            return [Var("pos", STATE, ("pos",), -5, 5, 2.0, 0.5, derivative="vel"),
                    Var("vel", STATE, ("vel",), -5, 5, 3.0, 0.0),
                    Var("u", CONTROL, ("acc",), -50, 50, 10.0, 0.0)]

        def dynamics(self, ctx):
            return {"vel": ctx["u"]}
    with pytest.raises(ValueError, match="must end in a control"):
        transcribe(OptimalControlProblem([Bad()], FinalTime(1.0, 1.0, 1.0)), N=5, parallelization="serial")


def test_structured_hessian_matches_casadi_hessian():
    """The per-node Hessian assembly equals CasADi's exact Hessian of the Lagrangian."""
    class Distance(PointMass):
        def cost(self, ctx):  # a per-distance term and a plain one, as in the gait problem
            return [CostTerm("effort", ctx["u"][0] ** 2 + ctx["x"][1] ** 4, 1.5),
                    CostTerm("track", (ctx["x"][0] - 0.3) ** 2, 0.2, per_distance=False)]

        def boundary(self, b):
            X = b.mesh("x")
            return [Constraint("start", X[:, 0]), Constraint("end", X[1, -1]),
                    Constraint("speed", (X[0, -1] - X[0, 0]) / b.tf - 0.8)]

    prob = OptimalControlProblem([Distance()], FinalTime(0.5, 2.0, 1.0),
                                 distance=lambda b: b.mesh("x")[0, -1] - b.mesh("x")[0, 0])
    nlp = transcribe(prob, N=6, parallelization="serial")
    rng = np.random.default_rng(1)
    w0 = nlp.initial_guess() + 0.1 * rng.standard_normal(nlp.n_variables)
    w0[0] = 1.3
    lam_g = rng.standard_normal(nlp.n_constraints)
    Hs = np.asarray(ca.DM(nlp.hessian_function()(w0, [], 0.7, lam_g)))
    lf, lg = ca.MX.sym("lf"), ca.MX.sym("lg", nlp.n_constraints)
    ref = ca.Function("H", [nlp.w, lf, lg], [ca.triu(ca.hessian(lf * nlp.f + ca.dot(lg, nlp.g), nlp.w)[0])])
    Hr = np.asarray(ca.DM(ref(w0, 0.7, lam_g)))
    assert np.max(np.abs(Hs - Hr)) < 1e-9 * max(1.0, np.max(np.abs(Hr)))
