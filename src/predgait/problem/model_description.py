"""A subject's model declared in TOML: the ``.osim`` file and what predgait builds from it.

A model description (docs/model-description.md) is a table with the keys below; every value is
checked (pydantic), and an error names the file and the dotted field. Units: SI (m, N, N·m,
N/m), angles of ``geometry.ranges_deg`` in degrees.

* ``name``, ``osim`` (the model file, relative to the data root), ``extra_sets`` (set files
  merged into it, as Moco's examples add contact and path sets), ``opensim4_rounding``;
* ``[skeleton]``: model operators applied to the ``.osim`` skeleton, per side in turn
  (``per_side``, ``{s}`` stands for the side), then ``gravity`` (m/s²);
* ``[contact]``: the shared sphere–half-space parameters and ``[[contact.spheres]]`` (``body``,
  ``center`` in the body frame, ``radius``, ``side``), or ``from_model``: the model's own
  SmoothSphereHalfSpaceForces; ``points``: named body points for the ``[[separations]]``;
* ``[muscles]``: where the Hill parameters come from (``"osim"``: the model's; ``"personalized"``
  / ``"generic"``: the subject's MTParameters files; a path to one; ``"none"``: a torque-driven
  model), the tendon (compliant or rigid), the curve constants and their options;
* ``[geometry]``: the muscle-path surrogate, fitted by predgait (``"fit"``) or read from the
  subject's polynomial files (``"subject_polynomials"``), the model's own FunctionBasedPaths
  (``"model_paths"``), or ``"none"`` without muscles;
* ``[passive]``: passive joint torques: ``"none"``, the ``"predictcpgait"`` table on the listed
  coordinates, or the ``"model"``'s own ExpressionBasedCoordinateForces; ``cost_only``: torques of
  the predictcpgait table that enter only the passive-torque cost (the reference's trunk);
* ``actuators`` (coordinate → optimal torque, N·m or N), ``residual_coordinates`` (must carry
  zero generalized force: the floating base), ``muscle_coordinates``, ``forward_coordinate``,
  ``joint_damping`` (N·m·s/rad on the muscle-driven coordinates).
"""
from __future__ import annotations

import functools
from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, ValidationError, field_validator, model_validator

from ..errors import ConfigError

__all__ = ["ModelDescription", "SkeletonStep", "SphereDeclaration", "load_description", "packaged_description",
           "description_from_dict", "pydantic_error", "PACKAGED"]

#: folder of the model descriptions shipped with predgait (``models/<name>.toml``)
PACKAGED = Path(__file__).resolve().parents[1] / "models"


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class SkeletonStep(_Strict):
    """One model operator: exactly one of ``remove_body`` (a body, its joint and what hangs on it),
    ``freeze_translation`` (the joint of this body keeps its translations at the coordinates'
    value 0), ``weld`` (the joint of this body welded at its default) or ``merge_welded`` (a body
    welded to its parent merged into it)."""

    remove_body: str | None = None
    freeze_translation: str | None = None
    weld: str | None = None
    merge_welded: str | None = None

    @model_validator(mode="after")
    def _one(self):
        set_ = [k for k, v in self.model_dump().items() if v is not None]
        if len(set_) != 1:
            raise ValueError("each step names exactly one of remove_body, freeze_translation, weld, merge_welded")
        return self

    def on_side(self, side: str) -> tuple[str, str]:
        (op, body), = ((k, v) for k, v in self.model_dump().items() if v is not None)
        return op, body.replace("{s}", side)


class SkeletonSection(_Strict):
    """Model operators applied per side (``per_side``, ``{s}`` = the side), then ``gravity`` (m/s²)."""

    sides: tuple[str, ...] = ("r", "l")
    per_side: tuple[SkeletonStep, ...] = ()
    gravity: float | None = Field(None, gt=0)   # m/s², downward along y; None = the model's


class SphereDeclaration(_Strict):
    """A contact sphere: ``body``, ``center`` (m, body frame), ``radius`` (m; None = the
    contact's shared radius), ``side`` (``"r"``, ``"l"``; None = from the body's name)."""

    name: str
    body: str
    center: tuple[float, float, float]
    radius: float | None = Field(None, gt=0)
    side: str | None = None


