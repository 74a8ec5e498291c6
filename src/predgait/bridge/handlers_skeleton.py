"""Bridge handlers for checking :mod:`predgait.physics.skeleton` against OpenSim (server side).

- ``joint_frames``: the parent/child offset frames of every joint *as OpenSim holds them after
  loading* (an OpenSim 3.x file is converted on load), relative to the frame's base body.
"""
from __future__ import annotations

import numpy as np
import opensim as osim

from ._osim import load_model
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
