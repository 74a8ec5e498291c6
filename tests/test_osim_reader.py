"""read_osim on the two shipped models, small synthetic files, and malformed input."""
from __future__ import annotations

import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from predgait.errors import ModelError
from predgait.osim import format_summary, read_osim, summarize
from predgait.osim import functions as fn

# §4.1 of the spec: subject1_MRI.osim body masses [kg]
CP_MASSES = {"pelvis": 3.69727, "HeadArmsTrunk": 16.25541, "femur_r": 4.64393, "femur_l": 4.64393,
             "tibia_r": 1.43323, "tibia_l": 1.43323, "patella_r": 0.04303, "patella_l": 0.04303,
             "talus_r": 0.01986, "talus_l": 0.01986, "foot_r": 0.39058, "foot_l": 0.39058,
             "foot_marker_r": 0.0, "foot_marker_l": 0.0, "toes_r": 0.04303, "toes_l": 0.04303}


@pytest.fixture(scope="module")
def cp(cp_model_path):
    return read_osim(cp_model_path)


@pytest.fixture(scope="module")
def g2d(gait2d_model_path):
    return read_osim(gait2d_model_path)


def test_reader_does_not_import_opensim_or_casadi():
    code = ("import sys; import predgait.osim; "
            "sys.exit(1 if {'opensim', 'casadi'} & set(sys.modules) else 0)")
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


def test_child_model_structure(cp):
    assert cp.version == 30000 and cp.name == "subject1_MRI"
    assert np.array_equal(cp.gravity, [0, -9.80665, 0])
    assert len(cp.bodies) == 17 and list(cp.bodies)[0] == "ground"  # 16 + ground
    assert {n: b.mass for n, b in cp.bodies.items() if n != "ground"} == CP_MASSES
    assert cp.total_mass() == pytest.approx(33.1, abs=1e-9)
    assert len(cp.joints) == 16 and len(cp.coordinates) == 31
    assert cp.joints[0].name == "gnd_pelvis" and cp.joints[0].parent == "ground"
    types = [j.type for j in cp.joints]
    assert types.count("CustomJoint") == 14 and types.count("WeldJoint") == 2
    assert cp.locked_coordinates() == ("toe_angle_r", "toe_angle_l")
    assert len(cp.couplers) == 8
    assert set(cp.dependent_coordinates()) == {f"tib_pat_{s}_{k}" for s in "rl" for k in ("r3", "tx", "ty", "tz")}
    assert all(c.independent == (f"knee_flex_{c.dependent[8]}",) for c in cp.couplers)
    assert len(cp.independent_coordinates()) == 23
    assert len(cp.muscles) == 88 and {m.type for m in cp.muscles} == {"Thelen2003Muscle"}
    assert sum(p.kind == "conditional" for m in cp.muscles for p in m.path) == 16
    assert not any(m.has_wrapping for m in cp.muscles)
    assert len(cp.markers) == 44 and cp.contact_geometry == () and cp.contact_forces == ()
    assert cp.other_forces == () and cp.unsupported == ()


def test_child_model_values(cp):
    pelvis = cp.bodies["pelvis"]
    assert np.array_equal(pelvis.com, [-0.0737526, -0.0226889, 0])
    assert np.array_equal(pelvis.inertia, [0.0238289107, 0.0270444653, 0.029685404, 0, 0, 0])
    knee = cp.joint_of("tibia_r")
    assert knee.name == "knee_flexion_r" and knee.parent == "femur_r"
    assert np.array_equal(knee.child_offset.orientation, [-0.064206849712, -0.022848068757, -0.001468892896])
    assert np.array_equal(knee.spatial_transform[0].axis, [0, 0, -1])
    assert knee.coordinates == ("knee_flex_r",)
    c = cp.coordinates["knee_flex_r"]
    assert (c.motion_type, c.clamped, c.locked) == ("rotational", True, False)
    assert np.array_equal(c.range, [-0.174532925199, 2.094395102393])
    m = cp.muscle("glut_max1_r")
    assert (m.max_isometric_force, m.optimal_fiber_length, m.tendon_slack_length) == \
        (349.837, 0.113661598585912, 0.100061364242657)
    assert m.pennation_angle == 0.0872664626 and m.max_contraction_velocity == 10.0
    assert [p.body for p in m.path] == ["pelvis", "pelvis", "femur_r", "femur_r"]
    rf = cp.muscle("rectus_fem_r").path[1]
    assert (rf.kind, rf.coordinate, list(rf.range)) == ("conditional", "knee_flex_r", [1.45997, 2.61799])


