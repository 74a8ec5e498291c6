"""Validated ``[model] kind = "gait2d"`` (or ``"osim"``) scenarios: any OpenSim model with declared
contact, inline (e.g. ``configs/gait2d_predictive.toml``) or as ``[model] description = "file.toml"``
(docs/model-description.md).

The layout is the one :func:`predgait.planar_config.gait2d_from_scenario` reads:
``[model]`` (``file``, ``forward_coordinate``, ``[model.muscles]``, ``[model.geometry]``,
``[model.contact]`` with ``[[model.contact.spheres]]``, ``[model.actuators]``), ``[problem]``
(with ``[problem.bounds.q|qd|qdd]``), ``[guess]`` (``kinds``: the multi-start guesses,
``"data"`` and/or ``"quasi_random"``; ``file``: the coordinates of the data guess) and
``[solver]`` (the typed :class:`~predgait.solve.ipopt.SolverOptions`, IPOPT extras under
``[solver.extra]``). :func:`gait2d_scenario_from_dict` checks every key and value; an error
names the dotted field (``problem.final_time``, ``model.contact.spheres[2].radius``) and the
file. Units as in the file: angles in degrees, lengths m, times s, forces N.

Overrides (``--set``) address a field by dotted path or unique leaf name
(``mesh_intervals=20``, ``solver.max_iter=500``, ``guess.kinds=["data"]``).
"""
from __future__ import annotations

import copy
import math
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from . import paths
from .errors import ConfigError
from .solve.ipopt import SolverOptions

__all__ = ["Gait2DScenario", "gait2d_scenario_from_dict", "GAIT2D_KINDS", "GUESS_KINDS", "known_paths"]

GAIT2D_KINDS = ("gait2d", "planar", "osim")
PROBLEM_MODES = ("symmetric_half_cycle", "full_cycle", "tracking")
GUESS_KINDS = ("data", "quasi_random")
CONTACT_NUMBERS = ("stiffness", "dissipation", "static_friction", "dynamic_friction", "viscous_friction",
                   "transition_velocity", "hertz_smoothing", "hunt_crossley_smoothing", "constant_contact_force",
                   "friction_smoothing")
_MUSCLE_FIELDS = ("curves", "tendon", "ignore_passive_fiber_force", "active_force_width_scale", "fiber_damping")
_PROBLEM_NUMBERS = {"speed": (0.0, False), "excitation_weight": (0.0, True), "excitation_exponent": (0.0, False),
                    "acceleration_weight": (0.0, True)}   # name -> (bound, bound allowed)


@dataclass
class Gait2DScenario:
    """A validated gait2d scenario: ``raw`` is the checked table in the file's layout (paths
    absolute), ``guesses`` the multi-start kinds, ``solver`` the typed options."""

    name: str
    description: str
    data_root: Path
    raw: dict
    guesses: tuple[str, ...]
    solver: SolverOptions
    file: Path | None = None
    overrides: tuple[str, ...] = ()

    @property
    def kind(self) -> str:
        return "gait2d"

    @property
    def mesh_intervals(self) -> int:
        return int(self.raw["problem"].get("mesh_intervals", 50))

    def with_mesh(self, n: int) -> "Gait2DScenario":
        """This scenario on ``n`` mesh intervals (a mesh-continuation stage)."""
        raw = copy.deepcopy(self.raw)
        raw["problem"]["mesh_intervals"] = int(n)
        return replace(self, raw=raw)

    def to_dict(self) -> dict:
        """The effective scenario as JSON-able data."""
        d = copy.deepcopy(self.raw)
        d["solver"] = {k: v for k, v in asdict(self.solver).items() if v is not None}
        return {"name": self.name, "description": self.description, "data_root": str(self.data_root), **d}

    def to_toml(self) -> str:
        """TOML text of :meth:`to_dict` (readable by :func:`predgait.scenario.load_scenario`)."""
        from .tomlfile import toml_text

        head = "" if not self.file else (f"effective scenario of {self.file}" +
                                         (f" with --set {' '.join(self.overrides)}" if self.overrides else ""))
        return toml_text(self.to_dict(), head)


