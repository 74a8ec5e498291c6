"""problem.codegen: compiled node functions equal the originals, with derivatives, and are cached."""
import casadi as ca
import numpy as np
import pytest

from predgait.problem.codegen import compiled


def test_compiled_function_matches_and_is_cached(tmp_path):
    x = ca.SX.sym("x", 3)
    p = ca.SX.sym("p", 2)
    f = ca.Function("node_test", [x, p], [ca.vertcat(ca.sin(x[0]) * p[0], x[1] ** 3 + ca.exp(p[1] * x[2])),
                                          ca.sumsqr(x) * p[1]])
    g = compiled(f, tmp_path)
    libs = list(tmp_path.glob("node_test_*.so"))
    assert len(libs) == 1
    xv, pv = np.array([0.3, -1.2, 0.7]), np.array([2.0, 0.5])
    for a, b in zip(f(xv, pv), g(xv, pv)):
        np.testing.assert_allclose(np.asarray(b), np.asarray(a), rtol=1e-14)
    # AD through the mapped external (reverse mode, as for the cost gradient) equals the original's
    X = ca.MX.sym("X", 3, 4)
    for fn in (f, g):
        y = ca.sum2(fn.map(4, "thread", 2)(X, ca.repmat(ca.DM(pv), 1, 4))[1])
        grad = ca.Function("gr", [X], [ca.gradient(y, X)])(np.arange(12.0).reshape(3, 4))
        if fn is f:
            ref = np.asarray(grad)
        else:
            np.testing.assert_allclose(np.asarray(grad), ref, rtol=1e-12)
    compiled(f, tmp_path)                                  # second time: the cached library
    assert list(tmp_path.glob("node_test_*.so")) == libs


def test_compiler_failure_is_reported(tmp_path, monkeypatch):
    from predgait.errors import PredgaitError

    monkeypatch.setenv("CC", "/bin/false")
    x = ca.SX.sym("x")
    with pytest.raises(PredgaitError, match="compiling node function"):
        compiled(ca.Function("node_fail", [x], [x * 2]), tmp_path)
