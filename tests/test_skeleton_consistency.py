"""Self-consistency of the symbolic skeleton on a synthetic 3-D tree (no OpenSim needed).

Inverse dynamics is checked against an independent Lagrangian derivation
(tau = d/dt dT/dqd - dT/dq + dV/dq) built from the same kinematics; velocities against
derivatives of positions; external forces against -J^T F.
"""
import casadi as ca
import numpy as np
import pytest

from predgait.osim.functions import Constant, LinearFunction, PolynomialFunction, SimmSpline
from predgait.osim.model import Body, Coordinate, CoordinateCoupler, FrameOffset, Joint, Model, TransformAxis
from predgait.physics.skeleton import Skeleton

RNG = np.random.default_rng(7)


def _axes(rot, trans):
    """rot/trans: 3 (axis, coordinates, function) triples each."""
    out = []
    for k, (axis, coords, fn) in enumerate(rot):
        out.append(TransformAxis(f"rotation{k + 1}", "rotation", np.asarray(axis, float) / np.linalg.norm(axis),
                                 coords, fn))
    for k, (axis, coords, fn) in enumerate(trans):
        out.append(TransformAxis(f"translation{k + 1}", "translation", np.asarray(axis, float), coords, fn))
    return tuple(out)


def _body(name, mass):
    L = np.tril(RNG.normal(size=(3, 3))) * 0.1 + np.eye(3) * 0.2
    I = L @ L.T * mass * 0.1
    return Body(name, mass, RNG.normal(size=3) * 0.1, [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]])


def _coord(name, joint, lo=-1.0, hi=1.0, kind="rotational"):
    return Coordinate(name, joint, kind, 0.0, [lo, hi], False, False)


def synthetic_model() -> Model:
    ident = LinearFunction(1.0, 0.0)
    none = ((1, 0, 0), (), None)
    spline = SimmSpline(np.linspace(-1.5, 1.5, 7), [0.01, 0.0, -0.02, 0.0, 0.03, 0.02, -0.01])
    joints = (
        Joint("free", "CustomJoint", "ground", "base", FrameOffset([0.1, 0.9, -0.2], [0.1, -0.2, 0.3]),
              FrameOffset([0.02, -0.03, 0.01], [0.2, 0.0, -0.1]), ("rz", "rx", "ry", "tx", "ty", "tz"),
              _axes([((0, 0, 1), ("rz",), ident), ((1, 0, 0), ("rx",), ident), ((0, 1, 0), ("ry",), ident)],
                    [((1, 0, 0), ("tx",), ident), ((0, 1, 0), ("ty",), ident), ((0, 0, 1), ("tz",), ident)])),
        # knee-like: rotation about a skew axis, spline translations of the same coordinate
        Joint("knee", "CustomJoint", "base", "shank", FrameOffset([0.0, -0.4, 0.05], [0.0, 0.0, 0.2]),
              FrameOffset([0.0, 0.01, 0.0], [0.1, 0.05, -0.02]), ("k",),
              _axes([((0.1, 0.2, -1), ("k",), ident), none, none],
                    [((1, 0, 0), ("k",), spline), ((0, 1, 0), ("k",), PolynomialFunction((0.02, -0.01, -0.4))),
                     ((0, 0, 1), (), Constant(0.003))])),
        # two non-orthogonal rotations, one of them scaled
        Joint("hip2", "CustomJoint", "base", "thigh2", FrameOffset([-0.05, -0.1, 0.1], [0, 0, 0]),
              FrameOffset.identity(), ("a", "b"),
              _axes([((0, 0, 1), ("a",), ident), ((1, 0.3, 0), ("b",), LinearFunction(0.8, 0.1)), none],
                    [none, none, none])),
        # coupled body: driven by a coupler function of k
        Joint("pat", "CustomJoint", "shank", "pat", FrameOffset([0.03, 0.0, 0.0], [0, 0, 0]),
              FrameOffset.identity(), ("pr", "px"),
              _axes([((0, 0, 1), ("pr",), ident), none, none],
                    [((1, 0, 0), ("px",), ident), none, none])),
        Joint("pin", "PinJoint", "shank", "foot", FrameOffset([0.0, -0.38, 0.0], [0.3, 0.1, 0.0]),
              FrameOffset([0.01, 0.0, 0.0], [0, 0, 0]), ("f",),
              _axes([((0, 0, 1), ("f",), ident), none, none], [none, none, none])),
        Joint("weld", "WeldJoint", "foot", "toes", FrameOffset([0.15, -0.01, 0.0], [0.0, 0.2, 0.0]),
              FrameOffset([0.0, 0.0, 0.01], [0, 0, 0]), (), _axes([none] * 3, [none] * 3)),
    )
    names = ["rz", "rx", "ry", "tx", "ty", "tz", "k", "a", "b", "pr", "px", "f"]
    jn = ["free"] * 6 + ["knee", "hip2", "hip2", "pat", "pat", "pin"]
    coords = {n: _coord(n, j) for n, j in zip(names, jn)}
    couplers = (CoordinateCoupler("c1", ("k",), "pr", SimmSpline(np.linspace(-1, 1, 5), [0, 0.2, 0.1, 0.3, 0.5])),
                CoordinateCoupler("c2", ("k",), "px", PolynomialFunction((0.01, 0.02)), scale_factor=2.0))
    bodies = {"ground": Body("ground", 0, [0, 0, 0], [0] * 6)}
    for b in ("base", "shank", "thigh2", "pat", "foot", "toes"):
        bodies[b] = _body(b, float(RNG.uniform(0.5, 5)))
    return Model("synthetic.osim", "synthetic", 40000, [0.1, -9.81, 0.2], bodies, joints, coords, couplers)


