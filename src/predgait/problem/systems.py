"""The :class:`~predgait.problem.system.GaitSystem` of a model description, whatever the model.

:func:`build_system` reads the ``.osim`` file and its extra sets, applies the description's
skeleton operators, adds the contact spheres, builds the muscles (compliant tendon on the
subject's polynomials; rigid tendon on fitted polynomials or the model's FunctionBasedPaths; or
none), the passive torques and the actuators
(docs/model-description.md). The child of predictcpgait and the planar gait10dof18musc are two
descriptions of this one path.
"""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import casadi as ca
import numpy as np

from .. import paths
from ..errors import ConfigError
from ..osim import edit
from ..osim.reader import read_osim
from ..physics.muscle import OPENSIM_CURVES, SPEC_CURVES, MuscleOptions, MuscleParameters
from ..physics.passive import passive_torques
from ..physics.skeleton import Skeleton
from .model_description import ModelDescription
from .musculoskeletal import ContactSphere, GeometryBlock, polynomial_muscle_model, rigid_muscle_model, \
    skeleton_with_contact
from .symmetry import side_of
from .system import GaitSystem, Separation

__all__ = ["build_system", "skeleton_model", "muscle_parameters_of", "model_file", "set_files", "contact_spheres"]

_OPERATORS = {
    "remove_body": lambda m, body: edit.remove_body(m, body),
    "freeze_translation": lambda m, body: edit.freeze_joint_translation(
        m, m.joint_of(body).name, at={c: 0.0 for c in m.joint_of(body).coordinates}),
    "weld": lambda m, body: edit.weld_joint(m, m.joint_of(body).name),
    "merge_welded": lambda m, body: edit.merge_welded_body(m, body),
}


def model_file(desc: ModelDescription, data_root) -> Path:
    """The description's ``.osim`` file (relative to the data root unless absolute)."""
    return _data_path(desc.osim, data_root, "model.osim")


def _data_path(name: str, data_root, where: str) -> Path:
    rel = Path(name).expanduser()
    p = paths.data_file(rel, data_root)
    repos = {"predictcpgait": paths.predictcpgait_root, "opensim-models": paths.opensim_models_root}
    if not p.is_file() and not rel.is_absolute() and rel.parts[0] in repos:   # a root that is the repository
        p = repos[rel.parts[0]](data_root).joinpath(*rel.parts[1:])
    if not p.is_file():
        raise ConfigError(where, f"{p} is not a file (relative paths are relative to the data root)")
    return p


def set_files(desc: ModelDescription, data_root) -> list[Path]:
    """The description's extra set files (relative to the data root unless absolute)."""
    return [_data_path(x, data_root, f"model.extra_sets[{i}]") for i, x in enumerate(desc.extra_sets)]


def skeleton_model(desc: ModelDescription, data_root):
    """The ``.osim`` model after the description's skeleton operators, with its gravity."""
    model = read_osim(model_file(desc, data_root), opensim4_rounding=desc.opensim4_rounding,
                      extra_sets=set_files(desc, data_root))
    for side in desc.skeleton.sides:
        for step in desc.skeleton.per_side:
            op, body = step.on_side(side)
            try:
                model = _OPERATORS[op](model, body)
            except (KeyError, ValueError) as exc:
                raise ConfigError("model.skeleton.per_side", f"{op} {body!r}: {exc}") from None
    if desc.skeleton.gravity is not None:
        model = edit.set_gravity(model, desc.skeleton.gravity)
    return model


def muscle_parameters_of(desc: ModelDescription, model, data_root) -> MuscleParameters:
    """Hill parameters (N, m, m, rad, m/s): the model's own (``"osim"``; vmax =
    max_contraction_velocity·lopt) or an MTParameters file of the subject."""
    src = desc.muscles.parameters
    if src == "none":
        z = np.zeros(0)
        return MuscleParameters((), z, z, z, z, z)
    if src == "osim":
        ms = model.muscles
        lopt = np.array([m.optimal_fiber_length for m in ms])
        params = MuscleParameters(tuple(m.name for m in ms), np.array([m.max_isometric_force for m in ms]), lopt,
                                  np.array([m.tendon_slack_length for m in ms]),
                                  np.array([m.pennation_angle for m in ms]),
                                  np.array([m.max_contraction_velocity for m in ms]) * lopt)
    else:
        from ..data.predictcpgait import load_mt_parameters
        from ..data.subject import SubjectFiles

        path = _data_path(src, data_root, "model.muscles.parameters") if src not in ("generic", "personalized") \
            else SubjectFiles.locate(data_root).mt_parameters(src)
        t = load_mt_parameters(path)
        params = MuscleParameters(t.names, t.FMo, t.lMo, t.lTs, t.alpha0, t.vmax)
    return params.edited(desc.muscles.edits or None)


