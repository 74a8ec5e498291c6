"""Typed, immutable representation of an OpenSim model (.osim), independent of opensim.

Produced by :func:`predgait.osim.reader.read_osim`; OpenSim 3 (Version 30000) and OpenSim 4
(Version 40000) files are normalized into the same representation. All quantities are SI:
metres, kilograms, radians, newtons, seconds. Vectors are read-only ``numpy`` float arrays.

Frames and the joint transform convention (as in OpenSim / Simbody)
-------------------------------------------------------------------
Every joint connects a *parent* body P to a *child* body B through two fixed offset frames:

* F, fixed on P, with pose ``X_PF = parent_offset`` (position of F's origin in P, and the
  rotation of F relative to P);
* M, fixed on B, with pose ``X_BM = child_offset``.

A :class:`FrameOffset` with ``translation = p`` and ``orientation = (a, b, c)`` has
``R = Rx(a) @ Ry(b) @ Rz(c)`` (body-fixed X-Y-Z Euler sequence) and maps a vector expressed
in the offset frame into the body frame: ``v_P = R @ v_F``, ``x_P = p + R @ x_F``.

The mobilizer gives the pose of M in F as a function of the generalized coordinates,
``X_FM(q) = (R_FM(q), p_FM(q))``; the child body pose in the parent is then
``X_PB = X_PF * X_FM(q) * inverse(X_BM)``.

For a ``CustomJoint`` (and every other joint, which is expressed as an equivalent
:class:`SpatialTransform` — see :class:`Joint`), with rotation axes ``a1, a2, a3`` and angles
``t_i = f_i(q)`` of the TransformAxis ``rotation1..3`` and translation axes ``b1, b2, b3`` with
values ``s_i = g_i(q)`` of ``translation1..3``::

    R_FM = Rot(a1, t1) @ Rot(a2, t2) @ Rot(a3, t3)       (a_i normalized to unit length)
    p_FM = s1*b1 + s2*b2 + s3*b3                          (b_i normalized, expressed in F)

i.e. a body-fixed sequence: a2 is taken in the frame already rotated by rotation1, a3 in the
frame rotated by rotation1 then rotation2 (the axis components are the same numbers in each
successive intermediate frame). The translation is expressed in F, *not* rotated by R_FM: the
origin of M is displaced in F, then M is rotated about its own origin. ``Rot(a, t)`` is the
right-handed rotation by ``t`` about unit axis ``a`` (Rodrigues). Only the stored axis
vectors are used; OpenSim orthogonalizes nothing for rotations, so non-orthogonal axes are
allowed and honoured as written (Simbody's FunctionBased mobilizer normalizes each axis and
builds exactly this product). Verified numerically against OpenSim 4.6 body poses to 2e-15
on subject1_MRI.osim and gait10dof18musc.osim (tests/test_osim_opensim.py).

Note: OpenSim 4 rounds some fields of OpenSim 3 files (body inertias, joint offsets) to 6
significant digits on load; ``read_osim(..., opensim4_rounding=True)`` reproduces that.

An axis with ``function None`` contributes nothing (its value is 0). A TransformAxis whose
function takes several coordinates evaluates ``function(*q_of(coordinates))``; with one
coordinate and no function given in the file, the reader uses ``LinearFunction(1, 0)``.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Mapping

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from predgait.osim.expression import Expression
    from predgait.osim.functions import Function


#: Joint types whose OpenSim speeds of the rotational coordinates are the angular velocity of
#: M in F (in F components) rather than the coordinates' time derivatives
ANGULAR_VELOCITY_SPEED_JOINTS = ("BallJoint", "FreeJoint")


def _vec(x, n: int | None = None) -> np.ndarray:
    a = np.array(x, dtype=float).reshape(-1)
    if n is not None and a.shape != (n,):
        raise ValueError(f"expected {n} numbers, got {a.shape[0]}")
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class FrameOffset:
    """Fixed pose of an offset frame in its body: ``translation`` (3,) [m] and
    ``orientation`` (3,) [rad] body-fixed X-Y-Z Euler angles (R = Rx·Ry·Rz)."""

    translation: np.ndarray
    orientation: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "translation", _vec(self.translation, 3))
        object.__setattr__(self, "orientation", _vec(self.orientation, 3))

    @staticmethod
    def identity() -> "FrameOffset":
        return FrameOffset(np.zeros(3), np.zeros(3))


@dataclass(frozen=True)
class Body:
    """Rigid body. ``mass`` [kg]; ``com`` (3,) [m] in body frame; ``inertia`` (6,) [kg·m²]
    ``[Ixx, Iyy, Izz, Ixy, Ixz, Iyz]`` about the COM, in body-frame axes (OpenSim order).
    Ground is a Body named ``'ground'`` with zero mass and inertia."""

    name: str
    mass: float
    com: np.ndarray
    inertia: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "mass", float(self.mass))
        object.__setattr__(self, "com", _vec(self.com, 3))
        object.__setattr__(self, "inertia", _vec(self.inertia, 6))

    def inertia_matrix(self) -> np.ndarray:
        """3×3 inertia tensor about the COM [kg·m²], body-frame axes."""
        xx, yy, zz, xy, xz, yz = self.inertia
        return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


@dataclass(frozen=True)
class TransformAxis:
    """One of the six axes of a SpatialTransform.

    ``name`` 'rotation1'..'rotation3' or 'translation1'..'translation3'; ``kind`` 'rotation' |
    'translation'; ``axis`` (3,) unit vector (normalized by the reader) — see module docstring
    for which frame it is expressed in; ``coordinates`` names of the coordinates that drive it
    (may be empty); ``function`` maps the coordinate values to the angle [rad] or the
    displacement [m] (``None``: the axis is inactive, value 0)."""

    name: str
    kind: str
    axis: np.ndarray
    coordinates: tuple[str, ...]
    function: "Function | None"

    def __post_init__(self):
        object.__setattr__(self, "axis", _vec(self.axis, 3))
        object.__setattr__(self, "coordinates", tuple(self.coordinates))

    def value(self, *q):
        """Angle [rad] / displacement [m] given the values of ``coordinates`` (numeric or casadi)."""
        if self.function is None:
            return 0.0
        return self.function(*q)


@dataclass(frozen=True)
class Joint:
    """A joint of the kinematic tree.

    ``type`` the OpenSim class name ('CustomJoint', 'PinJoint', 'WeldJoint', ...);
    ``parent``/``child`` body names; ``parent_offset`` X_PF and ``child_offset`` X_BM (see
    module docstring); ``coordinates`` the joint's own coordinates in file order;
    ``spatial_transform`` six TransformAxis in order rotation1..3, translation1..3.

    Non-Custom joints are converted into the same SpatialTransform form (coordinates in joint
    order, identity functions; verified against OpenSim 4.6 poses, velocities, accelerations
    and inverse dynamics in tests/test_joints_opensim.py): PinJoint = rotation about z;
    SliderJoint = translation along x; UniversalJoint = rotation about x, then about the new y;
    GimbalJoint and BallJoint = body-fixed X-Y-Z rotations; PlanarJoint = rotation about z and
    translations along x, y (of F); FreeJoint = X-Y-Z rotations and x, y, z translations (of
    F); a WeldJoint has no coordinates and six inactive axes. OpenSim's generalized *speeds*
    of the BallJoint and FreeJoint rotations (:data:`ANGULAR_VELOCITY_SPEED_JOINTS`) are the
    angular velocity of M in F, in F components, not the coordinates' derivatives (predgait's
    speeds); see ``Skeleton.opensim_speeds``.
    """

    name: str
    type: str
    parent: str
    child: str
    parent_offset: FrameOffset
    child_offset: FrameOffset
    coordinates: tuple[str, ...]
    spatial_transform: tuple[TransformAxis, ...]

    def __post_init__(self):
        object.__setattr__(self, "coordinates", tuple(self.coordinates))
        object.__setattr__(self, "spatial_transform", tuple(self.spatial_transform))

    @property
    def rotations(self) -> tuple[TransformAxis, ...]:
        return tuple(a for a in self.spatial_transform if a.kind == "rotation")

    @property
    def translations(self) -> tuple[TransformAxis, ...]:
        return tuple(a for a in self.spatial_transform if a.kind == "translation")


@dataclass(frozen=True)
class Coordinate:
    """Generalized coordinate. ``motion_type`` 'rotational' [rad] | 'translational' [m] |
    'coupled'; ``default_value`` and ``range`` (2,) in those units; ``locked`` the coordinate is
    locked at its default value by default; ``clamped`` its range is enforced by default."""

    name: str
    joint: str
    motion_type: str
    default_value: float
    range: np.ndarray
    locked: bool
    clamped: bool

    def __post_init__(self):
        object.__setattr__(self, "default_value", float(self.default_value))
        object.__setattr__(self, "range", _vec(self.range, 2))


@dataclass(frozen=True)
class CoordinateCoupler:
    """Enabled CoordinateCouplerConstraint: ``q[dependent] = scale_factor * function(*q[independent])``."""

    name: str
    independent: tuple[str, ...]
    dependent: str
    function: "Function"
    scale_factor: float = 1.0

    def __post_init__(self):
        object.__setattr__(self, "independent", tuple(self.independent))
        object.__setattr__(self, "scale_factor", float(self.scale_factor))


@dataclass(frozen=True)
class PathPoint:
    """Point of a muscle path. ``location`` (3,) [m] in ``body`` frame. ``kind`` 'fixed' |
    'conditional' (active only while ``coordinate`` is within ``range`` (2,), inclusive, in the
    coordinate's units) | 'moving' (location = (x_function, y_function, z_function) of
    ``coordinate``; ``location`` then holds the values at the coordinate's default value)."""

    name: str
    body: str
    location: np.ndarray
    kind: str = "fixed"
    coordinate: str | None = None
    range: np.ndarray | None = None
    x_function: "Function | None" = None
    y_function: "Function | None" = None
    z_function: "Function | None" = None

    def __post_init__(self):
        object.__setattr__(self, "location", _vec(self.location, 3))
        if self.range is not None:
            object.__setattr__(self, "range", _vec(self.range, 2))


@dataclass(frozen=True)
class FunctionPath:
    """OpenSim ``FunctionBasedPath``: the path length [m] is ``length_function(*q[coordinates])``.

    ``coordinates`` the model coordinates (names) that are the function's arguments, in order
    (rad or m). Moment arms are ``-d length / d q`` and the lengthening speed is
    ``sum_i d length / d q_i * qdot_i`` (what OpenSim computes when the path has no
    ``moment_arm_functions`` / ``lengthening_speed_function``)."""

    coordinates: tuple[str, ...]
    length_function: "Function"

    def __post_init__(self):
        object.__setattr__(self, "coordinates", tuple(self.coordinates))

    def length(self, *q):
        """Path length [m] at the values (numbers, arrays or casadi) of ``coordinates``."""
        return self.length_function(*q)


@dataclass(frozen=True)
class Muscle:
    """Hill-type muscle. ``max_isometric_force`` [N], ``optimal_fiber_length`` [m],
    ``tendon_slack_length`` [m], ``pennation_angle`` [rad] at optimal fiber length,
    ``max_contraction_velocity`` [optimal fiber lengths / s]; ``path`` its path points in order;
    ``has_wrapping`` the path has PathWrap entries (the geometry is then not representable by
    ``path`` alone; the bridge must be used for lengths). ``path_function`` is set instead of
    ``path`` (which is then empty) when the muscle's path is a ``FunctionBasedPath``."""

    name: str
    type: str
    max_isometric_force: float
    optimal_fiber_length: float
    tendon_slack_length: float
    pennation_angle: float
    max_contraction_velocity: float
    path: tuple[PathPoint, ...]
    has_wrapping: bool = False
    path_function: FunctionPath | None = None

    def __post_init__(self):
        object.__setattr__(self, "path", tuple(self.path))


@dataclass(frozen=True)
class CoordinateForce:
    """``ExpressionBasedCoordinateForce``: generalized force [N·m or N] ``expression(q, qdot)``
    applied to ``coordinate`` (``q`` its value [rad | m], ``qdot`` its speed [rad/s | m/s]).
    ``expression`` is the parsed :class:`~predgait.osim.expression.Expression`; call
    :meth:`value` with numbers, arrays or casadi expressions."""

    name: str
    type: str
    coordinate: str
    expression: "Expression"

    def value(self, q, qdot):
        """Generalized force [N·m | N] at coordinate value ``q`` and speed ``qdot``."""
        return self.expression(q=q, qdot=qdot)


@dataclass(frozen=True)
class ContactGeometry:
    """ContactSphere / ContactHalfSpace / ... attached to ``body`` (the body the geometry's
    frame is fixed on). ``location`` (3,) [m] and ``orientation`` (3,) [rad, X-Y-Z body-fixed]
    in that body frame (an intermediate offset frame is already folded in); ``radius`` [m] or
    None for non-spheres."""

    name: str
    type: str
    body: str
    location: np.ndarray
    orientation: np.ndarray
    radius: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "location", _vec(self.location, 3))
        object.__setattr__(self, "orientation", _vec(self.orientation, 3))


