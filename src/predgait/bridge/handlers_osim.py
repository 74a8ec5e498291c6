"""Bridge handlers that let :mod:`predgait.osim` be checked against OpenSim (server side).

- ``osim_function_eval``: value and 1st/2nd derivatives of an OpenSim Function built from
  knots/coefficients, at given points.
- ``osim_model_info``: what OpenSim itself reads from an .osim (bodies, joints, coordinates,
  constraints, muscles, forces, markers, gravity), for comparison with ``read_osim``.
- ``osim_body_transforms``: ground poses (R, p) of every body for given coordinate values,
  set directly in the SimTK state (locked coordinates unlocked, constraints NOT enforced).
"""
from __future__ import annotations

import numpy as np
import opensim as osim

from ._osim import CoordinateMap, as_batch, load_model
from .registry import handler

_SPLINES = {"SimmSpline": osim.SimmSpline, "PiecewiseLinearFunction": osim.PiecewiseLinearFunction}


def _make_function(function_type: str, x=None, y=None, coefficients=None, value=None):
    if function_type in _SPLINES:
        f = _SPLINES[function_type]()
        for a, b in zip(np.asarray(x, float), np.asarray(y, float)):
            f.addPoint(float(a), float(b))
        return f
    if function_type == "PolynomialFunction":
        return osim.PolynomialFunction(osim.Vector.createFromMat(np.asarray(coefficients, float)))
    if function_type == "LinearFunction":
        c = np.asarray(coefficients, float)
        return osim.LinearFunction(float(c[0]), float(c[1]))
    if function_type == "Constant":
        return osim.Constant(float(value))
    raise ValueError(f"osim_function_eval: unsupported function type '{function_type}'")


@handler("osim_function_eval", version="1")
def osim_function_eval(model_path, function_type: str, points, x=None, y=None,
                       coefficients=None, value=None) -> dict:
    """``{"value", "d1", "d2"}`` arrays (len(points)) of OpenSim's ``function_type``."""
    f = _make_function(function_type, x, y, coefficients, value)
    pts = np.asarray(points, float).reshape(-1)
    d1i, d2i = osim.StdVectorInt(), osim.StdVectorInt()
    d1i.append(0)
    d2i.append(0)
    d2i.append(0)
    val, d1, d2 = (np.empty(pts.size) for _ in range(3))
    for k, t in enumerate(pts):
        v = osim.Vector(1, float(t))
        val[k] = f.calcValue(v)
        d1[k] = f.calcDerivative(d1i, v)
        d2[k] = f.calcDerivative(d2i, v)
    return {"value": val, "d1": d1, "d2": d2}


def _v3(v) -> list:
    return [float(v.get(i)) for i in range(3)]


@handler("osim_model_info", version="1")
def osim_model_info(model_path) -> dict:
    """Bodies, joints, coordinates, constraints, muscles, forces, markers as OpenSim reads them."""
    model, state = load_model(model_path)
    bodies = {}
    for b in model.getBodySet():
        I = b.getInertia()
        mom, prod = I.getMoments(), I.getProducts()
        bodies[b.getName()] = {"mass": b.getMass(), "com": _v3(b.getMassCenter()),
                               "inertia": _v3(mom) + _v3(prod)}
    joints = []
    for j in model.getJointSet():
        joints.append({"name": j.getName(), "type": j.getConcreteClassName(),
                       "parent": j.getParentFrame().findBaseFrame().getName(),
                       "child": j.getChildFrame().findBaseFrame().getName(),
                       "coordinates": [j.get_coordinates(i).getName()
                                       for i in range(j.numCoordinates())]})
    coords = []
    for c in model.getCoordinateSet():
        coords.append({"name": c.getName(), "joint": c.getJoint().getName(),
                       "motion_type": int(c.getMotionType()), "default_value": c.getDefaultValue(),
                       "range": [c.getRangeMin(), c.getRangeMax()],
                       "locked": bool(c.getDefaultLocked()), "clamped": bool(c.getDefaultClamped())})
    constraints = [{"name": k.getName(), "type": k.getConcreteClassName(),
                    "enabled": bool(k.isEnforced(state))} for k in model.getConstraintSet()]
    muscles = []
    for m in model.getMuscles():
        muscles.append({"name": m.getName(), "type": m.getConcreteClassName(),
                        "max_isometric_force": m.getMaxIsometricForce(),
                        "optimal_fiber_length": m.getOptimalFiberLength(),
                        "tendon_slack_length": m.getTendonSlackLength(),
                        "pennation_angle": m.getPennationAngleAtOptimalFiberLength(),
                        "max_contraction_velocity": m.getMaxContractionVelocity(),
                        "n_path_points": m.getGeometryPath().getPathPointSet().getSize()})
    forces = [(f.getConcreteClassName(), f.getName()) for f in model.getForceSet()]
    g = model.getGravity()
    return {"bodies": bodies, "joints": joints, "coordinates": coords, "constraints": constraints,
            "muscles": muscles, "forces": forces, "gravity": _v3(g),
            "markers": [mk.getName() for mk in model.getMarkerSet()],
            "total_mass": model.getTotalMass(state)}


@handler("osim_body_transforms", version="1")
def osim_body_transforms(model_path, coordinates, values) -> dict:
    """Ground poses of all bodies: ``R`` (S, nb, 3, 3) ground<-body, ``p`` (S, nb, 3) [m].

    ``coordinates``: names (all model coordinates); ``values``: (S, n) in their units. Values
    are written straight into Q (no constraint projection), so coupler dependents take the
    given values.
    """
    model, state = load_model(model_path, unlock=True, muscles=False)
    cmap = CoordinateMap(model, state)
    order = cmap.order(coordinates, complete=True)
    vals = as_batch(values, "values", len(order))
    names = [b.getName() for b in model.getBodySet()]
    S = vals.shape[0]
    R = np.empty((S, len(names), 3, 3))
    p = np.empty((S, len(names), 3))
    for s in range(S):
        cs = np.empty(len(order))
        cs[order] = vals[s]
        state.setQ(osim.Vector.createFromMat(cmap.to_q(cs)))
        model.realizePosition(state)
        for k, b in enumerate(model.getBodySet()):
            X = b.getTransformInGround(state)
            Rm = X.R()
            R[s, k] = [[Rm.get(i, j) for j in range(3)] for i in range(3)]
            p[s, k] = _v3(X.p())
    return {"bodies": names, "R": R, "p": p}
