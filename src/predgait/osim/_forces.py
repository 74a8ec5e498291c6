"""Force-set, contact-geometry and marker parts of the .osim reader (see :mod:`.reader`).

* A ForceSet element whose type ends in ``Muscle`` is a :class:`Muscle` (defaults as in
  OpenSim: pennation 0 rad, max_contraction_velocity 10 lopt/s).
* ``HuntCrossleyForce``, ``SmoothSphereHalfSpaceForce``, ``ElasticFoundationForce`` are
  :class:`ContactForce`; everything else goes to ``Model.other_forces`` as (type, name).
* Muscles with PathWrap entries get ``has_wrapping=True`` and an ``unsupported`` entry;
  disabled forces (``isDisabled`` true / ``appliesForce`` false) an ``unsupported`` entry too.
* A muscle whose path is a ``FunctionBasedPath`` gets ``path_function`` (its
  ``length_function`` of its ``coordinate_paths``) and no path points. Optional
  ``moment_arm_functions`` / ``lengthening_speed_function`` are not read (an ``unsupported``
  entry; moment arms are then -dL/dq of the length function).
* ``ExpressionBasedCoordinateForce`` becomes a :class:`CoordinateForce` (its expression in the
  variables ``q`` and ``qdot`` parsed by :mod:`.expression`); disabled ones are left out with
  an ``unsupported`` entry.
* Forces are read from the ForceSet and from the model's ``<components>`` (where OpenSim
  writes forces added with ``Model.addComponent``).
"""
from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from ._extra import model_forces
from ._xml import Ctx, function_element, last_component, parse_function
from .expression import parse_expression
from .model import ContactForce, ContactGeometry, CoordinateForce, FunctionPath, Marker, Muscle, PathPoint

CONTACT_FORCES = ("HuntCrossleyForce", "SmoothSphereHalfSpaceForce", "ElasticFoundationForce")
EXPRESSION_FORCES = ("ExpressionBasedCoordinateForce",)
#: the variables of an ExpressionBasedCoordinateForce expression: coordinate value and speed
EXPRESSION_VARIABLES = ("q", "qdot")
POINT_TYPES = {"PathPoint": "fixed", "ConditionalPathPoint": "conditional", "MovingPathPoint": "moving"}


def _objects(parent: ET.Element, set_tag: str) -> list[ET.Element]:
    s = parent.find(set_tag)
    objs = None if s is None else s.find("objects")
    return [] if objs is None else list(objs)


def _body_ref(ctx: Ctx, el: ET.Element, bodies, tags=("socket_parent_frame", "body", "body_name",
                                                       "socket_frame")) -> str:
    for t in tags:
        if el.find(t) is not None and (el.find(t).text or "").strip():
            b = last_component(ctx.text(el, t))
            if b not in bodies:
                raise ctx.error(f"<{t}> names unknown body or frame '{b}' (only bodies are "
                                "supported here)", el)
            return b
    raise ctx.error(f"missing required field <{tags[0]}> (or <{tags[1]}>)", el)


def _coord_ref(ctx: Ctx, el, tags, coords) -> str:
    for t in tags:
        if el.find(t) is not None and (el.find(t).text or "").strip():
            c = last_component(ctx.text(el, t))
            if c not in coords:
                raise ctx.error(f"<{t}> names unknown coordinate '{c}'", el)
            return c
    raise ctx.error(f"missing required field <{tags[0]}>", el)


def _path_point(ctx: Ctx, el: ET.Element, bodies, coords) -> PathPoint:
    kind = POINT_TYPES.get(el.tag)
    if kind is None:
        raise ctx.error(f"unsupported path point type '{el.tag}'", el)
    body = _body_ref(ctx, el, bodies)
    if kind == "fixed":
        return PathPoint(el.get("name"), body, ctx.floats(el, "location", 3))
    if kind == "conditional":
        c = _coord_ref(ctx, el, ("socket_coordinate", "coordinate"), coords)
        return PathPoint(el.get("name"), body, ctx.floats(el, "location", 3), kind, c,
                         ctx.floats(el, "range", 2))
    cs, fs = [], []
    for ax, v3 in (("x", "XFunction"), ("y", "YFunction"), ("z", "ZFunction")):
        cs.append(_coord_ref(ctx, el, (f"socket_{ax}_coordinate", f"{ax}_coordinate"), coords))
        fel = function_element(ctx, el, f"{ax}_location", required=False)
        if fel is None:
            fel = function_element(ctx, el, v3)
        fs.append(parse_function(ctx, fel, el))
    if len(set(cs)) != 1:
        raise ctx.error(f"MovingPathPoint with different coordinates per axis {cs} is not supported", el)
    q0 = coords[cs[0]].default_value
    loc = np.array([float(f(q0)) for f in fs])
    return PathPoint(el.get("name"), body, loc, kind, cs[0], None, *fs)


