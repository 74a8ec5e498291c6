"""Study files: a grid of scenario variants, each a base scenario plus ``--set`` overrides.

A study TOML names one base scenario and the variants to run::

    name = "cp_child_mt_parameters"
    description = "Personalized vs generic muscle-tendon parameters, from both guesses."
    scenario = "cp_child_personalized.toml"      # relative to this file
    profile = "fast"                             # solver profile (optional; solve.profiles)
    set = ["solver.n_threads=1"]                 # applied to every run (optional)

    [grid]                                       # every combination of these values
    "model.muscles.parameters" = ["personalized", "generic"]
    "problem.synergies" = [0, 4]

    [[run]]                                      # single runs besides the grid (optional)
    name = "td_tracking"
    set = ["problem.kinematics_tracking.weight=100"]

    [[run]]                                      # a run that starts from another run's solution
    name = "faster"
    set = ['guess.kinds=[{run = "slow", warm = "kinematics"}]', "problem.speed=1.2"]

    [[condition]]                                # a reported result: the best of its candidates
    name = "slow_walking"
    candidates = ["slow", "td_tracking"]

Keys of ``[grid]`` and the texts of ``set`` are the overrides of ``predgait simulate --set``.
A run's name (given, made from its grid values, or the base scenario's file name) is its folder
``OUT/runs/<name>``: letters, digits, '_', '.', '-', no leading dot, no ``.partial`` ending; a
comparison's title names its figures folder ``OUT/figures/<title>`` (:func:`figures_folder`).
A run whose guesses name other runs (``{run = "name"}``) starts when those have converged and is
skipped when one did not; an unknown name or a dependency cycle is an error at load time.
:func:`load_study` expands the grid and validates every variant's scenario before any work, so
a bad field is reported (with the study file and the run's name) before anything runs.
"""
from __future__ import annotations

import hashlib
import json
import itertools
import re
from dataclasses import dataclass, replace
from pathlib import Path

from ..analysis.folders import PARTIAL_SUFFIX
from ..errors import ConfigError
from ..scenario import _toml_value, load_scenario, read_toml
from ..solve.profiles import profile_overrides

__all__ = ["StudyRun", "Study", "Condition", "Comparison", "load_study", "fingerprint", "dependency_order",
           "figures_folder"]

_NAME = re.compile(r"^[A-Za-z0-9_\-][A-Za-z0-9_.\-]*$")   # no leading dot ("..", ".hidden")
_KEYS = ("name", "description", "scenario", "profile", "set", "grid", "run", "condition", "comparison")


@dataclass(frozen=True)
class StudyRun:
    """One variant: its ``name`` (its result folder), the base scenario file and the overrides;
    ``after``: the runs whose solutions its ``{run = "name"}`` guesses start from."""

    name: str
    scenario_file: Path
    overrides: tuple[str, ...]
    after: tuple[str, ...] = ()

    def load(self):
        """The validated scenario of this run."""
        return load_scenario(self.scenario_file, self.overrides)

    def fingerprint(self) -> str:
        """:func:`fingerprint` of this run's scenario."""
        return fingerprint(self.load())


#: fields of a scenario that do not change its solution (left out of the fingerprint)
COSMETIC = ("description", "solver.print_level", "solver.n_threads", "solver.parallelization",
            "solver.guess_workers", "solver.checkpoint_every_s")


def _without_unset(d):
    """``d`` without the fields that are unset (None): an optional setting added to the schema
    later leaves the fingerprints of existing records unchanged."""
    if isinstance(d, dict):
        return {k: _without_unset(v) for k, v in d.items() if v is not None}
    return d


