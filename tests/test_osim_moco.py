"""Moco's 3D walking model with its extra sets (read_osim(..., extra_sets=...)), without OpenSim.

Reading, the merge rules and their errors, MultivariatePolynomialFunction, the expression
grammar, and the physics helpers built on them (function-based path lengths and moment arms,
expression-based coordinate forces, contact parameters). The comparison with OpenSim itself is
tests/test_moco_opensim.py.
"""
from __future__ import annotations

import math
import re

import casadi as ca
import numpy as np
import pytest

from predgait import paths
from predgait.errors import ModelError
from predgait.osim import format_summary, read_osim, summarize
from predgait.osim import functions as fn
from predgait.osim.edit import shift_contact_spheres
from predgait.osim.expression import parse_expression
from predgait.physics import contact as C
from predgait.physics.skeleton import Skeleton

MOCO = paths.data_root() / "opensim-core" / "OpenSim" / "Examples" / "Moco" / "example3DWalking"
BASE = MOCO / "subject_walk_scaled.osim"
SETS = [MOCO / f"subject_walk_scaled_{k}.xml" for k in
        ("ContactGeometrySet", "ContactForceSet", "ExpressionBasedCoordinateForceSet", "FunctionBasedPathSet")]

pytestmark = pytest.mark.skipif(not BASE.is_file(), reason="Moco example3DWalking data not present")


@pytest.fixture(scope="module")
def base():
    return read_osim(BASE)


@pytest.fixture(scope="module")
def moco():
    return read_osim(BASE, extra_sets=SETS)


# ---------------------------------------------------------------------- the model itself
def test_base_model_reads(base):
    assert base.version == 40500 and len(base.bodies) == 23 and len(base.joints) == 22
    types = [j.type for j in base.joints]
    assert (types.count("CustomJoint"), types.count("PinJoint"), types.count("WeldJoint")) == (10, 8, 4)
    assert len(base.coordinates) == 33 and base.dependent_coordinates() == ("knee_angle_r_beta", "knee_angle_l_beta")
    assert base.total_mass() == pytest.approx(85.2698, abs=1e-4)
    knee = next(j for j in base.joints if j.name == "walker_knee_r")
    assert knee.coordinates == ("knee_angle_r",)
    assert all(a.coordinates == ("knee_angle_r",) for a in knee.spatial_transform)   # all six axes coupled
    assert len(base.muscles) == 80 and sum(m.has_wrapping for m in base.muscles) == 42
    assert len(base.unsupported) == 42 and base.coordinate_forces == () and base.contact_forces == ()
    assert [t for t, _ in base.other_forces] == ["CoordinateActuator"] * 13


def test_extra_sets_merged(moco):
    assert [p.name for p in moco.extra_sets] == [p.name for p in SETS]
    assert len(moco.contact_geometry) == 13 and len(moco.contact_forces) == 12
    assert len(moco.coordinate_forces) == 20 and moco.unsupported == ()
    assert all(m.path_function is not None and m.path == () and not m.has_wrapping for m in moco.muscles)
    heel = next(g for g in moco.contact_geometry if g.name == "heel_r")
    assert (heel.type, heel.body, heel.radius) == ("ContactSphere", "calcn_r", 0.035000000000000003)
    assert np.array_equal(heel.location, [0.0146421, 0.0, -0.0122799])
    f = moco.contact_forces[0]
    assert (f.name, f.geometry) == ("contactHeel_r", ("heel_r", "floor"))
    assert f.parameters["stiffness"] == 1e6 and f.parameters["transition_velocity"] == 0.2
    ab = moco.muscle("addbrev_r").path_function
    assert ab.coordinates == ("hip_flexion_r", "hip_adduction_r", "hip_rotation_r")
    lf = ab.length_function
    assert isinstance(lf, fn.MultivariatePolynomialFunction) and (lf.dimension, lf.order) == (3, 5)
    assert lf(0.0, 0.0, 0.0) == 0.14245710812942461 and len(lf.coefficients) == 56
    toe = next(c for c in moco.coordinate_forces if c.name == "PassiveToeDamping_r")
    assert toe.coordinate == "mtp_angle_r" and toe.value(0.1, -2.0) == pytest.approx(-25 * 0.1 + 4.0, abs=1e-15)
    text = format_summary(summarize(moco))
    assert "80 with FunctionBasedPath" in text and "PassiveToeDamping_r (mtp_angle_r: -25.0*q-2.0*qdot)" in text


def test_shift_contact_spheres(moco):
    up = shift_contact_spheres(moco, (0, 0.02, 0))
    for a, b in zip(moco.contact_geometry, up.contact_geometry):
        d = [0, 0.02, 0] if a.type == "ContactSphere" else [0, 0, 0]
        assert np.array_equal(b.location, a.location + d)
    with pytest.raises(ModelError, match="no ContactSphere named"):
        shift_contact_spheres(moco, (0, 1, 0), names=["floor"])


