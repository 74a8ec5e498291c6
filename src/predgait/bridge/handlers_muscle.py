"""Bridge handlers: OpenSim reference values for the muscle, metabolic and contact physics.

Each handler builds a tiny model programmatically (no model file): a body on a slider joint
pulled by one ``DeGrooteFregly2016Muscle`` running from the ground origin to the body origin
(so the musculotendon length is the slider coordinate, m, and its speed the lengthening
speed, m/s), or a free body carrying a ``ContactSphere`` above a ground ``ContactHalfSpace``
with a ``SmoothSphereHalfSpaceForce``. Gravity is zero. Outputs are numpy arrays in SI units.
"""
from __future__ import annotations

import math

import numpy as np
import opensim as osim

from .registry import handler

_MUSCLE_PROPS = ("max_isometric_force", "optimal_fiber_length", "tendon_slack_length",
                 "pennation_angle_at_optimal", "max_contraction_velocity", "tendon_strain_at_one_norm_force",
                 "fiber_damping", "active_force_width_scale", "ignore_tendon_compliance",
                 "ignore_activation_dynamics", "ignore_passive_fiber_force",
                 "passive_fiber_strain_at_one_norm_force")


def _vec3(v) -> np.ndarray:
    return np.array([v.get(i) for i in range(3)], dtype=float)


def _one_muscle_model(muscle: dict, body_mass: float = 1.0, metabolics: dict | None = None):
    """(model, state, muscle, coordinate, metabolics-or-None) for property dict ``muscle``."""
    model = osim.Model()
    model.setGravity(osim.Vec3(0, 0, 0))
    body = osim.Body("body", float(body_mass), osim.Vec3(0), osim.Inertia(1, 1, 1))
    joint = osim.SliderJoint("slider", model.getGround(), body)
    model.addBody(body)
    model.addJoint(joint)
    mus = osim.DeGrooteFregly2016Muscle()
    mus.setName("muscle")
    for key, val in muscle.items():
        if key not in _MUSCLE_PROPS:
            raise KeyError(f"unknown DeGrooteFregly2016Muscle property '{key}' (known: {_MUSCLE_PROPS})")
        getattr(mus, f"set_{key}")(type(getattr(mus, f"get_{key}")())(val))
    mus.addNewPathPoint("origin", model.getGround(), osim.Vec3(0))
    mus.addNewPathPoint("insertion", body, osim.Vec3(0))
    model.addForce(mus)
    met = None
    if metabolics is not None:
        met = osim.Bhargava2004SmoothedMuscleMetabolics()
        met.setName("metabolics")
        for key, val in metabolics.get("properties", {}).items():
            getattr(met, f"set_{key}")(val)
        mass = metabolics.get("muscle_mass")
        met.addMuscle("muscle", mus, float(metabolics["ratio_slow_twitch_fibers"]),
                      float(metabolics["specific_tension"]), math.nan if mass is None else float(mass))
        model.addComponent(met)
    state = model.initSystem()
    mus = osim.DeGrooteFregly2016Muscle.safeDownCast(model.getForceSet().get("muscle"))
    coord = model.getCoordinateSet().get(0)
    if met is not None:
        met = osim.Bhargava2004SmoothedMuscleMetabolics.safeDownCast(model.getComponent("metabolics"))
    return model, state, mus, coord, met


@handler("degroote_curves", version="1")
def degroote_curves(model_path, muscle: dict, fl_lengths, fv_velocities, tendon_lengths, tendon_forces) -> dict:
    """``DeGrooteFregly2016Muscle`` calc* curve values on grids (all dimensionless).

    Returns ``fl`` (calcActiveForceLengthMultiplier), ``fl_deriv``, ``fpe``
    (calcPassiveForceMultiplier) at ``fl_lengths``; ``fv`` (calcForceVelocityMultiplier) at
    ``fv_velocities``; ``ft`` (calcTendonForceMultiplier) at ``tendon_lengths``; ``lt_inv``
    (calcTendonForceLengthInverseCurve) at ``tendon_forces``.
    """
    model, _, mus, _, _ = _one_muscle_model(muscle)  # keep the model alive: it owns mus
    f = lambda fn, xs: np.array([fn(float(x)) for x in np.asarray(xs, float)])  # noqa: E731
    res = {"fl": f(mus.calcActiveForceLengthMultiplier, fl_lengths),
           "fl_deriv": f(mus.calcActiveForceLengthMultiplierDerivative, fl_lengths),
           "fpe": f(mus.calcPassiveForceMultiplier, fl_lengths),
           "fv": f(mus.calcForceVelocityMultiplier, fv_velocities),
           "ft": f(mus.calcTendonForceMultiplier, tendon_lengths),
           "lt_inv": f(mus.calcTendonForceLengthInverseCurve, tendon_forces)}
    del model
    return res


