"""TOML scenarios: one file fully determines a predictive-simulation run.

A scenario file (see ``configs/*.toml``) has the top-level keys ``name``, ``description``,
``data_root`` and ``guesses`` and the tables ``[model]``, ``[problem]`` (with
``[problem.weights]``) and ``[solver]`` (with an optional free ``[solver.extra]`` of IPOPT
options). :func:`load_scenario` reads it into a typed :class:`Scenario`, checking every field:
an unknown key, a value of the wrong type or out of range raises
:class:`~predgait.errors.ConfigError` naming the dotted field (``problem.weights.activation``,
``guesses[1].previous``) and the file.

Overrides (``predgait simulate --set key=value``) address a field by its dotted path
(``problem.mesh_intervals=30``) or by its leaf name when that name is unique
(``mesh_intervals=30``). The value is a TOML literal (``30``, ``1e-3``, ``true``,
``"generic"``, ``["td"]``); a value that is not valid TOML is taken as a plain string, so
``model.muscle_parameters=generic`` works too.

Relative paths (``data_root``, ``model.muscle_parameters``, ``guesses[i].previous``) are
relative to the scenario file's folder (the current folder for a scenario without a file). A
path the run writes (``solver.extra.output_file``, IPOPT's log) is relative to the result folder
and must stay inside it (:func:`~predgait.scenario_checks.result_file`; :mod:`predgait.study.outputs`).

:func:`load_scenario` dispatches on ``[model] kind``: ``"cp_child"`` (default) gives a
:class:`Scenario`; ``"gait2d"`` (aliases ``"planar"``, ``"osim"``: any OpenSim model with declared contact, inline or
as a model description file, docs/model-description.md)
a :class:`~predgait.scenario_osim.OsimScenario`, validated the same way.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

try:
    import tomllib
except ImportError:  # Python 3.10
    import tomli as tomllib

from . import paths
from .errors import ConfigError
from .scenario_checks import check_keys, choice, relative_path, relocated, solver_table, typed_table
from .scenario_guesses import NAME_RE, TRAJECTORIES_FILE, WARM_KINDS, GuessSpec, guess_list
from .tomlfile import read_toml, toml_text
from .problem.settings import ProblemSettings, Weights
from .solve.options import SolverOptions

__all__ = ["Scenario", "ModelSpec", "GuessSpec", "load_scenario", "scenario_from_dict", "apply_overrides",
           "parse_override", "TRAJECTORIES_FILE", "WARM_KINDS"]

MODEL_KINDS = ("cp_child",)
#: Kinds read by :mod:`predgait.scenario_osim` (any OpenSim model with declared contact).
OSIM_KINDS = ("gait2d", "planar", "osim")
MUSCLE_PARAMETER_SETS = ("personalized", "generic")
FRICTION_LAWS = ("reference", "smooth")
DATA_GUESSES = ("td", "cp")
#: ProblemSettings fields a scenario does not expose: the child's contact-body separations are
#: fixed by the system (docs/formulation.md, "Transcription", constraint 6), so a value here
#: would have no effect.
_PROBLEM_HIDDEN: tuple[str, ...] = ()
_TOP_KEYS = ("name", "description", "data_root", "model", "problem", "guesses", "solver", "analysis")
_MODEL_KEYS = ("kind", "muscle_parameters", "contact_friction", "muscle_edits", "spasticity_gains")


@dataclass(frozen=True)
class ModelSpec:
    """Which model: ``kind`` (only ``"cp_child"``, the predictcpgait child), ``muscle_parameters``
    (``"personalized"``, ``"generic"`` or an absolute path to an MTParameters .mat file) and the
    contact ``contact_friction`` law (``"reference"``: the C++ model's; ``"smooth"``)."""

    kind: str = "cp_child"
    muscle_parameters: str = "personalized"
    contact_friction: str = "reference"
    muscle_edits: dict = field(default_factory=dict)   # muscle or stem -> {parameter: factor}
    spasticity_gains: str | None = None   # a gains.json of `predgait estimate spasticity` (None: the stored gains)


@dataclass(frozen=True)
class AnalysisSpec:
    """How a result is analysed: ``right_heel_strike_threshold`` (N), the vertical GRF below
    which the right foot counts as off the ground when the cycle is cut at right heel strike
    (None = the default 30 N of docs/formulation.md, "Gait measures"; the seed's case 34 uses 28 N)."""

    right_heel_strike_threshold: float | None = None


@dataclass
class Scenario:
    """A validated scenario. ``file`` is where it was read from (None if built from a dict) and
    ``overrides`` the ``--set`` texts applied on top of it."""

    name: str
    description: str
    data_root: Path
    model: ModelSpec
    problem: ProblemSettings
    guesses: tuple[GuessSpec, ...]
    solver: SolverOptions
    file: Path | None = None
    overrides: tuple[str, ...] = ()
    analysis: AnalysisSpec = field(default_factory=AnalysisSpec)

    @property
    def right_heel_strike_threshold(self) -> float | None:
        """:attr:`AnalysisSpec.right_heel_strike_threshold` (N), or None for the default."""
        return self.analysis.right_heel_strike_threshold

    @property
    def kind(self) -> str:
        """The model kind (``model.kind``)."""
        return self.model.kind

    def with_mesh(self, n: int) -> "Scenario":
        """This scenario on ``n`` mesh intervals (a mesh-continuation stage)."""
        return replace(self, problem=replace(self.problem, mesh_intervals=int(n)))

    def to_dict(self) -> dict:
        """The effective scenario as JSON-able data (every value, defaults included)."""
        prob = asdict(self.problem)
        for k in _PROBLEM_HIDDEN:
            prob.pop(k, None)
        prob["final_time"] = list(prob["final_time"])
        solver = {k: v for k, v in asdict(self.solver).items() if v is not None}   # None = not set
        analysis = {k: v for k, v in asdict(self.analysis).items() if v is not None}
        return {"name": self.name, "description": self.description, "data_root": str(self.data_root),
                "model": asdict(self.model), "problem": prob,
                "guesses": [g.to_toml_value() for g in self.guesses], "solver": solver,
                **({"analysis": analysis} if analysis else {})}

    def to_toml(self) -> str:
        """TOML text of :meth:`to_dict`; :func:`load_scenario` of it gives this scenario back."""
        head = "" if self.file is None else (f"# effective scenario of {self.file}" +
                                             (f" with --set {' '.join(self.overrides)}" if self.overrides else ""))
        return toml_text(self.to_dict(), head)

def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot write {v!r} as TOML")


# --------------------------------------------------------------------------- sections
def _model(table, base: Path, file) -> ModelSpec:
    check_keys(table, _MODEL_KEYS, "model", file)
    kind = choice(table.get("kind", "cp_child"), MODEL_KINDS + OSIM_KINDS, "model.kind", file)
    if kind in OSIM_KINDS:
        raise ConfigError("model.kind", f"{kind!r} scenarios are read by load_scenario (scenario_osim)", file)
    mp = table.get("muscle_parameters", "personalized")
    if not isinstance(mp, str) or not mp:
        raise ConfigError("model.muscle_parameters", f"expected 'personalized', 'generic' or a path, got {mp!r}", file)
    if mp not in MUSCLE_PARAMETER_SETS:
        p = relative_path(mp, "model.muscle_parameters", base, file)
        if p.suffix != ".mat" or not p.is_file():
            raise ConfigError("model.muscle_parameters",
                              f"not 'personalized' or 'generic', and {p} is not an existing .mat file", file)
        from .data.predictcpgait import load_mt_parameters

        load_mt_parameters(p)   # a bad file is reported now, before any run
        mp = str(p)
    fr = choice(table.get("contact_friction", "reference"), FRICTION_LAWS, "model.contact_friction", file)
    edits = table.get("muscle_edits", {})
    if not isinstance(edits, dict):
        raise ConfigError("model.muscle_edits", f"expected a table of muscle = {{parameter = factor}}, got {edits!r}",
                          file)
    from .data.names import MUSCLE_NAMES
    from .physics.muscle import MuscleParameters

    try:   # names and factors checked against the child's 86 muscles (unit parameters)
        ones = [1.0] * len(MUSCLE_NAMES)
        MuscleParameters(MUSCLE_NAMES, ones, ones, ones, [0.0] * len(ones), ones).edited(edits)
    except ConfigError as e:
        raise relocated(e, "model", file) from None
    gains = table.get("spasticity_gains")
    if gains is not None:
        g = relative_path(gains, "model.spasticity_gains", base, file)
        if not g.is_file():
            raise ConfigError("model.spasticity_gains", f"{g} is not a file (a gains.json of predgait estimate "
                                                        "spasticity)", file)
        from .data.neuro import load_gains_json

        load_gains_json(g)   # a bad file is reported now, before any run
        gains = str(g)
    return ModelSpec(kind, mp, fr, {k: dict(v) for k, v in edits.items()}, gains)


def _problem(table, file) -> ProblemSettings:
    def weights(t, where):
        try:
            return Weights(**typed_table(t, Weights, where, file))
        except ConfigError as e:
            raise relocated(e, "problem", file) from None

    kw = typed_table(table, ProblemSettings, "problem", file, skip=_PROBLEM_HIDDEN, nested={"weights": weights})
    syn = kw.get("synergies", 0)
    if not 0 <= syn <= 43:
        raise ConfigError("problem.synergies", f"synergies per leg must be 0 (off) .. 43 (muscles per leg), got {syn}",
                          file)
    try:
        return ProblemSettings(**kw)
    except ConfigError as e:
        raise relocated(e, "problem", file) from None


def scenario_from_dict(raw: dict, file: str | Path | None = None, base_dir: str | Path | None = None,
                       overrides: tuple[str, ...] = ()) -> Scenario:
    """Validate a parsed scenario table; relative paths resolve against ``base_dir`` (default: the
    folder of ``file``, else the current folder)."""
    file = None if file is None else Path(file).resolve()
    base = Path(base_dir).resolve() if base_dir is not None else (file.parent if file else Path.cwd())
    check_keys(raw, _TOP_KEYS, "", file)
    for k in ("name", "guesses"):
        if k not in raw:
            raise ConfigError(k, "missing (required)", file)
    name = raw["name"]
    if not isinstance(name, str) or not NAME_RE.match(name):
        raise ConfigError("name", f"expected a non-empty string of letters, digits, '_', '.', '-', got {name!r}", file)
    desc = raw.get("description", "")
    if not isinstance(desc, str):
        raise ConfigError("description", f"expected a string, got {desc!r}", file)
    if "data_root" in raw:
        root = relative_path(raw["data_root"], "data_root", base, file)
        if not root.is_dir():
            raise ConfigError("data_root", f"{root} is not a folder", file)
    else:
        root = paths.data_root()
    return Scenario(name=name, description=desc, data_root=root, model=_model(raw.get("model", {}), base, file),
                    problem=_problem(raw.get("problem", {}), file), guesses=guess_list(raw["guesses"], DATA_GUESSES, "guesses", base, file),
                    solver=solver_table(raw.get("solver", {}), file), file=file, overrides=tuple(overrides),
                    analysis=_analysis(raw.get("analysis", {}), file))


def _analysis(table, file) -> AnalysisSpec:
    t = check_keys(table, ("right_heel_strike_threshold",), "analysis", file)
    thr = t.get("right_heel_strike_threshold")
    if thr is not None and (isinstance(thr, bool) or not isinstance(thr, (int, float)) or not 0 < thr < 1e4):
        raise ConfigError("analysis.right_heel_strike_threshold", f"expected a force in N > 0, got {thr!r}", file)
    return AnalysisSpec(None if thr is None else float(thr))


# --------------------------------------------------------------------------- overrides
def _known_paths() -> list[str]:
    """Dotted paths of every settable field."""
    out = ["name", "description", "data_root", "guesses"] + [f"model.{k}" for k in _MODEL_KEYS]
    out += [f"problem.{f.name}" for f in fields(ProblemSettings) if f.name not in _PROBLEM_HIDDEN + ("weights",)]
    out += [f"problem.weights.{f.name}" for f in fields(Weights)]
    out += [f"solver.{f.name}" for f in fields(SolverOptions)]
    out += [f"analysis.{f.name}" for f in fields(AnalysisSpec)]
    return out


def parse_override(text: str, file=None) -> tuple[str, Any]:
    """``"key=value"`` → (key, value); value parsed as a TOML literal, else kept as a string.
    ConfigError (naming ``file``, the scenario overridden) for a text that is not key=value."""
    if "=" not in text:
        raise ConfigError(text, "--set: an override must read key=value (e.g. problem.mesh_intervals=30)", file)
    key, value = (s.strip() for s in text.split("=", 1))
    if not key:
        raise ConfigError(text, "--set: empty key in override (key=value)", file)
    try:
        val = tomllib.loads(f"v = {value}")["v"]
    except tomllib.TOMLDecodeError:
        val = value
    return key, val


def _resolve_key(key: str, file, known: list[str] | None = None) -> list[str]:
    known = _known_paths() if known is None else known
    if not all(key.split(".")):
        raise ConfigError(key, "--set: the dotted key has an empty part", file)
    if key in known or key.startswith("solver.extra."):
        return key.split(".")
    hits = [p for p in known if p.rsplit(".", 1)[-1] == key]
    if len(hits) == 1:
        return hits[0].split(".")
    if hits:
        raise ConfigError(key, f"ambiguous override, use one of {', '.join(hits)}", file)
    raise ConfigError(key, "unknown field to override (use a dotted path such as problem.mesh_intervals)", file)


def apply_overrides(raw: dict, overrides, file=None, known: list[str] | None = None) -> dict:
    """A copy of ``raw`` with each ``key=value`` of ``overrides`` set (tables created as needed);
    ``key=none`` removes the key, as if the file left it out (e.g. an optional solver setting).
    ``known``: the settable dotted paths (default: those of the cp_child :class:`Scenario`)."""
    import copy

    out = copy.deepcopy(raw)
    for text in overrides:
        key, val = parse_override(text, file)
        parts = _resolve_key(key, file, known)
        node = out
        for i, p in enumerate(parts[:-1]):
            nxt = node.setdefault(p, {})
            if not isinstance(nxt, dict):
                raise ConfigError(".".join(parts[:i + 1]), f"is not a table, cannot set {key}", file)
            node = nxt
        if isinstance(val, str) and val.lower() == "none":
            node.pop(parts[-1], None)
        else:
            node[parts[-1]] = val
    return out


def load_scenario(path: str | Path, overrides=()):
    """Read, override and validate the scenario file at ``path``: a :class:`Scenario` for
    ``model.kind = "cp_child"``, a :class:`~predgait.scenario_osim.OsimScenario` for ``"gait2d"``."""
    path = Path(path)
    raw = read_toml(path, "scenario")
    overrides = tuple(overrides)
    kind = raw.get("model", {}).get("kind", "cp_child") if isinstance(raw.get("model", {}), dict) else None
    if kind in OSIM_KINDS:
        from .scenario_osim import osim_scenario_from_dict, known_paths

        return osim_scenario_from_dict(apply_overrides(raw, overrides, path, known_paths(raw)), file=path,
                                         overrides=overrides)
    return scenario_from_dict(apply_overrides(raw, overrides, path), file=path, overrides=overrides)
