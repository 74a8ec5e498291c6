"""Pure model edits: each function returns an edited *copy* of a :class:`Model`.

They serve to derive simplified skeletons (e.g. the reference implementation's external-
function model, docs/formulation.md, "Model") and later "in-silico treatments". Nothing here
imports casadi or opensim; joint functions are evaluated numerically. All lengths in m, angles in rad, masses in
kg, inertias in kg·m², gravity in m/s².

Pose algebra: a pose ``X = (R, p)`` maps child-frame points into the parent frame,
``x_parent = p + R x_child``; ``X_PB = X_PF * X_FM(q) * inverse(X_BM)`` for every joint (see
:mod:`predgait.osim.model`).
"""
from __future__ import annotations

import dataclasses
from typing import Iterable, Mapping

import numpy as np

from ..errors import ModelError
from .model import Body, FrameOffset, Joint, Model, TransformAxis

__all__ = ["weld_joint", "lock_to_weld", "freeze_joint_translation", "remove_body",
           "merge_welded_body", "set_gravity", "coordinate_values",
           "joint_transform", "euler_xyz_from_matrix", "opensim4_rounding", "shift_contact_spheres"]


# ---------------------------------------------------------------------------- pose helpers
def _rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _rot(axis, angle):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def _offset_pose(off: FrameOffset):
    o = off.orientation
    return _rx(o[0]) @ _ry(o[1]) @ _rz(o[2]), np.array(off.translation, float)


def euler_xyz_from_matrix(R: np.ndarray) -> np.ndarray:
    """Body-fixed X-Y-Z Euler angles (a, b, c) [rad] with ``R = Rx(a) Ry(b) Rz(c)``."""
    b = np.arcsin(np.clip(R[0, 2], -1.0, 1.0))
    a = np.arctan2(-R[1, 2], R[2, 2])
    c = np.arctan2(-R[0, 1], R[0, 0])
    return np.array([a, b, c])


def _frame(R, p) -> FrameOffset:
    return FrameOffset(np.asarray(p, float), euler_xyz_from_matrix(R))


def _compose(X1, X2):
    return X1[0] @ X2[0], X1[1] + X1[0] @ X2[1]


def _inverse(X):
    return X[0].T, -X[0].T @ X[1]


def coordinate_values(model: Model, at: Mapping[str, float] | None = None) -> dict[str, float]:
    """Numeric value of every coordinate: ``at`` overrides, else the default value; coupled
    (dependent) coordinates are evaluated from their couplers."""
    vals = {n: float(c.default_value) for n, c in model.coordinates.items()}
    vals.update({k: float(v) for k, v in (at or {}).items()})
    fixed = set(at or ())
    couplers = {c.dependent: c for c in model.couplers}

    def resolve(name, depth=0):
        if name in couplers and name not in fixed and depth < 50:
            c = couplers[name]
            return c.scale_factor * float(c.function(*[resolve(i, depth + 1) for i in c.independent]))
        return vals[name]

    return {n: resolve(n) for n in model.coordinates}


def _axis_value(ta: TransformAxis, vals) -> float:
    return float(ta.value(*[vals[c] for c in ta.coordinates])) if ta.function is not None else 0.0


def joint_transform(joint: Joint, vals: Mapping[str, float]):
    """Numeric mobilizer pose X_FM = (R_FM, p_FM) at coordinate values ``vals``."""
    R = np.eye(3)
    for ta in joint.rotations:
        R = R @ _rot(ta.axis, _axis_value(ta, vals))
    p = sum((ta.axis * _axis_value(ta, vals) for ta in joint.translations), np.zeros(3))
    return R, p


def _inactive_axes():
    names = ("rotation1", "rotation2", "rotation3", "translation1", "translation2", "translation3")
    axes = ((1, 0, 0), (0, 1, 0), (0, 0, 1)) * 2
    return tuple(TransformAxis(n, n[:-1] if n.startswith("rot") else "translation", np.array(a, float),
                               (), None) for n, a in zip(names, axes))


def _replace_joint(model: Model, new: Joint) -> tuple[Joint, ...]:
    return tuple(new if j.name == new.name else j for j in model.joints)


def _joint(model: Model, name: str) -> Joint:
    for j in model.joints:
        if j.name == name:
            return j
    raise ModelError(model.file, "no such joint", element="Joint", name=name)


def _drop_coordinates(model: Model, names: Iterable[str], **changes) -> Model:
    names = set(names)
    coords = {n: c for n, c in model.coordinates.items() if n not in names}
    couplers = tuple(c for c in model.couplers
                     if c.dependent not in names and not (set(c.independent) & names))
    return dataclasses.replace(model, coordinates=coords, couplers=couplers, **changes)