@handler("degroote_equilibrium", version="1")
def degroote_equilibrium(model_path, muscle: dict, activation, lmt, residual_inputs=None) -> dict:
    """Static equilibrium by ``computeInitialFiberEquilibrium`` at zero speed, and residuals.

    ``activation``, ``lmt`` (m): arrays of S states (activation via ignore_activation_dynamics
    is not assumed; the activation state is set). Returns ``norm_tendon_force``, ``fiber_length``
    (m), ``norm_fiber_length``, ``tendon_force`` (N), each (S,). If ``residual_inputs`` (R x 5:
    lMT m, vMT m/s, a, F̃T, dF̃T 1/s) is given, also ``residual`` (R,) =
    ``calcEquilibriumResidual`` (in OpenSim 4.6 normalized by FMo: F̃T minus the normalized fiber
    force along the tendon, dimensionless).
    """
    model, state, mus, coord, _ = _one_muscle_model(muscle)
    out = {k: [] for k in ("norm_tendon_force", "fiber_length", "norm_fiber_length", "tendon_force")}
    for a, l in zip(np.asarray(activation, float), np.asarray(lmt, float)):
        coord.setValue(state, float(l))
        coord.setSpeedValue(state, 0.0)
        mus.setActivation(state, float(a))
        mus.computeInitialFiberEquilibrium(state)
        model.realizeDynamics(state)
        out["norm_tendon_force"].append(mus.getNormalizedTendonForce(state))
        out["fiber_length"].append(mus.getFiberLength(state))
        out["norm_fiber_length"].append(mus.getNormalizedFiberLength(state))
        out["tendon_force"].append(mus.getTendonForce(state))
    res = {k: np.array(v) for k, v in out.items()}
    if residual_inputs is not None:
        res["residual"] = np.array([mus.calcEquilibriumResidual(*map(float, row))
                                    for row in np.asarray(residual_inputs, float)])
    return res


@handler("bhargava_metabolics", version="1")
def bhargava_metabolics(model_path, muscle: dict, metabolics: dict, activation, lmt, vmt,
                        body_mass: float = 1.0) -> dict:
    """``Bhargava2004SmoothedMuscleMetabolics`` of one rigid-tendon muscle at S states.

    ``muscle`` should set ``ignore_tendon_compliance`` and ``ignore_activation_dynamics`` true,
    so the excitation equals the activation (as in the reference;
    docs/formulation.md, "Model constants"). ``metabolics``: dict with
    ``ratio_slow_twitch_fibers``, ``specific_tension`` (Pa), optional ``muscle_mass`` (kg) and
    ``properties`` (set_<name> values). Returns per state the OpenSim inputs (``activation``,
    ``excitation``, ``norm_fiber_length``, ``fiber_velocity`` m/s, ``active_fiber_force``,
    ``passive_elastic_force``, ``passive_damping_force`` N, ``active_fl``) and rates (W):
    ``activation_rate``, ``maintenance_rate``, ``shortening_rate``, ``work_rate``,
    ``muscle_rate``, ``total_rate`` (with basal); plus ``muscle_mass`` (kg), ``system_mass`` (kg).
    """
    model, state, mus, coord, met = _one_muscle_model(muscle, body_mass, metabolics)
    keys = ("activation", "excitation", "norm_fiber_length", "fiber_velocity", "active_fiber_force",
            "passive_elastic_force", "passive_damping_force", "active_fl", "activation_rate",
            "maintenance_rate", "shortening_rate", "work_rate", "muscle_rate", "total_rate")
    out = {k: [] for k in keys}
    path = mus.getAbsolutePathString()
    for a, l, v in zip(*(np.asarray(x, float) for x in (activation, lmt, vmt))):
        coord.setValue(state, float(l))
        coord.setSpeedValue(state, float(v))
        mus.setActivation(state, float(a))
        model.realizeDynamics(state)
        vals = (mus.getActivation(state), mus.getControl(state), mus.getNormalizedFiberLength(state),
                mus.getFiberVelocity(state), mus.getActiveFiberForce(state),
                mus.getPassiveFiberElasticForce(state), mus.getPassiveFiberDampingForce(state),
                mus.getActiveForceLengthMultiplier(state), met.getTotalActivationRate(state),
                met.getTotalMaintenanceRate(state), met.getTotalShorteningRate(state),
                met.getTotalMechanicalWorkRate(state), met.getMuscleMetabolicRate(state, path),
                met.getTotalMetabolicRate(state))
        for k, x in zip(keys, vals):
            out[k].append(x)
    res = {k: np.array(v, dtype=float) for k, v in out.items()}
    res["muscle_mass"] = float(met.get_muscle_parameters(0).getMuscleMass())
    res["system_mass"] = float(model.getTotalMass(state))
    return res