class PointDeclaration(_Strict):
    """A point of ``body`` at ``offset`` (m, body frame)."""

    body: str
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)


class ContactSection(_Strict):
    """Shared contact parameters (physics/contact.py, ``ContactParameters``; unset = its defaults)."""

    radius: float | None = Field(None, gt=0)
    stiffness: float | None = Field(None, gt=0)
    dissipation: float | None = Field(None, ge=0)
    static_friction: float | None = Field(None, ge=0)
    dynamic_friction: float | None = Field(None, ge=0)
    viscous_friction: float | None = Field(None, ge=0)
    transition_velocity: float | None = Field(None, gt=0)
    hertz_smoothing: float | None = Field(None, gt=0)
    hunt_crossley_smoothing: float | None = Field(None, gt=0)
    constant_contact_force: float | None = Field(None, gt=0)
    friction_law: Literal["reference", "smooth"] | None = None
    friction_smoothing: float | None = Field(None, gt=0)
    from_model: bool = False
    sphere_shift: tuple[float, float, float] | None = None   # m, added to each model sphere's location
    spheres: tuple[SphereDeclaration, ...] = ()
    points: dict[str, PointDeclaration] = {}

    @field_validator("spheres")
    @classmethod
    def _unique(cls, v):
        names = [s.name for s in v]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"spheres {dup} are declared twice")
        return v

    @model_validator(mode="after")
    def _some(self):
        if self.from_model:
            shared = [k for k in ("radius", "stiffness", "dissipation", "static_friction", "dynamic_friction",
                                  "viscous_friction", "transition_velocity", "hertz_smoothing",
                                  "hunt_crossley_smoothing", "constant_contact_force", "friction_smoothing")
                      if getattr(self, k) is not None]
            if shared and not self.spheres:
                raise ValueError(f"{shared}: the model's own spheres keep their parameters; these apply only to "
                                 "declared [[contact.spheres]]")
        if self.sphere_shift is not None and not self.from_model:
            raise ValueError("sphere_shift moves the model's own spheres: it needs from_model = true")
        if not self.spheres and not self.from_model:
            raise ValueError("declare [[contact.spheres]], or from_model = true to take the model's "
                             "SmoothSphereHalfSpaceForces")
        return self

    def parameters(self):
        """The shared :class:`~predgait.physics.contact.ContactParameters`."""
        from ..physics.contact import ContactParameters

        kw = {k: v for k, v in self.model_dump(exclude={"spheres", "points", "from_model", "sphere_shift"}).items() if v is not None}
        return ContactParameters(**kw)


class MetabolicsSection(_Strict):
    """Bhargava 2004 metabolics of a model's muscles: the slow-twitch fraction (–) and the
    specific tension (MPa, which sets the muscle mass) of every muscle, with per-muscle values
    (by name, or by name without its side suffix) overriding them."""

    slow_twitch_fraction: float = Field(0.5, ge=0, le=1)
    specific_tension: float = Field(0.25, gt=0)
    slow_twitch_fractions: dict[str, Annotated[float, Field(ge=0, le=1)]] = {}
    specific_tensions: dict[str, Annotated[float, Field(gt=0)]] = {}

    def per_muscle(self, names) -> tuple:
        """(slow-twitch fractions, specific tensions in MPa) as arrays over ``names``; ConfigError
        for a per-muscle value of a muscle the model lacks."""
        import numpy as np

        known = set(names) | {n[:-2] for n in names if n[-2:] in ("_l", "_r")}
        for key in ("slow_twitch_fractions", "specific_tensions"):
            unknown = sorted(set(getattr(self, key)) - known)
            if unknown:
                raise ConfigError(f"muscles.metabolics.{key}", f"no muscle {unknown} in the model")

        def value(table, default, name):
            stem = name[:-2] if name[-2:] in ("_l", "_r") else name
            return table.get(name, table.get(stem, default))

        return (np.array([value(self.slow_twitch_fractions, self.slow_twitch_fraction, n) for n in names]),
                np.array([value(self.specific_tensions, self.specific_tension, n) for n in names]))