@pytest.fixture(scope="module")
def skel():
    return Skeleton(synthetic_model())


def test_coordinates_are_the_independent_ones(skel):
    assert skel.coordinate_names == ("rz", "rx", "ry", "tx", "ty", "tz", "k", "a", "b", "f")


def _lagrangian_tau(skel: Skeleton):
    q, qd, qdd = skel.q, skel.qd, skel.qdd
    T, V = 0, 0
    g = ca.DM(skel.gravity)
    for name, b in skel.model.bodies.items():
        if name == "ground":
            continue
        R = skel.body_rotation(name)
        v = skel.point_velocity(name, b.com)
        w_l = ca.mtimes(R.T, skel.body_angular_velocity(name))
        T += 0.5 * b.mass * ca.dot(v, v) + 0.5 * ca.dot(w_l, ca.mtimes(ca.DM(b.inertia_matrix()), w_l))
        V += -b.mass * ca.dot(g, skel.point_position(name, b.com))
    dT_dqd = ca.gradient(T, qd)
    ddt = ca.jtimes(dT_dqd, q, qd) + ca.jtimes(dT_dqd, qd, qdd)
    return ddt - ca.gradient(T, q) + ca.gradient(V, q)


def _random_states(n, count):
    return [(RNG.uniform(-1, 1, n), RNG.uniform(-3, 3, n), RNG.uniform(-10, 10, n)) for _ in range(count)]


def test_inverse_dynamics_equals_lagrangian(skel):
    lag = ca.Function("lag", [skel.q, skel.qd, skel.qdd], [_lagrangian_tau(skel)])
    fid = skel.id_function()
    err = max(float(np.max(np.abs(np.array(fid(*s) - lag(*s))))) for s in _random_states(skel.n, 20))
    assert err < 1e-10