def fingerprint(scenario) -> str:
    """SHA-256 of the scenario's effective values (sorted JSON of ``to_dict()``, or of
    ``portable_dict()`` where the scenario has one: its paths relative to where the data and the
    scenario lie, so that a clone elsewhere resumes from the same records; without
    :data:`COSMETIC` fields and unset ones): the same for any spelling or order of the same
    overrides, and different whenever a value that shapes the solution changes."""
    as_dict = getattr(scenario, "portable_dict", scenario.to_dict)
    d = _without_unset(json.loads(json.dumps(as_dict(), default=str)))
    for key in COSMETIC:
        *head, leaf = key.split(".")
        t = d
        for h in head:
            t = t.get(h, {}) if isinstance(t, dict) else {}
        if isinstance(t, dict):
            t.pop(leaf, None)
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode("utf-8")).hexdigest()


@dataclass(frozen=True)
class Condition:
    """A result the study reports: the converged run with the lowest objective among
    ``candidates`` (the seed's "best optimal cost among guesses")."""

    name: str
    candidates: tuple[str, ...]
    description: str = ""


@dataclass(frozen=True)
class Comparison:
    """A question the report answers from the numbers: how each of the ``variants`` conditions
    differs from the ``baseline`` condition."""

    title: str
    baseline: str
    variants: tuple[str, ...]


@dataclass(frozen=True)
class Study:
    name: str
    description: str
    file: Path
    runs: tuple[StudyRun, ...]
    conditions: tuple[Condition, ...] = ()
    comparisons: tuple[Comparison, ...] = ()

    def run(self, name: str) -> StudyRun:
        return next(r for r in self.runs if r.name == name)


def _slug(key: str, value) -> str:
    leaf = key.rsplit(".", 1)[-1]
    if isinstance(value, list):
        value = "_".join(v if isinstance(v, str) else _toml_value(v) for v in value)
    text = value if isinstance(value, str) else _toml_value(value)
    text = Path(text).stem if isinstance(value, str) and ("/" in text or text.endswith(".mat")) else text
    return re.sub(r"[^A-Za-z0-9_.\-]+", "-", f"{leaf}-{text}").strip("-")


def _folder_name(name: str, where: str, file, origin: str = "") -> str:
    """``name`` as the name of a run's folder (``OUT/runs/<name>``, and ``<name>.partial`` while
    it runs): ConfigError naming ``where`` unless it is letters, digits, '_', '.', '-' without a
    leading dot (so no '/', '..' or hidden name) and does not end in ``.partial``."""
    if not isinstance(name, str) or not _NAME.match(name):
        raise ConfigError(where, f"run name {name!r}{origin} cannot name the run's folder OUT/runs/<name>: use "
                                 "letters, digits, '_', '.', '-' (no '/', no leading '.')", file)
    if name.endswith(PARTIAL_SUFFIX):
        raise ConfigError(where, f"run name {name!r}{origin} ends in {PARTIAL_SUFFIX!r}: OUT/runs/{name} is the "
                                 f"staging folder of a run {name[:-len(PARTIAL_SUFFIX)]!r}", file)
    return name


def figures_folder(title: str) -> str:
    """The folder (under ``OUT/figures/``) of a comparison's figures: its title in lower case,
    every run of other characters than letters and digits made one '_'."""
    return re.sub(r"[^a-z0-9]+", "_", title.lower()).strip("_")


def _strings(value, where: str, file) -> tuple[str, ...]:
    if not isinstance(value, list) or not all(isinstance(v, str) and "=" in v for v in value):
        raise ConfigError(where, f"expected an array of 'key=value' texts, got {value!r}", file)
    return tuple(value)