@dataclass(frozen=True)
class ContactForce:
    """HuntCrossleyForce / SmoothSphereHalfSpaceForce / ...: ``geometry`` the contact geometry
    names it couples; ``parameters`` its numeric parameters by OpenSim property name
    (stiffness [N/m or N/m^(3/2)... as in OpenSim], dissipation [s/m], static_friction,
    dynamic_friction, viscous_friction, transition_velocity [m/s], ...)."""

    name: str
    type: str
    geometry: tuple[str, ...]
    parameters: Mapping[str, float]

    def __post_init__(self):
        object.__setattr__(self, "geometry", tuple(self.geometry))
        object.__setattr__(self, "parameters", dict(self.parameters))


@dataclass(frozen=True)
class Marker:
    """Marker ``location`` (3,) [m] in ``body`` frame."""

    name: str
    body: str
    location: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "location", _vec(self.location, 3))


@dataclass(frozen=True)
class Model:
    """Whole model. ``version`` the file's Version attribute (e.g. 30000, 40000);
    ``gravity`` (3,) [m/s²] in ground; ``bodies`` by name incl. 'ground'; ``joints`` ordered
    parent-before-child (a tree rooted at ground, one joint per non-ground body);
    ``coordinates`` by name in model order (joint order, then file order within a joint);
    ``other_forces`` (type, name) of enabled force elements not modelled here;
    ``coordinate_forces`` the expression-based coordinate forces;
    ``unsupported`` (element_type, name, reason) of elements ignored with a reason;
    ``extra_sets`` the set files merged in by ``read_osim(..., extra_sets=...)``."""

    file: Path
    name: str
    version: int
    gravity: np.ndarray
    bodies: Mapping[str, Body]
    joints: tuple[Joint, ...]
    coordinates: Mapping[str, Coordinate]
    couplers: tuple[CoordinateCoupler, ...] = ()
    muscles: tuple[Muscle, ...] = ()
    other_forces: tuple[tuple[str, str], ...] = ()
    contact_geometry: tuple[ContactGeometry, ...] = ()
    contact_forces: tuple[ContactForce, ...] = ()
    markers: tuple[Marker, ...] = ()
    unsupported: tuple[tuple[str, str, str], ...] = ()
    coordinate_forces: tuple[CoordinateForce, ...] = ()
    extra_sets: tuple[Path, ...] = ()

    def __post_init__(self):
        object.__setattr__(self, "file", Path(self.file))
        object.__setattr__(self, "gravity", _vec(self.gravity, 3))
        object.__setattr__(self, "extra_sets", tuple(Path(p) for p in self.extra_sets))
        for f in ("joints", "couplers", "muscles", "other_forces", "contact_geometry",
                  "contact_forces", "markers", "unsupported", "coordinate_forces"):
            object.__setattr__(self, f, tuple(getattr(self, f)))

    def independent_coordinates(self) -> tuple[str, ...]:
        """Coordinate names (model order) that are not the dependent of a coupler (locked ones included)."""
        dep = {c.dependent for c in self.couplers}
        return tuple(n for n in self.coordinates if n not in dep)

    def dependent_coordinates(self) -> tuple[str, ...]:
        """Coordinate names (model order) driven by a CoordinateCoupler."""
        dep = {c.dependent for c in self.couplers}
        return tuple(n for n in self.coordinates if n in dep)

    def locked_coordinates(self) -> tuple[str, ...]:
        return tuple(n for n, c in self.coordinates.items() if c.locked)

    def total_mass(self) -> float:
        """Sum of body masses [kg]."""
        return float(sum(b.mass for b in self.bodies.values()))

    def joint_of(self, child_body: str) -> Joint:
        for j in self.joints:
            if j.child == child_body:
                return j
        raise KeyError(child_body)

    def muscle(self, name: str) -> Muscle:
        for m in self.muscles:
            if m.name == name:
                return m
        raise KeyError(name)
