"""Validated ``[model] kind = "gait2d"`` (aliases ``"planar"``, ``"osim"``) scenarios: any OpenSim
model with declared contact, inline (e.g. ``configs/gait2d_predictive.toml``) or as
``[model] description = "file.toml"`` (docs/model-description.md).

The layout is the one :func:`predgait.scenario_setup.setup_from_scenario` reads, one pydantic
model per table: ``[model]`` (:class:`ScenarioModel`: ``file``, ``forward_coordinate``,
``[model.muscles]``, ``[model.geometry]``, ``[model.contact]`` with ``[[model.contact.spheres]]``,
``[model.actuators]``; or :class:`DescribedModel`: ``description``), ``[problem]``
(:class:`ProblemSection`, :class:`TrackingProblem` for ``mode = "tracking"``; with
``[problem.bounds.q|qd|qdd]`` and ``[problem.bounds.data]``), ``[guess]`` (:class:`GuessSection`: ``kinds``, the multi-start
guesses, ``"data"`` and/or ``"quasi_random"``; ``file``, the coordinates of the data guess),
``[tracking]`` (:class:`TrackingSection`), ``[analysis]`` (:class:`AnalysisSection`: the measured
gait cycle of the figures) and ``[solver]`` (the typed
:class:`~predgait.solve.ipopt.SolverOptions`, IPOPT extras under ``[solver.extra]``). A field
left out takes the default of :mod:`predgait.scenario_setup` or of the model description. An
error names the file and the dotted field (``problem.final_time``,
``model.contact.spheres[2].radius``). Files of the data (``model.file``, ``guess.file``,
``tracking.coordinates``, ``tracking.external_loads``, ``problem.bounds.data.files``) are relative to the data root, a model
description to the scenario's folder. Units as in the file: angles in degrees, lengths m,
times s, forces N.

Overrides (``--set``) address a field by dotted path or unique leaf name
(``mesh_intervals=20``, ``solver.max_iter=500``, ``guess.kinds=["data"]``).
"""
from __future__ import annotations

import copy
import math
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Annotated, Literal

from pydantic import (AfterValidator, BaseModel, model_validator, ConfigDict, Field, Strict, StrictBool, StringConstraints,
                      ValidationError, ValidationInfo, field_validator)
from pydantic_core import PydanticCustomError

from . import paths
from .errors import ConfigError
from .problem.bounds import DATA_BOUND_DEFAULTS, DATA_BOUND_MIN_SAMPLES
from .problem.model_description import PACKAGED, PointDeclaration, SeparationDeclaration, load_description
from .solve.options import SolverOptions

__all__ = ["OsimScenario", "osim_scenario_from_dict", "known_paths", "check_against_model", "ScenarioModel",
           "DescribedModel", "ProblemSection", "TrackingProblem", "GuessSection", "TrackingSection",
           "OSIM_KINDS", "GUESS_KINDS", "PROBLEM_MODES"]

OSIM_KINDS = ("gait2d", "planar", "osim")
PROBLEM_MODES = ("symmetric_half_cycle", "full_cycle", "tracking")
GUESS_KINDS = ("data", "quasi_random")
_TOP_KEYS = ("name", "description", "data_root", "model", "problem", "guess", "solver", "tracking", "analysis")


