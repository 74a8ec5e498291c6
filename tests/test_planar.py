"""Planar predictive walking (gait10dof18musc): the symmetric half-cycle mode and the NLP.

The smoke solve (reduced mesh) is in ``test_planar_solve.py``.
"""
from __future__ import annotations

import tomllib
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from predgait.problem.nlp import transcribe
from predgait.problem.ocp import STATE, Var
from predgait.problem.symmetry import SymmetricPeriodicity, mirror_name, mirror_pairs, side_of

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "gait2d_predictive.toml"


@pytest.fixture(scope="module")
def scenario():
    return tomllib.loads(CONFIG.read_text())


@pytest.fixture(scope="module")
def setup(scenario):
    from predgait.scenario_setup import setup_from_scenario

    return setup_from_scenario(scenario, mesh_intervals=20)


def test_mirror_names():
    assert mirror_name("hip_flexion_r") == "hip_flexion_l"
    assert mirror_name("soleus_l") == "soleus_r"
    assert mirror_name("pelvis_tilt") == "pelvis_tilt"
    assert mirror_name("glut_max_r|syn1") == "glut_max_l|syn1"
    assert side_of("calcn_l") == "l" and side_of("lumbar_extension") is None
    with pytest.raises(ValueError, match="no contralateral partner"):
        mirror_pairs(("knee_angle_r", "pelvis_tx"))


def test_left_right_mapping_on_model_names(setup):
    """Every coordinate/muscle of gait10dof18musc maps to a name of the model, sides swap, the
    mapping is an involution, and midline coordinates map to themselves."""
    s = setup.system
    assert len(s.coordinates) == 10 and len(s.muscles) == 18
    for names in (s.coordinates, s.muscles):
        for n in names:
            m = mirror_name(n)
            assert m in names and mirror_name(m) == n
            assert (m == n) == (side_of(n) is None)
    mid = {n for n in s.coordinates if mirror_name(n) == n}
    assert mid == {"pelvis_tilt", "pelvis_tx", "pelvis_ty", "lumbar_extension"}
    assert {s.muscles[i] for i in s.legs["r"]} == {mirror_name(s.muscles[i]) for i in s.legs["l"]}
    # the symmetric piece: pairs over q (pelvis_tx excluded), qd and a
    sym = setup.problem.ocp.piece("symmetric_periodicity")
    assert ("hip_flexion_r", "hip_flexion_l") in sym.pairs["q"] and ("soleus_l", "soleus_r") in sym.pairs["a"]
    assert "pelvis_tx" not in [a for a, _ in sym.pairs["q"]]
    assert ("pelvis_tx", "pelvis_tx") in sym.pairs["qd"]
    assert len(sym.pairs["q"]) == 9 and len(sym.pairs["qd"]) == 10 and len(sym.pairs["a"]) == 18
    # no plain periodicity left on any block
    assert all(not v.periodic for v in setup.problem.ocp.variables())


def test_symmetric_constraint_values():
    """The boundary residuals vanish on a mirrored trajectory and not on an unmirrored one."""
    labels = ("pelvis_list", "hip_r", "hip_l", "pelvis_tx")
    var = Var("q", STATE, labels, -10, 10, 2.0, 0.0)
    piece = SymmetricPeriodicity([var], exclude={"q": ("pelvis_tx",)}, antisymmetric=("pelvis_list",))
    X = ca.MX.sym("X", 4, 3)

    class B:
        tf = 1.0

        @staticmethod
        def mesh(name):
            return X

    (con,) = piece.boundary(B)
    f = ca.Function("f", [X], [con.expr])
    x0 = np.array([0.1, 0.3, -0.2, 0.0])
    good = np.column_stack([x0, np.zeros(4), [-0.1, -0.2, 0.3, 5.0]])
    assert np.allclose(np.asarray(f(good)).ravel(), 0.0)
    bad = np.column_stack([x0, np.zeros(4), x0])
    r = np.asarray(f(bad)).ravel()
    assert np.allclose(np.sort(np.abs(r)), np.sort([0.1, 0.25, 0.25]))  # (x_N - s x_0)/scale


def test_nlp_builds(setup):
    N = 20
    nlp = transcribe(setup.problem.ocp, N)
    nx = 10 + 10 + 18  # q, qd, activations
    nu = 10 + 18 + 1  # qdd, excitations, lumbar
    nxc = nx  # every state has collocation variables (no state declares a derivative block)
    assert nlp.layout.nxc == nxc
    assert nlp.n_variables == 1 + nx * (N + 1) + nxc * 3 * N + nu * N
    names = [n for n, _ in nlp.constraint_blocks]
    assert "symmetry.q" in names and "symmetry.qd" in names and "symmetry.a" in names
    assert "average_speed" in names and "residual_forces" in names and "joint_equilibrium" in names
    assert not any(n.startswith("periodicity.") for n in names)
    w0 = nlp.initial_guess(setup.guess.overrides(), tf=setup.guess.tf)
    g = np.asarray(ca.Function("g", [nlp.w], [nlp.g])(w0)).ravel()
    assert np.all(np.isfinite(g))
    viol = nlp.constraint_violation(w0, g)
    assert viol["average_speed"] < 1e-9  # the guesses translate at the imposed speed
    assert set(nlp.cost_names) == {"joint_acceleration", "muscle_excitation", "actuator_excitation"}


def test_guesses(setup):
    s = setup.system
    q = setup.make_guess("quasi_random")
    ix = s.coordinates.index("pelvis_tx")
    assert np.allclose(np.diff(q.blocks["q"][ix]) / np.diff(q.time), setup.spec.speed)
    from predgait.problem.guesses import foot_clearance

    assert -0.003 < foot_clearance(s, q.blocks["q"][:, 0]) < 0.0  # feet just touch
    d = setup.make_guess("data")
    assert 0.4 <= d.tf <= 0.8 and d.info["symmetry_rms"] < np.deg2rad(5)
    ih, ihl = s.coordinates.index("hip_flexion_r"), s.coordinates.index("hip_flexion_l")
    # the window approximately swaps the hips
    assert abs(d.blocks["q"][ih, -1] - d.blocks["q"][ihl, 0]) < np.deg2rad(6)
