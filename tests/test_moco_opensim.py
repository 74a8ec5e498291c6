"""Moco's 3D walking model, combined with its extra sets, vs OpenSim 4.6 (through the bridge).

OpenSim combines the model the way Moco's example3DWalking does (bridge ``moco_combine_model``:
addComponent / addContactGeometry with the spheres raised 2 cm, ModOpReplacePathsWithFunctionBasedPaths)
and writes it out; predgait reads the same parts with ``read_osim(base, extra_sets=...)`` and
``shift_contact_spheres``. Compared at states around the measured walking kinematics
(coordinates.sto plus noise, feet pushed 2-8 mm into the floor):

* the file OpenSim writes reads into the same model as predgait's own merge;
* inverse dynamics with contact and expression-based forces (``bias="simbody"``): <= 1e-6 N·m;
* FunctionBasedPath lengths (<= 1 mm) and moment arms (<= 1.5 mm);
* SmoothSphereHalfSpaceForce forces and torques, ExpressionBasedCoordinateForce values;
* the expression grammar and MultivariatePolynomialFunction on their own.
"""
from __future__ import annotations

import os

import casadi as ca
import numpy as np
import pytest

from predgait import bridge, paths
from predgait.osim import read_osim
from predgait.osim.edit import shift_contact_spheres
from predgait.physics.verification import force_set_errors
from predgait.osim.expression import parse_expression
from predgait.osim.functions import MultivariatePolynomialFunction, polynomial_exponents
from predgait.physics import contact as C
from predgait.physics.skeleton import Skeleton

MOCO = paths.data_root() / "opensim-core" / "OpenSim" / "Examples" / "Moco" / "example3DWalking"
BASE = MOCO / "subject_walk_scaled.osim"
SETS = [MOCO / f"subject_walk_scaled_{k}.xml" for k in
        ("ContactGeometrySet", "ContactForceSet", "ExpressionBasedCoordinateForceSet", "FunctionBasedPathSet")]
SHIFT = (0.0, 0.02, 0.0)   # Moco's example raises the foot spheres by 2 cm
N_STATES = 8
TOL_ID = 1e-6              # N·m | N
TOL_LENGTH = 1e-3          # m
TOL_ARM = 1.5e-3           # m

pytestmark = [pytest.mark.opensim,
              pytest.mark.skipif(not bridge.available(), reason="opensim not importable by the bridge"),
              pytest.mark.skipif(not BASE.is_file(), reason="Moco example3DWalking data not present")]


def combined_model_file() -> os.PathLike:
    """The .osim OpenSim writes for base + extra sets (made once, kept in the cache by content)."""
    return bridge.combined_model(BASE, [SETS[2], SETS[1], SETS[0], SETS[3]], sphere_shift=SHIFT)


def _coordinates_table():
    text = (MOCO / "coordinates.sto").read_text().split("endheader", 1)[1].strip().splitlines()
    cols = text[0].split("\t")
    return cols, np.array([[float(v) for v in line.split("\t")] for line in text[1:]])


