"""Bridge handlers for checking models combined as in OpenSim Moco's examples (server side).

- ``moco_combine_model``: the base .osim plus extra set files, combined with OpenSim's own API the
  way Moco's ``example3DWalking`` does it, written to an .osim file;
- ``force_records``: ``getRecordLabels`` / ``getRecordValues`` of named forces at given states;
- ``multivariate_polynomial_eval``: value and gradient of OpenSim's MultivariatePolynomialFunction;
- ``expression_force_eval``: the generalized force of an ExpressionBasedCoordinateForce.

Units SI (rad, m, N, N·m, s). States: ``coordinates`` names the columns of ``q`` / ``qd`` (S×n,
all model coordinates; values written straight into Q and U, no constraint projection).
"""
from __future__ import annotations

import math

import numpy as np
import opensim as osim

from ._osim import CoordinateMap, as_batch, load_model, vec
from .registry import handler


@handler("moco_combine_model", version="1")
def moco_combine_model(model_path: str, out: str, force_sets=(), contact_geometry_sets=(),
                       function_based_paths=None, sphere_shift=None) -> dict:
    """Combine ``model_path`` with extra sets and write the result to ``out`` (.osim).

    As Moco's 3D walking example: every force of each ``force_sets`` file (ForceSet XML) is
    added with ``Model.addComponent``; every geometry of each ``contact_geometry_sets`` file with
    ``Model.addContactGeometry``, a ContactSphere's ``location`` moved by ``sphere_shift`` (3,)
    [m, its frame] if given; then ``finalizeConnections``; ``function_based_paths`` (a
    Set<FunctionBasedPath> file) is applied with ``ModOpReplacePathsWithFunctionBasedPaths``.
    Returns ``out``, ``forces`` and ``contact_geometry`` (names in the written model).
    """
    model = osim.Model(str(model_path))
    model.initSystem()
    for f in force_sets:
        fs = osim.ForceSet(str(f))
        for i in range(fs.getSize()):
            model.addComponent(fs.get(i).clone())
    for f in contact_geometry_sets:
        gs = osim.ContactGeometrySet(str(f))
        for i in range(gs.getSize()):
            g = gs.get(i).clone()
            if sphere_shift is not None and g.getConcreteClassName() == "ContactSphere":
                loc = g.upd_location()
                for k in range(3):
                    loc.set(k, loc.get(k) + float(sphere_shift[k]))
            model.addContactGeometry(g)
    model.finalizeConnections()
    if function_based_paths is not None:
        proc = osim.ModelProcessor(model)
        proc.append(osim.ModOpReplacePathsWithFunctionBasedPaths(str(function_based_paths)))
        model = proc.process()
    model.initSystem()
    model.printToXML(str(out))
    forces = [f.getName() for f in model.getComponentsList() if osim.Force.safeDownCast(f) is not None]
    geoms = [g.getName() for g in model.getContactGeometrySet()]
    return {"out": str(out), "forces": forces, "contact_geometry": geoms}


def _force(model, name: str):
    for path in (f"/forceset/{name}", f"/{name}"):
        if model.hasComponent(path):
            f = osim.Force.safeDownCast(model.getComponent(path))
            if f is not None:
                return f
    raise ValueError(f"no force '{name}' in the model (looked at /forceset/{name} and /{name})")


