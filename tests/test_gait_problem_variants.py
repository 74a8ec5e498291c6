"""The impairment pieces compose: NLP sizes of the synergy and spasticity variants equal the
reference's (spec §1.3 table, N = 150), and the node functions evaluate finite values."""
import casadi as ca
import numpy as np
import pytest

from child import SPASTIC_GAINS, child_guess, child_problem, child_run
from predgait.problem.nlp import transcribe


@pytest.mark.parametrize("synergies, spasticity, n_vars, n_cons", [
    (4, False, 101_584, 102_286),
    (0, True, 171_838, 186_064),
])
def test_variant_sizes_match_the_reference(synergies, spasticity, n_vars, n_cons):
    sets = [f"problem.synergies={synergies}"] + ([f'problem.spasticity.gains="{SPASTIC_GAINS}"'] if spasticity else [])
    gp = child_problem(sets=sets, N=150)
    nlp = transcribe(gp.ocp, 150, parallelization="serial")
    assert nlp.n_variables == n_vars
    assert nlp.n_constraints == n_cons


def test_combined_variant_evaluates_finite():
    run = child_run("spasticity", ["problem.synergies=3", "problem.kinematics_tracking.weight=100.0"])
    nlp = run.nlp
    w0 = nlp.initial_guess(child_guess(run, "td"))
    f, g = ca.Function("fg", [nlp.w], [nlp.f, nlp.g])(w0)
    assert np.isfinite(float(f)) and np.all(np.isfinite(np.asarray(g)))
    assert "kinematics_tracking" in nlp.cost_contributions(w0)
