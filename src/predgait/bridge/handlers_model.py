"""Bridge handlers on a model's structure and multibody dynamics.

Units: SI throughout -- angles rad, lengths m, masses kg, forces N, torques N·m, generalized
speeds rad/s or m/s, accelerations rad/s² or m/s². Arrays of states have a leading sample
dimension S; coordinate columns follow the ``coordinates`` names the caller passes.
"""
from __future__ import annotations

import numpy as np
import opensim as osim

from ._osim import MOTION_TYPES, CoordinateMap, as_batch, load_model, vec
from .registry import handler


def _couplers(model) -> list[dict]:
    out = []
    cons = model.getConstraintSet()
    for i in range(cons.getSize()):
        cc = osim.CoordinateCouplerConstraint.safeDownCast(cons.get(i))
        if cc is None:
            continue
        ind = cc.getIndependentCoordinateNames()
        out.append({"name": cc.getName(), "dependent": cc.getDependentCoordinateName(),
                    "independent": [ind.get(k) for k in range(ind.getSize())],
                    "scale_factor": float(cc.getPropertyByName("scale_factor").toString()),
                    "function": cc.getFunction().getConcreteClassName(),
                    "enabled": bool(cc.get_isEnforced())})
    return out


def _muscle_param(m, getter: str) -> float:
    try:
        return float(getattr(m, getter)())
    except AttributeError:
        return float("nan")


@handler("model_info", version="1")
def model_info(model_path: str) -> dict:
    """Structure of the model.

    Returns keys (n coordinates in CoordinateSet order, B bodies, M muscles):

    - ``coordinates`` list[str] n; ``motion_type`` list[str] ('rotational' | 'translational' |
      'coupled'); ``range`` n×2 (rad or m); ``locked`` n bool (default_locked);
      ``clamped`` n bool; ``default_value`` n; ``joint`` list[str] n;
      ``dependent`` n bool (dependent coordinate of an enabled CoordinateCouplerConstraint);
    - ``mobilized_body_index`` n int, ``mobilizer_q_index`` n int (q within its mobilizer),
      ``q_index`` n int, ``u_index`` n int (positions in the SimTK state's Q and U, i.e. the
      order of InverseDynamicsSolver output and of the mass matrix);
    - ``couplers`` list of {name, dependent, independent (list), scale_factor, function, enabled};
    - ``bodies`` list[str] B; ``body_mass`` B (kg); ``body_com`` B×3 (m, body frame);
      ``body_inertia`` B×6 (kg·m², xx yy zz xy xz yz about COM); ``total_mass`` (kg);
    - ``muscles`` list[str] M; ``muscle_type`` list[str]; ``FMo`` M (N); ``lMo`` M (m);
      ``lTs`` M (m); ``pennation`` M (rad, at optimal fiber length); ``vmax`` M (lMo/s);
      ``muscle_applies_force`` M bool;
    - ``forces`` list[str], ``force_type`` list[str] (whole ForceSet);
      ``constraints`` list[str], ``constraint_type`` list[str];
    - ``gravity`` 3 (m/s²); ``nq``, ``nu`` int; ``name`` str.
    """
    model, state = load_model(model_path)
    cmap = CoordinateMap(model, state)
    couplers = _couplers(model)
    dep = {c["dependent"] for c in couplers if c["enabled"]}
    cs = cmap.coords
    bs = model.getBodySet()
    bodies = [bs.get(i) for i in range(bs.getSize())]
    ms = model.getMuscles()
    muscles = [ms.get(i) for i in range(ms.getSize())]
    fs = model.getForceSet()
    cons = model.getConstraintSet()
    g = model.getGravity()

    def inertia(b):
        m = b.getInertia().getMoments(), b.getInertia().getProducts()
        return [m[0].get(k) for k in range(3)] + [m[1].get(k) for k in range(3)]

    return {
        "name": model.getName(),
        "coordinates": cmap.names,
        "motion_type": [MOTION_TYPES.get(int(c.getMotionType()), str(c.getMotionType())) for c in cs],
        "range": np.array([[c.getRangeMin(), c.getRangeMax()] for c in cs]),
        "locked": np.array([bool(c.getDefaultLocked()) for c in cs]),
        "clamped": np.array([bool(c.getDefaultClamped()) for c in cs]),
        "default_value": np.array([c.getDefaultValue() for c in cs]),
        "joint": [c.getJoint().getName() for c in cs],
        "dependent": np.array([n in dep for n in cmap.names]),
        "mobilized_body_index": np.array([int(c.getBodyIndex()) for c in cs]),
        "mobilizer_q_index": np.array([int(c.getMobilizerQIndex()) for c in cs]),
        "q_index": cmap.q_index.copy(),
        "u_index": cmap.u_index.copy(),
        "couplers": couplers,
        "bodies": [b.getName() for b in bodies],
        "body_mass": np.array([b.getMass() for b in bodies]),
        "body_com": np.array([[b.getMassCenter().get(k) for k in range(3)] for b in bodies]).reshape(-1, 3),
        "body_inertia": np.array([inertia(b) for b in bodies]).reshape(-1, 6),
        "total_mass": float(model.getTotalMass(state)),
        "muscles": [m.getName() for m in muscles],
        "muscle_type": [m.getConcreteClassName() for m in muscles],
        "FMo": np.array([m.getMaxIsometricForce() for m in muscles]),
        "lMo": np.array([m.getOptimalFiberLength() for m in muscles]),
        "lTs": np.array([m.getTendonSlackLength() for m in muscles]),
        "pennation": np.array([m.getPennationAngleAtOptimalFiberLength() for m in muscles]),
        "vmax": np.array([m.getMaxContractionVelocity() for m in muscles]),
        "muscle_applies_force": np.array([bool(m.get_appliesForce()) for m in muscles]),
        "forces": [fs.get(i).getName() for i in range(fs.getSize())],
        "force_type": [fs.get(i).getConcreteClassName() for i in range(fs.getSize())],
        "constraints": [cons.get(i).getName() for i in range(cons.getSize())],
        "constraint_type": [cons.get(i).getConcreteClassName() for i in range(cons.getSize())],
        "gravity": np.array([g.get(k) for k in range(3)]),
        "nq": int(state.getNQ()),
        "nu": int(state.getNU()),
    }