@dataclass
class OsimScenario:
    """A validated scenario of an OpenSim model: ``raw`` is the checked table in the file's layout (paths
    absolute), ``guesses`` the multi-start kinds, ``solver`` the typed options."""

    name: str
    description: str
    data_root: Path
    raw: dict
    guesses: tuple[str, ...]
    solver: SolverOptions
    file: Path | None = None
    overrides: tuple[str, ...] = ()
    states: tuple[tuple[str, Path], ...] = ()   # (guess kind, saved solver state to continue)

    @property
    def kind(self) -> str:
        return "gait2d"

    def state_of(self, kind: str) -> Path | None:
        """The saved solver state the guess ``kind`` continues (``predgait simulate --resume``)."""
        return dict(self.states).get(kind)

    @property
    def mesh_intervals(self) -> int:
        return int(self.raw["problem"].get("mesh_intervals", 50))

    def with_mesh(self, n: int) -> "OsimScenario":
        """This scenario on ``n`` mesh intervals (a mesh-continuation stage)."""
        raw = copy.deepcopy(self.raw)
        raw["problem"]["mesh_intervals"] = int(n)
        return replace(self, raw=raw, states=())   # a saved state belongs to the problem's own mesh

    def to_dict(self) -> dict:
        """The effective scenario as JSON-able data."""
        d = copy.deepcopy(self.raw)
        d["solver"] = {k: v for k, v in asdict(self.solver).items() if v is not None}
        return {"name": self.name, "description": self.description, "data_root": str(self.data_root), **d}

    def portable_dict(self) -> dict:
        """:meth:`to_dict` with every path under the data root, the scenario's folder or the
        package's model descriptions written relative to it (``data:``, ``scenario:``,
        ``package:`` prefixes) and the data root left out: what the study's fingerprint of this
        scenario reads, the same wherever the checkout and the data lie."""
        roots = [("data:", Path(self.data_root))]
        if self.file is not None:
            roots.append(("scenario:", Path(self.file).parent))
        roots.append(("package:", PACKAGED))

        def rel(v):
            if isinstance(v, dict):
                return {k: rel(x) for k, x in v.items()}
            if isinstance(v, list):
                return [rel(x) for x in v]
            if isinstance(v, str) and v.startswith("/"):
                for tag, root in roots:
                    for a, b in ((Path(v), root), (Path(v).resolve(), root.resolve())):
                        if a.is_relative_to(b):
                            return tag + a.relative_to(b).as_posix()
            return v
        d = self.to_dict()
        d.pop("data_root", None)
        return rel(d)

    def to_toml(self) -> str:
        """TOML text of :meth:`to_dict` (readable by :func:`predgait.scenario.load_scenario`)."""
        from .tomlfile import toml_text

        head = "" if not self.file else (f"effective scenario of {self.file}" +
                                         (f" with --set {' '.join(self.overrides)}" if self.overrides else ""))
        return toml_text(self.to_dict(), head)


# --------------------------------------------------------------------------- value types
def _ordered(v: list) -> list:
    if not v[0] < v[1]:
        raise PydanticCustomError("interval", "lower bound {lo} must be below upper bound {up}",
                                  {"lo": v[0], "up": v[1]})
    return v


def _time_range(v: list) -> list:
    if not 0 < v[0] <= v[2] <= v[1]:
        raise PydanticCustomError("time_range", "need 0 < lower <= guess <= upper (s), got {got}", {"got": v})
    return v


def _data_file(v: str, info: ValidationInfo) -> str:
    """The absolute path of an existing file named relative to the data root (the validation
    context's ``root``, else :func:`predgait.paths.data_root`)."""
    root = paths.data_root((info.context or {}).get("root"))
    p = paths.data_file(Path(v).expanduser(), root)      # a default root's missing repository comes from the cache
    if not p.is_file():
        raise PydanticCustomError("no_file", "{path} is not a file (relative paths are relative to the data root "
                                             "{root})", {"path": str(p), "root": str(root)})
    return str(p)


def _repeated(items: list):
    """The first item listed a second time, else None."""
    return next((x for i, x in enumerate(items) if x in items[:i]), None)


Text = Annotated[str, StringConstraints(strict=True, min_length=1)]     # a non-empty string
Number = Annotated[float, Strict()]               # an int or a float (no bool, no string); finite by the config
Count = Annotated[int, Strict()]
Positive = Annotated[Number, Field(gt=0)]
NonNegative = Annotated[Number, Field(ge=0)]
Interval = Annotated[list[Number], Field(min_length=2, max_length=2), AfterValidator(_ordered)]   # [lower, upper]
TimeRange = Annotated[list[Number], Field(min_length=3, max_length=3), AfterValidator(_time_range)]
DataFile = Annotated[Text, AfterValidator(_data_file)]


def _data_path(v: str, info: ValidationInfo) -> str:
    """The absolute path of an existing file or folder named relative to the data root."""
    root = paths.data_root((info.context or {}).get("root"))
    p = paths.data_file(Path(v).expanduser(), root)
    if not p.exists():
        raise PydanticCustomError("no_path", "{path} does not exist (relative paths are relative to the data root "
                                             "{root})", {"path": str(p), "root": str(root)})
    return str(p)