# --------------------------------------------------------------------------- checks
class _Check:
    def __init__(self, file):
        self.file = file

    def fail(self, where, msg):
        raise ConfigError(where, msg, self.file)

    def table(self, t, where, allowed) -> dict:
        if not isinstance(t, dict):
            self.fail(where, f"expected a table, got {type(t).__name__} {t!r}")
        for k in t:
            if k not in allowed:
                self.fail(f"{where}.{k}" if where else k, f"unknown key (allowed: {', '.join(allowed)})")
        return t

    def number(self, v, where, lo=None, lo_ok=True, hi=None) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            self.fail(where, f"expected a finite number, got {v!r}")
        if lo is not None and (v < lo or (v == lo and not lo_ok)):
            self.fail(where, f"must be {'>=' if lo_ok else '>'} {lo}, got {v}")
        if hi is not None and v > hi:
            self.fail(where, f"must be <= {hi}, got {v}")
        return float(v)

    def integer(self, v, where, lo) -> int:
        if isinstance(v, bool) or not isinstance(v, int):
            self.fail(where, f"expected an integer, got {v!r}")
        if v < lo:
            self.fail(where, f"must be >= {lo}, got {v}")
        return v

    def string(self, v, where, choices=None) -> str:
        if not isinstance(v, str) or not v:
            self.fail(where, f"expected a non-empty string, got {v!r}")
        if choices and v not in choices:
            self.fail(where, f"must be one of {', '.join(map(repr, choices))}, got {v!r}")
        return v

    def strings(self, v, where) -> list:
        if not isinstance(v, list):
            self.fail(where, f"expected an array of strings, got {v!r}")
        return [self.string(x, f"{where}[{i}]") for i, x in enumerate(v)]

    def numbers(self, v, where, n) -> list:
        if not isinstance(v, list) or len(v) != n:
            self.fail(where, f"expected an array of {n} numbers, got {v!r}")
        return [self.number(x, f"{where}[{i}]") for i, x in enumerate(v)]

    def interval(self, v, where) -> list:
        lo, up = self.numbers(v, where, 2)
        if not lo < up:
            self.fail(where, f"lower bound {lo} must be below upper bound {up}")
        return [lo, up]

    def file_path(self, v, where, root: Path) -> str:
        p = Path(self.string(v, where)).expanduser()
        p = paths.data_file(p, root)      # a default root's missing repository comes from the cache
        if not p.is_file():
            self.fail(where, f"{p} is not a file (relative paths are relative to the data root {root})")
        return str(p)


def _described_model(c: _Check, t, base: Path) -> dict:
    """``[model] description = "file.toml"``: the model description of that file (relative to the
    scenario's folder), checked now; its errors name that file."""
    from .problem.model_description import load_description
    from .scenario_checks import _path

    c.table(t, "model", ("kind", "description"))
    c.string(t.get("kind"), "model.kind", GAIT2D_KINDS)
    path = _path(t["description"], "model.description", base, c.file)
    desc = load_description(path)
    if desc.muscles.tendon != "rigid" and desc.muscles.parameters != "none":
        c.fail("model.description", f"{path} declares compliant-tendon muscles; this kind of scenario poses the "
                                    "excitation-driven problem of rigid-tendon (or torque-driven) models")
    return {"kind": t["kind"], "description": str(path)}