def test_knee_translation_splines_equal_file_knots(cp, cp_model_path):
    root = ET.parse(cp_model_path).getroot()
    tib = next(b for b in root.iter("Body") if b.get("name") == "tibia_r")
    for name in ("translation1", "translation2"):
        ax_el = next(a for a in tib.iter("TransformAxis") if a.get("name") == name)
        xs = [float(v) for v in ax_el.find(".//SimmSpline/x").text.split()]
        ys = [float(v) for v in ax_el.find(".//SimmSpline/y").text.split()]
        ax = next(a for a in cp.joint_of("tibia_r").spatial_transform if a.name == name)
        assert isinstance(ax.function, fn.MultiplierFunction) and isinstance(ax.function.function, fn.SimmSpline)
        assert ax.coordinates == ("knee_flex_r",)
        assert np.array_equal(ax.function(np.array(xs)), np.array(ys))
    assert cp.joint_of("tibia_r").spatial_transform[4].value(0.0) == -0.394719


def test_gait2d_model(g2d):
    assert g2d.version == 40000
    assert len(g2d.bodies) == 13 and list(g2d.bodies)[0] == "ground"
    assert [j.type for j in g2d.joints].count("PinJoint") == 5
    assert [j.type for j in g2d.joints].count("WeldJoint") == 4
    assert len(g2d.coordinates) == 10 and len(g2d.independent_coordinates()) == 10
    assert g2d.couplers == () and g2d.locked_coordinates() == ()
    assert len(g2d.muscles) == 18 and {m.type for m in g2d.muscles} == {"Millard2012EquilibriumMuscle"}
    kinds = [p.kind for m in g2d.muscles for p in m.path]
    assert kinds.count("moving") == 4 and kinds.count("conditional") == 8
    hip = g2d.joint_of("femur_r")
    assert hip.type == "PinJoint" and hip.coordinates == ("hip_flexion_r",)
    assert np.array_equal(hip.parent_offset.translation, [-0.0707, -0.0661, 0.0835])
    rot1 = hip.spatial_transform[0]
    assert rot1.coordinates == ("hip_flexion_r",) and np.array_equal(rot1.axis, [0, 0, 1])
    assert all(a.function is None for a in hip.spatial_transform[1:])
    mtp = g2d.joint_of("toes_r")
    assert mtp.type == "WeldJoint" and mtp.coordinates == ()
    assert np.array_equal(mtp.parent_offset.translation, [0.1788, -0.002, 0.00108])
    assert g2d.coordinates["pelvis_ty"].default_value == 0.95
    assert g2d.coordinates["pelvis_tx"].motion_type == "translational"
    rf = g2d.muscle("rect_fem_r").path[2]
    assert rf.kind == "moving" and rf.coordinate == "knee_angle_r" and rf.body == "tibia_r"
    assert rf.location[0] == pytest.approx(0.0617576, abs=1e-15)  # x_location at q = 0 (a knot)


def test_summary(cp, g2d):
    s = summarize(cp)
    assert s["n_coordinates"] == 31 and s["n_bodies"] == 17 and s["n_muscles"] == 88
    assert s["muscles_by_type"] == {"Thelen2003Muscle": 88}
    assert s["locked_coordinates"] == ["toe_angle_r", "toe_angle_l"]
    assert len(s["free_coordinates"]) == 21
    text = format_summary(s)
    assert "31 (23 independent, 8 dependent, 2 locked)" in text and "tib_pat_r_r3" in text
    assert "Millard2012EquilibriumMuscle x18" in format_summary(summarize(g2d))


