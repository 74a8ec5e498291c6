"""The reference implementation's skeleton (spec §2.7) derived from subject1_MRI.osim.

The expected numbers are typed from spec §1.2 / §2.7 (an independent source: the external
function PredSim_CP.cpp), not computed from the .osim.
"""
import casadi as ca
import numpy as np
import pytest

from predgait.osim.reader import read_osim
from predgait.physics.skeleton import Skeleton
from predgait.physics.spatial import euler_xyz

# spec body name -> subject1_MRI body name
BODY = {"pelvis": "pelvis", "torso": "HeadArmsTrunk", **{f"{b}_{s}": f"{o}_{s}" for s in "lr"
        for b, o in (("femur", "femur"), ("tibia", "tibia"), ("talus", "talus"), ("calcn", "foot"), ("toes", "toes"))}}

SPEC_BODIES = {  # mass kg, COM m, (Ixx, Iyy, Izz) kg·m²
    "pelvis": (3.69727, (-0.0737526, -0.0226889, 0), (0.0238289107, 0.0270444653, 0.029685404)),
    "femur_l": (4.64393, (0, -0.159112, 0), (0.078825664, 0.0161678053, 0.078825664)),
    "femur_r": (4.64393, (0, -0.161537, 0), (0.078825664, 0.0161678053, 0.078825664)),
    "tibia_l": (1.43323, (0, -0.165359, 0), (0.0132395587, 0.002275956, 0.0137832813)),
    "tibia_r": (1.43323, (0, -0.162479, 0), (0.0132395587, 0.002275956, 0.0137832813)),
    "talus_l": (0.01986, (0.00464602, 0.00194288, 0), (1.324e-6, 4.413e-7, 1.324e-6)),
    "talus_r": (0.01986, (0.00459638, 0.00192212, 0), (1.324e-6, 4.413e-7, 1.324e-6)),
    "calcn_l": (0.39058, (0.0860486, 0.0131778, 0), (0.000401172, 0.0010212453, 0.0011840973)),
    "calcn_r": (0.39058, (0.085129, 0.013037, 0), (0.000401172, 0.0010212453, 0.0011840973)),
    "toes_l": (0.04303, (0.0259333, -0.0021963, -0.00887), (4.41333e-5, 0.00011254, 0.000129752)),
    "toes_r": (0.04303, (0.0256561, -0.00217283, 0.008775), (4.41333e-5, 0.00011254, 0.000129752)),
    "torso": (16.25541, (0.0123281, 0.218025, 0), (0.215542616846467, 0.135378536674077, 0.291668449684595)),
}

SPEC_DOFS = ["lower_torso_RX", "lower_torso_RY", "lower_torso_RZ", "lower_torso_TX", "lower_torso_TY",
             "lower_torso_TZ", "hip_flex_l", "hip_add_l", "hip_rot_l", "hip_flex_r", "hip_add_r", "hip_rot_r",
             "knee_flex_l", "knee_flex_r", "ankle_flex_l", "ankle_flex_r", "subt_angle_l", "subt_angle_r",
             "lumbar_pitch", "lumbar_roll", "lumbar_yaw"]

# child body -> (parent location (m), rotation axes (unit, in order) of the joint's coordinates)
SPEC_JOINTS = {
    "femur_l": ((-0.0384699, -0.0708953, -0.0646186), [(0, 0, 1), (-1, 0, 0), (0, -1, 0)]),
    "femur_r": ((-0.0443968, -0.0673054, 0.0671603), [(0, 0, 1), (1, 0, 0), (0, 1, 0)]),
    "tibia_l": ((9e-8, -0.393218, 0), [(0, 0, -1)]),
    "tibia_r": ((1e-7, -0.394719, -2e-8), [(0, 0, -1)]),
    "talus_l": ((0, -0.386280874342227, 0), [(0.104529047112, 0.173649078266, 0.979244441356)]),
    "talus_r": ((0, -0.386028856205262, 0), [(-0.104529047112, -0.173649078266, 0.979244441356)]),
    "calcn_l": ((-0.041198, -0.035436, -0.00669), [(-0.787180020856, -0.604747016023, -0.120949003205)]),
    "calcn_r": ((-0.040757, -0.035058, 0.006619), [(0.787180020856, 0.604747016023, -0.120949003205)]),
    "toes_l": ((0.149349, -0.001689, -0.000912), []),
    "toes_r": ((0.147753, -0.001671, 0.000903), []),
    "torso": ((-0.072018, 0.029113, 0), [(0, 0, 1), (1, 0, 0), (0, 1, 0)]),
}
SPEC_KNEE_CHILD_ORIENTATION = {"tibia_l": (0.105096325674, 0.048462535877, -0.005110024376),
                               "tibia_r": (-0.064206849712, -0.022848068757, -0.001468892896)}


