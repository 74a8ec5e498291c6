"""Plain summary of a :class:`~predgait.osim.model.Model` (for ``predgait check-model``)."""
from __future__ import annotations

from collections import Counter

from .model import Model

__all__ = ["summarize", "format_summary"]


def summarize(model: Model) -> dict:
    """Counts and name lists of ``model``; values are ints, floats, str, lists and dicts (JSON-able)."""
    locked = list(model.locked_coordinates())
    dep = list(model.dependent_coordinates())
    indep = list(model.independent_coordinates())
    return {
        "file": str(model.file),
        "name": model.name,
        "version": model.version,
        "gravity": [float(g) for g in model.gravity],
        "total_mass": model.total_mass(),
        "n_bodies": len(model.bodies),  # incl. ground
        "bodies": {n: b.mass for n, b in model.bodies.items()},
        "joints": {j.name: j.type for j in model.joints},
        "n_coordinates": len(model.coordinates),
        "independent_coordinates": indep,
        "dependent_coordinates": dep,
        "locked_coordinates": locked,
        "free_coordinates": [n for n in indep if n not in locked],
        "couplers": {c.name: f"{c.dependent} = {c.scale_factor:g}*{type(c.function).__name__}"
                             f"({', '.join(c.independent)})" for c in model.couplers},
        "n_muscles": len(model.muscles),
        "muscles_by_type": dict(Counter(m.type for m in model.muscles)),
        "muscles_with_wrapping": [m.name for m in model.muscles if m.has_wrapping],
        "muscles_with_function_paths": [m.name for m in model.muscles if m.path_function is not None],
        "contact_geometry": {g.name: f"{g.type} on {g.body}" for g in model.contact_geometry},
        "contact_forces": {f.name: f"{f.type} ({', '.join(f.geometry)})" for f in model.contact_forces},
        "coordinate_forces": {f.name: f"{f.coordinate}: {f.expression.text}" for f in model.coordinate_forces},
        "extra_sets": [str(p) for p in model.extra_sets],
        "n_markers": len(model.markers),
        "other_forces": [list(t) for t in model.other_forces],
        "unsupported": [list(t) for t in model.unsupported],
    }


def _names(xs, width: int = 96, indent: str = "    ") -> str:
    if not xs:
        return indent + "(none)"
    lines, line = [], indent
    for x in xs:
        piece = (", " if line.strip() else "") + str(x)
        if len(line) + len(piece) > width and line.strip():
            lines.append(line + ",")
            line, piece = indent, str(x)
        line += piece
    lines.append(line)
    return "\n".join(lines)


def format_summary(s: dict) -> str:
    """Human-readable multi-line text of a :func:`summarize` dict."""
    out = [f"model '{s['name']}' (OpenSim document version {s['version']})", f"  file: {s['file']}"]
    out += [f"  merged: {p}" for p in s.get("extra_sets", [])]
    out += [
        f"  gravity: {s['gravity']} m/s^2, total mass {s['total_mass']:.5g} kg",
        f"  bodies: {s['n_bodies']} incl. ground",
        _names([f"{n} {m:.5g} kg" for n, m in s["bodies"].items()]),
        f"  joints: {len(s['joints'])}",
        _names([f"{n} ({t})" for n, t in s["joints"].items()]),
        f"  coordinates: {s['n_coordinates']} ({len(s['independent_coordinates'])} independent, "
        f"{len(s['dependent_coordinates'])} dependent, {len(s['locked_coordinates'])} locked)",
        "   free:", _names(s["free_coordinates"]),
        "   dependent:", _names(s["dependent_coordinates"]),
        "   locked:", _names(s["locked_coordinates"]),
        f"  coordinate couplers: {len(s['couplers'])}",
        _names([f"{n}: {v}" for n, v in s["couplers"].items()]),
        f"  muscles: {s['n_muscles']} " + ", ".join(f"{t} x{k}" for t, k in s["muscles_by_type"].items())
        + (f"; {len(s['muscles_with_function_paths'])} with FunctionBasedPath"
           if s.get("muscles_with_function_paths") else ""),
        f"  contact geometry: {len(s['contact_geometry'])}",
        _names([f"{n}: {v}" for n, v in s["contact_geometry"].items()]),
        f"  contact forces: {len(s['contact_forces'])}",
        _names([f"{n}: {v}" for n, v in s["contact_forces"].items()]),
        f"  expression-based coordinate forces: {len(s.get('coordinate_forces', {}))}",
        _names([f"{n} ({v})" for n, v in s.get("coordinate_forces", {}).items()]),
        f"  markers: {s['n_markers']}",
        f"  other forces (not modelled): {len(s['other_forces'])}",
        _names([f"{t} '{n}'" for t, n in s["other_forces"]]),
        f"  unsupported / ignored: {len(s['unsupported'])}",
        _names([f"{t} '{n}': {r}" for t, n, r in s["unsupported"]])]
    return "\n".join(out)
