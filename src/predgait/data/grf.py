"""Ground-reaction-force storage files and the matching OpenSim ExternalLoads XML.

Column layout per side ``s`` (``"r"``/``"l"``), as OpenSim's ExternalForce identifiers expect::

    ground_force_s_vx  ground_force_s_vy  ground_force_s_vz     force, N (ground frame)
    ground_force_s_px  ground_force_s_py  ground_force_s_pz     point of application, m (ground frame)
    ground_torque_s_x  ground_torque_s_y  ground_torque_s_z     free torque, N·m (ground frame)

The ExternalForce of side ``s`` then uses ``force_identifier=ground_force_s_v``,
``point_identifier=ground_force_s_p`` and ``torque_identifier=ground_torque_s_``.
"""
from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Mapping

import numpy as np

from ..errors import DataError
from .motion import Motion, atomic_write_text, write_motion

__all__ = ["grf_labels", "grf_motion", "write_grf_motion", "write_external_loads", "read_external_forces"]

_SIDE_NAMES = {"r": "right", "l": "left"}


def force_identifier(side: str) -> str:
    return f"ground_force_{side}_v"


def point_identifier(side: str) -> str:
    return f"ground_force_{side}_p"


def torque_identifier(side: str) -> str:
    return f"ground_torque_{side}_"


def grf_labels(side: str) -> tuple[str, ...]:
    """The 9 column labels of one side: force v{x,y,z} (N), point p{x,y,z} (m), torque {x,y,z} (N·m)."""
    return (tuple(force_identifier(side) + a for a in "xyz")
            + tuple(point_identifier(side) + a for a in "xyz")
            + tuple(torque_identifier(side) + a for a in "xyz"))


def _as_t3(arr, n: int, what: str) -> np.ndarray:
    a = np.asarray(arr, dtype=float)
    if a.shape != (n, 3):
        raise DataError("<memory>", f"expected shape ({n}, 3), got {a.shape}", field=what)
    if not np.all(np.isfinite(a)):
        raise DataError("<memory>", "non-finite values", field=what)
    return a


def grf_motion(time, forces: Mapping[str, np.ndarray], points: Mapping[str, np.ndarray],
               torques: Mapping[str, np.ndarray] | None = None) -> Motion:
    """Build the GRF table.

    Args:
        time: (T,) s.
        forces: side → (T, 3) ground reaction force, N, ground frame.
        points: side → (T, 3) centre of pressure, m, ground frame (same sides as ``forces``).
        torques: side → (T, 3) free torque, N·m; zeros when omitted.
    """
    t = np.asarray(time, dtype=float).reshape(-1)
    torques = torques or {}
    if set(points) != set(forces) or not set(torques) <= set(forces):
        raise DataError("<memory>", f"sides differ: forces {sorted(forces)}, points {sorted(points)}, "
                                    f"torques {sorted(torques)}", field="sides")
    labels: list[str] = []
    cols = []
    for side in forces:
        labels.extend(grf_labels(side))
        cols.append(_as_t3(forces[side], t.size, f"forces[{side}]"))
        cols.append(_as_t3(points[side], t.size, f"points[{side}]"))
        cols.append(_as_t3(torques[side], t.size, f"torques[{side}]") if side in torques
                    else np.zeros((t.size, 3)))
    return Motion(time=t, labels=tuple(labels), values=np.hstack(cols), in_degrees=False)


def write_grf_motion(path: str | os.PathLike, time, forces, points, torques=None) -> Path:
    """Write the GRF ``.mot`` (atomic). Arguments as :func:`grf_motion`."""
    return write_motion(path, grf_motion(time, forces, points, torques))