@pytest.fixture(scope="module")
def full(cp_model_path):
    return read_osim(cp_model_path)


@pytest.fixture(scope="module")
def ref(cp_model_path):
    """The skeleton the child's model description (predgait/models/cp_child.toml) declares."""
    from predgait.problem.model_description import packaged_description
    from predgait.problem.systems import skeleton_model

    return skeleton_model(packaged_description("cp_child").with_updates(osim=str(cp_model_path)), None)


def test_bodies_and_masses(ref):
    assert sorted(ref.bodies) == sorted(["ground", *BODY.values()])
    assert ref.total_mass() == pytest.approx(33.01394, abs=1e-9)
    for spec, (mass, com, inertia) in SPEC_BODIES.items():
        b = ref.bodies[BODY[spec]]
        assert b.mass == pytest.approx(mass, abs=1e-12), spec
        np.testing.assert_allclose(b.com, com, atol=1e-12, err_msg=spec)
        np.testing.assert_allclose(b.inertia, [*inertia, 0, 0, 0], rtol=1e-10, atol=1e-15, err_msg=spec)


def test_coordinates_are_the_21_dofs(ref):
    assert sorted(ref.coordinates) == sorted(SPEC_DOFS)
    assert ref.couplers == ()
    sk = Skeleton(ref, coordinates=SPEC_DOFS)
    assert sk.coordinate_names == tuple(SPEC_DOFS)


def test_gravity(ref, full):
    np.testing.assert_array_equal(ref.gravity, [0, -9.81, 0])
    assert full.gravity[1] == pytest.approx(-9.80665)


def test_joint_frames_and_axes(ref):
    for spec, (loc, axes) in SPEC_JOINTS.items():
        j = ref.joint_of(BODY[spec])
        tol = 1e-8 if spec.startswith("tibia") else 1e-15     # §2.7 rounds the knee's frozen x/z to 1e-8
        np.testing.assert_allclose(j.parent_offset.translation, loc, atol=tol, err_msg=spec)
        np.testing.assert_allclose(euler_xyz(j.parent_offset.orientation), np.eye(3), atol=1e-15)
        driven = [a for a in j.rotations if a.coordinates]
        assert len(driven) == len(axes) == len(j.coordinates), spec
        for a, ax in zip(driven, axes):
            np.testing.assert_allclose(a.axis, np.array(ax) / np.linalg.norm(ax), atol=1e-11, err_msg=spec)
        assert all(a.function is None or not a.coordinates for a in j.translations), spec
        if not axes:
            assert j.type == "WeldJoint"
    for spec, ori in SPEC_KNEE_CHILD_ORIENTATION.items():
        np.testing.assert_allclose(ref.joint_of(BODY[spec]).child_offset.orientation, ori, atol=1e-15)


def test_knee_is_the_full_knee_at_zero_flexion(full, ref):
    """Frozen knee = splined knee at 0 rad: the tibia pose agrees with the full model there, and
    differs by the spline translation away from 0."""
    sk_full, sk_ref = Skeleton(full), Skeleton(ref)
    for s in "lr":
        knee = f"knee_flex_{s}"

        def tibia(sk, angle):
            f = ca.Function("f", [sk.q], [sk.body_origin(f"tibia_{s}"), sk.body_rotation(f"tibia_{s}")])
            q = np.zeros(sk.n)
            q[sk.coordinate_names.index(knee)] = angle
            return [np.array(v) for v in f(q)]

        for a, b in zip(tibia(sk_full, 0.0), tibia(sk_ref, 0.0)):
            np.testing.assert_allclose(a, b, atol=1e-15)
        assert np.abs(tibia(sk_full, 1.2)[0] - tibia(sk_ref, 1.2)[0]).max() > 1e-3


def test_edits_drop_the_right_things(full, ref):
    assert not any("patella" in b for b in ref.bodies) and not any("tib_pat" in c for c in ref.coordinates)
    assert not any(m.body.startswith("foot_marker") for m in ref.markers)
    assert len(ref.markers) == len(full.markers)
    # merging the massless marker body moved its markers rigidly: same ground position
    sk_full, sk_ref = Skeleton(full), Skeleton(ref)
    mk_full = {m.name: m for m in full.markers if m.body.startswith("foot_marker")}
    for m in ref.markers:
        if m.name in mk_full:
            a = ca.Function("a", [sk_full.q], [sk_full.point_position(mk_full[m.name].body, mk_full[m.name].location)])
            b = ca.Function("b", [sk_ref.q], [sk_ref.point_position(m.body, m.location)])
            np.testing.assert_allclose(np.array(a(np.zeros(sk_full.n))), np.array(b(np.zeros(sk_ref.n))), atol=1e-15)