class Moco:
    """predgait's model and skeleton, states and their full-coordinate images for OpenSim."""

    def __init__(self, seed: int = 7):
        self.file = combined_model_file()
        self.model = shift_contact_spheres(read_osim(BASE, extra_sets=SETS), SHIFT)
        sk = self.skel = Skeleton(self.model, bias="simbody")
        self.contacts = C.model_sphere_contacts(self.model)
        self.loads = C.contact_loads(sk, self.contacts)
        self.names, qfull = sk.full_coordinates()
        J = ca.jacobian(qfull, sk.q)
        qd_full = ca.mtimes(J, sk.qd)
        qdd_full = ca.mtimes(J, sk.qdd) + ca.jtimes(qd_full, sk.q, sk.qd)
        full = ca.Function("full", [sk.q, sk.qd, sk.qdd], [qfull, qd_full, qdd_full, J])
        low = ca.Function("low", [sk.q], [ca.vertcat(*[sk.point_position(c.body, c.centre)[1] - c.params.radius
                                                      for c in self.contacts])])
        rng = np.random.default_rng(seed)
        cols, data = _coordinates_table()
        rows = rng.choice(len(data), N_STATES, replace=False)
        S, n = N_STATES, sk.n
        self.q, self.qd, self.qdd = np.empty((S, n)), np.empty((S, n)), np.empty((S, n))
        for i, c in enumerate(sk.coordinate_names):
            col = [k for k, name in enumerate(cols) if name.split("/")[-2:] == [c, "value"]]
            q0 = data[rows, col[0]] if col else np.full(S, self.model.coordinates[c].default_value)
            lin = self.model.coordinates[c].motion_type == "translational"
            self.q[:, i] = q0 + rng.uniform(-1, 1, S) * (0.02 if lin else 0.1)
            self.qd[:, i] = rng.uniform(-1, 1, S) * (1.0 if lin else 3.0)
            self.qdd[:, i] = rng.uniform(-1, 1, S) * (3.0 if lin else 10.0)
        iy = sk.coordinate_names.index("pelvis_ty")
        for s in range(S):   # lowest sphere 2-8 mm deep in the floor
            self.q[s, iy] -= float(np.min(np.array(low(self.q[s])))) + rng.uniform(0.002, 0.008)
        outs = [full(self.q[s], self.qd[s], self.qdd[s]) for s in range(S)]
        self.Q, self.QD, self.QDD = (np.array([np.array(o[k]).ravel() for o in outs]) for k in range(3))
        self.J = np.array([np.array(o[3]) for o in outs])


@pytest.fixture(scope="module")
def moco():
    return Moco()


def test_opensim_combined_file_reads_like_extra_sets(moco):
    theirs = read_osim(moco.file)
    ours = moco.model
    assert theirs.unsupported == () and ours.unsupported == ()
    assert [j.name for j in theirs.joints] == [j.name for j in ours.joints]
    assert list(theirs.coordinates) == list(ours.coordinates)
    key = lambda g: (g.name, g.type, g.body, tuple(g.location), tuple(g.orientation), g.radius)  # noqa: E731
    assert sorted(map(key, theirs.contact_geometry)) == sorted(map(key, ours.contact_geometry))
    fkey = lambda f: (f.name, f.geometry, tuple(sorted(f.parameters.items())))  # noqa: E731
    assert sorted(map(fkey, theirs.contact_forces)) == sorted(map(fkey, ours.contact_forces))
    ckey = lambda f: (f.name, f.coordinate, f.expression.text)  # noqa: E731
    assert sorted(map(ckey, theirs.coordinate_forces)) == sorted(map(ckey, ours.coordinate_forces))
    for a, b in zip(theirs.muscles, ours.muscles):
        assert a.name == b.name and a.path_function == b.path_function
        assert (a.max_isometric_force, a.tendon_slack_length) == (b.max_isometric_force, b.tendon_slack_length)


def test_the_extra_sets_forces_match_opensim():
    """``predgait check-model``'s check of a combined model (physics/verification.py,
    ``force_set_errors``): inverse dynamics with contact and expression forces, the
    FunctionBasedPaths' lengths and moment arms, and every force's record, at gait states with
    the feet in the floor."""
    rep = force_set_errors(combined_model_file(), n_states=N_STATES)
    assert rep["forces_id_max_abs_error"] <= TOL_ID
    assert rep["path_length_max_abs_error_m"] < 1e-12 and rep["path_moment_arm_max_abs_error_m"] < 1e-12   # the
    # same polynomials: round-off only (tolerances {TOL_LENGTH} m, {TOL_ARM} m)
    assert rep["contact_force_max_abs_error"] <= 1e-8 and rep["contact_force_max_abs"] > 100.0   # N: really in contact
    assert rep["expression_force_max_abs_error"] <= 1e-10


