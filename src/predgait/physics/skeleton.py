"""Multibody skeleton dynamics of an osim :class:`~predgait.osim.model.Model` as CasADi SX.

:class:`Skeleton` turns the joint tree (Custom, Pin, Weld and every other joint the reader
expresses as a SpatialTransform) into symbolic expressions of the *independent* generalized
coordinates ``q`` (every coordinate that is not the dependent of a CoordinateCouplerConstraint;
locked coordinates stay coordinates). Dependent coordinates are replaced by their coupler
functions of ``q``, so the reduced model is exactly the constrained OpenSim model.

Inverse dynamics is a recursive Newton-Euler pass in joint frames (:mod:`predgait.physics.rnea`);
point kinematics come from a ground-frame pass (:mod:`predgait.physics.kinematics`)::

    tau = M(q) qdd + C(q, qd) - G(q) - sum_k J_k(q)^T [F_k; M_k]

projected on the independent coordinates by the chain rule through the axis functions
(``tau_i = sum_joint sum_axis (axis . wrench) d(axis value)/dq_i``), i.e. the OpenSim
full-coordinate residual projected with ``d q_full / d q``. Units: ``q`` rad or m, ``qd``
rad/s or m/s, ``qdd`` rad/s² or m/s², ``tau`` N·m or N; forces N, moments N·m, points m.
"""
from __future__ import annotations

from typing import Sequence

import casadi as ca
import numpy as np

from ..errors import ModelError
from ..osim.model import ANGULAR_VELOCITY_SPEED_JOINTS, Model
from . import rnea
from .kinematics import BodyState, forward_pass
from .spatial import cross, euler_xyz, sx, vec3

__all__ = ["Skeleton"]


