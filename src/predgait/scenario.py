"""TOML scenarios: one file fully determines a predictive-simulation run.

A scenario file (see ``configs/*.toml``) describes an OpenSim model with declared contact, inline
or as a model description (``[model] description = "cp_child"``, docs/model-description.md), its
problem, guesses, analysis and solver. :func:`load_scenario` reads, overrides and validates it into
an :class:`~predgait.scenario_osim.OsimScenario`: an unknown key, a value of the wrong type or out
of range raises :class:`~predgait.errors.ConfigError` naming the dotted field and the file.

Overrides (``predgait simulate --set key=value``) address a field by its dotted path
(``problem.mesh_intervals=30``) or by its leaf name when that name is unique
(``mesh_intervals=30``). The value is a TOML literal (``30``, ``1e-3``, ``true``,
``"generic"``, ``["td"]``); a value that is not valid TOML is taken as a plain string, so
``model.muscles.parameters=generic`` works too. ``key=none`` removes the key.

A path the run writes (``solver.extra.output_file``, IPOPT's log) is relative to the result folder
and must stay inside it (:func:`~predgait.scenario_checks.result_file`; :mod:`predgait.study.outputs`).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

try:
    import tomllib
except ImportError:  # Python 3.10
    import tomli as tomllib

from .errors import ConfigError
from .scenario_guesses import TRAJECTORIES_FILE, WARM_KINDS, GuessSpec
from .scenario_tables import OSIM_KINDS
from .tomlfile import read_toml

__all__ = ["GuessSpec", "load_scenario", "scenario_from_dict", "apply_overrides", "parse_override",
           "TRAJECTORIES_FILE", "WARM_KINDS"]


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


def _resolve_key(key: str, file, known: list[str]) -> list[str]:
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
    ``known``: the settable dotted paths (default: those of ``raw``'s scenario)."""
    import copy

    from .scenario_osim import known_paths

    known = known_paths(raw) if known is None else known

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


def _check_kind(raw: dict, file) -> None:
    """A scenario's ``[model] kind`` is one of :data:`OSIM_KINDS` (default ``"osim"``)."""
    model = raw.get("model", {})
    kind = model.get("kind", "osim") if isinstance(model, dict) else "osim"
    if kind == "cp_child":
        raise ConfigError("model.kind", "the predictcpgait child is the model description 'cp_child' of an "
                                        "OpenSim-model scenario: see configs/cp_child_personalized.toml", file)
    if kind not in OSIM_KINDS:
        raise ConfigError("model.kind", f"expected one of {', '.join(map(repr, OSIM_KINDS))}, got {kind!r}", file)


def scenario_from_dict(raw: dict, file: str | Path | None = None, overrides: tuple[str, ...] = ()):
    """Validate a parsed scenario table (an :class:`~predgait.scenario_osim.OsimScenario`)."""
    from .scenario_osim import osim_scenario_from_dict

    _check_kind(raw, file)
    return osim_scenario_from_dict(raw, file=file, overrides=tuple(overrides))


def load_scenario(path: str | Path, overrides=()):
    """Read, override and validate the scenario file at ``path`` (an
    :class:`~predgait.scenario_osim.OsimScenario`)."""
    path = Path(path)
    raw = read_toml(path, "scenario")
    overrides = tuple(overrides)
    return scenario_from_dict(apply_overrides(raw, overrides, path), file=path, overrides=overrides)