DataPath = Annotated[Text, AfterValidator(_data_path)]
ModelKind = Literal[OSIM_KINDS]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


# --------------------------------------------------------------------------- [model]
class MuscleOptions(_Strict):
    """``[model.muscles]`` of an inline model: its muscles as rigid-tendon DeGroote 2016 muscles
    (compliant tendons need the passive torques and metabolic constants of a model description)."""

    curves: Literal["opensim", "spec"] | None = None
    tendon: Literal["rigid"] | None = None
    ignore_passive_fiber_force: StrictBool | None = None
    active_force_width_scale: Positive | None = None
    fiber_damping: NonNegative | None = None


class DescribedMuscles(MuscleOptions):
    """``[model.muscles]`` beside a ``description``: the fields that replace the description's own,
    rigid or compliant tendons (docs/model-description.md)."""

    tendon: Literal["rigid", "compliant"] | None = None
    tendon_stiffness: Positive | None = None
    parameters: Text | None = None
    edits: dict[str, dict[str, Positive]] | None = None


class GeometryOptions(_Strict):
    """``[model.geometry]``: the fitted muscle-path polynomials (``ranges_deg``: coordinate →
    [min, max], degrees; ``envelope``: the others over the gait envelope, default true)."""

    samples: Annotated[Count, Field(ge=8)] | None = None
    seed: Annotated[Count, Field(ge=0)] | None = None
    ranges_deg: dict[str, Interval] = {}
    envelope: Annotated[bool, Strict()] | None = None


class ContactSphere(_Strict):
    """A contact sphere: ``center`` (m, in the frame of ``body``) and ``radius`` (m)."""

    name: Text
    body: Text
    center: Annotated[list[Number], Field(min_length=3, max_length=3)]
    radius: Positive


class ContactOptions(_Strict):
    """``[model.contact]``: the parameters shared by all spheres (N/m, s/m, m/s) and the spheres."""

    stiffness: NonNegative | None = None
    dissipation: NonNegative | None = None
    static_friction: NonNegative | None = None
    dynamic_friction: NonNegative | None = None
    viscous_friction: NonNegative | None = None
    transition_velocity: NonNegative | None = None
    hertz_smoothing: NonNegative | None = None
    hunt_crossley_smoothing: NonNegative | None = None
    constant_contact_force: NonNegative | None = None
    friction_law: Literal["reference", "smooth"] | None = None
    friction_smoothing: NonNegative | None = None
    spheres: list[ContactSphere] = Field([], validate_default=True)

    @field_validator("spheres", mode="before")
    @classmethod
    def _declared(cls, v):
        if not isinstance(v, list) or not v:
            raise PydanticCustomError("no_spheres", "declare at least one [[model.contact.spheres]] (name, body, "
                                                    "center, radius)")
        return v

    @field_validator("spheres")
    @classmethod
    def _unique(cls, v):
        if (name := _repeated([s.name for s in v])) is not None:
            raise PydanticCustomError("duplicate", "sphere {name} is declared twice", {"name": repr(name)})
        return v


class ScenarioModel(_Strict):
    """An inline ``[model]``: the ``.osim`` ``file`` (relative to the data root), its muscles,
    muscle-path geometry, contact and the extra ``actuators`` (coordinate → optimal force, N·m or
    N). A ``[model]`` with ``description`` is a :class:`DescribedModel`."""

    kind: ModelKind
    file: DataFile
    forward_coordinate: Text | None = None
    muscles: MuscleOptions = MuscleOptions()
    geometry: GeometryOptions = GeometryOptions()
    contact: ContactOptions = Field({}, validate_default=True)
    actuators: dict[str, Positive] = {}