# ---------------------------------------------------------------------------- edits
def weld_joint(model: Model, joint: str, at: Mapping[str, float] | None = None) -> Model:
    """Replace ``joint`` by a WeldJoint frozen at its coordinates' values ``at`` (default: the
    default values; coupled coordinates follow their couplers). The frozen mobilizer pose is
    folded into the parent offset; the joint's coordinates and the couplers touching them are
    removed."""
    j = _joint(model, joint)
    vals = coordinate_values(model, at)
    X_PF = _offset_pose(j.parent_offset)
    X_new = _compose(X_PF, joint_transform(j, vals))
    new = dataclasses.replace(j, type="WeldJoint", parent_offset=_frame(*X_new), coordinates=(),
                              spatial_transform=_inactive_axes())
    return _drop_coordinates(model, j.coordinates, joints=_replace_joint(model, new))


def lock_to_weld(model: Model) -> Model:
    """Weld every joint all of whose (non-coupled) coordinates are locked, at their defaults.
    Joints with a mix of locked and free coordinates are left alone."""
    dep = set(model.dependent_coordinates())
    out = model
    for j in model.joints:
        own = [c for c in j.coordinates if c not in dep]
        if own and all(model.coordinates[c].locked for c in own):
            out = weld_joint(out, j.name)
    return out


def freeze_joint_translation(model: Model, joint: str, at: Mapping[str, float] | None = None) -> Model:
    """Make ``joint``'s translation constant at its value for coordinates ``at`` (others at
    their defaults), folded into the parent offset; the rotations are unchanged. E.g. the knee
    with SimmSpline translations becomes a pin at its translation at ``{knee: 0.0}``."""
    j = _joint(model, joint)
    vals = coordinate_values(model, at)
    _, p_FM = joint_transform(j, vals)
    R_PF, p_PF = _offset_pose(j.parent_offset)
    inactive = {a.name: a for a in _inactive_axes()}
    axes = tuple(inactive[a.name] if a.kind == "translation" else a for a in j.spatial_transform)
    used = {c for a in axes for c in a.coordinates}
    new = dataclasses.replace(
        j, parent_offset=FrameOffset(p_PF + R_PF @ p_FM, j.parent_offset.orientation),
        spatial_transform=axes, coordinates=tuple(c for c in j.coordinates if c in used))
    dropped = [c for c in j.coordinates if c not in used]
    return _drop_coordinates(model, dropped, joints=_replace_joint(model, new))


def _subtree(model: Model, body: str) -> list[str]:
    out, todo = [], [body]
    while todo:
        b = todo.pop()
        out.append(b)
        todo += [j.child for j in model.joints if j.parent == b]
    return out


def remove_body(model: Model, body: str) -> Model:
    """Drop ``body`` and its subtree, their joints and coordinates, the couplers touching those
    coordinates, and the muscles, markers and contact geometry attached to them."""
    if body not in model.bodies or body == "ground":
        raise ModelError(model.file, "no such (non-ground) body", element="Body", name=body)
    gone = set(_subtree(model, body))
    joints = tuple(j for j in model.joints if j.child not in gone)
    coords = [c for j in model.joints if j.child in gone for c in j.coordinates]
    return _drop_coordinates(
        model, coords, joints=joints,
        bodies={n: b for n, b in model.bodies.items() if n not in gone},
        muscles=tuple(m for m in model.muscles if not any(p.body in gone for p in m.path)),
        markers=tuple(m for m in model.markers if m.body not in gone),
        contact_geometry=tuple(g for g in model.contact_geometry if g.body not in gone))