class Skeleton:
    """Symbolic skeleton of ``model``.

    Attributes
    ----------
    coordinate_names : tuple[str, ...]
        The independent coordinates, in model order; the order of ``q``, ``qd``, ``qdd`` and
        ``tau`` everywhere.
    q, qd, qdd : casadi.SX (n, 1)
        The skeleton's own symbols (rad | m, per second, per second²).
    gravity : numpy (3,)
        Gravitational acceleration in ground [m/s²] (the model's unless overridden).
    """

    def __init__(self, model: Model, coordinates: Sequence[str] | None = None, gravity=None,
                 bias: str = "exact"):
        """``coordinates``: optional order of the independent coordinates (a permutation of
        ``model.independent_coordinates()``; default model order). ``gravity`` (3,) [m/s²]
        overrides the model's. ``bias``: 'exact' (default; accelerations are the exact time
        derivatives of the velocities) or 'simbody' (OpenSim's CustomJoint bias acceleration,
        which differs for joints whose rotations share a coordinate, e.g. the walker knee; see
        :mod:`predgait.physics.kinematics`)."""
        self.model = model
        self.gravity = np.asarray(model.gravity if gravity is None else gravity, dtype=float).reshape(3)
        indep = model.independent_coordinates()
        if coordinates is None:
            coordinates = indep
        if sorted(coordinates) != sorted(indep):
            raise ModelError(model.file, f"coordinate order {list(coordinates)} is not a permutation of the "
                             f"independent coordinates {list(indep)}")
        self.coordinate_names: tuple[str, ...] = tuple(coordinates)
        n = len(self.coordinate_names)
        self.q = ca.SX.sym("q", n)
        self.qd = ca.SX.sym("qd", n)
        self.qdd = ca.SX.sym("qdd", n)
        self.bias = bias
        self._coord_expr = self._coordinate_expressions()
        self._states = forward_pass(model.joints, self._coord_expr, self.q, self.qd, self.qdd, bias)
        self._joint_by_name = {j.name: j for j in model.joints}
        self._id_cache: dict = {}

    # ------------------------------------------------------------------ coordinates
    @property
    def n(self) -> int:
        """Number of independent coordinates."""
        return len(self.coordinate_names)

    def _coordinate_expressions(self) -> dict:
        expr = {name: self.q[i] for i, name in enumerate(self.coordinate_names)}
        couplers = {c.dependent: c for c in self.model.couplers}
        resolving: set[str] = set()

        def resolve(name):
            if name in expr:
                return expr[name]
            if name not in couplers:
                raise KeyError(f"coordinate '{name}' is neither independent nor coupled")
            if name in resolving:
                raise ValueError(f"cyclic CoordinateCouplerConstraint at '{name}'")
            resolving.add(name)
            c = couplers[name]
            val = c.scale_factor * c.function(*[resolve(i) for i in c.independent])
            expr[name] = sx(val)
            return expr[name]

        for name in self.model.coordinates:
            resolve(name)
        return expr

    def coordinate_expression(self, name: str) -> ca.SX:
        """Any model coordinate (independent or coupled) as an SX expression of ``q``."""
        return self._coord_expr[name]

    def full_coordinates(self) -> tuple[tuple[str, ...], ca.SX]:
        """All model coordinates (model order) and their SX expressions (m, 1) in ``q``."""
        names = tuple(self.model.coordinates)
        return names, ca.vertcat(*[self._coord_expr[c] for c in names])

    # ------------------------------------------------------------------ kinematics
    def _state(self, body: str) -> BodyState:
        try:
            return self._states[body]
        except KeyError:
            raise KeyError(f"no body '{body}' in the skeleton") from None

    @property
    def body_names(self) -> tuple[str, ...]:
        """Body names incl. 'ground', parent before child."""
        return tuple(self._states)

    def body_rotation(self, body: str) -> ca.SX:
        """R_GB(q) (3, 3): maps body-frame components to ground."""
        return self._state(body).R

    def body_origin(self, body: str) -> ca.SX:
        """Ground position [m] (3, 1) of the body frame's origin, in ``q``."""
        return self._state(body).p

    def point_position(self, body: str, point) -> ca.SX:
        """Ground position [m] (3, 1) of ``point`` (3,) [m, body frame] of ``body``, in ``q``."""
        s = self._state(body)
        return s.p + ca.mtimes(s.R, vec3(point))

    def point_velocity(self, body: str, point) -> ca.SX:
        """Ground velocity [m/s] (3, 1) of the body-fixed ``point`` [m, body frame], in ``q, qd``."""
        s = self._state(body)
        return s.v + cross(s.w, ca.mtimes(s.R, vec3(point)))

    def point_acceleration(self, body: str, point) -> ca.SX:
        """Ground acceleration [m/s²] (3, 1) of the body-fixed ``point``, in ``q, qd, qdd``."""
        s = self._state(body)
        r = ca.mtimes(s.R, vec3(point))
        return s.a + cross(s.dw, r) + cross(s.w, cross(s.w, r))

    def body_velocity(self, body: str) -> ca.SX:
        """Ground velocity [m/s] (3, 1) of the body frame's origin, in ``q, qd``."""
        return self._state(body).v

    def body_angular_velocity(self, body: str) -> ca.SX:
        """Angular velocity [rad/s] (3, 1) of ``body`` in ground components, in ``q, qd``."""
        return self._state(body).w

    # ------------------------------------------------------------------ dynamics
    def _id_expression(self, loads) -> ca.SX:
        """tau (n, 1) for ``loads``: list of (body, r (3,), F (3,) ground, M (3,) | None, r_in_ground)."""
        loads_M: dict[str, list] = {}
        for body, r, f, m, in_ground in loads:
            s = self._state(body)
            R_BM, p_BM = euler_xyz(self.model.joint_of(body).child_offset.orientation), \
                self.model.joint_of(body).child_offset.translation
            R_GM = ca.mtimes(s.R, sx(R_BM))
            o_M = s.p + ca.mtimes(s.R, vec3(p_BM))
            rG = vec3(r) if in_ground else s.p + ca.mtimes(s.R, vec3(r))
            n = cross(rG - o_M, vec3(f)) + (vec3(m) if m is not None else 0)
            loads_M.setdefault(body, []).append((ca.mtimes(R_GM.T, vec3(f)), ca.mtimes(R_GM.T, n)))
        return rnea.inverse_dynamics(self.model, self._coord_expr, self.q, self.qd, self.qdd, self.gravity, loads_M,
                                     self.bias)

    def _id_function_for(self, signature: tuple, points_in: str = "body") -> ca.Function:
        """Cached Function for a load signature: tuple of (body, has_moment)."""
        if points_in not in ("body", "ground"):
            raise ValueError(f"points_in must be 'body' or 'ground', not {points_in!r}")
        key = (signature, points_in)
        if key not in self._id_cache:
            args, names, loads = [self.q, self.qd, self.qdd], ["q", "qd", "qdd"], []
            for k, (body, has_m) in enumerate(signature):
                self._state(body)
                r, f = ca.SX.sym(f"r{k}", 3), ca.SX.sym(f"F{k}", 3)
                m = ca.SX.sym(f"M{k}", 3) if has_m else None
                args += [r, f] + ([m] if has_m else [])
                names += [f"r{k}", f"F{k}"] + ([f"M{k}"] if has_m else [])
                loads.append((body, r, f, m, points_in == "ground"))
            tau = self._id_expression(loads)
            self._id_cache[key] = ca.Function("inverse_dynamics", args, [tau], names, ["tau"], {"cse": True})
        return self._id_cache[key]

    def inverse_dynamics(self, q, qd, qdd, point_forces: Sequence = (), points_in: str = "body"):
        """Generalized forces tau (n, 1) [N·m | N] over :attr:`coordinate_names`.

        ``q``, ``qd``, ``qdd``: (n,) numbers, SX or MX (e.g. the skeleton's own symbols).
        ``point_forces``: sequence of ``(body, point, force)`` or ``(body, point, force,
        moment)``: ``point`` (3,) [m] in the body frame (``points_in='body'``) or the ground
        position of the application point (``points_in='ground'``, e.g. a contact point p*
        that is not body-fixed), ``force`` (3,) [N] and ``moment`` (3,) [N·m] in ground,
        applied *to* the body. Returns
        ``M qdd + C - G - sum J^T [force; moment]`` (SX/MX like the inputs, DM for numbers).
        """
        sig = tuple((pf[0], len(pf) > 3 and pf[3] is not None) for pf in point_forces)
        fn = self._id_function_for(sig, points_in)
        args = [q, qd, qdd]
        for pf in point_forces:
            args += [pf[1], pf[2]] + ([pf[3]] if len(pf) > 3 and pf[3] is not None else [])
        return fn(*args)

    def id_function(self, point_force_bodies: Sequence[str] = (), with_moments: bool = False,
                    points_in: str = "body") -> ca.Function:
        """``casadi.Function('inverse_dynamics', [q, qd, qdd, r0, F0, (M0), r1, F1, ...], [tau])``.

        Inputs: ``q`` (n,) rad|m, ``qd`` (n,) rad/s|m/s, ``qdd`` (n,) rad/s²|m/s² in the order
        of :attr:`coordinate_names`; then for each body in ``point_force_bodies`` the point
        ``r{k}`` (3,) [m, body frame, or ground if ``points_in='ground'``], the force ``F{k}`` (3,) [N, ground] and, if
        ``with_moments``, the moment ``M{k}`` (3,) [N·m, ground] applied to the body.
        Output ``tau`` (n,) [N·m | N] = M qdd + C - G - sum J^T [F; M].
        """
        return self._id_function_for(tuple((b, bool(with_moments)) for b in point_force_bodies), points_in)

    def mass_matrix(self) -> ca.SX:
        """M(q) (n, n) [kg·m² | kg·m | kg] as the Jacobian of tau w.r.t. qdd."""
        return ca.jacobian(self.inverse_dynamics(self.q, self.qd, self.qdd), self.qdd)

    def total_mass(self) -> float:
        """Sum of the body masses [kg]."""
        return self.model.total_mass()

    # ------------------------------------------------------------------ OpenSim speeds
    def mobilizer_angular_velocity(self, joint: str) -> ca.SX:
        """Angular velocity [rad/s] (3, 1) of the joint's child frame M relative to its parent
        frame F, in F components, in ``q, qd``."""
        j = self._joint_by_name[joint]
        R_F = ca.mtimes(self._state(j.parent).R, sx(euler_xyz(j.parent_offset.orientation)))
        return ca.mtimes(R_F.T, self._state(j.child).w - self._state(j.parent).w)

    def _angular_speeds(self) -> dict:
        """Coordinate name -> OpenSim speed (SX) of the rotational coordinates of Ball/Free joints."""
        out = {}
        for j in self.model.joints:
            if j.type in ANGULAR_VELOCITY_SPEED_JOINTS:
                w = self.mobilizer_angular_velocity(j.name)
                out.update({c: w[k] for k, c in enumerate(j.coordinates[:3])})
        return out

    def opensim_speeds(self) -> ca.SX:
        """OpenSim's generalized speeds U (n, 1) over :attr:`coordinate_names`, in ``q, qd``.

        Equal to ``qd`` except for the rotational coordinates of BallJoint and FreeJoint,
        whose OpenSim speeds are the components of :meth:`mobilizer_angular_velocity` (x, y, z
        in coordinate order); predgait's ``qd`` are always coordinate derivatives. The
        generalized forces conjugate to U follow from power: ``tau_q = (dU/dqd)^T tau_U``.
        """
        ang = self._angular_speeds()
        u = [ang.get(c, self.qd[i]) for i, c in enumerate(self.coordinate_names)]
        return ca.vertcat(*u) if u else ca.SX(0, 1)

    def opensim_full_speeds(self) -> tuple[tuple[str, ...], ca.SX]:
        """All model coordinates (model order) and OpenSim's speeds of them (m, 1) in ``q, qd``:
        :meth:`opensim_speeds` for Ball/Free rotations, ``d q_c / dt`` for every other
        coordinate (dependent ones through their couplers)."""
        names, qfull = self.full_coordinates()
        qd_full = ca.jtimes(qfull, self.q, self.qd)
        ang = self._angular_speeds()
        return names, ca.vertcat(*[ang.get(c, qd_full[k]) for k, c in enumerate(names)])

    # ------------------------------------------------------------------ applied forces
    def coordinate_speed(self, name: str) -> ca.SX:
        """Time derivative [rad/s | m/s] of any model coordinate, in ``q, qd``."""
        return ca.jtimes(self._coord_expr[name], self.q, self.qd)

    def coordinate_forces(self, forces=None) -> ca.SX:
        """Generalized forces (n, 1) [N·m | N] over :attr:`coordinate_names` of expression-based
        coordinate forces (default: ``model.coordinate_forces``), in ``q, qd``.

        A force f(q_c, qdot_c) on coordinate c contributes ``f * d q_c / d q`` (a dependent c
        is projected onto the independent coordinates by the chain rule). These are *applied*
        forces: inverse dynamics with them is ``tau - coordinate_forces()``.
        """
        forces = self.model.coordinate_forces if forces is None else forces
        tau = ca.SX.zeros(self.n, 1)
        for f in forces:
            qc = self._coord_expr[f.coordinate]
            val = f.value(qc, self.coordinate_speed(f.coordinate))
            tau = tau + ca.jacobian(qc, self.q).T * val
        return tau

    # ------------------------------------------------------------------ function-based paths
    def _function_path(self, muscle):
        m = self.model.muscle(muscle) if isinstance(muscle, str) else muscle
        if m.path_function is None:
            raise ModelError(self.model.file, "the muscle's path is not a FunctionBasedPath",
                             element=m.type, name=m.name)
        return m.path_function

    def path_length(self, muscle) -> ca.SX:
        """Length [m] of a muscle's FunctionBasedPath (muscle name or Muscle) in ``q``."""
        fp = self._function_path(muscle)
        return sx(fp.length(*[self._coord_expr[c] for c in fp.coordinates]))

    def path_moment_arms(self, muscle) -> ca.SX:
        """Moment arms (n, 1) [m | -] of a FunctionBasedPath about :attr:`coordinate_names`:
        ``-d length / d q`` (through the couplers for dependent coordinates), in ``q``."""
        return -ca.jacobian(self.path_length(muscle), self.q).T

    def path_lengthening_speed(self, muscle) -> ca.SX:
        """Lengthening speed [m/s] of a FunctionBasedPath, in ``q, qd``."""
        return ca.jtimes(self.path_length(muscle), self.q, self.qd)