def load_study(path) -> Study:
    """Read and validate a study file (see the module doc). Raises ConfigError naming the field."""
    path = Path(path).resolve()
    raw = read_toml(path, "study")
    for k in raw:
        if k not in _KEYS:
            raise ConfigError(k, f"unknown key (allowed: {', '.join(_KEYS)})", path)
    name = raw.get("name", path.stem)
    if not isinstance(name, str) or not _NAME.match(name):
        raise ConfigError("name", f"letters, digits, '_', '.', '-' only, got {name!r}", path)
    if not isinstance(raw.get("scenario"), str):
        raise ConfigError("scenario", "the base scenario file (a path) is required", path)
    base = (path.parent / raw["scenario"]).resolve()
    if not base.is_file():
        raise ConfigError("scenario", f"base scenario file {base} not found", path)
    common = _strings(raw.get("set", []), "set", path)
    if "profile" in raw:   # a named bundle of solver settings, before the study's own overrides
        common = profile_overrides(raw["profile"], "profile", path) + common
    grid = raw.get("grid", {})
    if not isinstance(grid, dict):
        raise ConfigError("grid", "expected a table of key = [values]", path)
    for k, vals in grid.items():
        if not isinstance(vals, list) or not vals:
            raise ConfigError(f"grid.{k}", f"expected a non-empty array of values, got {vals!r}", path)
    runs: list[StudyRun] = []
    if grid:
        keys = list(grid)
        for combo in itertools.product(*(grid[k] for k in keys)):
            sets = tuple(f"{k}={_toml_value(v)}" for k, v in zip(keys, combo))
            rname = _folder_name("__".join(_slug(k, v) for k, v in zip(keys, combo)), "grid", path,
                                 f" (of {', '.join(sets)})")
            runs.append(StudyRun(rname, base, common + sets))
    extra = raw.get("run", [])
    if not isinstance(extra, list):
        raise ConfigError("run", "expected an array of tables ([[run]])", path)
    for i, r in enumerate(extra):
        if not isinstance(r, dict) or "name" not in r:
            raise ConfigError(f"run[{i}].name", "each [[run]] needs a name (letters, digits, '_', '.', '-')", path)
        _folder_name(r["name"], f"run[{i}].name", path)
        bad = set(r) - {"name", "set", "scenario"}
        if bad:
            raise ConfigError(f"run[{i}]", f"unknown keys {sorted(bad)} (allowed: name, set, scenario)", path)
        rbase = (path.parent / r["scenario"]).resolve() if "scenario" in r else base
        runs.append(StudyRun(r["name"], rbase, common + _strings(r.get("set", []), f"run[{i}].set", path)))
    if not runs:   # no grid and no [[run]]: the base scenario alone; an empty grid or run list is an error
        for key, other in (("grid", "[[run]]"), ("run", "[grid]")):
            if key in raw:
                raise ConfigError(key, f"is empty and there is no {other}: nothing to run (leave out both [grid] "
                                       "and [[run]] to run the base scenario alone)", path)
        runs.append(StudyRun(_folder_name(base.stem, "scenario", path, " (the base scenario's file name)"), base,
                             common))
    names = [r.name for r in runs]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ConfigError("run", f"run names must be unique, repeated: {dup}", path)
    checked = []
    for r in runs:   # every variant must be a valid scenario before anything runs
        try:
            sc = r.load()
        except ConfigError as e:
            msg = str(e).split(f"field '{e.field}': ", 1)[-1]
            raise ConfigError(e.field, f"in run '{r.name}' (base {r.scenario_file.name}, "
                                       f"--set {' '.join(r.overrides) or '(none)'}): {msg}", path) from None
        after = tuple(dict.fromkeys(g.run for g in sc.guesses if getattr(g, "kind", None) == "run"))
        unknown = [a for a in after if a not in names]
        if unknown:
            raise ConfigError(f"run '{r.name}'.guesses", f"names unknown run(s) {unknown} (runs: {', '.join(names)})",
                              path)
        checked.append(replace(r, after=after))
    dependency_order(checked, path)
    conditions = _conditions(raw.get("condition", []), names, path)
    return Study(name, raw.get("description", ""), path, tuple(checked), conditions,
                 _comparisons(raw.get("comparison", []), [c.name for c in conditions], path))