# ---------------------------------------------------------------------- synthetic files
BODY = """<Body name="{n}"><mass>{m}</mass><mass_center>0 -0.1 0</mass_center>
<inertia>0.1 0.2 0.3 0 0 0</inertia></Body>"""
PIN = """<PinJoint name="{j}"><socket_parent_frame>{p}_offset</socket_parent_frame>
<socket_child_frame>{c}_offset</socket_child_frame>
<coordinates><Coordinate name="{j}_q"><default_value>0.1</default_value><range>-1 1</range></Coordinate></coordinates>
<frames><PhysicalOffsetFrame name="{p}_offset"><socket_parent>{pp}</socket_parent><translation>0 0.5 0</translation>
<orientation>0 0 0.2</orientation></PhysicalOffsetFrame>
<PhysicalOffsetFrame name="{c}_offset"><socket_parent>/bodyset/{c}</socket_parent><translation>0 0 0</translation>
<orientation>0 0 0</orientation></PhysicalOffsetFrame></frames></{jt}>"""


def osim4(bodies="", joints="", forces="", contacts="", constraints="", version="40000"):
    return (f'<?xml version="1.0"?><OpenSimDocument Version="{version}"><Model name="t">'
            f'<Ground name="ground"/><gravity>0 -9.81 0</gravity>'
            f'<BodySet><objects>{bodies}</objects></BodySet><JointSet><objects>{joints}</objects></JointSet>'
            f'<ConstraintSet><objects>{constraints}</objects></ConstraintSet>'
            f'<ForceSet><objects>{forces}</objects></ForceSet>'
            f'<ContactGeometrySet><objects>{contacts}</objects></ContactGeometrySet></Model></OpenSimDocument>')


def pin(j, p, c, jt="PinJoint"):
    pp = "/ground" if p == "ground" else f"/bodyset/{p}"
    return PIN.format(j=j, p=p, c=c, pp=pp, jt=jt).replace("<PinJoint", f"<{jt}", 1)


def write(tmp_path, text, name="m.osim"):
    f = tmp_path / name
    f.write_text(text)
    return f


def test_contacts_and_other_forces(tmp_path):
    contacts = """<ContactSphere name="heel"><socket_frame>/bodyset/b1</socket_frame><location>0.1 -0.02 0</location>
      <orientation>0 0 0</orientation><radius>0.032</radius></ContactSphere>
      <ContactHalfSpace name="floor"><socket_frame>/ground</socket_frame><location>0 0 0</location>
      <orientation>0 0 -1.5707963267949</orientation></ContactHalfSpace>"""
    forces = """<SmoothSphereHalfSpaceForce name="c1"><socket_sphere>/contactgeometryset/heel</socket_sphere>
      <socket_half_space>/contactgeometryset/floor</socket_half_space><stiffness>1000000</stiffness>
      <dissipation>2</dissipation><static_friction>0.8</static_friction><transition_velocity>0.2</transition_velocity>
      </SmoothSphereHalfSpaceForce>
      <HuntCrossleyForce name="hc"><HuntCrossleyForce_ContactParametersSet><objects>
      <HuntCrossleyForce_ContactParameters><geometry>heel floor</geometry><stiffness>2e6</stiffness>
      <dissipation>1</dissipation></HuntCrossleyForce_ContactParameters></objects></HuntCrossleyForce_ContactParametersSet>
      <transition_velocity>0.1</transition_velocity></HuntCrossleyForce>
      <CoordinateLimitForce name="lim"><coordinate>j1_q</coordinate></CoordinateLimitForce>
      <CoordinateActuator name="act"><coordinate>j1_q</coordinate><appliesForce>false</appliesForce></CoordinateActuator>"""
    m = read_osim(write(tmp_path, osim4(BODY.format(n="b1", m=2.0), pin("j1", "ground", "b1"), forces, contacts)))
    heel, floor = m.contact_geometry
    assert (heel.type, heel.body, heel.radius) == ("ContactSphere", "b1", 0.032)
    assert floor.body == "ground" and floor.radius is None and floor.orientation[2] == -1.5707963267949
    c1, hc = m.contact_forces
    assert c1.geometry == ("heel", "floor") and c1.parameters["stiffness"] == 1e6
    assert c1.parameters["transition_velocity"] == 0.2
    assert hc.geometry == ("heel", "floor") and hc.parameters == {"stiffness": 2e6, "dissipation": 1.0,
                                                                  "transition_velocity": 0.1}
    assert m.other_forces == (("CoordinateLimitForce", "lim"), ("CoordinateActuator", "act"))
    assert m.unsupported == (("CoordinateActuator", "act", "disabled in the file (still read)"),)
    j = m.joints[0]
    assert np.array_equal(j.parent_offset.translation, [0, 0.5, 0]) and j.parent == "ground"
    assert m.coordinates["j1_q"].default_value == 0.1 and m.coordinates["j1_q"].motion_type == "rotational"