class DescribedModel(_Strict):
    """``[model] description = "file.toml"``: the model description of that file (relative to the
    scenario's folder), read when validated (its errors name that file). ``points`` and
    ``separations`` add named body points and their transverse-plane separations
    (docs/model-description.md) to the description's own, for a problem that keeps the feet apart
    where another problem of the same model does not; ``muscles`` and ``joint_damping``
    (N·m·s/rad) replace the description's, e.g. compliant tendons for a prediction of a model that
    is tracked with rigid ones."""

    kind: ModelKind
    description: Text
    points: dict[str, PointDeclaration] = {}
    separations: list[SeparationDeclaration] = []
    muscles: DescribedMuscles = DescribedMuscles()
    joint_damping: NonNegative | None = None

    @field_validator("description")
    @classmethod
    def _described(cls, v, info: ValidationInfo):
        p = Path(v).expanduser()
        p = (p if p.is_absolute() else (info.context or {}).get("base", Path.cwd()) / p).resolve()
        if not p.is_file() and (PACKAGED / f"{v}.toml").is_file():   # a description shipped with predgait
            p = PACKAGED / f"{v}.toml"
        load_description(p)   # a bad description is reported now, naming its file
        return str(p)


# --------------------------------------------------------------------------- [problem]
class RateBounds(BaseModel):
    """Bounds of the speeds (deg/s, m/s) or accelerations (deg/s², m/s²) by kind of coordinate,
    and of single coordinates (by name, or by name without the side suffix)."""

    model_config = ConfigDict(extra="allow", frozen=True, allow_inf_nan=False)
    rotational: Interval | None = None
    translational: Interval | None = None

    @model_validator(mode="after")
    def _per_coordinate(self):
        for k, v in (self.model_extra or {}).items():
            ok = isinstance(v, list) and len(v) == 2 and all(
                isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)
            if not ok or not v[0] < v[1]:
                raise ValueError(f"{k}: expected [lower, upper] with lower below upper, got {v!r}")
        return self


class _Window(_Strict):
    start_time: NonNegative | None = None
    end_time: Positive | None = None

    @model_validator(mode="after")
    def _window(self):
        if self.start_time is not None and self.end_time is not None and self.end_time <= self.start_time:
            raise ValueError(f"end_time {self.end_time} s must lie after start_time {self.start_time} s")
        return self


class DataSource(_Window):
    """One measured file of ``[problem.bounds.data]`` with settings of its own: ``file``
    (.sto/.mot, or a predictcpgait ReferenceTracking.mat), ``cutoff_hz``, the window
    (``start_time``, ``end_time``, s) and ``in_degrees`` (the angle unit of a header that does not
    say); unset: the section's."""

    file: DataFile
    cutoff_hz: Positive | None = None
    in_degrees: StrictBool | None = None


class DataBounds(_Window):
    """``[problem.bounds.data]``: bounds of q, q̇ and q̈ from measured coordinates by the rule of
    docs/formulation.md, "Bounds". The ``files`` (paths relative to the data root, or
    :class:`DataSource` tables) between ``start_time`` and ``end_time`` (s, default: all samples)
    are filtered at ``cutoff_hz``, resampled to ``samples`` points with spline derivatives (q̈
    filtered at 10 Hz), left and right pooled, and each range widened on each side by ``widen`` =
    [q, q̇, q̈] times its width. ``in_degrees``: the angle unit of files whose header does not say."""

    files: Annotated[list[DataFile | DataSource], Field(min_length=1)]
    cutoff_hz: Positive = DATA_BOUND_DEFAULTS["cutoff_hz"]
    samples: Annotated[Count, Field(ge=DATA_BOUND_MIN_SAMPLES)] = DATA_BOUND_DEFAULTS["samples"]
    widen: Annotated[list[NonNegative], Field(min_length=3, max_length=3)] = list(DATA_BOUND_DEFAULTS["widen"])
    in_degrees: StrictBool | None = None


class Bounds(_Strict):
    """``[problem.bounds]``: ``q`` (coordinate, or its name without the side suffix → [lower,
    upper], deg or m), ``qd`` and ``qdd``, and ``data``, the bounds derived from measured
    coordinates (:class:`DataBounds`). A coordinate's own entry wins over the data, the data over
    an entry by kind (``rotational``, ``translational``) and over the model's range."""

    q: dict[str, Interval] = {}
    qd: RateBounds = RateBounds()
    qdd: RateBounds = RateBounds()
    data: DataBounds | None = None