def merge_welded_body(model: Model, body: str) -> Model:
    """Fold ``body``, attached to its parent by a joint without coordinates, into the parent:
    mass, COM and inertia combine (parallel-axis theorem), child joints, markers, path points and
    contact geometry are re-expressed in the parent frame."""
    j = model.joint_of(body)
    if j.coordinates:
        raise ModelError(model.file, "joint has coordinates; weld it first", element="Joint", name=j.name)
    X_PB = _compose(_compose(_offset_pose(j.parent_offset), joint_transform(j, {})),
                    _inverse(_offset_pose(j.child_offset)))
    R, p = X_PB
    P, B = model.bodies[j.parent], model.bodies[body]
    m = P.mass + B.mass
    cB = p + R @ B.com
    com = (P.mass * P.com + B.mass * cB) / m if m > 0 else P.com
    I = np.zeros((3, 3))
    for mass, c, Ic in ((P.mass, P.com, P.inertia_matrix()), (B.mass, cB, R @ B.inertia_matrix() @ R.T)):
        d = c - com
        I += Ic + mass * (d @ d * np.eye(3) - np.outer(d, d))
    bodies = {n: b for n, b in model.bodies.items() if n != body}
    bodies[P.name] = Body(P.name, m, com, [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]])
    joints = []
    for k in model.joints:
        if k.name == j.name:
            continue
        if k.parent == body:
            k = dataclasses.replace(k, parent=P.name,
                                    parent_offset=_frame(*_compose(X_PB, _offset_pose(k.parent_offset))))
        joints.append(k)

    def moved(obj, attr="location"):
        if obj.body != body:
            return obj
        return dataclasses.replace(obj, body=P.name, **{attr: p + R @ getattr(obj, attr)})

    muscles = tuple(dataclasses.replace(mu, path=tuple(moved(pt) for pt in mu.path)) for mu in model.muscles)
    geoms = tuple(g if g.body != body else dataclasses.replace(
        g, body=P.name, location=p + R @ g.location,
        orientation=euler_xyz_from_matrix(R @ _offset_pose(FrameOffset(g.location, g.orientation))[0]))
        for g in model.contact_geometry)
    return dataclasses.replace(model, bodies=bodies, joints=tuple(joints), muscles=muscles,
                               markers=tuple(moved(mk) for mk in model.markers), contact_geometry=geoms)


def _round_sig(v, digits=6):
    return np.array([float(f"{x:.{digits}g}") for x in np.asarray(v, float)])


def opensim4_rounding(model: Model) -> Model:
    """The model as OpenSim 4 holds it after loading a pre-4.0 file.

    OpenSim 4 converts an OpenSim 3 file (XML Version < 30505) through text with 6
    significant digits: the joints' ``location(_in_parent)`` / ``orientation(_in_parent)``
    become offset frames and the six ``inertia_xx..yz`` become one ``inertia`` property. So
    e.g. subject1_MRI's ankle ``location_in_parent`` y = -0.386028856205262 becomes -0.386029 m,
    the knee child orientations move by up to 3e-7 rad and HeadArmsTrunk's Ixx
    0.215542616846467 becomes 0.215543 kg·m² (verified against OpenSim 4.6 with the bridge's
    ``joint_frames`` and ``osim_model_info``; masses and COMs are kept as written). Compare with
    OpenSim on this model; the reference external function (docs/formulation.md, "Model") uses the
    full-precision file values. Files of Version >= 30505 are returned unchanged.
    """
    if model.version >= 30505:
        return model

    def frame(off):
        return FrameOffset(_round_sig(off.translation), _round_sig(off.orientation))

    joints = tuple(dataclasses.replace(j, parent_offset=frame(j.parent_offset), child_offset=frame(j.child_offset))
                   for j in model.joints)
    bodies = {n: dataclasses.replace(b, inertia=_round_sig(b.inertia)) for n, b in model.bodies.items()}
    return dataclasses.replace(model, joints=joints, bodies=bodies)


def shift_contact_spheres(model: Model, delta, names: Iterable[str] | None = None) -> Model:
    """Move every ContactSphere (or those in ``names``) by ``delta`` (3,) [m] in its body frame.

    Moco's 3D walking example raises its foot spheres with ``delta = (0, 0.02, 0)`` after adding
    ``subject_walk_scaled_ContactGeometrySet.xml``. Unknown ``names`` raise ModelError.
    """
    d = np.asarray(delta, dtype=float).reshape(3)
    wanted = None if names is None else set(names)
    spheres = {g.name for g in model.contact_geometry if g.type == "ContactSphere"}
    if wanted is not None and wanted - spheres:
        raise ModelError(model.file, f"no ContactSphere named {sorted(wanted - spheres)}", element="ContactSphere")
    geoms = tuple(dataclasses.replace(g, location=g.location + d)
                  if g.type == "ContactSphere" and (wanted is None or g.name in wanted) else g
                  for g in model.contact_geometry)
    return dataclasses.replace(model, contact_geometry=geoms)


def set_gravity(model: Model, g) -> Model:
    """Gravity ``g``: a magnitude [m/s²] (gravity ``(0, -g, 0)``) or a (3,) vector."""
    vec = np.array([0.0, -float(g), 0.0]) if np.ndim(g) == 0 else np.asarray(g, float).reshape(3)
    return dataclasses.replace(model, gravity=vec)