@handler("smooth_sphere_contact", version="2")
def smooth_sphere_contact(model_path, contact: dict, radius: float, sphere_location, q, u,
                          centre_height=None) -> dict:
    """``SmoothSphereHalfSpaceForce`` on a free body; ground half-space with normal +y, offset 0.

    ``contact``: property values (stiffness, dissipation, static_friction, dynamic_friction,
    viscous_friction, transition_velocity, constant_contact_force, hertz_smoothing,
    hunt_crossley_smoothing). ``sphere_location`` (3,, m in the body). ``q``, ``u``: S x 6 free
    joint coordinates / speeds (rotations X, Y, Z in rad, then translations in m). If
    ``centre_height`` (S,) is given, the y translation is adjusted so the sphere centre is at that
    height (m) above the plane. Returns per state ``centre`` (sphere centre in ground), ``origin``
    (body origin), ``omega`` (rad/s) and ``velocity`` (m/s of the origin) in ground, and the
    ``force`` (N) and ``torque`` (N·m, about the body origin) applied to the body, in ground.
    """
    model = osim.Model()
    model.setGravity(osim.Vec3(0, 0, 0))
    body = osim.Body("body", 1.0, osim.Vec3(0), osim.Inertia(0.1, 0.1, 0.1))
    joint = osim.FreeJoint("free", model.getGround(), body)
    model.addBody(body)
    model.addJoint(joint)
    loc = osim.Vec3(*map(float, sphere_location))
    sphere = osim.ContactSphere(float(radius), loc, body, "sphere")
    floor = osim.ContactHalfSpace(osim.Vec3(0), osim.Vec3(0, 0, -math.pi / 2), model.getGround(), "floor")
    model.addContactGeometry(sphere)
    model.addContactGeometry(floor)
    force = osim.SmoothSphereHalfSpaceForce("contact", sphere, floor)
    for key, val in contact.items():
        getattr(force, f"set_{key}")(float(val))
    model.addForce(force)
    state = model.initSystem()
    force = osim.SmoothSphereHalfSpaceForce.safeDownCast(model.getForceSet().get("contact"))
    body = model.getBodySet().get("body")
    coords = model.getCoordinateSet()
    out = {k: [] for k in ("centre", "origin", "omega", "velocity", "force", "torque")}
    heights = [None] * len(q) if centre_height is None else list(np.asarray(centre_height, float))
    for qi, ui, h in zip(np.asarray(q, float), np.asarray(u, float), heights):
        for i in range(6):
            coords.get(i).setValue(state, float(qi[i]), False)
            coords.get(i).setSpeedValue(state, float(ui[i]))
        if h is not None:
            model.realizePosition(state)
            y = body.findStationLocationInGround(state, loc).get(1)
            coords.get(4).setValue(state, float(qi[4]) + h - y, False)
        model.realizeDynamics(state)
        vel = body.getVelocityInGround(state)
        sf = force.getSphereForce(state)
        out["centre"].append(_vec3(body.findStationLocationInGround(state, loc)))
        out["origin"].append(_vec3(body.getPositionInGround(state)))
        out["omega"].append(_vec3(vel.get(0)))
        out["velocity"].append(_vec3(vel.get(1)))
        out["torque"].append(_vec3(sf.get(0)))
        out["force"].append(_vec3(sf.get(1)))
    return {k: np.array(v) for k, v in out.items()}