def _disabled(ctx: Ctx, el: ET.Element) -> bool:
    return ctx.bool(el, "isDisabled", False) or not ctx.bool(el, "appliesForce", True)


def _function_path(ctx: Ctx, fbp: ET.Element, coords, muscle: ET.Element, unsupported) -> FunctionPath:
    """FunctionPath of a muscle's ``<FunctionBasedPath>`` element ``fbp``."""
    names = ctx.names(fbp, "coordinate_paths")
    if not names:
        raise ctx.error("FunctionBasedPath without <coordinate_paths>", fbp, name=muscle.get("name"))
    cnames = tuple(last_component(n) for n in names)
    unknown = [n for n, c in zip(names, cnames) if c not in coords]
    if unknown:
        raise ctx.error(f"<coordinate_paths> names unknown coordinates {unknown}", fbp, name=muscle.get("name"))
    f = parse_function(ctx, function_element(ctx, fbp, "length_function"), fbp)
    if f.n_args not in (0, len(cnames)):
        raise ctx.error(f"length_function {type(f).__name__} takes {f.n_args} argument(s) but "
                        f"{len(cnames)} coordinate(s) are given", fbp, name=muscle.get("name"))
    for opt in ("moment_arm_functions", "lengthening_speed_function"):
        el = fbp.find(opt)
        if el is not None and len(el) and (len(el) > 1 or len(el[0])):
            unsupported.append((muscle.tag, muscle.get("name"), f"FunctionBasedPath <{opt}> not read; "
                                "moment arms and speeds are derived from the length function"))
    return FunctionPath(cnames, f)


def _muscle(ctx: Ctx, el: ET.Element, bodies, coords, unsupported) -> Muscle:
    fbp = el.find("FunctionBasedPath")
    gp = el.find("GeometryPath")
    path_function = None
    if fbp is not None:
        path_function = _function_path(ctx, fbp, coords, el, unsupported)
        pts, wraps = (), []
    elif gp is None:
        raise ctx.error("muscle without <GeometryPath> or <FunctionBasedPath>", el)
    else:
        pts = tuple(_path_point(ctx, p, bodies, coords) for p in _objects(gp, "PathPointSet"))
        if len(pts) < 2:
            raise ctx.error(f"muscle path has {len(pts)} points, needs at least 2", el)
        wraps = _objects(gp, "PathWrapSet")
    if wraps:
        unsupported.append((el.tag, el.get("name"), f"path wraps over {len(wraps)} wrap object(s); "
                            "the path points alone do not give its length (use the bridge)"))
    m = Muscle(el.get("name"), el.tag,
               max_isometric_force=ctx.float(el, "max_isometric_force"),
               optimal_fiber_length=ctx.float(el, "optimal_fiber_length"),
               tendon_slack_length=ctx.float(el, "tendon_slack_length"),
               pennation_angle=ctx.float(el, "pennation_angle_at_optimal", 0.0),
               max_contraction_velocity=ctx.float(el, "max_contraction_velocity", 10.0),
               path=pts, has_wrapping=bool(wraps), path_function=path_function)
    for attr in ("max_isometric_force", "optimal_fiber_length", "tendon_slack_length",
                 "max_contraction_velocity"):
        if getattr(m, attr) <= 0:
            raise ctx.error(f"{attr} must be positive, got {getattr(m, attr)}", el)
    return m


def _coordinate_force(ctx: Ctx, el: ET.Element, coords) -> CoordinateForce:
    """CoordinateForce of an ``ExpressionBasedCoordinateForce`` element."""
    c = _coord_ref(ctx, el, ("coordinate",), coords)
    text = ctx.text(el, "expression", "0.0")
    try:
        expr = parse_expression(text, EXPRESSION_VARIABLES)
    except ValueError as exc:
        raise ctx.error(f"<expression> {text!r}: {exc}", el) from None
    return CoordinateForce(el.get("name"), el.tag, c, expr)


def _numeric_children(ctx: Ctx, el: ET.Element) -> dict[str, float]:
    out = {}
    for child in el:
        txt = (child.text or "").strip()
        if len(child) or not txt:
            continue
        try:
            out[child.tag] = float(txt)
        except ValueError:
            continue
    return out


