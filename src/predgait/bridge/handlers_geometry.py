"""Bridge handlers on muscle path structure, for fitting and diagnosing path polynomials.

``muscle_paths``: the path points of each muscle as OpenSim sees them after loading (so
OpenSim 3 files are already upgraded), in particular ConditionalPathPoints with their
coordinate and active range. Units: m, rad (a conditional range is in the coordinate's
units). Lengths and moment arms themselves come from ``path_geometry`` (handlers_path.py).
"""
from __future__ import annotations

import opensim as osim

from ._osim import load_model
from .registry import handler


def _point(pp) -> dict:
    loc = pp.get_location() if hasattr(pp, "get_location") else None
    out = {"name": pp.getName(), "type": pp.getConcreteClassName(),
           "body": pp.getParentFrame().getName(),
           "location": [loc.get(k) for k in range(3)] if loc is not None else None,
           "kind": "fixed", "coordinate": None, "range": None}
    cpp = osim.ConditionalPathPoint.safeDownCast(pp)
    if cpp is not None:
        out.update(kind="conditional", coordinate=cpp.getCoordinate().getName(),
                   range=[float(cpp.get_range(0)), float(cpp.get_range(1))])
        return out
    mpp = osim.MovingPathPoint.safeDownCast(pp)
    if mpp is not None:
        names = set()
        for getter in ("getXCoordinate", "getYCoordinate", "getZCoordinate"):
            try:
                names.add(getattr(mpp, getter)().getName())
            except (AttributeError, RuntimeError):
                pass
        out.update(kind="moving", coordinate=sorted(names)[0] if len(names) == 1 else sorted(names))
    elif pp.getConcreteClassName() != "PathPoint":
        out["kind"] = "other"
    return out


@handler("muscle_paths", version="1")
def muscle_paths(model_path: str, muscles=None) -> dict:
    """Path structure of the model's muscles (all, or the names in ``muscles``).

    Returns ``muscles`` (list of names) and ``paths``: per muscle a dict with ``points``
    (list of {name, type, body, location (m, body frame), kind 'fixed' | 'conditional' |
    'moving' | 'other', coordinate, range (conditional only; coordinate units)}) and
    ``n_wrap`` (number of PathWrap entries).
    """
    model, _ = load_model(model_path)
    ms = model.getMuscles()
    names = [ms.get(i).getName() for i in range(ms.getSize())] if muscles is None else [str(m) for m in muscles]
    paths = {}
    for n in names:
        if not ms.contains(n):
            raise ValueError(f"muscle '{n}' not in the model")
        gp = ms.get(n).getGeometryPath()
        pps = gp.getPathPointSet()
        paths[n] = {"points": [_point(pps.get(i)) for i in range(pps.getSize())],
                    "n_wrap": int(gp.getWrapSet().getSize())}
    return {"muscles": names, "paths": paths}