def test_velocities_are_time_derivatives_of_poses(skel):
    q, qd = skel.q, skel.qd
    exprs = []
    for body in skel.body_names[1:]:
        p = skel.point_position(body, [0.03, -0.02, 0.05])
        exprs.append(skel.point_velocity(body, [0.03, -0.02, 0.05]) - ca.jtimes(p, q, qd))
        R = skel.body_rotation(body)
        W = ca.mtimes(ca.jtimes(R, q, qd), R.T)          # skew(w)
        w = skel.body_angular_velocity(body)
        exprs.append(ca.vertcat(W[2, 1] - w[0], W[0, 2] - w[1], W[1, 0] - w[2]))
        a = skel.point_acceleration(body, [0.03, -0.02, 0.05])
        v = skel.point_velocity(body, [0.03, -0.02, 0.05])
        exprs.append(a - ca.jtimes(v, q, qd) - ca.jtimes(v, qd, skel.qdd))
    f = ca.Function("f", [skel.q, skel.qd, skel.qdd], [ca.vertcat(*exprs)])
    err = max(float(np.max(np.abs(np.array(f(*s))))) for s in _random_states(skel.n, 10))
    assert err < 1e-12


def test_point_force_is_minus_jacobian_transpose(skel):
    point = np.array([0.05, -0.02, 0.01])
    F, M = ca.SX.sym("F", 3), ca.SX.sym("M", 3)
    tau0 = skel.inverse_dynamics(skel.q, skel.qd, skel.qdd)
    tauF = skel.inverse_dynamics(skel.q, skel.qd, skel.qdd, [("foot", point, F, M)])
    J = ca.jacobian(skel.point_position("foot", point), skel.q)
    Jw = ca.jacobian(skel.body_angular_velocity("foot"), skel.qd)
    f = ca.Function("f", [skel.q, skel.qd, skel.qdd, F, M],
                    [tauF - tau0 + ca.mtimes(J.T, F) + ca.mtimes(Jw.T, M)])
    for s in _random_states(skel.n, 10):
        assert float(np.max(np.abs(np.array(f(*s, RNG.normal(size=3) * 100, RNG.normal(size=3) * 10))))) < 1e-10


def test_mass_matrix_symmetric_positive_definite(skel):
    fM = ca.Function("M", [skel.q], [skel.mass_matrix()])
    for q, _, _ in _random_states(skel.n, 5):
        M = np.array(fM(q))
        assert np.allclose(M, M.T, atol=1e-12)
        assert np.linalg.eigvalsh(M).min() > 0


def test_static_gravity_load_of_free_base(skel):
    """At rest, the base's translational residuals carry the whole weight: tau_t = -m_total g (in F)."""
    tau = np.array(skel.id_function()(RNG.uniform(-1, 1, skel.n), np.zeros(skel.n), np.zeros(skel.n))).ravel()
    i = [skel.coordinate_names.index(c) for c in ("tx", "ty", "tz")]
    from predgait.physics.spatial import euler_xyz
    R_GF = euler_xyz(skel.model.joints[0].parent_offset.orientation)   # translations are along F's axes
    assert np.allclose(tau[i], -skel.total_mass() * R_GF.T @ skel.gravity, atol=1e-10)


def test_ground_application_point_equals_body_point(skel):
    point = np.array([0.05, -0.02, 0.01])
    F = ca.SX.sym("F", 3)
    P = skel.point_position("shank", point)
    body = skel.inverse_dynamics(skel.q, skel.qd, skel.qdd, [("shank", point, F)])
    ground = skel.inverse_dynamics(skel.q, skel.qd, skel.qdd, [("shank", P, F)], points_in="ground")
    f = ca.Function("f", [skel.q, skel.qd, skel.qdd, F], [body - ground])
    for s in _random_states(skel.n, 5):
        assert float(np.max(np.abs(np.array(f(*s, RNG.normal(size=3) * 100))))) < 1e-11
    fn = skel.id_function(["shank", "foot"], with_moments=True, points_in="ground")
    assert fn.name_in() == ["q", "qd", "qdd", "r0", "F0", "M0", "r1", "F1", "M1"]
