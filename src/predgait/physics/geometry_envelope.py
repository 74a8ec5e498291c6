"""The gait envelope: coordinate ranges over which path polynomials are fitted by default.

A model's coordinate ranges are joint limits (gait10dof18musc: hip ±120°, ankle ±90°), far
wider than walking needs; over them a polynomial of order <= 9 cannot follow a path that
wraps, switches a ConditionalPathPoint or crosses a joint axis near a limit. The fit therefore
samples each coordinate over the *intersection* of the model's range with the range that
gait uses for its kind of coordinate (table :data:`GAIT_ENVELOPE`, degrees; documented in
docs/geometry.md).

Rules of :func:`fit_range` for one coordinate (model range ``[a, b]``, rad):

1. a range given by the caller (``--range``, a scenario's ``ranges``) is used as given;
2. the coordinate's kind is the first :class:`EnvelopeKind` whose ``pattern`` matches the whole
   lower-case name with any side affix (``_r``, ``_l``, ``r_``, ``l_``) removed; none matches ->
   the model's range (unknown coordinate);
3. sign convention: the envelope is written with flexion, adduction, internal rotation,
   dorsiflexion, inversion and extension positive. Some models flex the knee negatively
   (gait10dof18musc's ``knee_angle`` spans −120°…10°). The envelope ``[lo, hi]`` and its mirror
   ``[−hi, −lo]`` are both intersected with ``[a, b]``; the mirror is used only when its
   intersection is strictly longer (so a symmetric model range keeps the table's sign);
4. an empty (or single-point) intersection -> the model's range, flagged ``no_overlap``.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Mapping, Sequence

_SIDE = re.compile(r"^(?:[lr]_)?(?P<stem>.+?)(?:_[lr])?$")


@dataclass(frozen=True)
class EnvelopeKind:
    """One row of the envelope table.

    Attributes:
        kind: name of the coordinate kind (e.g. ``'knee_flexion'``).
        pattern: regular expression matched (``re.fullmatch``) against the side-free,
            lower-case coordinate name.
        range_deg: ``(lo, hi)`` in degrees, flexion/adduction/internal rotation/dorsiflexion/
            inversion/extension positive.
    """

    kind: str
    pattern: str
    range_deg: tuple[float, float]

    def matches(self, name: str) -> bool:
        """True when ``name`` (a coordinate name, any side affix) is of this kind."""
        return re.fullmatch(self.pattern, side_free(name)) is not None


#: Ranges (deg) a gait cycle of walking, including pathological crouch gait, stays within.
GAIT_ENVELOPE: tuple[EnvelopeKind, ...] = (
    EnvelopeKind("hip_flexion", r"hip_flex(ion)?", (-30.0, 60.0)),
    EnvelopeKind("hip_adduction", r"hip_add(uction)?", (-20.0, 20.0)),
    EnvelopeKind("hip_rotation", r"hip_rot(ation)?", (-25.0, 25.0)),
    EnvelopeKind("knee_flexion", r"knee(_angle|_flex(ion)?)?", (-5.0, 90.0)),
    EnvelopeKind("ankle_dorsiflexion", r"ankle(_angle|_flex(ion)?|_dorsiflexion)?", (-30.0, 30.0)),
    EnvelopeKind("subtalar_inversion", r"subt(alar)?(_angle)?", (-20.0, 20.0)),
    EnvelopeKind("mtp_extension", r"(mtp|toe)(_angle)?", (-20.0, 40.0)),
    EnvelopeKind("lumbar_extension", r"lumbar_(extension|pitch)", (-20.0, 20.0)),
    EnvelopeKind("lumbar_bending", r"lumbar_(bending|roll)", (-15.0, 15.0)),
    EnvelopeKind("lumbar_rotation", r"lumbar_(rotation|yaw)", (-20.0, 20.0)),
)


@dataclass(frozen=True)
class FitRange:
    """The sampled range of one coordinate and where it came from.

    Attributes:
        coordinate: coordinate name.
        lo, hi: sampled range (rad).
        source: ``'given'`` (caller's range), ``'envelope'``, ``'envelope_mirrored'`` (the model
            uses the opposite sign), ``'model'`` (unknown coordinate kind) or ``'no_overlap'``
            (model range kept: it does not overlap the envelope).
        kind: the matched :attr:`EnvelopeKind.kind`, or None.
        model_range: the model's range (rad).
    """

    coordinate: str
    lo: float
    hi: float
    source: str
    kind: str | None
    model_range: tuple[float, float]

    def to_dict(self) -> dict:
        """JSON-able row, ranges in degrees (``lo_deg``, ``hi_deg``, ``model_range_deg``)."""
        return {"coordinate": self.coordinate, "lo_deg": math.degrees(self.lo), "hi_deg": math.degrees(self.hi),
                "source": self.source, "kind": self.kind,
                "model_range_deg": [math.degrees(x) for x in self.model_range]}


def side_free(name: str) -> str:
    """``name`` in lower case without a side affix: ``'hip_flexion_r'`` -> ``'hip_flexion'``."""
    m = _SIDE.match(name.lower())
    return m.group("stem") if m else name.lower()


def coordinate_kind(name: str, envelope: Sequence[EnvelopeKind] = GAIT_ENVELOPE) -> EnvelopeKind | None:
    """The first envelope row matching coordinate ``name``, or None for an unknown coordinate."""
    return next((k for k in envelope if k.matches(name)), None)


def _overlap(a: tuple[float, float], b: tuple[float, float]) -> tuple[float, float]:
    """Intersection ``(lo, hi)`` of two intervals (``lo >= hi`` when empty)."""
    return max(a[0], b[0]), min(a[1], b[1])


def fit_range(name: str, model_range: tuple[float, float], given: tuple[float, float] | None = None,
              envelope: Sequence[EnvelopeKind] | None = GAIT_ENVELOPE) -> FitRange:
    """The range (rad) to sample coordinate ``name`` over (rules in the module docstring).

    Args:
        name: coordinate name.
        model_range: the model's ``(min, max)`` (rad).
        given: a caller's ``(min, max)`` (rad) that overrides everything.
        envelope: envelope rows; None fits over the model's range.
    """
    mr = (float(model_range[0]), float(model_range[1]))
    if given is not None:
        return FitRange(name, float(given[0]), float(given[1]), "given", None, mr)
    row = coordinate_kind(name, envelope) if envelope is not None else None
    if row is None:
        return FitRange(name, mr[0], mr[1], "model", None, mr)
    lo, hi = (math.radians(x) for x in row.range_deg)
    direct, mirrored = _overlap((lo, hi), mr), _overlap((-hi, -lo), mr)
    use_mirror = mirrored[1] - mirrored[0] > direct[1] - direct[0]
    a, b = mirrored if use_mirror else direct
    if not a < b:
        return FitRange(name, mr[0], mr[1], "no_overlap", row.kind, mr)
    return FitRange(name, a, b, "envelope_mirrored" if use_mirror else "envelope", row.kind, mr)


def fit_ranges(model_ranges: Mapping[str, tuple[float, float]], given: Mapping[str, tuple[float, float]] | None = None,
               envelope: Sequence[EnvelopeKind] | None = GAIT_ENVELOPE) -> dict[str, FitRange]:
    """:func:`fit_range` of every coordinate of ``model_ranges`` (name -> (min, max) rad).

    Raises:
        ValueError naming the coordinate when ``given`` holds a coordinate not in
        ``model_ranges`` or an interval without ``min < max``.
    """
    given = dict(given or {})
    unknown = sorted(set(given) - set(model_ranges))
    if unknown:
        raise ValueError(f"ranges given for coordinates not in the model: {unknown}")
    for c, (lo, hi) in given.items():
        if not float(lo) < float(hi):
            raise ValueError(f"range of coordinate {c}: need min < max, got ({lo}, {hi}) rad")
    return {c: fit_range(c, r, given.get(c), envelope) for c, r in model_ranges.items()}
