"""Model edits (predgait.osim.edit) leave the mechanics they should leave unchanged."""
import dataclasses

import casadi as ca
import numpy as np
import pytest

from predgait.osim import edit
from predgait.physics.skeleton import Skeleton
from test_skeleton_consistency import synthetic_model

RNG = np.random.default_rng(3)


def _id(skel, values: dict, qd: dict, qdd: dict):
    f = skel.id_function()
    pick = lambda d: [d[c] for c in skel.coordinate_names]  # noqa: E731
    return dict(zip(skel.coordinate_names, np.array(f(pick(values), pick(qd), pick(qdd))).ravel()))


def _state(names):
    return ({c: RNG.uniform(-1, 1) for c in names}, {c: RNG.uniform(-3, 3) for c in names},
            {c: RNG.uniform(-10, 10) for c in names})


def test_weld_joint_equals_frozen_coordinate():
    model = synthetic_model()
    welded = edit.weld_joint(model, "pin", at={"f": 0.4})
    assert "f" not in welded.coordinates and welded.joint_of("foot").type == "WeldJoint"
    full, reduced = Skeleton(model), Skeleton(welded)
    for _ in range(5):
        q, qd, qdd = _state(full.coordinate_names)
        q["f"], qd["f"], qdd["f"] = 0.4, 0.0, 0.0
        a, b = _id(full, q, qd, qdd), _id(reduced, q, qd, qdd)
        assert max(abs(a[c] - b[c]) for c in b) < 1e-10


def test_lock_to_weld_welds_only_fully_locked_joints():
    model = synthetic_model()
    coords = dict(model.coordinates)
    coords["f"] = dataclasses.replace(coords["f"], locked=True, default_value=-0.2)
    coords["a"] = dataclasses.replace(coords["a"], locked=True)      # hip2 keeps its free 'b'
    out = edit.lock_to_weld(dataclasses.replace(model, coordinates=coords))
    assert out.joint_of("foot").type == "WeldJoint" and {"a", "b"} <= set(out.coordinates)
    assert "f" not in out.coordinates


def test_merging_a_welded_body_keeps_the_dynamics():
    model = synthetic_model()
    merged = edit.merge_welded_body(model, "toes")
    assert "toes" not in merged.bodies
    assert merged.total_mass() == pytest.approx(model.total_mass(), rel=1e-14)
    a_sk, b_sk = Skeleton(model), Skeleton(merged)
    for _ in range(5):
        q, qd, qdd = _state(a_sk.coordinate_names)
        a, b = _id(a_sk, q, qd, qdd), _id(b_sk, q, qd, qdd)
        assert max(abs(a[c] - b[c]) for c in a) < 1e-10


def test_merging_a_parent_reattaches_children():
    model = edit.weld_joint(synthetic_model(), "pin", at={"f": 0.3})
    merged = edit.merge_welded_body(model, "foot")             # toes now hang off the shank
    assert merged.joint_of("toes").parent == "shank"
    a_sk, b_sk = Skeleton(model), Skeleton(merged)
    pa = ca.Function("a", [a_sk.q], [a_sk.point_position("toes", [0.01, 0.02, 0.03])])
    pb = ca.Function("b", [b_sk.q], [b_sk.point_position("toes", [0.01, 0.02, 0.03])])
    q = RNG.uniform(-1, 1, a_sk.n)
    np.testing.assert_allclose(np.array(pa(q)), np.array(pb(q)), atol=1e-14)


def test_freeze_translation_keeps_the_pose_at_the_frozen_angle_only():
    model = synthetic_model()
    frozen = edit.freeze_joint_translation(model, "knee", at={"k": 0.5})
    assert all(a.function is None for a in frozen.joint_of("shank").translations)
    a_sk, b_sk = Skeleton(model), Skeleton(frozen)
    fa = ca.Function("a", [a_sk.q], [a_sk.body_origin("foot")])
    fb = ca.Function("b", [b_sk.q], [b_sk.body_origin("foot")])
    q = RNG.uniform(-1, 1, a_sk.n)
    q[a_sk.coordinate_names.index("k")] = 0.5
    np.testing.assert_allclose(np.array(fa(q)), np.array(fb(q)), atol=1e-15)
    q[a_sk.coordinate_names.index("k")] = -0.9
    assert np.abs(np.array(fa(q)) - np.array(fb(q))).max() > 1e-4


def test_remove_body_drops_subtree_and_couplers():
    model = synthetic_model()
    out = edit.remove_body(model, "shank")
    assert not {"shank", "pat", "foot", "toes"} & set(out.bodies)
    assert not {"k", "pr", "px", "f"} & set(out.coordinates) and out.couplers == ()
    assert Skeleton(out).coordinate_names == ("rz", "rx", "ry", "tx", "ty", "tz", "a", "b")


def test_euler_roundtrip():
    from predgait.physics.spatial import euler_xyz
    for _ in range(20):
        ang = RNG.uniform(-1.4, 1.4, 3)
        np.testing.assert_allclose(edit.euler_xyz_from_matrix(euler_xyz(ang)), ang, atol=1e-13)


def test_set_gravity():
    model = synthetic_model()
    np.testing.assert_array_equal(edit.set_gravity(model, 9.81).gravity, [0, -9.81, 0])
    np.testing.assert_array_equal(edit.set_gravity(model, [0, 0, -1]).gravity, [0, 0, -1])