def _full_states(cmap: CoordinateMap, coordinates, *arrays):
    """Caller-order S×n arrays → CoordinateSet-order S×n arrays (all coordinates required)."""
    order = cmap.order(coordinates, complete=True)
    out = []
    for name, a in arrays:
        a = as_batch(a, name, len(order))
        full = np.empty_like(a)
        full[:, order] = a
        out.append(full)
    if len({a.shape[0] for a in out}) > 1:
        raise ValueError(f"sample counts differ: {[(n, a.shape) for (n, _), a in zip(arrays, out)]}")
    return order, out


@handler("inverse_dynamics", version="1")
def inverse_dynamics(model_path: str, coordinates, q, qd, qdd, include_muscles: bool = False,
                     mass_matrix: bool = False) -> dict:
    """Generalized forces τ = M(q)·q̈ + c(q, q̇) − g(q) − (applied forces) of S states.

    ``coordinates``: all n coordinate names of the model, in the column order of ``q`` (rad or
    m), ``qd`` (rad/s or m/s) and ``qdd`` (rad/s² or m/s²), each S×n. All coordinates are
    unlocked; values go straight into the state's Q/U (no constraint enforcement: the
    caller supplies consistent dependent coordinates); constraints are ignored by
    ``InverseDynamicsSolver`` (no Lagrange multipliers). Muscles apply no force unless
    ``include_muscles`` (then at their default activation and fiber states).

    Returns ``tau`` S×n (N·m or N) and, if ``mass_matrix``, ``M`` S×n×n (kg·m², kg·m or kg),
    both in the caller's coordinate order; ``coordinates`` echoed.
    """
    model, state = load_model(model_path, unlock=True, muscles=include_muscles)
    cmap = CoordinateMap(model, state)
    order, (Q, QD, QDD) = _full_states(cmap, coordinates, ("q", q), ("qd", qd), ("qdd", qdd))
    solver = osim.InverseDynamicsSolver(model)
    matter = model.getMatterSubsystem()
    S, n = Q.shape
    tau = np.empty((S, n))
    M = np.empty((S, n, n)) if mass_matrix else None
    Mmat = osim.Matrix()
    for s in range(S):
        state.setQ(vec(cmap.to_q(Q[s])))
        state.setU(vec(cmap.to_u(QD[s])))
        model.realizeDynamics(state)
        t_u = solver.solve(state, vec(cmap.to_u(QDD[s]))).to_numpy()
        tau[s] = t_u[cmap.u_index][order]
        if mass_matrix:
            matter.calcM(state, Mmat)
            m_u = Mmat.to_numpy()
            ui = cmap.u_index[order]
            M[s] = m_u[np.ix_(ui, ui)]
    out = {"tau": tau, "coordinates": [str(c) for c in coordinates]}
    if mass_matrix:
        out["M"] = M
    return out


def _frame(model, body: str):
    if body == "ground":
        return model.getGround()
    if body.startswith("/"):
        return osim.PhysicalFrame.safeDownCast(model.getComponent(body))
    return model.getBodySet().get(body)