def test_walker_knees_need_simbodys_bias(moco):
    """OpenSim's CustomJoint bias acceleration differs from the exact one where a joint's rotations
    share a coordinate (the walker knee): matching OpenSim takes ``bias="simbody"``."""
    sk = moco.skel
    out = bridge.call("inverse_dynamics", model=moco.file, coordinates=list(moco.names),
                      q=moco.Q, qd=moco.QD, qdd=moco.QDD)
    tau_os = np.einsum("sf,sfi->si", out["tau"], moco.J)
    tau = sk.inverse_dynamics(sk.q, sk.qd, sk.qdd, moco.loads, points_in="ground") - sk.coordinate_forces()
    f = ca.Function("tau", [sk.q, sk.qd, sk.qdd], [tau])
    mine = np.array([np.array(f(moco.q[s], moco.qd[s], moco.qdd[s])).ravel() for s in range(N_STATES)])
    assert np.abs(mine - tau_os).max() <= TOL_ID
    exact = Skeleton(moco.model)
    tau_x = exact.inverse_dynamics(exact.q, exact.qd, exact.qdd, C.contact_loads(exact, moco.contacts),
                                   points_in="ground") - exact.coordinate_forces()
    fx = ca.Function("tau", [exact.q, exact.qd, exact.qdd], [tau_x])
    diff = max(np.abs(np.array(fx(moco.q[s], moco.qd[s], moco.qdd[s])).ravel() - tau_os[s]).max()
               for s in range(N_STATES))
    assert 1e-4 < diff < 5.0


EXPRESSIONS = ["-q^2", "2^3^2 + q", "2^-q*3", "-q*3 + qdot", "1.5E+2 - .5e1 + 2e-1*q",
               "max(q, qdot) + min(1, 2)/square(2) - cube(q)",
               "abs(-q) + sqrt(4) + log(exp(1)) + tanh(q) + sin(q) + cos(qdot) + tan(q)",
               "-2.44*exp(5.05*(q-1.81))+1.51*exp(-11.88*(q+0.50))-1.0*qdot", "-25.0*q-2.0*qdot",
               "q/qdot - -q", "-(q+1)^2", "(-q)^2*qdot^3"]


def test_expression_grammar_matches_opensim():
    rng = np.random.default_rng(5)
    q, qdot = rng.uniform(-1.5, 1.5, 6), rng.uniform(-2, 2, 6)
    out = bridge.call("expression_force_eval", expressions=EXPRESSIONS, q=q, qdot=qdot)["force"]
    for text, ref in zip(EXPRESSIONS, out):
        mine = parse_expression(text, ("q", "qdot"))(q=q, qdot=qdot)
        assert np.allclose(mine, ref, rtol=1e-13, atol=1e-13), text


def test_multivariate_polynomial_matches_opensim():
    rng = np.random.default_rng(11)
    calls, funcs = [], []
    for dim, order in ((1, 3), (2, 5), (3, 5), (4, 5), (3, 2)):
        c = rng.normal(size=len(polynomial_exponents(dim, order)))
        x = rng.uniform(-1.2, 1.2, (7, dim))
        funcs.append((MultivariatePolynomialFunction(c, dim, order), x))
        calls.append({"method": "multivariate_polynomial_eval",
                      "params": dict(coefficients=c, dimension=dim, order=order, points=x)})
    for (f, x), ans in zip(funcs, bridge.call_many(calls)):
        assert np.allclose(f(*x.T), ans["value"], rtol=1e-13, atol=1e-13)
        grad = np.column_stack([f.partial(j, *x.T) for j in range(f.dimension)])
        assert np.allclose(grad, ans["gradient"], rtol=1e-12, atol=1e-12)


SPHERE_MODEL = """<?xml version="1.0"?><OpenSimDocument Version="40600"><Model name="ball">
<Ground name="ground"/><gravity>0 -9.80665 0</gravity>
<BodySet><objects><Body name="b"><mass>2</mass><mass_center>0 0 0</mass_center>
<inertia>0.01 0.01 0.01 0 0 0</inertia></Body></objects></BodySet>
<JointSet><objects><CustomJoint name="free"><socket_parent_frame>ground_offset</socket_parent_frame>
<socket_child_frame>b_offset</socket_child_frame><coordinates>{coords}</coordinates>
<frames><PhysicalOffsetFrame name="ground_offset"><socket_parent>/ground</socket_parent></PhysicalOffsetFrame>
<PhysicalOffsetFrame name="b_offset"><socket_parent>/bodyset/b</socket_parent></PhysicalOffsetFrame></frames>
<SpatialTransform>{axes}</SpatialTransform></CustomJoint></objects></JointSet>
<ContactGeometrySet><objects><ContactSphere name="s"><socket_frame>/bodyset/b</socket_frame>
<location>0.02 -0.01 0.03</location><radius>0.03</radius></ContactSphere>
<ContactHalfSpace name="floor"><socket_frame>/ground</socket_frame><location>0 0.01 0</location>
<orientation>0.1 0 -1.4</orientation></ContactHalfSpace></objects></ContactGeometrySet>
<ForceSet><objects><SmoothSphereHalfSpaceForce name="c"><socket_sphere>/contactgeometryset/s</socket_sphere>
<socket_half_space>/contactgeometryset/floor</socket_half_space><stiffness>2e6</stiffness>
<dissipation>1.5</dissipation><static_friction>0.9</static_friction><dynamic_friction>0.7</dynamic_friction>
</SmoothSphereHalfSpaceForce></objects></ForceSet></Model></OpenSimDocument>"""


