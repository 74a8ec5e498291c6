"""Smooth Hunt-Crossley sphere / half-space contact (spec §2.7; Simbody's SmoothSphereHalfSpaceForce).

Positions in m, velocities in m/s, forces in N, all expressed in ground. The plane is
``{x : n·x = offset}`` with unit outward normal ``n`` (the solid half-space is ``n·x < offset``).

How the caller uses it (the skeleton supplies kinematics)::

    c = R_body @ centre_in_body + p_body             # sphere centre in ground
    p_star, depth = contact_point(c, params)         # adjusted contact point and indentation
    v_star = v_body + cross(omega_body, p_star - p_body)   # velocity of the body-fixed station at p*
    F, p_star = contact_force(c, v_star, params)     # force on the sphere's body, applied at p*

``contact_force`` also accepts ``v_star`` as a callable ``p_star -> v_star``.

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

from ..errors import ConfigError
from .activation import xp

__all__ = ["ContactParameters", "contact_point", "contact_force", "contact_force_components"]


@dataclass(frozen=True)
class ContactParameters:
    """Sphere/half-space contact parameters; defaults are the spec's (§2.7).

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