def _comparisons(value, conditions: list[str], path: Path) -> tuple[Comparison, ...]:
    """``[[comparison]]`` tables: ``title``, ``baseline`` and ``variants`` (condition names)."""
    if not isinstance(value, list):
        raise ConfigError("comparison", "expected an array of tables ([[comparison]])", path)
    out = []
    for i, c in enumerate(value):
        where = f"comparison[{i}]"
        if not isinstance(c, dict):
            raise ConfigError(where, "expected a table with title, baseline and variants", path)
        bad = set(c) - {"title", "baseline", "variants"}
        if bad:
            raise ConfigError(where, f"unknown keys {sorted(bad)} (allowed: title, baseline, variants)", path)
        if not isinstance(c.get("title"), str) or not c["title"]:
            raise ConfigError(f"{where}.title", "a comparison needs a title", path)
        folder = figures_folder(c["title"])
        if not folder:
            raise ConfigError(f"{where}.title", f"{c['title']!r} names no figures folder (OUT/figures/<title>): "
                                                "it needs a letter or a digit", path)
        if folder in [figures_folder(o.title) for o in out]:
            raise ConfigError(f"{where}.title", f"{c['title']!r} shares its figures folder OUT/figures/{folder} "
                                                "with an earlier comparison: give it another title", path)
        if c.get("baseline") not in conditions:
            raise ConfigError(f"{where}.baseline", f"expected one of the conditions {conditions}, got "
                                                   f"{c.get('baseline')!r}", path)
        var = c.get("variants")
        if not isinstance(var, list) or not var or any(v not in conditions for v in var):
            raise ConfigError(f"{where}.variants", f"expected a non-empty array of conditions {conditions}, "
                                                   f"got {var!r}", path)
        out.append(Comparison(c["title"], c["baseline"], tuple(var)))
    return tuple(out)


def _conditions(value, names: list[str], path: Path) -> tuple[Condition, ...]:
    """``[[condition]]`` tables: ``name``, ``candidates`` (run names) and an optional ``description``."""
    if not isinstance(value, list):
        raise ConfigError("condition", "expected an array of tables ([[condition]])", path)
    out = []
    for i, c in enumerate(value):
        where = f"condition[{i}]"
        if not isinstance(c, dict) or not isinstance(c.get("name"), str) or not _NAME.match(c["name"]):
            raise ConfigError(f"{where}.name", "each [[condition]] needs a name (letters, digits, '_', '.', '-')", path)
        bad = set(c) - {"name", "candidates", "description"}
        if bad:
            raise ConfigError(where, f"unknown keys {sorted(bad)} (allowed: name, candidates, description)", path)
        cand = c.get("candidates")
        if not isinstance(cand, list) or not cand or not all(isinstance(x, str) for x in cand):
            raise ConfigError(f"{where}.candidates", f"expected a non-empty array of run names, got {cand!r}", path)
        unknown = [x for x in cand if x not in names]
        if unknown:
            raise ConfigError(f"{where}.candidates", f"unknown run(s) {unknown}", path)
        out.append(Condition(c["name"], tuple(cand), str(c.get("description", ""))))
    dup = sorted({c.name for c in out if [d.name for d in out].count(c.name) > 1})
    if dup:
        raise ConfigError("condition", f"condition names must be unique, repeated: {dup}", path)
    return tuple(out)


def dependency_order(runs, path=None) -> list:
    """``runs`` in an order where every run comes after the runs it starts from (``after``),
    otherwise in the given order. Raises ConfigError naming a dependency cycle."""
    by_name = {r.name: r for r in runs}
    done: dict[str, None] = {}
    state: dict[str, str] = {}

    def visit(r, chain):
        if state.get(r.name) == "done":
            return
        if state.get(r.name) == "active":
            cycle = chain[chain.index(r.name):] + [r.name]
            raise ConfigError(f"run '{r.name}'.guesses", f"dependency cycle: {' -> '.join(cycle)}", path)
        state[r.name] = "active"
        for a in r.after:
            visit(by_name[a], chain + [r.name])
        state[r.name] = "done"
        done[r.name] = None

    for r in runs:
        visit(r, [])
    return [by_name[n] for n in done]
