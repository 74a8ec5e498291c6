"""Bridge handler ``path_geometry``: muscle-tendon lengths and moment arms over many poses.

Pose assembly (what the handler does with each row of ``q``):

1. every coordinate is unlocked (``default_locked`` false before ``initSystem``), so locked
   coordinates (e.g. toe_angle) can be posed and have moment arms;
2. coordinates not named in ``coordinates`` take their default values;
3. with ``constraints='functions'`` (default) each enabled CoordinateCouplerConstraint's
   dependent coordinate is set to ``scale_factor · f(independents)`` using the coupler's own
   OpenSim Function (given dependent columns are overwritten) -- exactly the pose the
   constraint defines, without an iterative assembly; ``'assemble'`` calls
   ``Model.assemble`` instead; ``'none'`` uses the given values as they are;
4. ``realizePosition`` (activates ConditionalPathPoints), then ``getLength`` per muscle.

Moment arms: ``method='speed'`` (default) builds, per moment-arm coordinate k, the coupling
vector c of generalized speeds: c_k = 1, every coupler dependent d gets
c_d = scale_factor · Σ_i ∂f/∂q_i · c_i (derivatives of the coupler's OpenSim Function, chained),
all others 0; it sets U = c, realizes Velocity and takes r = −dl/dt for *all* muscles at once.
This is exactly what OpenSim's ``MomentArmSolver`` (``muscle.computeMomentArm``) computes --
it projects a unit speed of k onto the velocity constraints and normalizes by k's speed, which
for coupler constraints yields the same c -- at a fraction of the cost. Models with enabled
constraints other than CoordinateCouplerConstraints need ``method='solver'``, which calls
``muscle.computeMomentArm(state, coordinate)`` per muscle and coordinate (slow; also used
to verify). Moment arms about a dependent coordinate are NaN with ``method='speed'``.
"""
from __future__ import annotations

import numpy as np
import opensim as osim

from ._osim import CoordinateMap, as_batch, load_model, vec
from .handlers_model import _couplers
from .registry import handler


def _dependents(model, cmap):
    cons = model.getConstraintSet()
    out = []
    for c in _couplers(model):
        if c["enabled"]:
            cc = osim.CoordinateCouplerConstraint.safeDownCast(cons.get(c["name"]))
            out.append((cmap.order([c["dependent"]], complete=False)[0], cc.getFunction(),
                        cmap.order(c["independent"], complete=False), c["scale_factor"]))
    return out


def _coupling(k: int, full: np.ndarray, deps, n: int) -> np.ndarray:
    """Speeds (CoordinateSet order) of a unit speed of coordinate ``k`` obeying the couplers."""
    c = np.zeros(n)
    c[k] = 1.0
    for _ in range(2):  # twice: a dependent may feed another coupler
        for dep, f, ind, scale in deps:
            x = vec(full[ind])
            tot = 0.0
            for i, ii in enumerate(ind):
                if c[ii] != 0.0:
                    d = osim.StdVectorInt()
                    d.append(i)
                    tot += f.calcDerivative(d, x) * c[ii]
            c[dep] = scale * tot
    return c


def _pose(model, state, cmap, full, deps, constraints):
    """Write one CoordinateSet-order pose into ``state`` per the chosen constraint handling."""
    if constraints == "functions":
        for _ in range(2):  # twice: a dependent may feed another coupler
            for dep, f, ind, scale in deps:
                full[dep] = scale * f.calcValue(vec(full[ind]))
    state.setQ(vec(cmap.to_q(full)))
    if constraints == "assemble":
        model.assemble(state)
    model.realizePosition(state)


@handler("path_geometry", version="1")
def path_geometry(model_path: str, coordinates, q, muscles=None, moment_arm_coordinates=(),
                  constraints: str = "functions", method: str = "speed") -> dict:
    """Muscle-tendon lengths and moment arms for S poses.

    ``coordinates``: names of the columns of ``q`` (S×n, rad or m), any subset of the model's;
    ``muscles``: M muscle names (default all, ForceSet order); ``moment_arm_coordinates``: K
    coordinate names; ``constraints``: 'functions' | 'assemble' | 'none' and ``method``:
    'speed' | 'solver' (see module doc).

    Returns ``length`` S×M (m), ``moment_arm`` S×M×K (m for rotational coordinates, i.e.
    N·m per N of tension; dimensionless for translational), ``muscles``,
    ``moment_arm_coordinates``, and ``q_all`` S×n_model (the poses used, CoordinateSet order,
    names in ``coordinates_all``).
    """
    if constraints not in ("functions", "assemble", "none"):
        raise ValueError(f"constraints must be 'functions', 'assemble' or 'none', got {constraints!r}")
    if method not in ("speed", "solver"):
        raise ValueError(f"method must be 'speed' or 'solver', got {method!r}")
    model, state = load_model(model_path, unlock=True)
    cmap = CoordinateMap(model, state)
    order = cmap.order(coordinates, complete=False)
    Q = as_batch(q, "q", len(order))
    allm = model.getMuscles()
    if muscles is None:
        muscles = [allm.get(i).getName() for i in range(allm.getSize())]
    names = {allm.get(i).getName() for i in range(allm.getSize())}
    bad = [m for m in muscles if m not in names]
    if bad:
        raise ValueError(f"muscles not in the model: {bad}")
    mus = [allm.get(str(m)) for m in muscles]
    kidx = cmap.order(list(moment_arm_coordinates), complete=False)
    kcoords = [cmap.coords[i] for i in kidx]
    deps = _dependents(model, cmap)
    dep_set = {d[0] for d in deps}
    cons = model.getConstraintSet()
    others = [cons.get(i).getName() for i in range(cons.getSize())
              if cons.get(i).getConcreteClassName() != "CoordinateCouplerConstraint"
              and cons.get(i).get_isEnforced()]
    if others and method == "speed" and len(kidx):
        raise ValueError(f"method='speed' handles CoordinateCouplerConstraints only; model has {others}: "
                         "use method='solver'")
    default = np.array([c.getDefaultValue() for c in cmap.coords])
    S, M, K = Q.shape[0], len(mus), len(kidx)
    length = np.empty((S, M))
    arm = np.empty((S, M, K))
    q_all = np.empty((S, len(cmap.names)))
    n = len(cmap.names)
    zero_u = vec(np.zeros(cmap.nu))
    for s in range(S):
        full = default.copy()
        full[order] = Q[s]
        _pose(model, state, cmap, full, deps if constraints == "functions" else [], constraints)
        q_all[s] = state.getQ().to_numpy()[cmap.q_index]
        for j, m in enumerate(mus):
            length[s, j] = m.getLength(state)
        for k in range(K):
            if method == "solver":
                for j, m in enumerate(mus):
                    arm[s, j, k] = m.computeMomentArm(state, kcoords[k])
                continue
            if kidx[k] in dep_set:
                arm[s, :, k] = np.nan
                continue
            state.setU(vec(cmap.to_u(_coupling(kidx[k], q_all[s], deps, n))))
            model.realizeVelocity(state)
            for j, m in enumerate(mus):
                arm[s, j, k] = -m.getLengtheningSpeed(state)
        if K and method == "speed":
            state.setU(zero_u)
    return {"length": length, "moment_arm": arm, "muscles": [str(m) for m in muscles],
            "moment_arm_coordinates": [str(c) for c in moment_arm_coordinates],
            "coordinates_all": cmap.names, "q_all": q_all}