def _model(c: _Check, t, root: Path, base: Path) -> dict:
    if isinstance(t, dict) and "description" in t:
        return _described_model(c, t, base)
    c.table(t, "model", ("kind", "file", "forward_coordinate", "muscles", "geometry", "contact", "actuators"))
    out = dict(t)
    c.string(t.get("kind"), "model.kind", GAIT2D_KINDS)
    if "file" not in t:
        c.fail("model.file", "missing (required): the .osim model")
    out["file"] = c.file_path(t["file"], "model.file", root)
    c.string(t.get("forward_coordinate", "pelvis_tx"), "model.forward_coordinate")
    mus = c.table(t.get("muscles", {}), "model.muscles", _MUSCLE_FIELDS)
    c.string(mus.get("curves", "opensim"), "model.muscles.curves", ("opensim", "spec"))
    c.string(mus.get("tendon", "rigid"), "model.muscles.tendon", ("rigid",))
    if not isinstance(mus.get("ignore_passive_fiber_force", False), bool):
        c.fail("model.muscles.ignore_passive_fiber_force", "expected true or false")
    c.number(mus.get("active_force_width_scale", 1.0), "model.muscles.active_force_width_scale", 0.0, False)
    c.number(mus.get("fiber_damping", 0.0), "model.muscles.fiber_damping", 0.0)
    geo = c.table(t.get("geometry", {}), "model.geometry", ("samples", "seed", "ranges_deg"))
    c.integer(geo.get("samples", 2000), "model.geometry.samples", 8)
    c.integer(geo.get("seed", 0), "model.geometry.seed", 0)
    for k, v in c.table(geo.get("ranges_deg", {}), "model.geometry.ranges_deg", list(geo.get("ranges_deg", {}))).items():
        c.interval(v, f"model.geometry.ranges_deg.{k}")
    con = c.table(t.get("contact", {}), "model.contact", CONTACT_NUMBERS + ("friction_law", "spheres"))
    for k in CONTACT_NUMBERS:
        if k in con:
            c.number(con[k], f"model.contact.{k}", 0.0)
    c.string(con.get("friction_law", "smooth"), "model.contact.friction_law", ("reference", "smooth"))
    sph = con.get("spheres")
    if not isinstance(sph, list) or not sph:
        c.fail("model.contact.spheres", "declare at least one [[model.contact.spheres]] (name, body, center, radius)")
    names = set()
    for i, s in enumerate(sph):
        w = f"model.contact.spheres[{i}]"
        c.table(s, w, ("name", "body", "center", "radius"))
        for k in ("name", "body", "center", "radius"):
            if k not in s:
                c.fail(f"{w}.{k}", "missing (required)")
        if c.string(s["name"], f"{w}.name") in names:
            c.fail(f"{w}.name", f"sphere {s['name']!r} is declared twice")
        names.add(s["name"])
        c.string(s["body"], f"{w}.body")
        c.numbers(s["center"], f"{w}.center", 3)
        c.number(s["radius"], f"{w}.radius", 0.0, False)
    for k, v in c.table(t.get("actuators", {}), "model.actuators", list(t.get("actuators", {}))).items():
        c.number(v, f"model.actuators.{k}", 0.0, False)
    return out


def _problem(c: _Check, t) -> None:
    c.table(t, "problem", ("mode", "exclude", "antisymmetric", "mesh_intervals", "speed", "final_time",
                           "initial_time", "bounds") + tuple(_PROBLEM_NUMBERS))
    mode = c.string(t.get("mode", "symmetric_half_cycle"), "problem.mode", PROBLEM_MODES)
    if mode == "tracking":
        if "initial_time" not in t:
            c.fail("problem.initial_time", "missing (required): the start of the tracked window (s)")
        c.number(t["initial_time"], "problem.initial_time", 0.0)
    elif "initial_time" in t:
        c.fail("problem.initial_time", "only a tracking problem has a fixed window")
    for k in ("exclude", "antisymmetric"):
        if k in t:
            c.strings(t[k], f"problem.{k}")
    c.integer(t.get("mesh_intervals", 50), "problem.mesh_intervals", 2)
    for k, (lo, ok) in _PROBLEM_NUMBERS.items():
        if k in t:
            c.number(t[k], f"problem.{k}", lo, ok)
    if mode == "tracking":
        end = c.number(t.get("final_time", math.nan), "problem.final_time", 0.0, False)
        if end <= t["initial_time"]:
            c.fail("problem.final_time", f"the tracked window must end after problem.initial_time "
                                         f"{t['initial_time']} s, got {end} s")
    elif "final_time" in t:
        lo, up, g = c.numbers(t["final_time"], "problem.final_time", 3)
        if not 0 < lo <= g <= up:
            c.fail("problem.final_time", f"need 0 < lower <= guess <= upper (s), got {t['final_time']}")
    b = c.table(t.get("bounds", {}), "problem.bounds", ("q", "qd", "qdd"))
    for k, v in c.table(b.get("q", {}), "problem.bounds.q", list(b.get("q", {}))).items():
        c.interval(v, f"problem.bounds.q.{k}")
    for kind in ("qd", "qdd"):
        for k, v in c.table(b.get(kind, {}), f"problem.bounds.{kind}", ("rotational", "translational")).items():
            c.interval(v, f"problem.bounds.{kind}.{k}")