@handler("force_records", version="1")
def force_records(model_path: str, coordinates, q, qd, forces) -> dict:
    """Record values of the named ``forces`` for S states.

    All coordinates are unlocked; ``q`` (rad | m) and ``qd`` (rad/s | m/s, OpenSim's speeds U)
    are S×n in the column order of ``coordinates`` (all model coordinates). The state is
    realized to Dynamics. Returns ``labels`` {force: [labels]} and ``values`` {force: S×k}
    (e.g. SmoothSphereHalfSpaceForce: force [N] and torque [N·m] on the sphere's body, then on
    the half-space's body, in ground; ExpressionBasedCoordinateForce: its generalized force),
    and ``magnitude`` {force: S} for ExpressionBasedCoordinateForces (``getForceMagnitude``).
    """
    model, state = load_model(model_path, unlock=True, muscles=False)
    cmap = CoordinateMap(model, state)
    order = cmap.order(coordinates, complete=True)
    Q, QD = as_batch(q, "q", len(order)), as_batch(qd, "qd", len(order))
    elems = {str(n): _force(model, str(n)) for n in forces}
    labels = {n: [f.getRecordLabels().get(i) for i in range(f.getRecordLabels().getSize())]
              for n, f in elems.items()}
    values = {n: np.empty((Q.shape[0], len(labels[n]))) for n in elems}
    mags = {}
    for s in range(Q.shape[0]):
        full_q, full_u = np.empty(len(order)), np.empty(len(order))
        full_q[order], full_u[order] = Q[s], QD[s]
        state.setQ(vec(cmap.to_q(full_q)))
        state.setU(vec(cmap.to_u(full_u)))
        model.realizeDynamics(state)
        for n, f in elems.items():
            rv = f.getRecordValues(state)
            values[n][s] = [rv.get(i) for i in range(rv.size())]
            ebf = osim.ExpressionBasedCoordinateForce.safeDownCast(f)
            if ebf is not None:
                mags.setdefault(n, np.empty(Q.shape[0]))[s] = ebf.getForceMagnitude(state)
    return {"labels": labels, "values": values, "magnitude": mags}


@handler("multivariate_polynomial_eval", version="1")
def multivariate_polynomial_eval(model_path, coefficients, dimension: int, order: int, points) -> dict:
    """``value`` (P,) and ``gradient`` (P, dimension) of OpenSim's MultivariatePolynomialFunction
    at ``points`` (P, dimension)."""
    f = osim.MultivariatePolynomialFunction(vec(np.asarray(coefficients, float)), int(dimension), int(order))
    pts = as_batch(points, "points", int(dimension))
    val = np.empty(pts.shape[0])
    grad = np.empty(pts.shape)
    for k, x in enumerate(pts):
        v = vec(x)
        val[k] = f.calcValue(v)
        for j in range(int(dimension)):
            d = osim.StdVectorInt()
            d.append(j)
            grad[k, j] = f.calcDerivative(d, v)
    return {"value": val, "gradient": grad}


@handler("expression_force_eval", version="1")
def expression_force_eval(model_path, expressions, q, qdot) -> dict:
    """Generalized force (N·m) of an ExpressionBasedCoordinateForce with each of ``expressions``
    on the coordinate of a pin joint, at values ``q`` (P,) [rad] and speeds ``qdot`` (P,) [rad/s]:
    ``force`` (E, P); NaN where OpenSim's value is not finite."""
    q, qdot = np.asarray(q, float).reshape(-1), np.asarray(qdot, float).reshape(-1)
    model = osim.Model()
    body = osim.Body("b", 1.0, osim.Vec3(0.0), osim.Inertia(0.1, 0.1, 0.1))
    model.addBody(body)
    pin = osim.PinJoint("pin", model.getGround(), body)
    model.addJoint(pin)
    coord = pin.upd_coordinates(0)
    coord.setName("c")
    coord.setRangeMin(-100.0)
    coord.setRangeMax(100.0)
    forces = []
    for i, e in enumerate(expressions):
        f = osim.ExpressionBasedCoordinateForce("c", str(e))
        f.setName(f"f{i}")
        model.addForce(f)
        forces.append(f)
    state = model.initSystem()
    out = np.full((len(forces), q.size), np.nan)
    for k in range(q.size):
        coord.setValue(state, float(q[k]), False)
        coord.setSpeedValue(state, float(qdot[k]))
        model.realizeDynamics(state)
        for i, f in enumerate(forces):
            v = f.getForceMagnitude(state)
            out[i, k] = v if math.isfinite(v) else np.nan
    return {"force": out}