# ---------------------------------------------------------------------- merge errors
def _write(tmp_path, name, body):
    p = tmp_path / name
    p.write_text(f'<?xml version="1.0"?><OpenSimDocument Version="40600">{body}</OpenSimDocument>')
    return p


def test_merge_errors_name_the_extra_file(tmp_path):
    fbp = _write(tmp_path, "paths.xml", '<Set_FunctionBasedPath_><objects><FunctionBasedPath name="/forceset/nope">'
                 '<coordinate_paths>/jointset/hip_r/hip_flexion_r</coordinate_paths></FunctionBasedPath>'
                 '</objects></Set_FunctionBasedPath_>')
    with pytest.raises(ModelError, match="names force '/forceset/nope'") as e:
        read_osim(BASE, extra_sets=[fbp])
    assert e.value.file == str(fbp)
    dup = _write(tmp_path, "geom.xml", '<ContactGeometrySet><objects><ContactHalfSpace name="floor">'
                 '<socket_frame>/ground</socket_frame></ContactHalfSpace></objects></ContactGeometrySet>')
    with pytest.raises(ModelError, match="name already used") as e:
        read_osim(BASE, extra_sets=[SETS[0], dup])
    assert e.value.file == str(dup) and e.value.name == "floor"
    bad = _write(tmp_path, "expr.xml", '<ForceSet><objects><ExpressionBasedCoordinateForce name="x">'
                 '<coordinate>knee_angle_r</coordinate><expression>q + __import__("os")</expression>'
                 '</ExpressionBasedCoordinateForce></objects></ForceSet>')
    with pytest.raises(ModelError, match="unexpected character") as e:
        read_osim(BASE, extra_sets=[bad])
    assert (e.value.file, e.value.element, e.value.name) == (str(bad), "ExpressionBasedCoordinateForce", "x")
    unk = _write(tmp_path, "expr2.xml", '<ForceSet><objects><ExpressionBasedCoordinateForce name="y">'
                 '<coordinate>nope</coordinate><expression>q</expression></ExpressionBasedCoordinateForce>'
                 '</objects></ForceSet>')
    with pytest.raises(ModelError, match="unknown coordinate 'nope'") as e:
        read_osim(BASE, extra_sets=[unk])
    assert e.value.file == str(unk)
    other = _write(tmp_path, "markers.xml", '<MarkerSet><objects/></MarkerSet>')
    with pytest.raises(ModelError, match="unsupported set type"):
        read_osim(BASE, extra_sets=[other])
    with pytest.raises(ModelError, match="extra set file not found"):
        read_osim(BASE, extra_sets=[tmp_path / "missing.xml"])
    poly = _write(tmp_path, "poly.xml", '<Set_FunctionBasedPath_><objects>'
                  '<FunctionBasedPath name="/forceset/addbrev_r">'
                  '<coordinate_paths>/jointset/hip_r/hip_flexion_r</coordinate_paths><length_function>'
                  '<MultivariatePolynomialFunction><coefficients>1 2</coefficients><dimension>1</dimension>'
                  '<order>2</order></MultivariatePolynomialFunction></length_function></FunctionBasedPath>'
                  '</objects></Set_FunctionBasedPath_>')
    with pytest.raises(ModelError, match="needs 3 coefficients, got 2") as e:
        read_osim(BASE, extra_sets=[poly])
    assert e.value.file == str(poly)


# ---------------------------------------------------------------------- functions
def test_multivariate_polynomial_order_and_derivatives():
    e = fn.polynomial_exponents(2, 2)
    assert e.tolist() == [[0, 0], [0, 1], [0, 2], [1, 0], [1, 1], [2, 0]]
    assert fn.polynomial_exponents(3, 5).shape == (56, 3) and fn.polynomial_exponents(4, 5).shape == (126, 4)
    rng = np.random.default_rng(3)
    for dim in (1, 2, 3, 4):
        ex = fn.polynomial_exponents(dim, 4)
        c = rng.normal(size=len(ex))
        f = fn.MultivariatePolynomialFunction(c, dim, 4)
        x = rng.uniform(-1, 1, (5, dim))
        brute = np.array([sum(ci * np.prod(xi ** ei) for ci, ei in zip(c, ex)) for xi in x])
        assert np.allclose(f(*x.T), brute, rtol=1e-13, atol=1e-13)
        xs = ca.SX.sym("x", dim)
        g = ca.Function("g", [xs], [f(*[xs[k] for k in range(dim)]), ca.gradient(f(*[xs[k] for k in range(dim)]), xs)])
        for xi in x:
            val, grad = g(xi)
            assert float(val) == pytest.approx(f(*xi), rel=1e-13, abs=1e-13)
            assert np.allclose(np.array(grad).ravel(), [f.partial(j, *xi) for j in range(dim)], rtol=1e-12, atol=1e-12)
    with pytest.raises(ValueError, match="needs 6 coefficients"):
        fn.MultivariatePolynomialFunction([1, 2, 3], 2, 2)