def _guess(c: _Check, t, root: Path) -> tuple[dict, tuple[str, ...]]:
    c.table(t, "guess", ("kinds", "file", "hold", "start_time"))
    if "hold" in t:
        c.strings(t["hold"], "guess.hold")
    if "start_time" in t:
        c.number(t["start_time"], "guess.start_time", 0.0)
    kinds = t.get("kinds", ["data"])
    if not isinstance(kinds, list) or not kinds:
        c.fail("guess.kinds", f"expected a non-empty array of {', '.join(map(repr, GUESS_KINDS))}, got {kinds!r}")
    for i, k in enumerate(kinds):
        c.string(k, f"guess.kinds[{i}]", GUESS_KINDS)
        if k in kinds[:i]:
            c.fail(f"guess.kinds[{i}]", f"guess {k!r} is listed twice")
    out = dict(t)
    if "data" in kinds:
        if "file" not in t:
            c.fail("guess.file", "the 'data' guess needs a coordinates file (.sto/.mot)")
        out["file"] = c.file_path(t["file"], "guess.file", root)
        from .data.motion import read_motion

        read_motion(out["file"])   # a bad file is reported now, before any run
    return out, tuple(kinds)


class TrackingSection(BaseModel):
    """``[tracking]``: the measured ``coordinates`` (.sto/.mot) and ``external_loads`` (OpenSim
    ExternalLoads .xml, optional), the weights (state, per-state, control effort, GRF), the
    initial-state tolerances (rad or m; per s) and whether the states are periodic."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
    coordinates: str
    external_loads: str | None = None
    state_weight: float = Field(0.05, ge=0)
    state_weights: dict[str, float] = {}
    control_weight: float = Field(0.1, ge=0)
    grf_weight: float = Field(5e-3, ge=0)
    initial_value_tolerance: float = Field(0.05, gt=0)
    initial_speed_tolerance: float = Field(0.1, gt=0)
    periodic: bool = False


def _tracking(t, root: Path, file) -> dict:
    """The checked ``[tracking]`` table, file paths absolute (relative ones: to the data root)."""
    from .problem.model_description import pydantic_error

    if t is None:
        raise ConfigError("tracking", "missing: a tracking problem needs a [tracking] table", file)
    try:
        sec = TrackingSection.model_validate(t)
    except ValidationError as exc:
        raise pydantic_error(exc, file, "tracking") from None
    out = sec.model_dump()
    c = _Check(file)
    out["coordinates"] = c.file_path(sec.coordinates, "tracking.coordinates", root)
    if sec.external_loads is not None:
        out["external_loads"] = c.file_path(sec.external_loads, "tracking.external_loads", root)
    else:
        out.pop("external_loads")
    for k, v in sec.state_weights.items():
        if v < 0:
            c.fail(f"tracking.state_weights.{k}", f"must be >= 0, got {v}")
    return out


def gait2d_scenario_from_dict(raw: dict, file=None, overrides: tuple[str, ...] = ()) -> Gait2DScenario:
    """Validate a parsed gait2d scenario (module docstring); relative data paths resolve against
    ``data_root`` (a folder relative to the file), else :func:`predgait.paths.data_root`."""
    from .scenario_checks import _path, _solver

    file = None if file is None else Path(file).resolve()
    c = _Check(file)
    c.table(raw, "", ("name", "description", "data_root", "model", "problem", "guess", "solver", "tracking"))
    base = file.parent if file else Path.cwd()
    root = _path(raw["data_root"], "data_root", base, file) if "data_root" in raw else paths.data_root()
    if not root.is_dir():
        c.fail("data_root", f"{root} is not a folder")
    name = c.string(raw.get("name", file.stem if file else "gait2d"), "name")
    desc = raw.get("description", "")
    if not isinstance(desc, str):
        c.fail("description", f"expected a string, got {desc!r}")
    model = _model(c, raw.get("model", {}), root, base)
    prob = copy.deepcopy(raw.get("problem", {}))
    _problem(c, prob)
    guess, kinds = _guess(c, raw.get("guess", {}), root)
    solver = _solver(c.table(raw.get("solver", {}), "solver", [f.name for f in fields(SolverOptions)]), file)
    checked = {"model": model, "problem": prob, "guess": guess}
    if prob.get("mode") == "tracking":
        checked["tracking"] = _tracking(raw.get("tracking"), root, file)
    elif "tracking" in raw:
        c.fail("tracking", "a [tracking] table needs problem.mode = 'tracking'")
    return Gait2DScenario(name, desc, root, checked, kinds, solver, file, tuple(overrides))


def known_paths(raw: dict) -> list[str]:
    """Dotted paths an override may set: the schema's fields plus every leaf present in ``raw``."""
    out = ["name", "description", "data_root", "model.kind", "model.file", "model.forward_coordinate",
           "guess.kinds", "guess.file", "guess.hold", "guess.start_time", "problem.initial_time", "problem.mode", "problem.exclude", "problem.antisymmetric",
           "problem.mesh_intervals", "problem.final_time"] + [f"problem.{k}" for k in _PROBLEM_NUMBERS]
    out += [f"model.muscles.{k}" for k in _MUSCLE_FIELDS] + [f"model.contact.{k}" for k in CONTACT_NUMBERS]
    out += ["model.contact.friction_law", "model.geometry.samples", "model.geometry.seed"]
    out += [f"solver.{f.name}" for f in fields(SolverOptions)]
    out += [f"tracking.{k}" for k in TrackingSection.model_fields]

    def walk(t, pre):
        for k, v in t.items():
            p = f"{pre}.{k}" if pre else k
            if isinstance(v, dict):
                walk(v, p)
            elif p not in out and not (isinstance(v, list) and v and isinstance(v[0], dict)):
                out.append(p)
    walk(raw, "")
    return out