def _options(desc: ModelDescription) -> MuscleOptions:
    m = desc.muscles
    return MuscleOptions(curves=OPENSIM_CURVES if m.curves == "opensim" else SPEC_CURVES, tendon=m.tendon,
                         ignore_passive_fiber_force=m.ignore_passive_fiber_force,
                         active_force_width_scale=m.active_force_width_scale, fiber_damping=m.fiber_damping,
                         tendon_stiffness=m.tendon_stiffness)


def contact_spheres(desc: ModelDescription, model) -> list[ContactSphere]:
    """The description's contact spheres on ``model`` (its skeleton model): the model's own
    SmoothSphereHalfSpaceForces (``from_model``, moved by ``sphere_shift``), then the declared ones."""
    shared = desc.contact.parameters()
    out = []
    if desc.contact.from_model:
        from ..physics.contact import model_sphere_contacts

        shift = np.asarray(desc.contact.sphere_shift or (0.0, 0.0, 0.0), dtype=float)
        for c in model_sphere_contacts(model, desc.contact.friction_law or "reference"):
            out.append(ContactSphere(c.name, c.body, tuple(float(x) for x in np.asarray(c.centre) + shift),
                                     side_of(c.body) or "c", c.params))
    for i, s in enumerate(desc.contact.spheres):
        if s.body not in model.bodies:
            raise ConfigError(f"model.contact.spheres[{i}].body", f"no body {s.body!r} in the model")
        params = shared if s.radius is None else replace(shared, radius=float(s.radius))
        out.append(ContactSphere(s.name, s.body, tuple(float(x) for x in s.center), s.side or side_of(s.body) or "c",
                                 params))
    return out


def _check_coordinates(desc: ModelDescription, coords) -> None:
    if desc.coordinates is not None and set(coords) != set(desc.coordinates):
        raise ConfigError("model.coordinates", f"the model has coordinates {list(coords)}, the description "
                                               f"declares {list(desc.coordinates)}")
    for where, names in (("actuators", desc.actuators), ("forward_coordinate", [desc.forward_coordinate]),
                         ("residual_coordinates", desc.residual_coordinates or ()),
                         ("muscle_coordinates", desc.muscle_coordinates or ()),
                         ("passive.coordinates", desc.passive.coordinates)):
        bad = [c for c in names if c not in coords]
        if bad:
            raise ConfigError(f"model.{where}", f"unknown coordinates {bad} (model has {list(coords)})")


def _subject_geometry(desc: ModelDescription, params: MuscleParameters, coords, data_root):
    """Compliant-tendon muscles on the subject's polynomial files, one block per side."""
    from ..physics.polynomials import load_reference_polynomials

    blocks, legs = [], {}
    for s in desc.geometry.sides:
        poly = load_reference_polynomials(s, data_root)
        missing = [m for m in poly.muscle_names if m not in params.names]
        if missing:
            raise ConfigError("model.muscles.parameters", f"the parameters lack muscles {missing[:5]} of the "
                                                          f"{s} polynomials")
        idx = tuple(params.names.index(m) for m in poly.muscle_names)
        legs[s] = idx
        blocks.append(GeometryBlock(poly, idx, tuple(coords.index(c) for c in poly.coordinates)))
    covered = sorted(i for v in legs.values() for i in v)
    if covered != list(range(len(params))):
        raise ConfigError("model.muscles.parameters", f"{len(params)} muscles, of which the polynomials cover "
                                                      f"{len(covered)}")
    spanned = tuple(c for c in coords if any(c in b.polynomials.coordinates for b in blocks))
    return polynomial_muscle_model(params, blocks, len(coords), _options(desc)), legs, spanned