# ---------------------------------------------------------------------- expressions
@pytest.mark.parametrize("text,q,qdot,expected", [
    ("-q^2", 3.0, 0.0, -9.0),
    ("2^3^2", 0.0, 0.0, 512.0),
    ("2^-q*3", 1.0, 0.0, 1.5),
    ("-q*3", 2.0, 0.0, -6.0),
    ("1.5E+2 - .5e1 + 2e-1", 0.0, 0.0, 145.2),
    ("max(q, qdot) + min(1, 2)/square(2) - cube(q)", 0.5, 2.0, 2.0 + 0.25 - 0.125),
    ("abs(-q) + sqrt(4) + log(exp(1)) + tanh(0) + sin(0) + cos(0) + tan(0)", -2.0, 0.0, 2 + 2 + 1 + 0 + 0 + 1 + 0),
    ("6.09*exp(33.94*(-q-0.13))-11.03*exp(-11.33*(-q+2.40))-0.1*qdot", 0.3, 1.0,
     6.09 * math.exp(33.94 * (-0.3 - 0.13)) - 11.03 * math.exp(-11.33 * (-0.3 + 2.40)) - 0.1),
])
def test_expression_values(text, q, qdot, expected):
    e = parse_expression(text, ("q", "qdot"))
    assert e(q=q, qdot=qdot) == pytest.approx(expected, rel=1e-14, abs=1e-14)
    x = ca.SX.sym("x")
    y = ca.SX.sym("y")
    f = ca.Function("f", [x, y], [e(q=x, qdot=y) + 0 * x])
    assert float(f(q, qdot)) == pytest.approx(expected, rel=1e-14, abs=1e-14)


@pytest.mark.parametrize("text,message", [
    ("q+", "expected a number"), ("__import__('os')", "unexpected character"), ("q.real", "unexpected character"),
    ("foo(q)", "unknown function 'foo'"), ("x + 1", "unknown variable 'x'"), ("min(q)", "takes 2 argument"),
    ("+q", "expected a number"), ("q**2", "expected a number"), ("(q", "expected ')'"), ("q q", "unexpected 'q'"),
    ("1e999", "not finite"), ("", "empty expression"), ("q; import os", "unexpected character"),
])
def test_expression_rejects(text, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        parse_expression(text, ("q", "qdot"))


# ---------------------------------------------------------------------- physics helpers
@pytest.fixture(scope="module")
def skel(moco):
    return Skeleton(moco)


def test_function_path_moment_arms_are_minus_length_gradient(moco, skel):
    m = moco.muscle("recfem_r")        # hip and knee: the knee through its own coordinate
    L = ca.Function("L", [skel.q], [skel.path_length(m)])
    r = ca.Function("r", [skel.q], [skel.path_moment_arms(m)])
    q = np.zeros(skel.n)
    q[skel.coordinate_names.index("knee_angle_r")] = 0.7
    q[skel.coordinate_names.index("hip_flexion_r")] = 0.3
    h = 1e-6
    for c in ("hip_flexion_r", "knee_angle_r", "ankle_angle_r"):
        i = skel.coordinate_names.index(c)
        dq = np.zeros(skel.n)
        dq[i] = h
        fd = -(float(L(q + dq)) - float(L(q - dq))) / (2 * h)
        assert float(r(q)[i]) == pytest.approx(fd, abs=1e-9)
    fp = m.path_function
    assert float(L(q)) == pytest.approx(fp.length(*[q[skel.coordinate_names.index(c)] for c in fp.coordinates]),
                                        abs=1e-15)


def test_coordinate_forces(moco, skel):
    tau = ca.Function("t", [skel.q, skel.qd], [skel.coordinate_forces()])
    q, qd = np.full(skel.n, 0.1), np.full(skel.n, -0.5)
    out = np.array(tau(q, qd)).ravel()
    i = skel.coordinate_names.index("mtp_angle_r")
    assert out[i] == pytest.approx(-25 * 0.1 - 2 * -0.5, abs=1e-14)
    assert out[skel.coordinate_names.index("pelvis_tx")] == 0.0


def test_sphere_contacts(moco):
    cs = C.model_sphere_contacts(moco)
    assert len(cs) == 12 and cs[0].body == "calcn_r" and cs[0].params.radius == 0.035000000000000003
    p = cs[0].params
    assert np.allclose(p.normal, [0, 1, 0], atol=1e-15) and abs(p.offset) < 1e-15
    assert (p.stiffness, p.dissipation, p.viscous_friction, p.constant_contact_force) == (1e6, 2.0, 0.5, 1e-5)