class SpasticitySection(_Strict):
    """``[problem.spasticity]``: force and force-rate feedback on the spastic muscles
    (docs/formulation.md, "Impairments") with the ``gains`` of a ``gains.json`` of ``predgait
    estimate spasticity`` or of a folder of the reference's estimation outputs (relative to the
    data root). Compliant tendons only."""

    gains: DataPath


class KinematicsTrackingSection(_Strict):
    """``[problem.kinematics_tracking]``: the kinematics-tracking term (docs/formulation.md, "Cost"),
    ``weight`` · Σ (scaled q error)² (not per distance), towards the ``coordinates`` (in this
    order) of a measured trajectory: ``file`` (relative to the data root), ``cutoff_hz``,
    ``in_degrees``, preprocessed on ``samples`` points (default: the mesh) and resampled to the
    mesh; ``zero``: coordinates held at zero (they may be missing from the file)."""

    weight: Positive
    file: DataFile
    coordinates: Annotated[list[Text], Field(min_length=1)]
    cutoff_hz: Positive | None = None
    in_degrees: StrictBool | None = None
    samples: Annotated[Count, Field(ge=DATA_BOUND_MIN_SAMPLES)] | None = None
    zero: list[Text] = []


class ProblemSection(_Strict):
    """``[problem]`` of a predictive scenario: ``final_time`` = [lower, upper, guess] (s), the
    imposed ``speed`` (m/s), the cost's weights and the bounds. ``mode = "tracking"`` is a
    :class:`TrackingProblem`."""

    mode: Literal[PROBLEM_MODES] = "symmetric_half_cycle"
    initial_time: NonNegative | None = None
    final_time: TimeRange | None = None
    exclude: list[Text] | None = None
    antisymmetric: list[Text] | None = None
    mesh_intervals: Annotated[Count, Field(ge=2)] | None = None
    speed: Positive | None = None
    excitation_weight: NonNegative | None = None
    excitation_exponent: Positive | None = None
    acceleration_weight: NonNegative | None = None
    metabolic_weight: NonNegative | None = None
    metabolic_exponent: Positive | None = None
    activation_weight: NonNegative | None = None
    activation_exponent: Positive | None = None
    actuator_weight: NonNegative | None = None
    actuator_exponent: Positive | None = None
    actuator_mean: Annotated[bool, Strict()] | None = None
    passive_torque_weight: NonNegative | None = None
    rates_weight: NonNegative | None = None
    synergies: Annotated[Count, Field(ge=0)] | None = None
    spasticity: SpasticitySection | None = None
    kinematics_tracking: KinematicsTrackingSection | None = None
    speed_end_offset: Annotated[Count, Field(ge=0)] | None = None
    collocation_degree: Annotated[Count, Field(ge=1, le=5)] | None = None
    bounds: Bounds = Bounds()

    @field_validator("initial_time")
    @classmethod
    def _tracking_only(cls, v, info: ValidationInfo):
        if info.data.get("mode", "tracking") != "tracking":
            raise PydanticCustomError("fixed_window", "only a tracking problem has a fixed window")
        return v


#: [problem] fields of a predictive problem only: the symmetry, the imposed speed and the cost terms
PREDICTIVE_ONLY = tuple(k for k in ProblemSection.model_fields
                        if k not in ("mode", "initial_time", "final_time", "exclude", "mesh_intervals", "bounds"))


class TrackingProblem(ProblemSection):
    """``[problem]`` with ``mode = "tracking"``: the tracked window ``initial_time`` to
    ``final_time`` (s)."""

    mode: Literal["tracking"]
    initial_time: NonNegative
    final_time: Number

    @model_validator(mode="after")
    def _no_predictive_fields(self):
        given = [k for k in PREDICTIVE_ONLY if getattr(self, k) is not None]
        if given:
            raise ValueError(f"{given} belong to a predictive problem; a tracking problem's weights are in [tracking]")
        return self

    @field_validator("final_time")
    @classmethod
    def _after_start(cls, v, info: ValidationInfo):
        t0 = info.data.get("initial_time")
        if t0 is not None and v <= t0:
            raise PydanticCustomError("window", "the tracked window must end after problem.initial_time {t0} s, "
                                                "got {end} s", {"t0": t0, "end": v})
        return v


