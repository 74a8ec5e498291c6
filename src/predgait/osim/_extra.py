"""Extra set files merged into a model, as OpenSim Moco's examples combine them (see :mod:`.reader`).

``read_osim(model, extra_sets=[...])`` merges, in the order given, files whose
``<OpenSimDocument>`` holds one of

* ``<ContactGeometrySet>``: its ContactSphere / ContactHalfSpace / ... are added to the model's
  ContactGeometrySet (``Model.addContactGeometry``);
* ``<ForceSet>``: its forces (e.g. SmoothSphereHalfSpaceForce, ExpressionBasedCoordinateForce)
  are added to the model (``Model.addComponent`` / ``addForce``: the same physics);
* ``<Set_FunctionBasedPath_>``: each ``FunctionBasedPath`` named by the path of a force (e.g.
  ``/forceset/addbrev_r``) replaces that force's path (``ModOpReplacePathsWithFunctionBasedPaths``).

The merge works on the XML tree before it is read, so every element is checked exactly as if
it had been written in the .osim. Elements coming from an extra file are recorded in
``Ctx.origins``: errors about them name that file. Names must stay unique (geometry, forces).
"""
from __future__ import annotations

import copy
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Callable, Iterable

from ..errors import ModelError
from ._xml import Ctx, last_component

__all__ = ["merge_extra_sets", "model_forces"]

PATH_TAGS = ("GeometryPath", "FunctionBasedPath")


def _set_objects(m: ET.Element, set_tag: str, name: str) -> ET.Element:
    """The ``<objects>`` element of the model's set ``set_tag`` (created when absent)."""
    s = m.find(set_tag)
    if s is None:
        s = ET.SubElement(m, set_tag, {"name": name})
    objs = s.find("objects")
    if objs is None:
        objs = ET.SubElement(s, "objects")
    return objs


def model_forces(m: ET.Element) -> list[ET.Element]:
    """Force-like elements of a model: its ForceSet objects, then its ``<components>``."""
    out = []
    fs = m.find("ForceSet")
    if fs is not None and fs.find("objects") is not None:
        out += list(fs.find("objects"))
    comps = m.find("components")
    if comps is not None:
        out += list(comps)
    return out


def _remember(ctx: Ctx, el: ET.Element, file: Path) -> None:
    for e in el.iter():
        ctx.origins[id(e)] = file


def _append(ctx: Ctx, file: Path, objects: ET.Element, existing: Iterable[ET.Element], new: list[ET.Element],
            what: str) -> None:
    names = {e.get("name") for e in existing}
    for el in new:
        if el.get("name") in names:
            raise ModelError(file, f"{what} name already used in the model", element=el.tag, name=el.get("name"))
        names.add(el.get("name"))
        _remember(ctx, el, file)
        objects.append(el)


def _replace_paths(ctx: Ctx, file: Path, m: ET.Element, objs: list[ET.Element]) -> None:
    forces = {el.get("name"): el for el in model_forces(m)}
    for fbp in objs:
        if fbp.tag != "FunctionBasedPath":
            raise ModelError(file, f"a path set holds <{fbp.tag}>, expected FunctionBasedPath",
                             element=fbp.tag, name=fbp.get("name"))
        target = fbp.get("name") or ""
        force = forces.get(last_component(target)) if target.strip() else None
        if force is None:
            raise ModelError(file, f"names force '{target}', which is not in the model", element=fbp.tag,
                             name=target)
        olds = [c for c in force if c.tag in PATH_TAGS]
        if not olds:
            raise ModelError(file, f"force '{target}' ({force.tag}) has no path to replace", element=fbp.tag,
                             name=target)
        new = copy.deepcopy(fbp)
        new.set("name", "path")
        _remember(ctx, new, file)
        i = list(force).index(olds[0])
        force.remove(olds[0])
        force.insert(i, new)


def merge_extra_sets(ctx: Ctx, m: ET.Element, files: Iterable, parse: Callable[[Path], ET.Element]) -> tuple:
    """Merge the set ``files`` (in order) into the model element ``m``; returns their paths."""
    out = []
    for f in files:
        f = Path(f)
        if not f.is_file():
            raise ModelError(f, "extra set file not found")
        root = parse(f)
        sets = list(root) if root.tag == "OpenSimDocument" else [root]
        sets = [s for s in sets if s.find("objects") is not None]
        if len(sets) != 1:
            raise ModelError(f, f"expected one set (with <objects>) in the document, found {len(sets)}")
        s = sets[0]
        objs = list(s.find("objects"))
        if s.tag == "ContactGeometrySet":
            _append(ctx, f, _set_objects(m, "ContactGeometrySet", "contactgeometryset"),
                    list(_set_objects(m, "ContactGeometrySet", "contactgeometryset")), objs, "contact geometry")
        elif s.tag == "ForceSet":
            _append(ctx, f, _set_objects(m, "ForceSet", "forceset"), model_forces(m), objs, "force")
        elif s.tag.startswith("Set_FunctionBasedPath") or (objs and all(o.tag == "FunctionBasedPath" for o in objs)):
            _replace_paths(ctx, f, m, objs)
        else:
            raise ModelError(f, "unsupported set type (supported: ContactGeometrySet, ForceSet, "
                             "Set<FunctionBasedPath>)", element=s.tag, name=s.get("name"))
        out.append(f.resolve())
    return tuple(out)
