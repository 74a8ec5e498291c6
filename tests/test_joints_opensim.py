"""Joint types read as SpatialTransforms vs OpenSim 4.6: poses, velocities, accelerations, ID.

A chain ground -Free- b1 -Ball- b2 -Universal- b3 -Gimbal- b4 -Planar- b5 -Slider- b6
-Custom(3 rotations of one coordinate, like a walker knee)- b7 -Custom(3 coordinates, rotation2
a function of the first)- b8, with offset frames, COM offsets and products of inertia.

OpenSim's generalized speeds of BallJoint and FreeJoint rotations are the angular velocity of
M in F (in F), predgait's are Euler-angle rates: states are mapped with
``Skeleton.opensim_speeds`` (u = E(q) qd) and OpenSim's tau projected as tau_q = E^T tau_u.
"""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from predgait import bridge
from predgait.osim import read_osim
from predgait.physics.skeleton import Skeleton

COORDS = {"FreeJoint": 6, "BallJoint": 3, "UniversalJoint": 2, "GimbalJoint": 3, "PlanarJoint": 3,
          "SliderJoint": 1}
CHAIN = ["FreeJoint", "BallJoint", "UniversalJoint", "GimbalJoint", "PlanarJoint", "SliderJoint", "Knee", "Custom3"]


def _lin():
    return '<LinearFunction name="function"><coefficients>1 0</coefficients></LinearFunction>'


def _poly(c):
    return f'<PolynomialFunction name="function"><coefficients>{c}</coefficients></PolynomialFunction>'


def _axis(name, axis, coords="", function=None):
    f = function if function is not None else '<Constant name="function"><value>0</value></Constant>'
    return f'<TransformAxis name="{name}"><coordinates>{coords}</coordinates><axis>{axis}</axis>{f}</TransformAxis>'


CUSTOM = {
    # one coordinate drives three rotations and two translations (as the walker knee)
    "Knee": (["k"], _axis("rotation1", "1 0 0", "k", _lin())
             + _axis("rotation2", "0 0 1", "k", _poly("0.05 -0.1 0.02"))
             + _axis("rotation3", "0 1 0", "k", _poly("-0.08 0.03 0"))
             + _axis("translation1", "1 0 0", "k", _poly("0.01 -0.02 0.003"))
             + _axis("translation2", "0 1 0", "k", _poly("-0.004 0.01 -0.4")) + _axis("translation3", "0 0 1")),
    # three coordinates, rotation2 a function of the first one, a translation coordinate
    "Custom3": (["c1", "c2", "c3"], _axis("rotation1", "0 0 1", "c1", _lin())
                + _axis("rotation2", "1 0 0", "c1", _poly("0.3 0.1")) + _axis("rotation3", "0 1 0", "c2", _lin())
                + _axis("translation1", "1 0 0", "c3", _lin()) + _axis("translation2", "0 1 0")
                + _axis("translation3", "0 0 1")),
}


def chain_osim(path):
    rng = np.random.default_rng(4)
    bodies, joints, parent = "", "", "ground"
    for k, jt in enumerate(CHAIN, start=1):
        b = f"b{k}"
        I = np.diag(rng.uniform(0.01, 0.03, 3))
        I[0, 1] = I[1, 0] = 0.002
        I[0, 2] = I[2, 0] = -0.001
        I[1, 2] = I[2, 1] = 0.0015
        com = " ".join(f"{v:.4f}" for v in rng.uniform(-0.1, 0.1, 3))
        bodies += (f'<Body name="{b}"><mass>{1 + k * 0.3}</mass><mass_center>{com}</mass_center><inertia>'
                   f'{I[0, 0]} {I[1, 1]} {I[2, 2]} {I[0, 1]} {I[0, 2]} {I[1, 2]}</inertia></Body>')
        pp = "/ground" if parent == "ground" else f"/bodyset/{parent}"
        t1, o1, t2, o2 = (" ".join(f"{v:.4f}" for v in rng.uniform(-0.3, 0.3, 3)) for _ in range(4))
        if jt in CUSTOM:
            names, st = CUSTOM[jt]
            tag, extra = "CustomJoint", f"<SpatialTransform>{st}</SpatialTransform>"
        else:
            names, tag, extra = [f"{b}_{i}" for i in range(COORDS[jt])], jt, ""
        coords = "".join(f'<Coordinate name="{n}"><range>-1.2 1.2</range></Coordinate>' for n in names)
        joints += (f'<{tag} name="j{k}"><socket_parent_frame>p{k}</socket_parent_frame>'
                   f'<socket_child_frame>c{k}</socket_child_frame><coordinates>{coords}</coordinates>'
                   f'<frames><PhysicalOffsetFrame name="p{k}"><socket_parent>{pp}</socket_parent>'
                   f'<translation>{t1}</translation><orientation>{o1}</orientation></PhysicalOffsetFrame>'
                   f'<PhysicalOffsetFrame name="c{k}"><socket_parent>/bodyset/{b}</socket_parent>'
                   f'<translation>{t2}</translation><orientation>{o2}</orientation></PhysicalOffsetFrame>'
                   f'</frames>{extra}</{tag}>')
        parent = b
    path.write_text(f'<?xml version="1.0"?><OpenSimDocument Version="40600"><Model name="chain">'
                    f'<Ground name="ground"/><gravity>0.3 -9.80665 0.1</gravity>'
                    f'<BodySet><objects>{bodies}</objects></BodySet>'
                    f'<JointSet><objects>{joints}</objects></JointSet></Model></OpenSimDocument>')
    return path