def _path_muscles(desc: ModelDescription, params: MuscleParameters, coords, model_path: Path, polys=None):
    """Muscles with the description's tendon on the geometry ``polys`` (the model's paths, or
    fitted polynomials), or on polynomials fitted here to OpenSim's paths (through the bridge,
    cached) when it is None; compliant tendons as one geometry block over all muscles."""
    from ..physics.geometry_sampling import fit_polynomials

    g = desc.geometry
    if polys is None:
        ranges = {k: tuple(np.deg2rad(v)) for k, v in g.ranges_deg.items()} or None
        from ..physics.geometry_envelope import GAIT_ENVELOPE

        polys, _ = fit_polynomials(model_path, samples=g.samples, seed=g.seed, muscles=list(params.names),
                                   ranges=ranges, envelope=GAIT_ENVELOPE if g.envelope else None)
    legs: dict[str, list[int]] = {}
    for i, m in enumerate(params.names):
        s = side_of(m)
        if s:
            legs.setdefault(s, []).append(i)
    met = desc.muscles.metabolics
    met = None if met is None else met.per_muscle(params.names)
    if desc.muscles.tendon == "compliant":
        missing = [m for m in params.names if m not in polys.muscle_names]
        extra = [m for m in polys.muscle_names if m not in params.names]
        if missing or extra:
            raise ConfigError("model.geometry", f"the path geometry lacks the muscles {missing[:5]}" if missing else
                              f"the path geometry holds muscles {extra[:5]} the parameters lack")
        if met is None:
            raise ConfigError("model.muscles.metabolics", "compliant-tendon muscles of a model's own paths need "
                                                          "their Bhargava 2004 constants declared")
        block = GeometryBlock(polys, tuple(params.names.index(m) for m in polys.muscle_names),
                              tuple(coords.index(c) for c in polys.coordinates))
        model = polynomial_muscle_model(params, [block], len(coords), _options(desc), metabolics=met)
    else:
        model = rigid_muscle_model(params, polys, coords, _options(desc), metabolics=met)
    return model, {s: tuple(v) for s, v in legs.items()}, polys


def _passive(desc: ModelDescription, coords, model=None):
    if desc.passive.table == "model":   # the model's ExpressionBasedCoordinateForces, summed per coordinate
        forces = tuple(f for f in model.coordinate_forces if f.coordinate in coords)   # not on welded joints
        pc = tuple(dict.fromkeys(f.coordinate for f in forces))

        def from_model(q, qd):
            out = [ca.SX(0)] * len(pc)
            for f in forces:
                i, j = pc.index(f.coordinate), coords.index(f.coordinate)
                out[i] = out[i] + f.value(q[j], qd[j])
            return ca.vertcat(*out) if out else ca.SX(0, 1)
        return from_model, pc
    pc = tuple(desc.passive.coordinates)
    if desc.passive.table == "none" or not pc:
        return (lambda q, qd: ca.SX(0, 1)), ()
    pidx = [coords.index(c) for c in pc]
    return (lambda q, qd: passive_torques(q[pidx], qd[pidx], pc)), pc


def _passive_cost(desc: ModelDescription, coords, passive, passive_coords, muscle_coords):
    """The torques the passive-torque cost squares (docs/formulation.md, "Cost"): the predictcpgait
    table's own; else the elastic part (at q̇ = 0) of the model's passive torques on the
    muscle-driven coordinates, then the ``passive.cost_only`` torques of the predictcpgait table."""
    extra = dict(desc.passive.cost_only)
    if desc.passive.table == "predictcpgait":   # the reference's term: its table's torques, as they are
        if extra:
            raise ConfigError("model.passive.cost_only", "the predictcpgait table lists its cost-only torques in "
                                                         "passive.coordinates", desc.file)
        return passive, passive_coords
    for c in extra:
        if c not in coords:
            raise ConfigError(f"model.passive.cost_only.{c}", "not a coordinate of the model", desc.file)
        if c in passive_coords:
            raise ConfigError(f"model.passive.cost_only.{c}", "the coordinate has passive torques of the model's own",
                              desc.file)
    own = [c for c in passive_coords if c in muscle_coords]
    if not own and not extra:
        return None, ()
    own_idx = [passive_coords.index(c) for c in own]
    extra_idx = [coords.index(c) for c in extra]

    def cost_torques(q, qd=None):
        parts = []
        if own:
            parts.append(passive(q, ca.SX.zeros(q.shape))[own_idx])
        if extra:
            qe = q[extra_idx]
            parts.append(passive_torques(qe, ca.SX.zeros(qe.shape), tuple(extra), mapping=extra))
        return ca.vertcat(*parts)
    return cost_torques, (*own, *extra)


def ground_coordinates(model) -> tuple[str, ...]:
    """Coordinates of the joints whose parent is ground (the floating base)."""
    return tuple(c for j in model.joints if j.parent == "ground" for c in j.coordinates)


