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
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path

from pydantic import ValidationError

from . import paths
from .errors import ConfigError
from .problem.model_description import PACKAGED
from .scenario_guesses import GuessSpec, guess_list
from .scenario_tables import (GUESS_KINDS, OSIM_KINDS, PROBLEM_MODES, AnalysisSection, ContactOptions, DataBounds,
                              DescribedModel, DescribedMuscles, GuessSection, KinematicsTrackingSection,
                              MeasuredSection, ProblemSection, ScenarioModel, TrackingProblem, TrackingSection, _Strict)
from .solve.options import SolverOptions

__all__ = ["OsimScenario", "osim_scenario_from_dict", "known_paths", "check_against_model", "ScenarioModel",
           "DescribedModel", "ProblemSection", "TrackingProblem", "GuessSection", "TrackingSection",
           "OSIM_KINDS", "GUESS_KINDS", "PROBLEM_MODES"]

_TOP_KEYS = ("name", "description", "data_root", "model", "problem", "guess", "solver", "tracking", "analysis")


@dataclass
class OsimScenario:
    """A validated scenario of an OpenSim model: ``raw`` is the checked table in the file's layout (paths
    absolute), ``guesses`` the multi-start guesses, ``solver`` the typed options."""

    name: str
    description: str
    data_root: Path
    raw: dict
    guesses: tuple[GuessSpec, ...]
    solver: SolverOptions
    file: Path | None = None
    overrides: tuple[str, ...] = ()

    @property
    def kind(self) -> str:
        return "gait2d"

    @property
    def right_heel_strike_threshold(self) -> float | None:
        """``[analysis] right_heel_strike_threshold`` (N), or None for the default."""
        return (self.raw.get("analysis") or {}).get("right_heel_strike_threshold")

    @property
    def mesh_intervals(self) -> int:
        return int(self.raw["problem"].get("mesh_intervals", 50))

    def with_mesh(self, n: int) -> "OsimScenario":
        """This scenario on ``n`` mesh intervals (a mesh-continuation stage)."""
        raw = copy.deepcopy(self.raw)
        raw["problem"]["mesh_intervals"] = int(n)
        # a saved state belongs to the problem's own mesh
        return replace(self, raw=raw, guesses=tuple(replace(g, state=None) for g in self.guesses))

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
    guesses = guess_list(list(guess.kinds), (*GUESS_KINDS, *guess.trajectories), "guess.kinds", base, file)
    if any(isinstance(k, dict) for k in guess.kinds):   # their folders made absolute
        checked["guess"]["kinds"] = [g.to_toml_value() for g in guesses]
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
    return OsimScenario(name, desc, root, checked, guesses, solver, file, tuple(overrides))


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
    out += [f"analysis.measured.{k}" for k in MeasuredSection.model_fields] + ["analysis.right_heel_strike_threshold"]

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
    for where in ("hold", "warm_start_zero"):
        for k in sc.raw.get("guess", {}).get(where, []):
            if k not in coords:
                fail(f"guess.{where}", f"no coordinate {k!r} in the model")
    for k in (sc.raw.get("tracking") or {}).get("state_weights", {}):
        if k.removesuffix("/speed") not in coords:
            fail(f"tracking.state_weights.{k}", f"no state {k!r} in the model (a coordinate, or "
                                                f"'<coordinate>/speed')")
    if "description" not in sc.raw["model"] and m.get("forward_coordinate", "pelvis_tx") not in coords:
        fail("model.forward_coordinate", f"no coordinate {m.get('forward_coordinate')!r} in the model")
    for i, s in enumerate(m.get("contact", {}).get("spheres", [])):
        if s["body"] not in bodies:
            fail(f"model.contact.spheres[{i}].body", f"no body {s['body']!r} in the model")