@pytest.fixture(scope="module")
def chain(tmp_path_factory):
    return chain_osim(tmp_path_factory.mktemp("joints") / "chain.osim")


def test_joint_types_as_spatial_transforms(chain):
    m = read_osim(chain)
    assert [j.type for j in m.joints] == [t if t not in CUSTOM else "CustomJoint" for t in CHAIN]
    axes = {j.type: [(a.name, tuple(a.axis), a.coordinates) for a in j.spatial_transform if a.coordinates]
            for j in m.joints if j.type != "CustomJoint"}
    X, Y, Z = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)
    assert axes["UniversalJoint"] == [("rotation1", X, ("b3_0",)), ("rotation2", Y, ("b3_1",))]
    assert axes["BallJoint"] == [("rotation1", X, ("b2_0",)), ("rotation2", Y, ("b2_1",)), ("rotation3", Z, ("b2_2",))]
    assert axes["PlanarJoint"] == [("rotation1", Z, ("b5_0",)), ("translation1", X, ("b5_1",)),
                                   ("translation2", Y, ("b5_2",))]
    assert axes["SliderJoint"] == [("translation1", X, ("b6_0",))]
    assert [a[0] for a in axes["FreeJoint"]] == ["rotation1", "rotation2", "rotation3", "translation1",
                                                 "translation2", "translation3"]
    assert all(m.coordinates[c].motion_type == ("translational" if c in ("b1_3", "b1_4", "b1_5", "b5_1", "b5_2",
                                                                          "b6_0") else "rotational")
               for j in m.joints if j.type != "CustomJoint" for c in j.coordinates)


def test_ball_joint_coordinate_count_checked(tmp_path):
    text = chain_osim(tmp_path / "c.osim").read_text()
    i = text.index("<BallJoint")
    j = text.index("</coordinates>", i)
    k = text.rindex("<Coordinate ", i, j)
    bad = tmp_path / "bad.osim"
    bad.write_text(text[:k] + text[j:])
    from predgait.errors import ModelError
    with pytest.raises(ModelError, match="a BallJoint needs exactly 3 coordinate"):
        read_osim(bad)


def test_exact_bias_is_the_time_derivative(chain):
    """The default accelerations are the exact time derivatives of the velocities (central
    differences along q(t) = q + qd t + qdd t²/2)."""
    sk = Skeleton(read_osim(chain))
    rng = np.random.default_rng(1)
    q, qd, qdd = rng.uniform(-0.8, 0.8, sk.n), rng.uniform(-2, 2, sk.n), rng.uniform(-4, 4, sk.n)
    for b in ("b7", "b8"):
        w = ca.Function("w", [sk.q, sk.qd], [sk.body_angular_velocity(b)])
        st = sk._state(b)
        dw = ca.Function("dw", [sk.q, sk.qd, sk.qdd], [st.dw])
        h = 1e-5
        fd = (np.array(w(q + qd * h + qdd * h * h / 2, qd + qdd * h)) - np.array(w(q - qd * h + qdd * h * h / 2,
                                                                                 qd - qdd * h))) / (2 * h)
        assert np.allclose(np.array(dw(q, qd, qdd)), fd, atol=1e-6)


class Case:
    def __init__(self, path, bias):
        self.path = path
        self.model = read_osim(path)
        sk = self.skel = Skeleton(self.model, bias=bias)
        u = sk.opensim_speeds()
        udot = ca.jtimes(u, sk.q, sk.qd) + ca.jtimes(u, sk.qd, sk.qdd)
        self.E = ca.Function("E", [sk.q, sk.qd, sk.qdd], [u, udot, ca.jacobian(u, sk.qd)])
        rng = np.random.default_rng(9)
        S = self.S = 12
        self.q = rng.uniform(-1.0, 1.0, (S, sk.n))
        self.qd = rng.uniform(-2.0, 2.0, (S, sk.n))
        self.qdd = rng.uniform(-5.0, 5.0, (S, sk.n))
        outs = [self.E(self.q[s], self.qd[s], self.qdd[s]) for s in range(S)]
        self.u, self.udot = (np.array([np.array(o[k]).ravel() for o in outs]) for k in range(2))
        self.Em = np.array([np.array(o[2]) for o in outs])


