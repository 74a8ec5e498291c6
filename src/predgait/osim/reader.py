"""``read_osim(path) -> Model``: OpenSim 3 (Version 3xxxx) and 4 (4xxxx) .osim files, stdlib XML only.

Bodies, joints (CustomJoint, and Pin, Slider, Universal, Gimbal, Ball, Planar, Free and Weld
joints expressed as SpatialTransforms, see ``FIXED_JOINTS``), coordinates and
CoordinateCouplerConstraints are read here; muscles (point or function-based paths), other
forces, expression-based coordinate forces, contact geometry/forces and markers in
:mod:`._forces`; extra set files merged in by :mod:`._extra`.
Anything that cannot be represented raises :class:`predgait.errors.ModelError` naming the
file, the element type and its name. Display geometry is ignored.

Conventions (same as OpenSim 4 after it loads the file):

* ``Model.bodies`` holds ground first (OpenSim 3: the ``ground`` Body; OpenSim 4: ``<Ground>``),
  then the BodySet in file order. For subject1_MRI.osim that is 17 bodies incl. ground.
* Coordinates of a CustomJoint are ordered as they first appear in rotation1..translation3
  (OpenSim ≥ 4.4 reorders them so); joints keep file order unless a child precedes its
  parent, in which case they are reordered parent-before-child (stable).
* ``motion_type`` is derived as OpenSim 4 does (the file's ``<motion_type>`` is ignored): a
  coordinate driving some axis through a LinearFunction of slope ±1 is 'rotational' (axis
  1-3) or 'translational' (4-6), the last such axis winning; otherwise 'coupled'.
"""
from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from ..errors import ModelError
from . import _extra, _forces
from ._xml import Ctx, function_element, last_component, parse_function
from .functions import LinearFunction
from .model import Body, Coordinate, CoordinateCoupler, FrameOffset, Joint, Model, TransformAxis

__all__ = ["read_osim"]

AXIS_NAMES = ("rotation1", "rotation2", "rotation3", "translation1", "translation2", "translation3")
DEFAULT_GRAVITY = (0.0, -9.80665, 0.0)


def read_osim(path, *, opensim4_rounding: bool = False, extra_sets=()) -> Model:
    """Read the .osim file at ``path`` into a :class:`~predgait.osim.model.Model`.

    ``extra_sets``: paths of set files merged into the model before it is read, in order, as
    OpenSim Moco's examples add them (ContactGeometrySet, ForceSet, Set<FunctionBasedPath>;
    see :mod:`predgait.osim._extra`). E.g. Moco's 3D walking example::

        read_osim("subject_walk_scaled.osim", extra_sets=[
            "subject_walk_scaled_ContactGeometrySet.xml", "subject_walk_scaled_ContactForceSet.xml",
            "subject_walk_scaled_ExpressionBasedCoordinateForceSet.xml",
            "subject_walk_scaled_FunctionBasedPathSet.xml"])

    By default every number is the file's own value. OpenSim 4 loads an OpenSim 3 file
    (Version < 40000) by converting some fields through text with 6 significant digits (%g):
    body ``inertia_xx..yz`` and joint ``location_in_parent``, ``orientation_in_parent``,
    ``location``, ``orientation`` (verified with OpenSim 4.6 on subject1_MRI.osim: e.g. the
    right ankle at y = -0.386028856205262 becomes -0.386029, relative changes up to ~1e-6).
    ``opensim4_rounding=True`` applies the same rounding, so the model agrees with what
    OpenSim (the bridge) simulates to machine precision; it has no effect on 4.x files.
    """
    path = Path(path)
    ctx = Ctx(path)
    if path.is_dir():
        raise ModelError(path, "is a directory, not an .osim file")
    if not path.is_file():
        raise ModelError(path, "file not found")
    root = _parse_xml(path)
    if root.tag != "OpenSimDocument":
        raise ModelError(path, f"root element is <{root.tag}>, expected <OpenSimDocument>")
    try:
        version = int(root.get("Version", ""))
    except ValueError:
        raise ModelError(path, f"OpenSimDocument Version {root.get('Version')!r} is not an integer") from None
    ctx.round_v3 = opensim4_rounding and version < 40000
    m = root.find("Model")
    if m is None:
        raise ModelError(path, "no <Model> element")
    unsupported: list[tuple[str, str, str]] = []
    extra = _extra.merge_extra_sets(ctx, m, extra_sets, _parse_xml)

    bodies, v3_joints, ground = _read_bodies(ctx, m)
    if version >= 40000 or m.find("JointSet") is not None:
        joint_els = [(j, None) for j in _objects(m, "JointSet")]
    else:
        joint_els = v3_joints
    joints, coords = [], {}
    for el, child in joint_els:
        joint, jcoords = _read_joint(ctx, el, child, bodies, ground)
        if any(j.name == joint.name for j in joints):
            raise ctx.error("joint defined twice (joint names must be unique)", el)
        joints.append(joint)
        for c in jcoords:
            if c.name in coords:
                raise ctx.error(f"coordinate '{c.name}' defined twice", el)
            coords[c.name] = c
    joints = _tree_order(ctx, joints, bodies, ground)
    coords = {n: coords[n] for j in joints for n in j.coordinates}
    couplers = _read_constraints(ctx, m, coords, unsupported)
    gravity = ctx.floats(m, "gravity", 3, default=DEFAULT_GRAVITY)
    parts = _forces.read_forces(ctx, m, bodies, coords, unsupported)
    return Model(file=path, name=m.get("name") or path.stem, version=version, gravity=gravity,
                 bodies=bodies, joints=tuple(joints), coordinates=coords, couplers=tuple(couplers),
                 muscles=parts["muscles"], other_forces=parts["other_forces"],
                 contact_geometry=parts["contact_geometry"], contact_forces=parts["contact_forces"],
                 markers=_forces.read_markers(ctx, m, bodies), unsupported=tuple(unsupported),
                 coordinate_forces=parts["coordinate_forces"], extra_sets=extra)