class MuscleSection(_Strict):
    """Hill parameters (``parameters``), the tendon, the curve constants (``curves``), and their
    options: ``active_force_width_scale`` (≥ 1, –), ``fiber_damping`` (normalized force per
    normalized fiber velocity), ``tendon_stiffness`` kT (–), ``activation_time_constants``
    (activation, deactivation; s; default 15 and 60 ms) of excitation-driven muscles, ``metabolics``
    (the Bhargava 2004 constants, :class:`MetabolicsSection`, of muscles that are not the child's);
    ``edits``: muscle or stem →
    parameter (fmax, lopt, ltslack, alpha0, vmax) → factor."""

    parameters: str = Field("osim", min_length=1)
    tendon: Literal["compliant", "rigid"] = "compliant"
    curves: Literal["spec", "opensim"] = "spec"
    ignore_passive_fiber_force: bool = False
    active_force_width_scale: float = Field(1.0, ge=1)
    fiber_damping: float = Field(0.01, ge=0)
    tendon_stiffness: float = Field(35.0, gt=0)
    activation_time_constants: tuple[float, float] | None = None   # s: activation, deactivation
    metabolics: MetabolicsSection | None = None
    edits: dict[str, dict[str, float]] = {}

    @field_validator("activation_time_constants")
    @classmethod
    def _positive(cls, v):
        if v is not None and min(v) <= 0:
            raise ValueError(f"time constants must be positive (s), got {list(v)}")
        return v


class GeometrySection(_Strict):
    """Muscle-path geometry: ``source``; for the subject's polynomials the ``sides``; for a fit the
    ``samples``, ``seed``, ``ranges_deg`` (coordinate → [min, max], degrees) and ``envelope``
    (the other coordinates sampled over their model range clipped to the gait envelope, as
    ``predgait check-model`` does; false: the model's ranges)."""

    source: Literal["fit", "subject_polynomials", "model_paths", "none"] = "fit"
    sides: tuple[str, ...] = ("l", "r")
    samples: int = Field(2000, ge=8)
    seed: int = Field(0, ge=0)
    ranges_deg: dict[str, tuple[float, float]] = {}
    envelope: bool = True   # clip the other coordinates' model ranges to the gait envelope (docs/geometry.md)


class PassiveSection(_Strict):
    """Passive joint torques (N·m): the ``table`` and, for ``"predictcpgait"``, its ``coordinates``;
    ``cost_only``: coordinate → joint type of the predictcpgait table, torques that enter the
    passive-torque cost term only, as the reference's trunk torques do (docs/formulation.md, "Cost")."""

    table: Literal["none", "predictcpgait", "model"] = "none"
    coordinates: tuple[str, ...] = ()
    cost_only: dict[str, str] = {}

    @field_validator("cost_only")
    @classmethod
    def _known_joint_types(cls, v):
        from ..physics.passive import PASSIVE_TORQUE_TABLE

        unknown = {c: t for c, t in v.items() if t not in PASSIVE_TORQUE_TABLE}
        if unknown:
            raise ValueError(f"{unknown} name no joint type of the predictcpgait table ({sorted(PASSIVE_TORQUE_TABLE)})")
        return v


class SeparationDeclaration(_Strict):
    """Two named points kept ``min_distance`` to ``max_distance`` (m) apart in the ground's
    transverse plane."""

    point_a: str
    point_b: str
    min_distance: float = Field(ge=0)
    max_distance: float = Field(2.0, gt=0)

    @model_validator(mode="after")
    def _ordered(self):
        if not self.min_distance < self.max_distance:
            raise ValueError(f"min_distance {self.min_distance} must be below max_distance {self.max_distance}")
        return self


