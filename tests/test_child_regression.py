"""The child's NLP at N = 150 is the one the committed study records were solved on: sizes, the
objective and every cost term at the TD guess, the constraint values per block and the bounds,
to 1e-9 relative (``tests/data/child_nlp_N150.json``, computed by the code that solved them).
A change to the model, the muscles or the transcription that would alter the child's results
fails here, before any solve."""
import json
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from child import child_guess, child_run

EXPECTED = json.loads((Path(__file__).with_name("data") / "child_nlp_N150.json").read_text())
N = 150
REL = 1e-9


def _close(a: float, b: float, what: str) -> None:
    assert abs(a - b) <= REL * max(abs(b), 1e-300) + 1e-300, f"{what}: {a!r} against {b!r}"


@pytest.mark.parametrize("variant", ["personalized", "generic"])
def test_child_nlp_is_unchanged(variant):
    exp = EXPECTED[variant]
    run = child_run(variant, N=None)   # configs/cp_child_<variant>.toml at its N = 150
    nlp = run.nlp
    assert nlp.layout.N == N and (nlp.n_variables, nlp.n_constraints) == (exp["n_variables"], exp["n_constraints"])
    w0 = np.asarray(nlp.initial_guess(child_guess(run, "td"))).ravel()
    _close(float(np.sum(w0)), exp["w0_sum"], "guess")
    lbw, ubw = np.asarray(nlp.lbw, dtype=float), np.asarray(nlp.ubw, dtype=float)
    _close(float(np.sum(lbw[np.isfinite(lbw)])), exp["lbw_sum"], "lower bounds")
    _close(float(np.sum(ubw[np.isfinite(ubw)])), exp["ubw_sum"], "upper bounds")
    f, g = ca.Function("fg", [nlp.w], [nlp.f, nlp.g])(w0)
    _close(float(f), exp["objective"], "objective")
    for k, v in nlp.cost_contributions(w0).items():
        _close(float(v), exp["cost_terms"][k], f"cost term {k}")
    assert set(nlp.cost_contributions(w0)) == set(exp["cost_terms"])
    g = np.asarray(g).ravel()
    assert [n for n, _ in nlp.constraint_blocks] == list(exp["g_blocks"])
    for n, s in nlp.constraint_blocks:
        total, absolute = exp["g_blocks"][n]
        assert abs(float(np.sum(g[s.start:s.stop])) - total) <= REL * max(absolute, 1e-12), n
        _close(float(np.sum(np.abs(g[s.start:s.stop]))), absolute, f"constraints {n}")