def write_external_loads(path: str | os.PathLike, datafile: str | os.PathLike,
                         bodies: Mapping[str, str] | None = None, name: str = "externalloads") -> Path:
    """Write an OpenSim ExternalLoads ``.xml`` for a file made by :func:`write_grf_motion` (atomic).

    Args:
        path: the ``.xml`` to write.
        datafile: the GRF ``.mot``; stored relative to the xml's folder when possible.
        bodies: side → body the force is applied to (default ``{"r": "calcn_r", "l": "calcn_l"}``;
            for the predictcpgait model use ``foot_r``/``foot_l``). Forces and points are in ground.
    """
    bodies = dict(bodies or {"r": "calcn_r", "l": "calcn_l"})
    p = Path(path)
    df = Path(datafile)
    try:
        rel = os.path.relpath(df.resolve(), p.parent.resolve()) if df.is_absolute() else str(df)
    except ValueError:  # different drives on Windows
        rel = str(df)
    root = ET.Element("OpenSimDocument", Version="40000")
    loads = ET.SubElement(root, "ExternalLoads", name=name)
    objects = ET.SubElement(loads, "objects")
    for side, body in bodies.items():
        ef = ET.SubElement(objects, "ExternalForce", name=_SIDE_NAMES.get(side, side))
        for tag, text in (("applied_to_body", body), ("force_expressed_in_body", "ground"),
                          ("point_expressed_in_body", "ground"), ("force_identifier", force_identifier(side)),
                          ("point_identifier", point_identifier(side)),
                          ("torque_identifier", torque_identifier(side)), ("data_source_name", "Unassigned")):
            ET.SubElement(ef, tag).text = text
    ET.SubElement(loads, "groups")
    ET.SubElement(loads, "datafile").text = rel
    ET.indent(root, space="\t")
    text = '<?xml version="1.0" encoding="UTF-8" ?>\n' + ET.tostring(root, encoding="unicode") + "\n"
    return atomic_write_text(p, text)


def read_external_forces(path: str | os.PathLike) -> dict[str, tuple[str, np.ndarray, np.ndarray]]:
    """The forces of an OpenSim ExternalLoads ``.xml`` and its data file: ExternalForce name →
    (``applied_to_body``, time (T,) in s, force (T, 3) in N, ground frame).

    DataError (naming the file and field) for a missing file, a force not expressed in ground, or
    a data file without the force identifier's x/y/z columns.
    """
    from .motion import read_motion

    p = Path(path)
    if not p.is_file():
        raise DataError(p, "file not found", field="path")
    try:
        root = ET.parse(p).getroot()
    except ET.ParseError as e:
        raise DataError(p, f"not an XML file ({e})") from None
    loads = root.find("ExternalLoads") if root.tag != "ExternalLoads" else root
    if loads is None:
        raise DataError(p, "no <ExternalLoads> element", field="ExternalLoads")
    datafile = (loads.findtext("datafile") or "").strip()
    if not datafile:
        raise DataError(p, "no data file named", field="datafile")
    mot = read_motion(p.parent / datafile if not Path(datafile).is_absolute() else datafile)
    out = {}
    for f in loads.iter("ExternalForce"):
        name = f.get("name", "")
        if not name or name in out:
            raise DataError(p, f"an ExternalForce {'without a name' if not name else f'named {name!r} twice'}; "
                               f"each force needs its own name", field="ExternalForce.name")
        body = (f.findtext("applied_to_body") or "").strip()
        frame = (f.findtext("force_expressed_in_body") or "ground").strip()
        if frame != "ground":
            raise DataError(p, f"force {name!r} is expressed in {frame!r}; only ground is read",
                            field=f"{name}.force_expressed_in_body")
        ident = (f.findtext("force_identifier") or "").strip()
        cols = [ident + a for a in "xyz"]
        missing = [c for c in cols if c not in mot.labels]
        if missing:
            raise DataError(mot.source, f"no columns {missing} for force {name!r} of {p}", field="labels")
        out[name] = (body, mot.time, mot.columns(cols))
    if not out:
        raise DataError(p, "no ExternalForce", field="objects")
    return out