def build_system(desc: ModelDescription, data_root=None, name: str | None = None, polynomials=None) -> GaitSystem:
    """The :class:`GaitSystem` of ``desc`` (module docstring); ``name`` defaults to the description's;
    ``polynomials``: fitted path polynomials to use instead of fitting (fitted geometry only).
    A ConfigError names the description's file."""
    try:
        return _build_system(desc, data_root, name, polynomials)
    except ConfigError as e:
        if e.file is not None or desc.file is None:
            raise
        raise ConfigError(e.field, str(e).split(f"field '{e.field}': ", 1)[-1], desc.file) from None


def _build_system(desc: ModelDescription, data_root, name, polynomials) -> GaitSystem:
    model = skeleton_model(desc, data_root)
    skel = Skeleton(model)
    coords = skel.coordinate_names
    _check_coordinates(desc, coords)
    points = {k: (p.body, p.offset) for k, p in desc.contact.points.items()}
    spheres = contact_spheres(desc, model)
    sk = skeleton_with_contact(skel, spheres, points)
    params = muscle_parameters_of(desc, model, data_root)
    if desc.geometry.source == "none" or not len(params):
        if len(params):
            raise ConfigError("model.geometry.source", f"'none', but the model has {len(params)} muscles: set "
                                                       "muscles.parameters = 'none' for a torque-driven model")
        muscles, legs, polys = None, {}, None
    elif desc.geometry.source == "model_paths":
        from ..physics.function_paths import FunctionPathGeometry

        polys = FunctionPathGeometry(model, params.names)
        muscles, legs, polys = _path_muscles(desc, params, coords, None, polys)
    elif desc.geometry.source == "subject_polynomials":
        if desc.muscles.tendon != "compliant":
            raise ConfigError("model.muscles.tendon", "the subject's polynomials drive compliant-tendon muscles")
        muscles, legs, spanned = _subject_geometry(desc, params, coords, data_root)
        polys = None
        if desc.muscle_coordinates is None:
            desc = desc.with_updates(muscle_coordinates=spanned)
        missing = [c for c in desc.muscle_coordinates if c not in desc.passive.coordinates]
        if missing:
            raise ConfigError("model.passive.coordinates", f"lacks the muscle-driven coordinates {missing}: "
                                                           "compliant-tendon joints balance muscle and passive torques")
    else:
        muscles, legs, polys = _path_muscles(desc, params, coords, model_file(desc, data_root), polynomials)
    if desc.muscles.tendon == "compliant" and params.names and desc.geometry.source in ("model_paths", "fit"):
        covered = {f.coordinate for f in model.coordinate_forces} if desc.passive.table == "model" else \
            set(desc.passive.coordinates) if desc.passive.table == "predictcpgait" else set()
        uncovered = [c for c in (desc.muscle_coordinates or polys.coordinates) if c not in covered]
        if uncovered:
            raise ConfigError("model.passive", f"no passive torques on the muscle-driven coordinates {uncovered}: "
                                               "compliant-tendon joints balance muscle and passive torques")
    passive, passive_coords = _passive(desc, coords, model)
    muscle_coords = tuple(desc.muscle_coordinates or (polys.coordinates if polys is not None else ()))
    cost_passive, cost_coords = _passive_cost(desc, coords, passive, passive_coords, muscle_coords)
    system = GaitSystem(
        name=name or desc.name, coordinates=coords, muscles=tuple(params.names), mass=skel.total_mass(),
        skeleton=sk, muscle_model=muscles, passive_torques=passive, passive_coordinates=passive_coords,
        residual_coordinates=tuple(desc.residual_coordinates or ground_coordinates(model)),
        muscle_coordinates=muscle_coords, passive_cost_torques=cost_passive, passive_cost_coordinates=cost_coords,
        passive_acting=tuple(c for c in passive_coords if c not in muscle_coords) if desc.passive.table == "model"
        else (),
        torque_actuators={c: float(f) for c, f in desc.actuators.items()}, forward_coordinate=desc.forward_coordinate,
        legs=legs, separations=tuple(Separation(s.point_a, s.point_b, s.min_distance, s.max_distance)
                                     for s in desc.separations),
        joint_damping=desc.joint_damping, tendon_stiffness=desc.muscles.tendon_stiffness, tendon=desc.muscles.tendon)
    system.extras = {"skeleton": skel, "model": model, "polynomials": polys, "muscle_parameters": params,
                     "spheres": tuple(spheres), "description": desc,
                     "activation_time_constants": desc.muscles.activation_time_constants}
    return system