def _sphere_model(tmp_path):
    names = ["rx", "ry", "rz", "tx", "ty", "tz"]
    coords = "".join(f'<Coordinate name="{n}"><range>-3 3</range></Coordinate>' for n in names)
    axes = ""
    for k, (ax, vec) in enumerate(zip(["rotation1", "rotation2", "rotation3", "translation1", "translation2",
                                       "translation3"], ["1 0 0", "0 1 0", "0 0 1"] * 2)):
        axes += (f'<TransformAxis name="{ax}"><coordinates>{names[k]}</coordinates><axis>{vec}</axis>'
                 f'<LinearFunction name="function"><coefficients>1 0</coefficients></LinearFunction></TransformAxis>')
    p = tmp_path / "sphere.osim"
    p.write_text(SPHERE_MODEL.format(coords=coords, axes=axes))
    return p


def test_smooth_sphere_defaults_and_tilted_floor(tmp_path):
    """A force that leaves most properties to OpenSim's defaults, on a tilted, offset floor."""
    path = _sphere_model(tmp_path)
    model = read_osim(path)
    sk = Skeleton(model)
    (contact,) = C.model_sphere_contacts(model)
    assert contact.params.transition_velocity == 0.01 and contact.params.viscous_friction == 0.0
    loads = C.contact_loads(sk, [contact])
    rng = np.random.default_rng(2)
    S = 10
    q = np.column_stack([rng.uniform(-0.4, 0.4, (S, 3)), rng.uniform(-0.1, 0.1, (S, 3))])
    qd = np.column_stack([rng.uniform(-2, 2, (S, 3)), rng.uniform(-0.3, 0.3, (S, 3))])
    centre = ca.Function("c", [sk.q], [sk.point_position("b", contact.centre)])
    n, off = np.array(contact.params.normal), contact.params.offset
    for s in range(S):   # put the sphere 2-10 mm deep along the floor normal
        depth = off - (n @ np.array(centre(q[s])).ravel() - contact.params.radius)
        q[s, 3:] += n * (depth - rng.uniform(0.002, 0.01))
    out = bridge.call("force_records", model=path, coordinates=list(sk.coordinate_names), q=q, qd=qd, forces=["c"])
    _, p_star, F = loads[0]
    f = ca.Function("w", [sk.q, sk.qd], [ca.vertcat(F, ca.cross(p_star - sk.body_origin("b"), F))])
    mine = np.array([np.array(f(q[s], qd[s])).ravel() for s in range(S)])
    theirs = out["values"]["c"][:, :6]
    assert np.abs(theirs[:, :3]).max() > 20.0
    assert np.allclose(mine, theirs, rtol=1e-10, atol=1e-9 * np.abs(theirs).max())


def test_check_model_inverse_dynamics_on_the_base_model():
    """What ``predgait check-model --against-opensim`` measures (uniform random states, walker
    knees included): the Simbody bias matches OpenSim, the exact one does not."""
    from predgait.physics.verification import inverse_dynamics_error, random_states

    rep = inverse_dynamics_error(BASE, n_states=20, seed=3)
    assert rep["id_max_abs_error"] <= TOL_ID and rep["id_tau_max_abs"] > 100.0 and rep["id_bias"] == "simbody"
    exact = inverse_dynamics_error(BASE, states=random_states(BASE, 20, seed=3, bias="exact"))
    assert exact["id_max_abs_error"] > 1e-3