def _contact_force(ctx: Ctx, el: ET.Element) -> ContactForce:
    params = _numeric_children(ctx, el)
    params.pop("isDisabled", None)
    geoms = [last_component(ctx.text(el, t)) for t in ("socket_sphere", "socket_half_space",
                                                        "socket_sphere_frame", "socket_half_space_frame")
             if el.find(t) is not None and (el.find(t).text or "").strip()]
    sets = [s for s in el if s.tag.endswith("ContactParametersSet")]
    cps = [p for s in sets for p in (s.find("objects") if s.find("objects") is not None else [])]
    if len(cps) > 1:
        raise ctx.error(f"{len(cps)} contact parameter sets in one force are not supported", el)
    for p in cps:
        geoms += list(ctx.names(p, "geometry"))
        params.update(_numeric_children(ctx, p))
    if not geoms:
        raise ctx.error("contact force without contact geometry", el)
    return ContactForce(el.get("name"), el.tag, tuple(geoms), params)


def _is_force(el: ET.Element) -> bool:
    """Whether a ``<components>`` element is a force (by its OpenSim type name)."""
    return el.tag.endswith(("Muscle", "Force", "Actuator")) or el.tag in CONTACT_FORCES + EXPRESSION_FORCES


def read_forces(ctx: Ctx, m: ET.Element, bodies, coords, unsupported) -> dict:
    muscles, other, cforces, coord_forces = [], [], [], []
    comps = set(map(id, m.find("components") if m.find("components") is not None else []))
    for el in model_forces(m):
        name = el.get("name")
        if id(el) in comps and not _is_force(el):
            unsupported.append((el.tag, name, "model component not read"))
            continue
        disabled = _disabled(ctx, el)
        if el.tag in EXPRESSION_FORCES:
            f = _coordinate_force(ctx, el, coords)
            if disabled:
                unsupported.append((el.tag, name, "disabled in the file, not applied"))
            else:
                coord_forces.append(f)
            continue
        if disabled:
            unsupported.append((el.tag, name, "disabled in the file (still read)"))
        if el.tag.endswith("Muscle"):
            muscles.append(_muscle(ctx, el, bodies, coords, unsupported))
        elif el.tag in CONTACT_FORCES:
            cforces.append(_contact_force(ctx, el))
        else:
            other.append((el.tag, name))
    geoms = tuple(_contact_geometry(ctx, g, bodies) for g in _objects(m, "ContactGeometrySet"))
    known = {g.name for g in geoms}
    for f in cforces:
        missing = [g for g in f.geometry if g not in known]
        if missing:
            raise ctx.error(f"contact geometry {missing} not in the ContactGeometrySet",
                            element=f.type, name=f.name)
    _check_unique_muscles(ctx, muscles)
    return {"muscles": tuple(muscles), "other_forces": tuple(other),
            "contact_geometry": geoms, "contact_forces": tuple(cforces),
            "coordinate_forces": tuple(coord_forces)}


def _check_unique_muscles(ctx: Ctx, muscles) -> None:
    """ModelError naming the (first) repeated muscle name, and all repeated names when several."""
    names = [x.name for x in muscles]
    dup = list(dict.fromkeys(n for n in names if names.count(n) > 1))
    if dup:
        first = next(x for x in muscles if x.name == dup[0])
        also = f"; also repeated: {', '.join(dup[1:])}" if len(dup) > 1 else ""
        raise ctx.error(f"muscle defined {names.count(dup[0])} times in the ForceSet (muscle names must be "
                        f"unique{also})", element=first.type, name=dup[0])


def _contact_geometry(ctx: Ctx, el: ET.Element, bodies) -> ContactGeometry:
    if el.tag not in ("ContactSphere", "ContactHalfSpace", "ContactMesh", "ContactEllipsoid",
                      "ContactCylinder", "ContactTorus", "ContactBrick"):
        raise ctx.error(f"unsupported contact geometry type '{el.tag}'", el)
    body = _body_ref(ctx, el, bodies, ("socket_frame", "body_name", "socket_parent_frame", "body"))
    radius = ctx.float(el, "radius") if el.tag == "ContactSphere" else None
    if radius is not None and radius <= 0:
        raise ctx.error(f"radius must be positive, got {radius}", el)
    return ContactGeometry(el.get("name"), el.tag, body, ctx.floats(el, "location", 3, default=(0, 0, 0)),
                           ctx.floats(el, "orientation", 3, default=(0, 0, 0)), radius)


def read_markers(ctx: Ctx, m: ET.Element, bodies) -> tuple[Marker, ...]:
    return tuple(Marker(el.get("name"), _body_ref(ctx, el, bodies), ctx.floats(el, "location", 3))
                 for el in _objects(m, "MarkerSet"))
