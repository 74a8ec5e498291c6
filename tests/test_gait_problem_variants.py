"""The impairment pieces compose: NLP sizes of the synergy and spasticity variants equal the
reference's (spec §1.3 table, N = 150), and the node functions evaluate finite values."""
import casadi as ca
import numpy as np
import pytest

from predgait.data.subject import SubjectFiles
from predgait.problem.cp_child import cp_child_problem, data_guess
from predgait.problem.nlp import transcribe
from predgait.problem.settings import ProblemSettings


@pytest.mark.parametrize("synergies, spasticity, n_vars, n_cons", [
    (4, False, 101_584, 102_286),
    (0, True, 171_838, 186_064),
])
def test_variant_sizes_match_the_reference(synergies, spasticity, n_vars, n_cons):
    files = SubjectFiles.locate()
    gp = cp_child_problem(files, ProblemSettings(mesh_intervals=150, synergies=synergies, spasticity=spasticity))
    nlp = transcribe(gp.ocp, 150, parallelization="serial")
    assert nlp.n_variables == n_vars
    assert nlp.n_constraints == n_cons


def test_combined_variant_evaluates_finite():
    files = SubjectFiles.locate()
    N = 6
    gp = cp_child_problem(files, ProblemSettings(mesh_intervals=N, synergies=3, spasticity=True, track_td=True,
                                                 weights=ProblemSettings().weights.__class__(tracking=100.0)))
    nlp = transcribe(gp.ocp, N, parallelization="serial")
    w0 = nlp.initial_guess(data_guess(files, gp.system, "td", N))
    f, g = ca.Function("fg", [nlp.w], [nlp.f, nlp.g])(w0)
    assert np.isfinite(float(f)) and np.all(np.isfinite(np.asarray(g)))
    assert "kinematics_tracking" in nlp.cost_contributions(w0)
