"""XML helpers of the .osim reader: typed field access that raises ModelError, and Function parsing."""
from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ModelError
from . import functions as fn

_MISSING = object()


@dataclass
class Ctx:
    """Reading context: the file (for error messages) and the OpenSim-4 rounding flag.

    ``origins`` maps ``id(element)`` to the file an element came from when it was merged in
    from an extra set file (``read_osim(..., extra_sets=...)``); errors name that file.
    """

    file: Path
    round_v3: bool = False
    origins: dict = field(default_factory=dict)

    def file_of(self, el: ET.Element | None) -> Path:
        """The file element ``el`` was read from."""
        return self.origins.get(id(el), self.file) if el is not None else self.file

    def v3(self, a: np.ndarray) -> np.ndarray:
        """``a`` rounded to 6 significant digits if ``round_v3`` (see ``read_osim``)."""
        if not self.round_v3:
            return a
        return np.array([float("%g" % v) for v in np.ravel(a)], dtype=float)

    def error(self, message: str, el: ET.Element | None = None, *, element: str | None = None,
              name: str | None = None) -> ModelError:
        if el is not None:
            element = element or el.tag
            name = name or el.get("name")
        return ModelError(self.file_of(el), message, element=element, name=name)

    # ------------------------------------------------------------------ fields
    def text(self, el: ET.Element, tag: str, default=_MISSING) -> str:
        child = el.find(tag)
        if child is None or child.text is None or not child.text.strip():
            if default is _MISSING:
                raise self.error(f"missing required field <{tag}>", el)
            return default
        return child.text.strip()

    def floats(self, el: ET.Element, tag: str, n: int | None = None, default=_MISSING) -> np.ndarray:
        raw = self.text(el, tag, None)
        if raw is None:
            if default is _MISSING:
                raise self.error(f"missing required field <{tag}>", el)
            return None if default is None else np.array(default, dtype=float)
        return self.parse_floats(raw, el, tag, n)

    def parse_floats(self, raw: str, el: ET.Element, tag: str, n: int | None = None) -> np.ndarray:
        try:
            a = np.array([float(v) for v in raw.replace(",", " ").split()], dtype=float)
        except ValueError:
            raise self.error(f"field <{tag}> is not a list of numbers: {raw!r}", el) from None
        if not np.all(np.isfinite(a)):
            raise self.error(f"field <{tag}> holds non-finite numbers: {raw!r}", el)
        if n is not None and a.size != n:
            raise self.error(f"field <{tag}> must hold {n} numbers, got {a.size}: {raw!r}", el)
        return a

    def float(self, el: ET.Element, tag: str, default=_MISSING) -> float:
        if el.find(tag) is None or not (el.find(tag).text or "").strip():
            if default is _MISSING:
                raise self.error(f"missing required field <{tag}>", el)
            return float(default)
        return float(self.floats(el, tag, 1)[0])

    def bool(self, el: ET.Element, tag: str, default: bool) -> bool:
        raw = self.text(el, tag, None)
        if raw is None:
            return default
        low = raw.lower()
        if low in ("true", "1"):
            return True
        if low in ("false", "0"):
            return False
        raise self.error(f"field <{tag}> is not a boolean: {raw!r}", el)

    def names(self, el: ET.Element, tag: str) -> tuple[str, ...]:
        raw = self.text(el, tag, "")
        return tuple(raw.split())


def last_component(path: str) -> str:
    """'/jointset/knee_r/knee_angle_r' -> 'knee_angle_r'; 'pelvis' -> 'pelvis'."""
    return path.strip().rstrip("/").split("/")[-1]


# ---------------------------------------------------------------------- functions
def function_element(ctx: Ctx, owner: ET.Element, prop: str, required: bool = True) -> ET.Element | None:
    """The Function element stored in property ``prop`` of ``owner``.

    OpenSim 3 (and some 4.x properties) write ``<prop><Type>..</Type></prop>``; OpenSim 4
    writes ``<Type name="prop">..</Type>`` directly inside ``owner``.
    """
    container = owner.find(prop)
    if container is not None:
        kids = list(container)
        if len(kids) == 1:
            return kids[0]
        if len(kids) > 1:
            raise ctx.error(f"property <{prop}> holds {len(kids)} elements, expected one function", owner)
    for child in owner:
        if child.get("name") == prop:
            return child  # an unknown type makes parse_function raise with its type name
    if required:
        raise ctx.error(f"missing required function <{prop}>", owner)
    return None


def parse_function(ctx: Ctx, el: ET.Element, owner: ET.Element) -> fn.Function:
    """Function object of element ``el`` (its tag is the OpenSim type); ``owner`` names errors."""
    kind = el.tag
    where = f"{owner.tag} '{owner.get('name')}'" if owner.get("name") else owner.tag
    try:
        if kind == "Constant":
            return fn.Constant(ctx.float(el, "value", 0.0))
        if kind == "LinearFunction":
            c = ctx.floats(el, "coefficients", 2, default=(1.0, 0.0))
            return fn.LinearFunction(float(c[0]), float(c[1]))
        if kind == "PolynomialFunction":
            return fn.PolynomialFunction(tuple(ctx.floats(el, "coefficients")))
        if kind in ("SimmSpline", "NaturalCubicSpline", "PiecewiseLinearFunction"):
            return fn.FUNCTION_TYPES[kind](ctx.floats(el, "x"), ctx.floats(el, "y"))
        if kind == "MultivariatePolynomialFunction":
            return fn.MultivariatePolynomialFunction(tuple(ctx.floats(el, "coefficients")),
                                                     _int(ctx, el, "dimension"), _int(ctx, el, "order"))
        if kind == "MultiplierFunction":
            inner = parse_function(ctx, function_element(ctx, el, "function"), owner)
            return fn.MultiplierFunction(inner, ctx.float(el, "scale", 1.0))
    except ValueError as exc:
        raise ModelError(ctx.file_of(owner), f"{kind} in {where}: {exc}", element=kind,
                         name=owner.get("name")) from None
    raise ModelError(ctx.file_of(owner), f"unknown function type '{kind}' in {where} (supported: "
                     f"{', '.join(fn.FUNCTION_TYPES)})", element=kind, name=owner.get("name"))


def _int(ctx: Ctx, el: ET.Element, tag: str) -> int:
    """Required integer field ``tag`` of ``el``."""
    raw = ctx.text(el, tag)
    try:
        return int(raw)
    except ValueError:
        raise ctx.error(f"field <{tag}> is not an integer: {raw!r}", el) from None