def check_against_model(sc: Gait2DScenario, coordinates, bodies) -> None:
    """Names in the scenario that must exist in the model (bounds, ranges, actuators, labels,
    sphere bodies): ConfigError naming the field otherwise."""
    c = _Check(sc.file)
    coords = set(coordinates)
    stems = {x[:-2] for x in coords if x[-2:] in ("_l", "_r")}
    p, m = sc.raw["problem"], sc.raw["model"]
    if "description" in m:   # its own names are checked when its system is built
        m = {}
    for k in p.get("bounds", {}).get("q", {}):
        if k not in coords and k not in stems:
            c.fail(f"problem.bounds.q.{k}", f"no coordinate (or side-free stem) {k!r} in the model: {sorted(coords)}")
    for where, names in (("model.geometry.ranges_deg", m.get("geometry", {}).get("ranges_deg", {})),
                         ("model.actuators", m.get("actuators", {})), ("problem.exclude", p.get("exclude", [])),
                         ("problem.antisymmetric", p.get("antisymmetric", []))):
        for k in names:
            if k not in coords:
                c.fail(f"{where}.{k}" if isinstance(names, dict) else where, f"no coordinate {k!r} in the model")
    if "description" not in sc.raw["model"] and m.get("forward_coordinate", "pelvis_tx") not in coords:
        c.fail("model.forward_coordinate", f"no coordinate {m.get('forward_coordinate')!r} in the model")
    for i, s in enumerate(m.get("contact", {}).get("spheres", [])):
        if s["body"] not in bodies:
            c.fail(f"model.contact.spheres[{i}].body", f"no body {s['body']!r} in the model")