def _parse_xml(path: Path) -> ET.Element:
    """Root element; OpenSim 3 tags like ``HuntCrossleyForce::ContactParameters`` become ``_``."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ModelError(path, f"cannot read the file: {exc.strerror or exc}") from None
    if re.search(rb"<!\s*(DOCTYPE|ENTITY)", data[:1 << 20], re.IGNORECASE):   # entity expansion, external files
        raise ModelError(path, "declares a DOCTYPE or entities: not read (an .osim needs neither)")
    try:
        return ET.fromstring(data)
    except ET.ParseError as exc:
        first = exc
    if b"::" in data:
        try:
            return ET.fromstring(re.sub(rb"(</?[A-Za-z_][\w.-]*)::", rb"\1_", data))
        except ET.ParseError:
            pass
    raise ModelError(path, f"malformed XML: {first}") from None


def _objects(parent: ET.Element, set_tag: str) -> list[ET.Element]:
    s = parent.find(set_tag)
    if s is None:
        return []
    objs = s.find("objects")
    return [] if objs is None else list(objs)


# ---------------------------------------------------------------------- bodies
def _body(ctx: Ctx, el: ET.Element) -> Body:
    name = el.get("name")
    if not name:
        raise ctx.error("body without a name", el)
    if el.find("inertia") is not None:
        inertia = ctx.floats(el, "inertia", 6)
    else:
        inertia = ctx.v3(np.array([ctx.float(el, f"inertia_{k}", 0.0)
                                   for k in ("xx", "yy", "zz", "xy", "xz", "yz")]))
    return Body(name, ctx.float(el, "mass"), ctx.floats(el, "mass_center", 3, default=(0, 0, 0)), inertia)


def _read_bodies(ctx: Ctx, m: ET.Element):
    bodies: dict[str, Body] = {}
    v3_joints = []
    g = m.find("Ground")
    ground = g.get("name", "ground") if g is not None else "ground"
    bodies[ground] = Body(ground, 0.0, np.zeros(3), np.zeros(6))
    seen: set[str] = set()   # BodySet names; an OpenSim 3 file lists its ground body there once
    for el in _objects(m, "BodySet"):
        if el.tag != "Body":
            raise ctx.error("unsupported body type", el)
        name = el.get("name")
        if name in seen or (name == ground and g is not None):
            raise ctx.error("body defined twice (body names must be unique)", el)
        seen.add(name)
        b = Body(name, 0.0, np.zeros(3), np.zeros(6)) if name == ground else _body(ctx, el)
        if b.mass < 0:
            raise ctx.error(f"negative mass {b.mass}", el)
        bad = _inertia_problem(b)
        if bad:
            raise ctx.error(bad, el)
        bodies[name] = b
        jwrap = el.find("Joint")
        if jwrap is not None and len(jwrap):
            if len(jwrap) > 1:
                raise ctx.error("more than one joint inside a body", el)
            v3_joints.append((jwrap[0], name))
    if sum(b.mass for b in bodies.values()) <= 0.0:
        raise ctx.error("the model's total mass is zero (every body has mass 0 kg)", m)
    return bodies, v3_joints, ground


#: relative tolerance (of the largest principal moment) of the inertia checks
INERTIA_TOL = 1e-9


def _inertia_problem(b: Body) -> str | None:
    """Why the body's inertia (kg·m², about its centre of mass) is not a physical one, or None:
    a principal moment below zero, or one larger than the sum of the other two."""
    I = b.inertia_matrix()
    if not np.all(np.isfinite(I)):
        return "inertia holds NaN or infinity"
    p = np.sort(np.linalg.eigvalsh(0.5 * (I + I.T)))
    tol = INERTIA_TOL * max(abs(p[-1]), 1e-12)
    if p[0] < -tol:
        return f"inertia is not positive semi-definite (principal moments {p[0]:.4g}, {p[1]:.4g}, {p[2]:.4g} kg·m²)"
    if p[2] > p[0] + p[1] + tol:
        return (f"inertia breaks the triangle inequality (principal moment {p[2]:.4g} > {p[0]:.4g} + {p[1]:.4g} "
                "kg·m²)")
    return None


# ---------------------------------------------------------------------- joints
def _frame_target(ctx, ref: str, frames: dict, bodies, ground, el) -> tuple[str, FrameOffset]:
    key = last_component(ref)
    if key in frames:
        fr = frames[key]
        parent = last_component(ctx.text(fr, "socket_parent"))
        if parent in frames:
            raise ctx.error(f"offset frame '{key}' is attached to another offset frame "
                            "(chained offset frames are not supported)", el)
        if parent not in bodies:
            raise ctx.error(f"offset frame '{key}' is attached to unknown frame '{parent}'", el)
        return parent, FrameOffset(ctx.floats(fr, "translation", 3, default=(0, 0, 0)),
                                   ctx.floats(fr, "orientation", 3, default=(0, 0, 0)))
    if key in bodies:
        return key, FrameOffset.identity()
    raise ctx.error(f"frame '{ref}' is neither a body nor one of the joint's frames", el)


def _coordinate_elements(el: ET.Element) -> list[ET.Element]:
    c4 = el.find("coordinates")
    if c4 is not None:
        return list(c4.findall("Coordinate"))
    return _objects(el, "CoordinateSet")


def _named_coordinates(ctx: Ctx, el: ET.Element) -> dict[str, ET.Element]:
    """Name -> Coordinate element of joint ``el``; ModelError for a nameless or repeated coordinate."""
    out: dict[str, ET.Element] = {}
    for c in _coordinate_elements(el):
        name = c.get("name")
        if not name:
            raise ctx.error("coordinate without a name", el)
        if name in out:
            raise ctx.error(f"coordinate '{name}' defined twice", el)
        out[name] = c
    return out


def _read_joint(ctx: Ctx, el: ET.Element, child: str | None, bodies, ground):
    jtype, jname = el.tag, el.get("name")
    if not jname:
        raise ctx.error("joint without a name", el)
    if ctx.bool(el, "reverse", False):
        raise ctx.error("reversed joints (<reverse>true</reverse>) are not supported", el)
    if child is not None:  # OpenSim 3: the joint lives inside its child body
        parent = ctx.text(el, "parent_body")
        if parent not in bodies:
            raise ctx.error(f"unknown parent body '{parent}'", el)
        pofs = FrameOffset(ctx.v3(ctx.floats(el, "location_in_parent", 3, default=(0, 0, 0))),
                           ctx.v3(ctx.floats(el, "orientation_in_parent", 3, default=(0, 0, 0))))
        cofs = FrameOffset(ctx.v3(ctx.floats(el, "location", 3, default=(0, 0, 0))),
                           ctx.v3(ctx.floats(el, "orientation", 3, default=(0, 0, 0))))
    else:
        frames_el = el.find("frames")
        frames = {f.get("name"): f for f in (frames_el if frames_el is not None else [])}
        parent, pofs = _frame_target(ctx, ctx.text(el, "socket_parent_frame"), frames, bodies, ground, el)
        child, cofs = _frame_target(ctx, ctx.text(el, "socket_child_frame"), frames, bodies, ground, el)
    if child == ground:
        raise ctx.error("ground cannot be the child of a joint", el)
    celems = _named_coordinates(ctx, el)
    if jtype == "CustomJoint":
        axes = _spatial_transform(ctx, el, celems)
        order = []
        for ax in axes:
            order += [c for c in ax.coordinates if c not in order]
        extra = sorted(set(celems) - set(order))
        if extra:
            raise ctx.error(f"coordinates {extra} are not used by any TransformAxis", el)
    elif jtype in FIXED_JOINTS:
        axes, order = _fixed_joint_axes(ctx, el, jtype, celems)
    else:
        raise ctx.error(f"unsupported joint type '{jtype}' (supported: CustomJoint, "
                        f"{', '.join(FIXED_JOINTS)})", el)
    coords = [_coordinate(ctx, celems[n], jname, _motion_type(n, axes)) for n in order]
    joint = Joint(jname, jtype, parent, child, pofs, cofs, tuple(order), tuple(axes))
    return joint, coords


_X, _Y, _Z = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)

#: Joints other than CustomJoint as (rotation axes, translation axes) of their mobilities, in
#: the order of the joint's coordinates (rotations first). Axes are in the frames of the
#: model docstring: a rotation axis in the frame rotated by the previous rotations, translations
#: in F. Verified against OpenSim 4.6 body poses (tests/test_joints_opensim.py):
#: Universal = rotation about x, then about the new y; Gimbal and Ball = body-fixed X-Y-Z;
#: Planar = rotation about z, translation along x and y of F; Free = X-Y-Z + translation in F.
FIXED_JOINTS: dict[str, tuple[tuple, tuple]] = {
    "WeldJoint": ((), ()),
    "PinJoint": ((_Z,), ()),
    "SliderJoint": ((), (_X,)),
    "UniversalJoint": ((_X, _Y), ()),
    "GimbalJoint": ((_X, _Y, _Z), ()),
    "BallJoint": ((_X, _Y, _Z), ()),
    "PlanarJoint": ((_Z,), (_X, _Y)),
    "FreeJoint": ((_X, _Y, _Z), (_X, _Y, _Z)),
}

def _fill_axes(active) -> list[tuple]:
    """``active`` axes followed by unused unit axes, cyclically after the last active one
    (after z: x, y; none active: x, y, z), three in all."""
    cycle = (_X, _Y, _Z)
    start = cycle.index(active[-1]) + 1 if active else 0
    out = list(active)
    for k in range(3):
        cand = cycle[(start + k) % 3]
        if len(out) < 3 and cand not in out:
            out.append(cand)
    return out


def _fixed_joint_axes(ctx: Ctx, el: ET.Element, jtype: str, celems: dict):
    """SpatialTransform and coordinate order of a non-Custom joint (see FIXED_JOINTS)."""
    rots, trans = FIXED_JOINTS[jtype]
    need = len(rots) + len(trans)
    if len(celems) != need:
        raise ctx.error(f"a {jtype} needs exactly {need} coordinate(s), found {len(celems)}", el)
    names = list(celems)
    lin = LinearFunction(1.0, 0.0)
    axes = []
    for i, ax in enumerate(_fill_axes(rots)):
        c = (names[i],) if i < len(rots) else ()
        axes.append(TransformAxis(AXIS_NAMES[i], "rotation", ax, c, lin if c else None))
    for i, ax in enumerate(_fill_axes(trans)):
        c = (names[len(rots) + i],) if i < len(trans) else ()
        axes.append(TransformAxis(AXIS_NAMES[3 + i], "translation", ax, c, lin if c else None))
    return axes, names


def _spatial_transform(ctx: Ctx, el: ET.Element, celems: dict) -> list[TransformAxis]:
    st = el.find("SpatialTransform")
    if st is None:
        raise ctx.error("CustomJoint without <SpatialTransform>", el)
    found = {a.get("name"): a for a in st.findall("TransformAxis")}
    if set(found) != set(AXIS_NAMES):
        raise ctx.error(f"SpatialTransform must have the six TransformAxis {AXIS_NAMES}, "
                        f"found {sorted(n or '?' for n in found)}", el)
    axes = []
    for n in AXIS_NAMES:
        a = found[n]
        vec = ctx.floats(a, "axis", 3)
        norm = float(np.linalg.norm(vec))
        if norm == 0.0:
            raise ctx.error(f"{n} has a zero axis", a, name=f"{el.get('name')}/{n}")
        cnames = ctx.names(a, "coordinates")
        unknown = [c for c in cnames if c not in celems]
        if unknown:
            raise ctx.error(f"{n} uses coordinates {unknown} the joint does not define", el)
        fel = function_element(ctx, a, "function", required=False)
        f = None if fel is None else parse_function(ctx, fel, a)
        if f is None and cnames:
            raise ctx.error(f"{n} has coordinates {list(cnames)} but no function", el)
        if f is not None and f.n_args not in (0, len(cnames)):
            raise ctx.error(f"{n}: {type(f).__name__} takes {f.n_args} argument(s) but "
                            f"{len(cnames)} coordinate(s) are given", el)
        axes.append(TransformAxis(n, "rotation" if n.startswith("rot") else "translation",
                                  vec / norm, cnames, f))
    return axes


def _motion_type(cname: str, axes) -> str:
    mt = None
    for i, ax in enumerate(axes):
        if cname in ax.coordinates and ax.function is not None:
            f = ax.function
            if isinstance(f, LinearFunction) and abs(f.slope) == 1.0:
                mt = "rotational" if i < 3 else "translational"
            elif mt is None:
                mt = "coupled"
    return mt or "coupled"


def _coordinate(ctx: Ctx, el: ET.Element, joint: str, motion_type: str) -> Coordinate:
    rng = ctx.floats(el, "range", 2)
    if rng[0] > rng[1]:
        raise ctx.error(f"range minimum {rng[0]} exceeds maximum {rng[1]}", el)
    return Coordinate(el.get("name"), joint, motion_type, ctx.float(el, "default_value", 0.0), rng,
                      locked=ctx.bool(el, "locked", False), clamped=ctx.bool(el, "clamped", False))


def _tree_order(ctx: Ctx, joints, bodies, ground):
    by_child = {}
    for j in joints:
        if j.child in by_child:
            raise ModelError(ctx.file, f"body '{j.child}' is the child of two joints "
                             f"('{by_child[j.child].name}', '{j.name}'); closed loops are not supported",
                             element=j.type, name=j.name)
        by_child[j.child] = j
    missing = [b for b in bodies if b != ground and b not in by_child]
    if missing:
        raise ModelError(ctx.file, f"bodies without a joint: {missing}", element="Body", name=missing[0])
    ordered, placed = [], {ground}
    pending = list(joints)
    while pending:  # take the first joint (file order) whose parent is placed: stable
        j = next((j for j in pending if j.parent in placed), None)
        if j is None:
            raise ModelError(ctx.file, "joints do not form a tree rooted at ground",
                             element=pending[0].type, name=pending[0].name)
        ordered.append(j)
        placed.add(j.child)
        pending.remove(j)
    return ordered


# ---------------------------------------------------------------------- constraints
def _read_constraints(ctx: Ctx, m: ET.Element, coords, unsupported):
    out = []
    for el in _objects(m, "ConstraintSet"):
        name = el.get("name")
        enabled = (not ctx.bool(el, "isDisabled", False)) and ctx.bool(el, "isEnforced", True)
        if el.tag != "CoordinateCouplerConstraint":
            if enabled:
                raise ctx.error(f"unsupported constraint type '{el.tag}' (only "
                                "CoordinateCouplerConstraint)", el)
            unsupported.append((el.tag, name, "disabled constraint, ignored"))
            continue
        if not enabled:
            unsupported.append((el.tag, name, "disabled constraint, ignored"))
            continue
        indep = ctx.names(el, "independent_coordinate_names")
        dep = ctx.text(el, "dependent_coordinate_name")
        for c in indep + (dep,):
            if c not in coords:
                raise ctx.error(f"unknown coordinate '{c}'", el)
        if not indep:
            raise ctx.error("no independent coordinate", el)
        f = parse_function(ctx, function_element(ctx, el, "coupled_coordinates_function"), el)
        if f.n_args not in (0, len(indep)):
            raise ctx.error(f"{type(f).__name__} takes {f.n_args} argument(s), "
                            f"{len(indep)} independent coordinate(s) given", el)
        out.append(CoordinateCoupler(name, indep, dep, f, ctx.float(el, "scale_factor", 1.0)))
    deps = [c.dependent for c in out]
    if len(set(deps)) != len(deps):
        raise ModelError(ctx.file, "a coordinate is the dependent of two couplers",
                         element="CoordinateCouplerConstraint")
    return out