@handler("point_kinematics", version="1")
def point_kinematics(model_path: str, coordinates, q, body: str, points, qd=None) -> dict:
    """Ground positions (and velocities) of points fixed in ``body`` for S states.

    ``coordinates``/``q`` (S×n, all coordinates, rad or m) as in :func:`inverse_dynamics`;
    ``qd`` S×n optional (rad/s or m/s); ``body``: body name, 'ground', or a frame path;
    ``points``: P×3 (m) in the body frame.

    Returns ``position`` S×P×3 (m, ground frame) and, if ``qd`` is given, ``velocity`` S×P×3
    (m/s, ground frame, expressed in ground).
    """
    model, state = load_model(model_path, unlock=True)
    cmap = CoordinateMap(model, state)
    arrays = [("q", q)] + ([("qd", qd)] if qd is not None else [])
    _, full = _full_states(cmap, coordinates, *arrays)
    Q = full[0]
    QD = full[1] if qd is not None else None
    frame = _frame(model, str(body))
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    stations = [osim.Vec3(*p) for p in pts]
    S, P = Q.shape[0], len(stations)
    pos = np.empty((S, P, 3))
    vel = np.empty((S, P, 3)) if QD is not None else None
    for s in range(S):
        state.setQ(vec(cmap.to_q(Q[s])))
        state.setU(vec(cmap.to_u(QD[s] if QD is not None else np.zeros(len(cmap.names)))))
        model.realizeVelocity(state) if QD is not None else model.realizePosition(state)
        for p, st in enumerate(stations):
            r = frame.findStationLocationInGround(state, st)
            pos[s, p] = [r.get(0), r.get(1), r.get(2)]
            if vel is not None:
                v = frame.findStationVelocityInGround(state, st)
                vel[s, p] = [v.get(0), v.get(1), v.get(2)]
    out = {"position": pos}
    if vel is not None:
        out["velocity"] = vel
    return out


@handler("coupled_coordinates", version="1")
def coupled_coordinates(model_path: str, coordinates, q_independent) -> dict:
    """Fill dependent coordinates by letting OpenSim satisfy the constraints (``Model.assemble``).

    ``coordinates``: k names (any non-dependent coordinates; others stay at their default
    values); ``q_independent``: S×k (rad or m). All coordinates are unlocked, the given values
    written into Q, then ``model.assemble(state)`` solves the CoordinateCouplerConstraints
    (AssemblySolver, coordinates kept at their current values as goals).

    Returns ``coordinates_all`` (n names, CoordinateSet order), ``q`` S×n after assembly,
    ``dependent`` (names of coupler dependents), ``q_dependent`` S×d,
    ``q_function`` S×d = scale_factor·f(independents) evaluated directly with each coupler's
    OpenSim Function at the *assembled* independents, and ``q_err`` S (max |constraint
    position error| after assembly).
    """
    model, state = load_model(model_path, unlock=True)
    cmap = CoordinateMap(model, state)
    order = cmap.order(coordinates, complete=False)
    Qi = as_batch(q_independent, "q_independent", len(order))
    couplers = [c for c in _couplers(model) if c["enabled"]]
    dep_idx = cmap.order([c["dependent"] for c in couplers], complete=False)
    if set(order.tolist()) & set(dep_idx.tolist()):
        raise ValueError("q_independent must not contain dependent coordinates "
                         f"{[cmap.names[i] for i in set(order) & set(dep_idx)]}")
    funcs = []
    cons = model.getConstraintSet()
    for c in couplers:
        cc = osim.CoordinateCouplerConstraint.safeDownCast(cons.get(c["name"]))
        funcs.append((cc.getFunction(), cmap.order(c["independent"], complete=False), c["scale_factor"]))
    default = np.array([cmap.coords[i].getDefaultValue() for i in range(len(cmap.names))])
    S = Qi.shape[0]
    Q = np.empty((S, len(cmap.names)))
    Qf = np.empty((S, len(couplers)))
    qerr = np.empty(S)
    for s in range(S):
        full = default.copy()
        full[order] = Qi[s]
        state.setQ(vec(cmap.to_q(full)))
        state.setU(vec(np.zeros(cmap.nu)))
        model.assemble(state)
        model.realizePosition(state)
        qs = state.getQ().to_numpy()
        Q[s] = qs[cmap.q_index]
        qerr[s] = float(np.max(np.abs(state.getQErr().to_numpy()))) if state.getNQErr() else 0.0
        for j, (f, ind, scale) in enumerate(funcs):
            Qf[s, j] = scale * f.calcValue(vec(Q[s, ind]))
    return {"coordinates_all": cmap.names, "q": Q, "dependent": [c["dependent"] for c in couplers],
            "q_dependent": Q[:, dep_idx], "q_function": Qf, "q_err": qerr}
