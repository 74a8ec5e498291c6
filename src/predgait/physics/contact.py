"""Smooth Hunt-Crossley sphere / half-space contact (docs/formulation.md, "Model";
Simbody's SmoothSphereHalfSpaceForce).

Positions in m, velocities in m/s, forces in N, all expressed in ground. The plane is
``{x : n·x = offset}`` with unit outward normal ``n`` (the solid half-space is ``n·x < offset``).

How the caller uses it (the skeleton supplies kinematics)::

    c = R_body @ centre_in_body + p_body             # sphere centre in ground
    p_star, depth = contact_point(c, params)         # adjusted contact point and indentation
    v_star = v_body + cross(omega_body, p_star - p_body)   # velocity of the body-fixed station at p*
    F, p_star = contact_force(c, v_star, params)     # force on the sphere's body, applied at p*

``contact_force`` also accepts ``v_star`` as a callable ``p_star -> v_star``.

A model's own ``SmoothSphereHalfSpaceForce`` elements (e.g. Moco's 3D walking contact set):
:func:`model_sphere_contacts` turns them into :class:`SphereContact` (sphere body, centre,
parameters incl. the plane of the ground ``ContactHalfSpace``: normal = the half-space frame's
-x axis, offset = normal · its origin) and :func:`contact_loads` into point forces for
``Skeleton.inverse_dynamics(..., points_in="ground")``.

Friction laws (``ContactParameters.friction_law``):

- ``"reference"``: ``f_n*(min(v_r, 1)*(μd + 2(μs - μd)/(1 + v_r^2)) + μv*v_slip)``. This is the
  predictcpgait law **and** what OpenSim 4.6 / Simbody 3.9 ``SmoothSphereHalfSpaceForce``
  computes (verified against OpenSim in ``tests/test_contact_opensim.py``); non-smooth at
  ``v_slip = v_t``.
- ``"smooth"``: ``min(v_r, 1)`` replaced by ``v_r + (1 - v_r)*(1/2 + tanh(b_f*(v_r - 1))/2)``
  (``b_f = friction_smoothing``), C-infinity; equal to the reference law to within
  ``|1 - v_r|*exp(-2 b_f |v_r - 1|)`` (relative to μ) away from ``v_r = 1``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import casadi as ca
import numpy as np

from ..errors import ConfigError, ModelError
from .activation import xp
from .spatial import cross, euler_xyz

__all__ = ["ContactParameters", "contact_point", "contact_force", "contact_force_components",
           "SphereContact", "OPENSIM_SMOOTH_SPHERE_DEFAULTS", "model_sphere_contacts", "contact_loads"]


@dataclass(frozen=True)
class ContactParameters:
    """Sphere/half-space contact parameters; defaults are the reference's
    (docs/formulation.md, "Model constants").

    ``radius`` (m), ``stiffness`` (N/m; the Hertz k is ½·stiffness^(2/3)), ``dissipation`` c
    (s/m), ``static_friction`` μs, ``dynamic_friction`` μd, ``viscous_friction`` μv (s/m),
    ``transition_velocity`` v_t (m/s), ``normal`` (unit, ground), ``offset`` (m),
    ``hertz_smoothing`` b_d (1/m), ``hunt_crossley_smoothing`` b_v (s/m),
    ``constant_contact_force`` ε (m² in the Hertz term, m²/s² in the slip speed),
    ``friction_law`` (see module doc), ``friction_smoothing`` b_f (–).
    """

    radius: float = 0.032
    stiffness: float = 1e6
    dissipation: float = 2.0
    static_friction: float = 0.8
    dynamic_friction: float = 0.8
    viscous_friction: float = 0.5
    transition_velocity: float = 0.2
    normal: tuple[float, float, float] = (0.0, 1.0, 0.0)
    offset: float = 0.0
    hertz_smoothing: float = 300.0
    hunt_crossley_smoothing: float = 50.0
    constant_contact_force: float = 1e-5
    friction_law: Literal["reference", "smooth"] = "reference"
    friction_smoothing: float = 20.0

    def __post_init__(self):
        for name in ("radius", "stiffness", "dissipation", "transition_velocity", "hertz_smoothing",
                     "hunt_crossley_smoothing", "constant_contact_force", "friction_smoothing"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(f"ContactParameters.{name}", f"must be finite and > 0, got {v!r}")
        for name in ("static_friction", "dynamic_friction", "viscous_friction", "offset"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise ConfigError(f"ContactParameters.{name}", f"must be a finite number, got {v!r}")
        n = np.asarray(self.normal, dtype=float)
        if n.shape != (3,) or not np.all(np.isfinite(n)) or abs(np.linalg.norm(n) - 1) > 1e-12:
            raise ConfigError("ContactParameters.normal", f"must be a unit 3-vector, got {self.normal!r}")
        object.__setattr__(self, "normal", tuple(float(x) for x in n))
        if self.friction_law not in ("reference", "smooth"):
            raise ConfigError("ContactParameters.friction_law",
                              f"must be 'reference' or 'smooth', got {self.friction_law!r}")


def _vec(x, m):
    if m is ca:
        return x if isinstance(x, (ca.SX, ca.MX)) else ca.DM(np.asarray(x, float).reshape(3, 1))
    return np.asarray(x, dtype=float).reshape(3)


def _dot(m, a, b):
    return ca.dot(a, b) if m is ca else float(np.dot(a, b))


def contact_point(centre, params: ContactParameters = ContactParameters()):
    """Adjusted contact point ``p*`` (3,) and indentation ``δ`` (m) of a sphere of centre ``centre``.

    ``p_c = centre - R n`` (lowest point), ``δ = offset - n·p_c`` (> 0 when penetrating),
    ``p* = p_c + δ/2 n`` (midway between the surfaces).
    """
    m = xp(centre)
    c = _vec(centre, m)
    n = _vec(params.normal, m)
    pc = c - params.radius * n
    depth = params.offset - _dot(m, n, pc)
    return pc + 0.5 * depth * n, depth


def contact_force_components(depth, v_star, params: ContactParameters = ContactParameters()):
    """Normal force magnitude ``f_n`` (N), friction magnitude ``f_f`` (N), tangential velocity
    ``v_t`` (3,, m/s) and slip speed ``v_slip`` (m/s) for indentation ``depth`` (m) and contact-point
    velocity ``v_star`` (3,, m/s)."""
    m = xp(depth, v_star)
    v = _vec(v_star, m)
    n = _vec(params.normal, m)
    vn = _dot(m, n, v)
    vt = v - vn * n
    ddepth = -vn
    eps = params.constant_contact_force
    k = 0.5 * params.stiffness ** (2.0 / 3.0)
    fh = (4.0 / 3.0) * k * math.sqrt(params.radius * k) * m.sqrt(depth ** 2 + eps) ** 1.5
    fh = fh * (0.5 + 0.5 * m.tanh(params.hertz_smoothing * depth))
    c = params.dissipation
    fn = fh * (1.0 + 1.5 * c * ddepth) * (0.5 + 0.5 * m.tanh(params.hunt_crossley_smoothing * (ddepth + 2.0 / (3.0 * c))))
    vslip = m.sqrt(_dot(m, vt, vt) + eps)
    vr = vslip / params.transition_velocity
    if params.friction_law == "reference":
        sat = m.fmin(vr, 1.0)
    else:
        sat = vr + (1.0 - vr) * (0.5 + 0.5 * m.tanh(params.friction_smoothing * (vr - 1.0)))
    us, ud = params.static_friction, params.dynamic_friction
    ff = fn * (sat * (ud + 2.0 * (us - ud) / (1.0 + vr ** 2)) + params.viscous_friction * vslip)
    return fn, ff, vt, vslip


def contact_force(centre, v_star, params: ContactParameters = ContactParameters()):
    """Force on the sphere's body (3,, N, ground) and its point of application ``p*`` (3,, m).

    ``centre``: sphere centre in ground (m). ``v_star``: velocity (m/s, ground) of the point of
    the sphere's body located at ``p*`` (see :func:`contact_point`), or a callable returning it
    from ``p*``. Force = ``f_n n - f_f v_t/v_slip``.
    """
    p_star, depth = contact_point(centre, params)
    if callable(v_star):
        v_star = v_star(p_star)
    m = xp(centre, v_star, depth)
    fn, ff, vt, vslip = contact_force_components(depth, v_star, params)
    n = _vec(params.normal, m)
    return fn * n - ff * vt / vslip, p_star


#: OpenSim 4.6 defaults of the SmoothSphereHalfSpaceForce properties a file may omit
#: (stiffness N/m, dissipation s/m, transition_velocity m/s, ...; verified against OpenSim in
#: tests/test_moco_opensim.py)
OPENSIM_SMOOTH_SPHERE_DEFAULTS = {
    "stiffness": 1.0, "dissipation": 0.0, "static_friction": 0.0, "dynamic_friction": 0.0,
    "viscous_friction": 0.0, "transition_velocity": 0.01, "constant_contact_force": 1e-5,
    "hertz_smoothing": 300.0, "hunt_crossley_smoothing": 50.0,
}


@dataclass(frozen=True)
class SphereContact:
    """One SmoothSphereHalfSpaceForce of a model: ``name`` of the force, ``body`` carrying the
    sphere, ``centre`` (3,) [m] in that body's frame, ``params`` (radius, ground plane, OpenSim
    parameters)."""

    name: str
    body: str
    centre: np.ndarray
    params: ContactParameters


def _half_space_plane(model, g):
    """(normal (3,), offset [m]) in ground of a ContactHalfSpace fixed on ground."""
    if g.body != "ground":
        raise ModelError(model.file, f"half-space on body '{g.body}': only ground half-spaces are supported",
                         element=g.type, name=g.name)
    n = euler_xyz(g.orientation) @ np.array([-1.0, 0.0, 0.0])
    n = n / np.linalg.norm(n)
    return n, float(n @ g.location)


def model_sphere_contacts(model, friction_law: str = "reference") -> tuple[SphereContact, ...]:
    """The model's SmoothSphereHalfSpaceForces as :class:`SphereContact` (file order).

    Missing properties take :data:`OPENSIM_SMOOTH_SPHERE_DEFAULTS`. ``friction_law``
    'reference' is OpenSim's law. Other contact force types are not returned. Raises
    ModelError for a half-space on a moving body or parameters outside ContactParameters' ranges.
    """
    geoms = {g.name: g for g in model.contact_geometry}
    out = []
    for f in model.contact_forces:
        if f.type != "SmoothSphereHalfSpaceForce":
            continue
        gs = [geoms[n] for n in f.geometry]
        spheres = [g for g in gs if g.type == "ContactSphere"]
        halves = [g for g in gs if g.type == "ContactHalfSpace"]
        if len(spheres) != 1 or len(halves) != 1:
            raise ModelError(model.file, f"needs one ContactSphere and one ContactHalfSpace, got "
                             f"{[g.type for g in gs]}", element=f.type, name=f.name)
        normal, offset = _half_space_plane(model, halves[0])
        vals = dict(OPENSIM_SMOOTH_SPHERE_DEFAULTS)
        vals.update({k: float(v) for k, v in f.parameters.items() if k in OPENSIM_SMOOTH_SPHERE_DEFAULTS})
        try:
            params = ContactParameters(radius=float(spheres[0].radius), normal=tuple(normal), offset=offset,
                                       friction_law=friction_law, **vals)
        except ConfigError as exc:
            raise ModelError(model.file, str(exc), element=f.type, name=f.name) from None
        out.append(SphereContact(f.name, spheres[0].body, np.array(spheres[0].location, float), params))
    return tuple(out)


def contact_loads(skeleton, contacts) -> list[tuple[str, ca.SX, ca.SX]]:
    """Point forces ``(body, p_star, F)`` (ground position [m] and force [N], SX in the
    skeleton's ``q, qd``) of ``contacts`` (:class:`SphereContact`), for
    ``skeleton.inverse_dynamics(q, qd, qdd, loads, points_in="ground")`` (the skeleton's own
    symbols as arguments)."""
    out = []
    for c in contacts:
        centre = skeleton.point_position(c.body, c.centre)
        o = skeleton.body_origin(c.body)
        v, w = skeleton.body_velocity(c.body), skeleton.body_angular_velocity(c.body)
        F, p_star = contact_force(centre, lambda p, v=v, w=w, o=o: v + cross(w, p - o), c.params)
        out.append((c.body, p_star, F))
    return out
