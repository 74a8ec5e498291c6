"""Display geometry of an .osim file: which mesh file each body shows, where, and how scaled.

OpenSim 3 files give it per body as ``VisibleObject/GeometrySet/DisplayGeometry`` (``geometry_file``,
``transform`` = 3 body-fixed X-Y-Z rotations [rad] then 3 translations [m], ``scale_factors``,
``color``, ``opacity``), scaled again by the ``VisibleObject``'s own ``scale_factors``. OpenSim 4
files give ``attached_geometry/Mesh`` (``mesh_file``, ``scale_factors``, ``Appearance``) on a body
or on a ``PhysicalOffsetFrame`` of it. Mesh files are looked up as OpenSim does for a model's
own folder: beside the model, then in its ``Geometry/`` folder; a file found in neither is
listed with ``path = None`` so the viewer can say what it could not draw.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ._xml import last_component
from .reader import _parse_xml

__all__ = ["MeshRef", "display_geometry", "euler_xyz"]


@dataclass(frozen=True)
class MeshRef:
    """One mesh shown on ``body``: vertices ``v`` of ``file`` (mesh units, m) appear at
    ``rotation @ (scale * v) + translation`` in the body frame (rotation (3, 3), translation (3,) m).
    ``path`` is the file found on disk, or None. ``color`` RGB in 0..1, ``opacity`` 0..1."""

    body: str
    file: str
    path: Path | None
    scale: tuple[float, float, float]
    rotation: np.ndarray
    translation: np.ndarray
    color: tuple[float, float, float] = (0.9, 0.87, 0.8)
    opacity: float = 1.0


def euler_xyz(angles) -> np.ndarray:
    """``Rx(a) @ Ry(b) @ Rz(c)`` for body-fixed X-Y-Z Euler angles ``(a, b, c)`` [rad]."""
    a, b, c = (float(v) for v in np.asarray(angles, dtype=float).reshape(3))
    rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    rz = np.array([[np.cos(c), -np.sin(c), 0], [np.sin(c), np.cos(c), 0], [0, 0, 1]])
    return rx @ ry @ rz


def _numbers(el: ET.Element | None, tag: str, n: int, default) -> np.ndarray:
    child = None if el is None else el.find(tag)
    if child is None or not (child.text or "").strip():
        return np.asarray(default, dtype=float)
    try:
        vals = np.array([float(t) for t in child.text.split()], dtype=float)
    except ValueError:
        return np.asarray(default, dtype=float)
    return vals if vals.shape == (n,) else np.asarray(default, dtype=float)


def _text(el: ET.Element, tag: str) -> str:
    child = el.find(tag)
    return (child.text or "").strip() if child is not None else ""


def _locate(name: str, folder: Path) -> Path | None:
    """The mesh file ``name`` beside the model or in its ``Geometry/`` folder, never elsewhere
    (an absolute path or ``..`` that leaves those folders is not followed)."""
    for base in (folder, folder / "Geometry"):
        cand = (base / name).resolve()
        if cand.is_file() and cand.is_relative_to(base.resolve()):
            return cand
    return None


def _opensim3(body: ET.Element, name: str, folder: Path) -> list[MeshRef]:
    vis = body.find("VisibleObject")
    if vis is None:
        return []
    vis_scale = _numbers(vis, "scale_factors", 3, (1, 1, 1))
    vis_tf = _numbers(vis, "transform", 6, np.zeros(6))
    R0, p0 = euler_xyz(vis_tf[:3]), vis_tf[3:]
    out = []
    for g in vis.iter("DisplayGeometry"):
        file = _text(g, "geometry_file")
        if not file:
            continue
        tf = _numbers(g, "transform", 6, np.zeros(6))
        scale = vis_scale * _numbers(g, "scale_factors", 3, (1, 1, 1))
        out.append(MeshRef(name, file, _locate(file, folder), tuple(scale), R0 @ euler_xyz(tf[:3]),
                           R0 @ tf[3:] + p0, tuple(_numbers(g, "color", 3, (0.9, 0.87, 0.8))),
                           float(_numbers(g, "opacity", 1, (1.0,))[0])))
    if not out:   # older files list bare names in <geometry_files>
        for file in _text(vis, "geometry_files").split():
            out.append(MeshRef(name, file, _locate(file, folder), tuple(vis_scale), R0, p0))
    return out


def _meshes(owner: ET.Element, body: str, R: np.ndarray, p: np.ndarray, folder: Path) -> list[MeshRef]:
    out = []
    ag = owner.find("attached_geometry")
    for m in ([] if ag is None else ag.iter("Mesh")):
        file = _text(m, "mesh_file")
        if not file:
            continue
        app = m.find("Appearance")
        color = tuple(_numbers(app, "color", 3, (0.9, 0.87, 0.8)))
        opacity = float(_numbers(app, "opacity", 1, (1.0,))[0])
        out.append(MeshRef(body, file, _locate(file, folder), tuple(_numbers(m, "scale_factors", 3, (1, 1, 1))),
                           R, p, color, opacity))
    return out


def _opensim4(body: ET.Element, name: str, folder: Path) -> list[MeshRef]:
    out = _meshes(body, name, np.eye(3), np.zeros(3), folder)
    comps = body.find("components")
    for f in ([] if comps is None else comps.findall("PhysicalOffsetFrame")):
        parent = last_component(_text(f, "socket_parent"))
        if parent not in ("", name, ".."):
            continue
        R = euler_xyz(_numbers(f, "orientation", 3, np.zeros(3)))
        out += _meshes(f, name, R, _numbers(f, "translation", 3, np.zeros(3)), folder)
    return out


def display_geometry(path) -> list[MeshRef]:
    """Every mesh the model at ``path`` shows, in file order (ModelError for unreadable XML)."""
    path = Path(path)
    root = _parse_xml(path)
    model = root.find("Model")
    if model is None:
        return []
    folder = path.parent
    out: list[MeshRef] = []
    for body in model.iter("Body"):
        name = body.get("name")
        if name:
            out += _opensim3(body, name, folder) + _opensim4(body, name, folder)
    ground = model.find("Ground")
    if ground is not None:
        out += _opensim4(ground, "ground", folder)
    return out