# --------------------------------------------------------------------------- [guess], [tracking]
def _unique_kinds(v: list) -> list:
    if (kind := _repeated(v)) is not None:
        raise PydanticCustomError("duplicate", "guess {kind} is listed twice", {"kind": repr(kind)})
    return v


def _guess_kind(v: str, info: ValidationInfo) -> str:
    labels = list(info.data.get("trajectories", {}))
    if v not in (*GUESS_KINDS, *labels):
        raise PydanticCustomError("guess_kind", "Input should be 'data' or 'quasi_random' or a label of "
                                                "guess.trajectories {labels}, got {kind}",
                                  {"kind": repr(v), "labels": labels})
    return v


class TrajectoryGuess(_Strict):
    """``[guess.trajectories.<label>]``: a guess of q, q̇ and q̈ from a measured trajectory (the
    reference's data-informed guesses, docs/formulation.md, "Initial guesses"): ``file``
    (.sto/.mot or a predictcpgait ReferenceTracking.mat, relative to the data root), filtered at
    ``cutoff_hz``, preprocessed on ``samples`` points (default: the mesh) and resampled to the mesh;
    ``zero``: coordinates held at zero; every other variable at its default guess."""

    file: DataFile
    cutoff_hz: Positive | None = None
    in_degrees: StrictBool | None = None
    samples: Annotated[Count, Field(ge=DATA_BOUND_MIN_SAMPLES)] | None = None
    zero: list[Text] = []


class GuessSection(_Strict):
    """``[guess]``: the multi-start ``kinds`` (``"data"``, ``"quasi_random"`` or the label of one
    of the ``trajectories``); for ``"data"`` the coordinates ``file`` (.sto/.mot, relative to the
    data root, read when validated), the coordinates ``hold`` at the model's default and the
    ``start_time`` (s) of the data used."""

    trajectories: dict[Text, TrajectoryGuess] = {}
    kinds: Annotated[list[Annotated[Text, AfterValidator(_guess_kind)]], Field(min_length=1),
                     AfterValidator(_unique_kinds)] = ["data"]
    file: Text | None = Field(None, validate_default=True)
    hold: list[Text] | None = None
    start_time: NonNegative | None = None

    @field_validator("trajectories")
    @classmethod
    def _labels(cls, v):
        taken = sorted(set(v) & set(GUESS_KINDS))
        if taken:
            raise PydanticCustomError("label", "{labels} name guess kinds of their own", {"labels": taken})
        return v

    @field_validator("file")
    @classmethod
    def _data_guess(cls, v, info: ValidationInfo):
        if "data" not in info.data.get("kinds", ()):
            return v
        if v is None:
            raise PydanticCustomError("missing", "the 'data' guess needs a coordinates file (.sto/.mot)")
        from .data.motion import read_motion

        path = _data_file(v, info)
        read_motion(path)   # a bad file is reported now, before any run
        return path


class TrackingSection(_Strict):
    """``[tracking]``: the measured ``coordinates`` (.sto/.mot) and ``external_loads`` (OpenSim
    ExternalLoads .xml, optional), both relative to the data root, the weights (state, per-state,
    control effort, GRF), the initial-state tolerances (rad or m; per s) and whether the states
    are periodic."""

    coordinates: DataFile
    external_loads: DataFile | None = None
    state_weight: NonNegative = 0.05
    state_weights: dict[str, NonNegative] = {}
    control_weight: NonNegative = 0.1
    grf_weight: NonNegative = 5e-3
    initial_value_tolerance: Positive = 0.05
    initial_speed_tolerance: Positive = 0.1
    periodic: Annotated[bool, Strict()] = False


