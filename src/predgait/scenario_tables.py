"""The tables of an OpenSim-model scenario, one pydantic model each (read by
:mod:`predgait.scenario_osim`): ``[model]`` (:class:`ScenarioModel`, or :class:`DescribedModel`
beside a ``description``), ``[problem]`` (:class:`ProblemSection`, :class:`TrackingProblem`, with
their bounds and impairments), ``[guess]`` (:class:`GuessSection`), ``[tracking]``
(:class:`TrackingSection`) and ``[analysis]`` (:class:`AnalysisSection`), and the value types they
share. Units as in the file: angles in degrees, lengths m, times s, forces N; data files are
relative to the data root (the validation context's ``root``), a description to the scenario's
folder (``base``).
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import (AfterValidator, BaseModel, model_validator, ConfigDict, Field, Strict, StrictBool, StringConstraints,
                      ValidationInfo, field_validator)
from pydantic_core import PydanticCustomError

from . import paths
from .problem.bounds import DATA_BOUND_DEFAULTS, DATA_BOUND_MIN_SAMPLES
from .problem.model_description import PACKAGED, PointDeclaration, SeparationDeclaration, load_description

OSIM_KINDS = ("gait2d", "planar", "osim")
PROBLEM_MODES = ("symmetric_half_cycle", "full_cycle", "tracking")
GUESS_KINDS = ("data", "quasi_random")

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

    @field_validator("parameters")
    @classmethod
    def _parameter_file(cls, v, info: ValidationInfo):
        """A parameter set's name, or an MTParameters .mat file (relative to the data root) that
        exists and reads; the value itself is kept as written."""
        if v is None or v in ("personalized", "generic", "osim", "none"):
            return v
        path = _data_file(v, info)
        if not path.endswith(".mat"):
            raise PydanticCustomError("no_mat", "{path} is not an MTParameters .mat file", {"path": path})
        from .data.predictcpgait import load_mt_parameters

        load_mt_parameters(path)   # a bad file is reported now (DataError naming it)
        return v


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
    data root). Compliant tendons only. A gains.json is read when the scenario is, so that a bad
    file is reported before any run (DataError naming the file and field)."""

    gains: DataPath

    @field_validator("gains")
    @classmethod
    def _readable(cls, v):
        if Path(v).is_file():
            from .data.neuro import load_gains_json

            load_gains_json(v)
        return v


class KinematicsTrackingSection(_Strict):
    """``[problem.kinematics_tracking]``: the kinematics-tracking term (docs/formulation.md, "Cost"),
    ``weight`` · Σ (scaled q error)² (not per distance), towards the ``coordinates`` (in this
    order) of a measured trajectory: ``file`` (relative to the data root), ``cutoff_hz``,
    ``in_degrees``, preprocessed on ``samples`` points (default: the mesh) and resampled to the
    mesh; ``zero``: coordinates held at zero (they may be missing from the file). ``weight = 0``
    declares the reference without the term (a study's tracking cases set the weight)."""

    weight: NonNegative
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


def _guess_kind(v, info: ValidationInfo):
    labels = list(info.data.get("trajectories", {}))
    if isinstance(v, dict):   # an earlier result: read by predgait.scenario_guesses.folder_guess
        return v
    if not isinstance(v, str):
        raise PydanticCustomError("guess", "expected a guess name ('data', 'quasi_random', a label of "
                                           "guess.trajectories) or a table naming an earlier result (previous, run or resume), got {kind}",
                                  {"kind": repr(v)})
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
    """``[guess]``: the multi-start ``kinds`` (``"data"``, ``"quasi_random"``, the label of one
    of the ``trajectories``, or a table naming an earlier result, :mod:`predgait.scenario_guesses`);
    for ``"data"`` the coordinates ``file`` (.sto/.mot, relative to the data root, read when
    validated), the coordinates ``hold`` at the model's default and the ``start_time`` (s) of the
    data used; ``warm_start_zero``: the coordinates a kinematics warm start from an earlier solution
    starts at zero (the reference's trunk)."""

    trajectories: dict[Text, TrajectoryGuess] = {}
    kinds: Annotated[list[Annotated[Any, AfterValidator(_guess_kind)]], Field(min_length=1),
                     AfterValidator(_unique_kinds)] = ["data"]
    warm_start_zero: list[Text] = []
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


class LabSection(_Strict):
    """``[analysis.lab]``: the subject's processed gait-lab data in the predictcpgait layout
    (docs/formulation.md, "Gait measures"): ``right`` and ``left`` (ExperimentalData .mat: mean ± SD of
    joint angles, GRFs and EMG over the lab's gait cycles), ``synergies`` (Synergies.mat, the
    synergies extracted from its EMG), ``emg`` (muscle stem → EMG channel stem, side letter
    prefixed), ``joints`` (coordinate stem → figure title, in panel order); files relative to the
    data root."""

    right: DataFile
    left: DataFile
    synergies: DataFile | None = None
    emg: dict[Text, Text] = {}
    joints: dict[Text, Text] = {}


class AnalysisSection(_Strict):
    """``[analysis]``: how the results are analysed, against ``measured`` (:class:`MeasuredSection`,
    a measured cycle) or ``lab`` (:class:`LabSection`, the lab's processed gait);
    ``right_heel_strike_threshold`` (N): the vertical GRF the right heel strike that cuts the cycle
    rises through (default 30 N, docs/formulation.md, "Gait measures"; the seed's case 34 uses 28 N)."""

    measured: MeasuredSection | None = None
    lab: LabSection | None = None
    right_heel_strike_threshold: Positive | None = None

    @model_validator(mode="after")
    def _one_reference(self):
        if self.measured is not None and self.lab is not None:
            raise ValueError("give the measured gait once: [analysis.measured] or [analysis.lab]")
        return self