@pytest.fixture(scope="module")
def case(chain):
    return Case(chain, "simbody")


@pytest.mark.opensim
@pytest.mark.skipif(not bridge.available(), reason="opensim not importable")
def test_poses_and_velocities_match_opensim(case):
    sk, names = case.skel, list(case.skel.coordinate_names)
    tr = bridge.call("osim_body_transforms", model=case.path, coordinates=names, values=case.q)
    poses = [ca.horzcat(sk.body_rotation(b), sk.body_origin(b)) for b in tr["bodies"]]
    f = ca.Function("X", [sk.q], [ca.horzcat(*poses)])
    worst = 0.0
    for s in range(case.S):
        X = np.array(f(case.q[s]))
        for k in range(len(tr["bodies"])):
            worst = max(worst, np.abs(X[:, 4 * k:4 * k + 3] - tr["R"][s, k]).max(),
                        np.abs(X[:, 4 * k + 3] - tr["p"][s, k]).max())
    assert worst < 1e-12, worst
    pts = np.array([[0.0, 0.0, 0.0], [0.05, -0.1, 0.07]])
    calls = [{"method": "point_kinematics", "model": case.path,
              "params": dict(coordinates=names, q=case.q, qd=case.u, body=b, points=pts)} for b in tr["bodies"]]
    worst_v = 0.0
    for b, ans in zip(tr["bodies"], bridge.call_many(calls)):
        g = ca.Function("v", [sk.q, sk.qd], [ca.horzcat(*[sk.point_velocity(b, p) for p in pts])])
        for s in range(case.S):
            worst_v = max(worst_v, np.abs(np.array(g(case.q[s], case.qd[s])).T - ans["velocity"][s]).max())
    assert worst_v < 1e-12, worst_v


@pytest.mark.opensim
@pytest.mark.skipif(not bridge.available(), reason="opensim not importable")
def test_accelerations_and_inverse_dynamics_match_opensim(case, chain):
    sk, names = case.skel, list(case.skel.coordinate_names)
    bodies = [b for b in sk.body_names if b != "ground"]
    acc = bridge.call("body_accelerations", model=case.path, coordinates=names, q=case.q, u=case.u,
                      udot=case.udot, bodies=bodies)
    st = [sk._state(b) for b in bodies]
    f = ca.Function("a", [sk.q, sk.qd, sk.qdd], [ca.horzcat(*[s.dw for s in st]), ca.horzcat(*[s.a for s in st])])
    worst = 0.0
    for s in range(case.S):
        dw, a = (np.array(x).T for x in f(case.q[s], case.qd[s], case.qdd[s]))
        worst = max(worst, np.abs(dw - acc["angular"][s]).max(), np.abs(a - acc["linear"][s]).max())
    assert worst < 1e-10, worst
    out = bridge.call("inverse_dynamics", model=case.path, coordinates=names, q=case.q, qd=case.u, qdd=case.udot)
    tau_os = np.einsum("si,sij->sj", out["tau"], case.Em)          # tau_q = E^T tau_u
    fid = sk.id_function()
    tau = np.array([np.array(fid(case.q[s], case.qd[s], case.qdd[s])).ravel() for s in range(case.S)])
    assert np.abs(tau_os).max() > 10.0
    assert np.abs(tau - tau_os).max() < 1e-9, np.abs(tau - tau_os).max()
    # the exact bias differs from OpenSim only at the custom joints with shared coordinates
    ex = Skeleton(case.model)
    fx = ex.id_function()
    tx = np.array([np.array(fx(case.q[s], case.qd[s], case.qdd[s])).ravel() for s in range(case.S)])
    d = np.abs(tx - tau_os).max(axis=0)
    knee_and_below = [i for i, c in enumerate(names) if c in ("k", "c1", "c2", "c3")]
    assert d.max() > 1e-6 and d[knee_and_below].max() > 1e-6


@pytest.mark.opensim
@pytest.mark.skipif(not bridge.available(), reason="opensim not importable")
def test_check_model_inverse_dynamics_with_ball_and_free_joints(chain):
    from predgait.physics.verification import inverse_dynamics_error

    rep = inverse_dynamics_error(chain, n_states=20, seed=1)
    assert rep["id_max_abs_error"] <= 1e-6 and rep["id_tau_max_abs"] > 10.0