class ModelDescription(_Strict):
    """A validated model description (module docstring); ``file`` is the TOML file it was read
    from (None when built in memory), which the builder's errors name."""

    _file: str | None = PrivateAttr(None)

    @property
    def file(self) -> str | None:
        return self._file

    name: str = Field(min_length=1)
    osim: str = Field(min_length=1)
    extra_sets: tuple[str, ...] = ()
    opensim4_rounding: bool = False
    skeleton: SkeletonSection = SkeletonSection()
    coordinates: tuple[str, ...] | None = None
    contact: ContactSection
    muscles: MuscleSection = MuscleSection()
    geometry: GeometrySection = GeometrySection()
    passive: PassiveSection = PassiveSection()
    actuators: dict[str, float] = {}
    residual_coordinates: tuple[str, ...] | None = None
    muscle_coordinates: tuple[str, ...] | None = None
    forward_coordinate: str = "pelvis_tx"
    separations: tuple[SeparationDeclaration, ...] = ()
    joint_damping: float = Field(0.0, ge=0)

    @model_validator(mode="after")
    def _separated_points_are_declared(self):
        pairs = [frozenset((s.point_a, s.point_b)) for s in self.separations]
        if len(set(pairs)) < len(pairs):
            raise ValueError("a pair of points is kept apart twice")
        for s in self.separations:
            for end in (s.point_a, s.point_b):
                if end not in self.contact.points:
                    raise ValueError(f"separation of {s.point_a!r} and {s.point_b!r}: no point {end!r} in "
                                     f"contact.points")
        return self

    def with_updates(self, prefix: str = "model", **sections) -> "ModelDescription":
        """A copy with the given sections' fields replaced, e.g.
        ``with_updates(muscles={"parameters": "generic"})``; the result is validated again (a
        ConfigError naming the field under ``prefix`` and this description's file)."""
        d = self.model_dump()
        for k, v in sections.items():
            d[k] = {**d[k], **v} if isinstance(v, dict) and isinstance(d.get(k), dict) else v
        try:
            out = ModelDescription.model_validate(d)
        except ValidationError as exc:
            raise pydantic_error(exc, self._file, prefix) from None
        out._file = self._file
        return out


def _model_names(cls=None) -> set[str]:
    """Class names of every pydantic model defined so far (a union branch's location tag)."""
    cls = cls or BaseModel
    out = set()
    for sub in cls.__subclasses__():
        out |= {sub.__name__} | _model_names(sub)
    return out


def _is_tag(part, models: set[str]) -> bool:
    """A location part pydantic adds for a union branch (``function-after[...]``, a constrained
    type's ``constrained-str``, one of the ``models``' class names), not a field of the file."""
    return isinstance(part, str) and ("[" in part or part.startswith("constrained-") or part in models)


def _field(loc, models: set[str]) -> str:
    out = ""
    for p in loc:
        if _is_tag(p, models):
            continue
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out


def _first_problem(exc: ValidationError, models: set[str]) -> dict:
    """The first problem of a validation error; where it lies in a union, the branch that got
    furthest into the value (an inline table's unknown key rather than "expected a string")."""
    errors = exc.errors()
    e = errors[0]
    tag = next((i for i, p in enumerate(e["loc"]) if _is_tag(p, models)), None)
    if tag is None:
        return e
    same = [x for x in errors if tuple(x["loc"][:tag]) == tuple(e["loc"][:tag])]
    return max(same, key=lambda x: len(x["loc"]))


def pydantic_error(exc: ValidationError, file=None, prefix: str = "") -> ConfigError:
    """The ConfigError of a pydantic validation error: its first problem's dotted field (under
    ``prefix``) and message, naming ``file``."""
    models = _model_names()   # once per error
    e = _first_problem(exc, models)
    where = _field(e["loc"], models) or "(table)"
    return ConfigError(f"{prefix}.{where}" if prefix and where != "(table)" else (prefix or where), e["msg"], file)


def description_from_dict(raw: dict, file=None, prefix: str = "") -> ModelDescription:
    """Validate a parsed description; ConfigError naming ``file`` and the dotted field (under
    ``prefix``, e.g. ``model``) of the first problem."""
    try:
        return ModelDescription.model_validate(raw)
    except ValidationError as exc:
        raise pydantic_error(exc, file, prefix) from None


def load_description(path: str | Path) -> ModelDescription:
    """The model description of the TOML file ``path``."""
    from ..tomlfile import read_toml

    path = Path(path)
    desc = description_from_dict(read_toml(path, "model description"), path)
    desc._file = str(path)
    return desc


@functools.lru_cache(maxsize=None)
def packaged_description(name: str) -> ModelDescription:
    """A description shipped with predgait (``predgait/models/<name>.toml``), read and checked
    once per process (descriptions are frozen)."""
    path = PACKAGED / f"{name}.toml"
    if not path.is_file():
        have = sorted(p.stem for p in PACKAGED.glob("*.toml"))
        raise ConfigError("model.kind", f"no packaged model description {name!r} (have: {', '.join(have)})")
    return load_description(path)
