"""Bridge handlers for checking :mod:`predgait.physics.skeleton` against OpenSim (server side).

- ``joint_frames``: the parent/child offset frames of every joint *as OpenSim holds them after
  loading* (an OpenSim 3.x file is converted on load), relative to the frame's base body.
- ``body_accelerations``: ground angular and origin accelerations of bodies for given q, u, u-dot
  (``SimbodyMatterSubsystem.calcBodyAccelerationFromUDot``).
"""
from __future__ import annotations

import numpy as np
import opensim as osim

from ._osim import CoordinateMap, as_batch, load_model, vec
from .registry import handler


def _pose(frame, state):
    """(translation (3,) [m], R (3, 3)) of ``frame`` in its base body frame."""
    X = frame.findTransformInBaseFrame()
    R = X.R()
    return ([float(X.p().get(i)) for i in range(3)],
            [[float(R.get(i, j)) for j in range(3)] for i in range(3)])


@handler("joint_frames", version="1")
def joint_frames(model_path: str) -> dict:
    """Per joint (JointSet order): ``name``, ``parent``/``child`` base bodies, ``parent_translation``
    (3,) [m] and ``parent_R`` (3, 3) of frame F in the parent body, ``child_translation`` and
    ``child_R`` of frame M in the child body."""
    model, state = load_model(model_path, muscles=False)
    out = []
    for j in model.getJointSet():
        pf, cf = j.getParentFrame(), j.getChildFrame()
        pt, pR = _pose(pf, state)
        ct, cR = _pose(cf, state)
        out.append({"name": j.getName(), "parent": pf.findBaseFrame().getName(),
                    "child": cf.findBaseFrame().getName(),
                    "parent_translation": np.array(pt), "parent_R": np.array(pR),
                    "child_translation": np.array(ct), "child_R": np.array(cR)})
    return {"joints": out, "opensim_version": osim.__version__}


@handler("body_accelerations", version="1")
def body_accelerations(model_path: str, coordinates, q, u, udot, bodies) -> dict:
    """Ground accelerations of ``bodies`` for S states.

    ``coordinates``: all model coordinates, the column order of ``q`` (rad | m), ``u``
    (OpenSim's speeds, rad/s | m/s) and ``udot`` (S×n); values go straight into Q and U (all
    coordinates unlocked, no constraint projection). Returns ``angular`` (S, B, 3) [rad/s²] and
    ``linear`` (S, B, 3) [m/s²] accelerations of each body's frame origin, in ground.
    """
    model, state = load_model(model_path, unlock=True, muscles=False)
    cmap = CoordinateMap(model, state)
    order = cmap.order(coordinates, complete=True)
    Q, U, UD = (as_batch(a, n, len(order)) for a, n in ((q, "q"), (u, "u"), (udot, "udot")))
    matter = model.getMatterSubsystem()
    index = [int(model.getBodySet().get(str(b)).getMobilizedBodyIndex()) for b in bodies]
    ang = np.empty((Q.shape[0], len(index), 3))
    lin = np.empty_like(ang)
    A = osim.VectorOfSpatialVec()
    for s in range(Q.shape[0]):
        vals = [np.empty(len(order)) for _ in range(3)]
        for v, src in zip(vals, (Q, U, UD)):
            v[order] = src[s]
        state.setQ(vec(cmap.to_q(vals[0])))
        state.setU(vec(cmap.to_u(vals[1])))
        model.realizeVelocity(state)
        matter.calcBodyAccelerationFromUDot(state, vec(cmap.to_u(vals[2])), A)
        for k, mb in enumerate(index):
            sv = A.get(mb)
            ang[s, k] = [sv.get(0).get(i) for i in range(3)]
            lin[s, k] = [sv.get(1).get(i) for i in range(3)]
    return {"angular": ang, "linear": lin}