# --------------------------------------------------------------------------- [analysis]
class MeasuredSection(_Strict):
    """``[analysis.measured]``: the measured gait cycle the results are drawn and measured against
    (docs/moco-walk3d.md, "The measured gait"): ``coordinates`` (.sto/.mot) and ``external_loads``
    (OpenSim ExternalLoads .xml), both relative to the data root, over one periodic gait cycle from
    ``start_time`` to ``end_time`` (s). A foot strikes where its vertical GRF rises through 30 N,
    the threshold of the gait measures (docs/formulation.md, "Gait measures")."""

    coordinates: DataFile
    external_loads: DataFile
    start_time: NonNegative
    end_time: Positive

    @model_validator(mode="after")
    def _window(self):
        if not self.end_time > self.start_time:
            raise ValueError(f"end_time {self.end_time} s must lie after start_time {self.start_time} s")
        return self


class AnalysisSection(_Strict):
    """``[analysis]``: how the results are analysed (``measured``: :class:`MeasuredSection`)."""

    measured: MeasuredSection | None = None


# --------------------------------------------------------------------------- the scenario
def _validated(cls: type[_Strict], table, where: str, file, context: dict) -> _Strict:
    from .problem.model_description import pydantic_error

    try:
        return cls.model_validate(table, context=context)
    except ValidationError as exc:
        raise pydantic_error(exc, file, where) from None


def osim_scenario_from_dict(raw: dict, file=None, overrides: tuple[str, ...] = ()) -> OsimScenario:
    """Validate a parsed scenario of an OpenSim model (module docstring); relative data paths resolve against
    ``data_root`` (a folder relative to the file), else :func:`predgait.paths.data_root`."""
    from .scenario_checks import check_keys, relative_path, solver_table

    file = None if file is None else Path(file).resolve()
    check_keys(raw, _TOP_KEYS, "", file)
    base = file.parent if file else Path.cwd()
    root = relative_path(raw["data_root"], "data_root", base, file) if "data_root" in raw else paths.data_root()
    if not root.is_dir():
        raise ConfigError("data_root", f"{root} is not a folder", file)
    name = raw.get("name", file.stem if file else "gait2d")
    if not isinstance(name, str) or not name:
        raise ConfigError("name", f"expected a non-empty string, got {name!r}", file)
    desc = raw.get("description", "")
    if not isinstance(desc, str):
        raise ConfigError("description", f"expected a string, got {desc!r}", file)
    ctx = {"root": root, "base": base}
    m, p, g = raw.get("model", {}), raw.get("problem", {}), raw.get("guess", {})
    described = isinstance(m, dict) and "description" in m
    model = _validated(DescribedModel if described else ScenarioModel, m, "model", file, ctx)
    tracking = isinstance(p, dict) and p.get("mode") == "tracking"
    problem = _validated(TrackingProblem if tracking else ProblemSection, p, "problem", file, ctx)
    guess = _validated(GuessSection, g, "guess", file, ctx)
    solver = solver_table(check_keys(raw.get("solver", {}), [f.name for f in fields(SolverOptions)], "solver", file),
                     file)
    # the tables as written, the files checked made absolute
    checked = copy.deepcopy({"model": m, "problem": p, "guess": g})
    if described:
        checked["model"] = model.model_dump()
    else:
        checked["model"]["file"] = model.file
    if "file" in g:
        checked["guess"]["file"] = guess.file
    if guess.trajectories:
        checked["guess"]["trajectories"] = {k: t.model_dump(exclude_none=True) for k, t in guess.trajectories.items()}
    if problem.bounds.data is not None:
        checked["problem"]["bounds"]["data"] = problem.bounds.data.model_dump(exclude_none=True)
    for key in ("spasticity", "kinematics_tracking"):   # their files made absolute
        if getattr(problem, key, None) is not None:
            checked["problem"][key] = getattr(problem, key).model_dump(exclude_none=True)
    if tracking:
        if raw.get("tracking") is None:
            raise ConfigError("tracking", "missing: a tracking problem needs a [tracking] table", file)
        checked["tracking"] = _validated(TrackingSection, raw["tracking"], "tracking", file, ctx).model_dump(
            exclude_none=True)
    elif "tracking" in raw:
        raise ConfigError("tracking", "a [tracking] table needs problem.mode = 'tracking'", file)
    if "analysis" in raw:
        checked["analysis"] = _validated(AnalysisSection, raw["analysis"], "analysis", file, ctx).model_dump(
            exclude_none=True)
    return OsimScenario(name, desc, root, checked, tuple(guess.kinds), solver, file, tuple(overrides))