def test_joints_reordered_parent_before_child(tmp_path):
    bodies = BODY.format(n="b1", m=1) + BODY.format(n="b2", m=1)
    m = read_osim(write(tmp_path, osim4(bodies, pin("j2", "b1", "b2") + pin("j1", "ground", "b1"))))
    assert [j.name for j in m.joints] == ["j1", "j2"] and list(m.coordinates) == ["j1_q", "j2_q"]


def _assert_model_error(path, *fragments):
    with pytest.raises(ModelError) as ei:
        read_osim(path)
    msg = str(ei.value)
    assert str(path) in msg, msg
    for frag in fragments:
        assert frag in msg, msg
    return ei.value


def test_malformed_xml(tmp_path):
    f = write(tmp_path, osim4(BODY.format(n="b1", m=1), pin("j1", "ground", "b1"))[:-30])
    _assert_model_error(f, "malformed XML")


def test_unknown_joint_type(tmp_path):
    f = write(tmp_path, osim4(BODY.format(n="b1", m=1), pin("j1", "ground", "b1", jt="EllipsoidJoint")))
    e = _assert_model_error(f, "EllipsoidJoint", "'j1'", "unsupported joint type")
    assert (e.element, e.name) == ("EllipsoidJoint", "j1")


def test_unknown_function_type(tmp_path, gait2d_model_path):
    text = gait2d_model_path.read_text()
    i = text.index('<SimmSpline name="function">')
    text = text[:i] + text[i:].replace("SimmSpline", "GCVSpline", 2)
    e = _assert_model_error(write(tmp_path, text), "unknown function type 'GCVSpline'", "translation1")
    assert e.element == "GCVSpline"


def test_bad_numbers_and_missing_fields(tmp_path):
    f = write(tmp_path, osim4(BODY.format(n="b1", m="heavy"), pin("j1", "ground", "b1")), "a.osim")
    _assert_model_error(f, "Body 'b1'", "<mass>", "heavy")
    body = BODY.format(n="b1", m=1).replace("<mass_center>0 -0.1 0</mass_center>", "<mass_center>0 1</mass_center>")
    _assert_model_error(write(tmp_path, osim4(body, pin("j1", "ground", "b1")), "b.osim"), "must hold 3 numbers")
    j = pin("j1", "ground", "b1").replace("<range>-1 1</range>", "")
    _assert_model_error(write(tmp_path, osim4(BODY.format(n="b1", m=1), j), "c.osim"), "Coordinate 'j1_q'", "<range>")
    _assert_model_error(write(tmp_path, osim4(BODY.format(n="b1", m=1) + BODY.format(n="b2", m=1),
                                              pin("j1", "ground", "b1")), "d.osim"), "bodies without a joint", "b2")


def test_unsupported_constraint(tmp_path):
    con = '<WeldConstraint name="w"><isEnforced>true</isEnforced></WeldConstraint>'
    base = (BODY.format(n="b1", m=1), pin("j1", "ground", "b1"))
    _assert_model_error(write(tmp_path, osim4(*base, constraints=con)), "WeldConstraint", "'w'")
    m = read_osim(write(tmp_path, osim4(*base, constraints=con.replace("true", "false")), "ok.osim"))
    assert m.unsupported == (("WeldConstraint", "w", "disabled constraint, ignored"),)


def test_missing_file_and_wrong_root(tmp_path):
    _assert_model_error(tmp_path / "none.osim", "file not found")
    _assert_model_error(write(tmp_path, "<Model/>"), "expected <OpenSimDocument>")


