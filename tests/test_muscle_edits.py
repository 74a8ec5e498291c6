"""In-silico treatment edits of muscle-tendon parameters (MuscleParameters.edited, model.muscle_edits)."""
import casadi as ca
import numpy as np
import pytest

from predgait.errors import ConfigError
from predgait.physics.muscle import MuscleParameters


def _params():
    n = ("soleus_l", "soleus_r", "tib_ant_r")
    return MuscleParameters(n, [1000.0, 1100.0, 900.0], [0.05, 0.05, 0.07], [0.25, 0.26, 0.22], [0.3, 0.3, 0.1])


def test_factors_scale_named_muscles_and_stems():
    p = _params().edited({"soleus": {"fmax": 0.5}, "tib_ant_r": {"lopt": 1.1, "ltslack": 0.9}})
    np.testing.assert_allclose(p.fmax, [500.0, 550.0, 900.0])
    np.testing.assert_allclose(p.lopt, [0.05, 0.05, 0.077])
    np.testing.assert_allclose(p.vmax, [0.5, 0.5, 0.77])           # vmax = 10 lopt follows lopt
    np.testing.assert_allclose(p.ltslack, [0.25, 0.26, 0.198])
    q = _params().edited({"tib_ant_r": {"lopt": 1.1, "vmax": 1.0}})
    np.testing.assert_allclose(q.vmax, [0.5, 0.5, 0.7])            # unless vmax has its own factor
    assert all(np.array_equal(getattr(_params().edited({}), f), getattr(_params(), f)) for f in MuscleParameters.EDITABLE)


@pytest.mark.parametrize("edits, field", [({"quad": {"fmax": 1.0}}, "muscle_edits.quad"),
                                          ({"soleus": {"force": 2.0}}, "muscle_edits.soleus.force"),
                                          ({"soleus": {"fmax": 0.0}}, "muscle_edits.soleus.fmax"),
                                          ({"soleus": {"fmax": True}}, "muscle_edits.soleus.fmax"),
                                          ({"soleus": 2.0}, "muscle_edits.soleus")])
def test_bad_edits_name_the_field(edits, field):
    with pytest.raises(ConfigError) as e:
        _params().edited(edits)
    assert e.value.field == field


def test_scenario_edit_reaches_the_muscle_model():
    """model.muscle_edits soleus fmax 0.5: the child's soleus tendon force at the same normalized
    tendon force halves, the other muscles are untouched."""
    from child import child_scenario
    from predgait.problem.systems import build_system
    from predgait.scenario_setup import model_description

    edit = ["model.muscles.edits={soleus = {fmax = 0.5}}"]
    sc = child_scenario(sets=edit)
    assert sc.raw["model"]["muscles"]["edits"] == {"soleus": {"fmax": 0.5}}
    forces = []
    for s in (child_scenario(), sc):
        sysm = build_system(model_description(s.raw["model"], s.data_root), s.data_root)
        M, n = len(sysm.muscles), len(sysm.coordinates)
        a, ft, dft = ca.SX.sym("a", M), ca.SX.sym("ft", M), ca.SX.sym("dft", M)
        q, qd = ca.SX.sym("q", n), ca.SX.sym("qd", n)
        f = ca.Function("f", [a, ft, dft, q, qd], [sysm.muscle_model(a, ft, dft, q, qd).tendon_force])
        forces.append(np.asarray(f(0.2, 0.5, 0.0, 0.0, 0.0)).ravel())
        names = sysm.muscles
    sol = [names.index("soleus_l"), names.index("soleus_r")]
    np.testing.assert_allclose(forces[1][sol], 0.5 * forces[0][sol], rtol=1e-12)
    rest = [i for i in range(len(names)) if i not in sol]
    np.testing.assert_allclose(forces[1][rest], forces[0][rest], rtol=1e-12)