def known_paths(raw: dict) -> list[str]:
    """Dotted paths an override may set: the schema's fields that hold a value (not a table) plus
    every leaf present in ``raw``."""
    out = ["name", "description", "data_root", "model.kind", "model.file", "model.forward_coordinate",
           "model.description", "model.joint_damping"]
    out += [f"guess.{k}" for k in GuessSection.model_fields]
    out += [f"problem.{k}" for k in ProblemSection.model_fields
            if k not in ("bounds", "spasticity", "kinematics_tracking")]
    out += ["problem.spasticity.gains"] + [f"problem.kinematics_tracking.{k}"
                                           for k in KinematicsTrackingSection.model_fields]
    out += [f"problem.bounds.data.{k}" for k in DataBounds.model_fields]
    out += [f"model.muscles.{k}" for k in DescribedMuscles.model_fields]
    out += [f"model.contact.{k}" for k in ContactOptions.model_fields if k != "spheres"]
    out += ["model.geometry.samples", "model.geometry.seed"]
    out += [f"solver.{f.name}" for f in fields(SolverOptions)]
    out += [f"tracking.{k}" for k in TrackingSection.model_fields]
    out += [f"analysis.measured.{k}" for k in MeasuredSection.model_fields]

    def walk(t, pre):
        for k, v in t.items():
            p = f"{pre}.{k}" if pre else k
            if isinstance(v, dict):
                walk(v, p)
            elif p not in out and not (isinstance(v, list) and v and isinstance(v[0], dict)):
                out.append(p)
    walk(raw, "")
    return out


def check_against_model(sc: OsimScenario, coordinates, bodies) -> None:
    """Names in the scenario that must exist in the model (bounds, ranges, actuators, labels,
    sphere bodies): ConfigError naming the field otherwise."""
    def fail(where, msg):
        raise ConfigError(where, msg, sc.file)

    coords = set(coordinates)
    stems = {x[:-2] for x in coords if x[-2:] in ("_l", "_r")}
    p, m = sc.raw["problem"], sc.raw["model"]
    if "description" in m:   # its own names are checked when its system is built
        for k, pt in m.get("points", {}).items():
            if pt["body"] not in bodies:
                fail(f"model.points.{k}.body", f"no body {pt['body']!r} in the model")
        m = {}
    for block in ("q", "qd", "qdd"):
        for k in p.get("bounds", {}).get(block, {}):
            if k not in coords and k not in stems and (block == "q" or k not in ("rotational", "translational")):
                fail(f"problem.bounds.{block}.{k}", f"no coordinate (or side-free stem) {k!r} in the model: "
                                                    f"{sorted(coords)}")
    for where, names in (("model.geometry.ranges_deg", m.get("geometry", {}).get("ranges_deg", {})),
                         ("model.actuators", m.get("actuators", {})), ("problem.exclude", p.get("exclude", [])),
                         ("problem.antisymmetric", p.get("antisymmetric", []))):
        for k in names:
            if k not in coords:
                fail(f"{where}.{k}" if isinstance(names, dict) else where, f"no coordinate {k!r} in the model")
    for k in sc.raw.get("guess", {}).get("hold", []):
        if k not in coords:
            fail("guess.hold", f"no coordinate {k!r} in the model")
    for k in (sc.raw.get("tracking") or {}).get("state_weights", {}):
        if k.removesuffix("/speed") not in coords:
            fail(f"tracking.state_weights.{k}", f"no state {k!r} in the model (a coordinate, or "
                                                f"'<coordinate>/speed')")
    if "description" not in sc.raw["model"] and m.get("forward_coordinate", "pelvis_tx") not in coords:
        fail("model.forward_coordinate", f"no coordinate {m.get('forward_coordinate')!r} in the model")
    for i, s in enumerate(m.get("contact", {}).get("spheres", [])):
        if s["body"] not in bodies:
            fail(f"model.contact.spheres[{i}].body", f"no body {s['body']!r} in the model")