V3 = """<?xml version="1.0"?><OpenSimDocument Version="30000"><Model name="v3"><gravity>0 -9.81 0</gravity>
<BodySet><objects><Body name="ground"><mass>0</mass><Joint/></Body>
<Body name="calcn_r"><mass>1.5</mass><mass_center>0.1 0 0</mass_center><inertia_xx>0.02</inertia_xx>
<inertia_yy>0.02</inertia_yy><inertia_zz>0.03</inertia_zz><inertia_xy>0</inertia_xy><inertia_xz>0</inertia_xz>
<inertia_yz>0.004</inertia_yz><Joint><PinJoint name="ankle"><parent_body>ground</parent_body>
<location_in_parent>0 1 0</location_in_parent><orientation_in_parent>0.1 0 0</orientation_in_parent>
<location>0 0 0</location><orientation>0 0 0</orientation><CoordinateSet><objects><Coordinate name="ang">
<motion_type>rotational</motion_type><default_value>0</default_value><range>-1 1</range><locked>true</locked>
</Coordinate></objects></CoordinateSet></PinJoint></Joint></Body></objects></BodySet>
<ConstraintSet><objects/></ConstraintSet>
<ForceSet><objects><HuntCrossleyForce name="foot"><isDisabled>false</isDisabled>
<HuntCrossleyForce::ContactParametersSet name="contact_parameters"><objects><HuntCrossleyForce::ContactParameters>
<geometry>heel ground_plane</geometry><stiffness>1e6</stiffness><dissipation>2</dissipation>
<static_friction>0.8</static_friction></HuntCrossleyForce::ContactParameters></objects>
</HuntCrossleyForce::ContactParametersSet><transition_velocity>0.2</transition_velocity></HuntCrossleyForce>
</objects></ForceSet>
<ContactGeometrySet><objects><ContactSphere name="heel"><body_name>calcn_r</body_name><location>0 -0.02 0</location>
<orientation>0 0 0</orientation><radius>0.032</radius></ContactSphere><ContactHalfSpace name="ground_plane">
<body_name>ground</body_name><location>0 0 0</location><orientation>0 0 -1.5707963</orientation></ContactHalfSpace>
</objects></ContactGeometrySet></Model></OpenSimDocument>"""


def test_opensim3_pin_joint_and_contacts(tmp_path):
    m = read_osim(write(tmp_path, V3))
    assert list(m.bodies) == ["ground", "calcn_r"]
    assert np.array_equal(m.bodies["calcn_r"].inertia, [0.02, 0.02, 0.03, 0, 0, 0.004])
    (j,) = m.joints
    assert (j.type, j.parent, j.child, j.coordinates) == ("PinJoint", "ground", "calcn_r", ("ang",))
    assert np.array_equal(j.parent_offset.translation, [0, 1, 0]) and j.parent_offset.orientation[0] == 0.1
    assert m.coordinates["ang"].locked and m.locked_coordinates() == ("ang",)
    (f,) = m.contact_forces
    assert f.geometry == ("heel", "ground_plane")
    assert f.parameters == {"stiffness": 1e6, "dissipation": 2.0, "static_friction": 0.8, "transition_velocity": 0.2}
    assert [g.body for g in m.contact_geometry] == ["calcn_r", "ground"]


def test_opensim4_rounding_option(cp_model_path, gait2d_model_path):
    exact, rounded = read_osim(cp_model_path), read_osim(cp_model_path, opensim4_rounding=True)
    assert exact.bodies["pelvis"].inertia[0] == 0.0238289107 and rounded.bodies["pelvis"].inertia[0] == 0.0238289
    assert exact.joint_of("talus_r").parent_offset.translation[1] == -0.386028856205262
    assert rounded.joint_of("talus_r").parent_offset.translation[1] == -0.386029
    assert rounded.bodies["pelvis"].mass == exact.bodies["pelvis"].mass  # masses are not converted
    g_exact, g_round = read_osim(gait2d_model_path), read_osim(gait2d_model_path, opensim4_rounding=True)
    assert all(np.array_equal(a.parent_offset.translation, b.parent_offset.translation)
               for a, b in zip(g_exact.joints, g_round.joints))  # no effect on 4.x files
