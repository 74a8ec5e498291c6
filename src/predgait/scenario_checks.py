"""The checks every scenario's tables share: a value of the declared type, the allowed keys of a
table, a choice among names, a path relative to the file, a file the run writes inside its result
folder, and the typed ``[solver]`` table. Each raises :class:`~predgait.errors.ConfigError` naming
the dotted field and the file."""
from __future__ import annotations

import functools
import json
import typing
from dataclasses import fields
from pathlib import Path, PurePosixPath
from typing import Any, Union

from pydantic import ConfigDict, StrictFloat, StrictInt, StrictStr, TypeAdapter, ValidationError

from .errors import ConfigError
from .solve.options import FILE_OPTIONS, SolverOptions, check_ipopt_options

__all__ = ["check_keys", "choice", "relative_path", "relocated", "result_file", "solver_table", "typed_table"]

MU_STRATEGIES = ("adaptive", "monotone")
LINEAR_SOLVERS = ("mumps", "ma27", "ma57", "ma77", "ma86", "ma97", "pardiso", "pardisomkl", "spral", "wsmp")


def _hints(cls) -> dict[str, Any]:
    return typing.get_type_hints(cls)


#: a bare ``dict`` field of a settings dataclass (e.g. IPOPT's extra options): names → a string or a number
_OPTION_TABLE = dict[str, Union[StrictStr, StrictInt, StrictFloat]]


@functools.lru_cache(maxsize=None)
def _adapter(hint) -> TypeAdapter:
    return TypeAdapter(_OPTION_TABLE if hint is dict else hint, config=ConfigDict(allow_inf_nan=False))


def _check_value(value, hint, where: str, file):
    """``value`` validated as the type ``hint`` of a settings dataclass field, by pydantic in
    strict JSON mode (TOML arrays as tuples, integers as floats; no strings or booleans for
    numbers, no NaN or infinity, no TOML dates), or ConfigError naming ``where`` (with the index
    of a bad array item or the key of a bad table entry)."""
    try:
        text = json.dumps(value)
    except TypeError:   # a TOML date or time
        raise ConfigError(where, f"expected {_expected(hint)}, got {type(value).__name__} {value!r}", file) from None
    try:
        return _adapter(hint).validate_json(text, strict=True)
    except ValidationError as exc:
        e = exc.errors()[0]
        if hint is dict:
            loc = f".{e['loc'][0]}" if e["loc"] else ""
            msg = "expected a string or a finite number" if e["loc"] else "expected a table"
        elif e["type"] in ("missing", "too_long", "too_short") and typing.get_origin(hint) is tuple:
            loc, msg = "", f"expected an array of {len(typing.get_args(hint))} numbers"
            e = {**e, "input": value}
        else:   # an array item's index; a union's branch names are no fields
            loc, msg = "".join(f"[{x}]" for x in e["loc"] if isinstance(x, int)), e["msg"].lower()
        got = e["input"]
        raise ConfigError(where + loc, f"{msg}, got {type(got).__name__} {got!r}", file) from None


def _expected(hint) -> str:
    return "a string or a finite number" if hint is dict else f"a value of type {getattr(hint, '__name__', hint)}"


def check_keys(table, allowed, where: str, file) -> dict:
    if not isinstance(table, dict):
        raise ConfigError(where, f"expected a table, got {type(table).__name__} {table!r}", file)
    for k in table:
        if k not in allowed:
            raise ConfigError(f"{where}.{k}" if where else k,
                              f"unknown key (allowed: {', '.join(allowed)})", file)
    return table


def typed_table(table, cls, where: str, file, skip=(), nested=None) -> dict:
    """kwargs for dataclass ``cls`` from a TOML table, every value type-checked."""
    hints = _hints(cls)
    nested = nested or {}
    allowed = [f.name for f in fields(cls) if f.name not in skip]
    check_keys(table, allowed, where, file)
    out = {}
    for k, v in table.items():
        if k in nested:
            out[k] = nested[k](v, f"{where}.{k}")
        else:
            out[k] = _check_value(v, hints[k], f"{where}.{k}", file)
    return out


def relocated(err: ConfigError, section: str, file) -> ConfigError:
    """A dataclass's own ConfigError with its field under ``section`` and the file attached."""
    f = err.field
    if not f.startswith(section + "."):
        f = f"{section}.{f}"
    msg = str(err).split(f"field '{err.field}': ", 1)[-1]
    return ConfigError(f, msg, file)


def relative_path(value, where: str, base: Path, file) -> Path:
    if not isinstance(value, str) or not value:
        raise ConfigError(where, f"expected a path (string), got {value!r}", file)
    p = Path(value).expanduser()
    return (p if p.is_absolute() else base / p).resolve()


def choice(value, choices, where, file) -> str:
    if not isinstance(value, str):
        raise ConfigError(where, f"expected a string, got {type(value).__name__} {value!r}", file)
    if value not in choices:
        raise ConfigError(where, f"must be one of {', '.join(map(repr, choices))}, got {value!r}", file)
    return value


def result_file(value, where: str, file) -> str:
    """A file a run writes, named relative to its result folder (e.g. ``solver.extra.output_file``):
    the value as a relative path, or ConfigError naming ``where`` when it is absolute, climbs out
    of the folder (``..``) or names no file."""
    if not isinstance(value, str) or not value.strip() or "\x00" in value:
        raise ConfigError(where, f"expected a file name inside the result folder, got {value!r}", file)
    p = PurePosixPath(value)
    if p.is_absolute() or value.startswith("~") or ".." in p.parts:
        raise ConfigError(where, f"{value!r} leaves the result folder: the run writes this file, so name it "
                                 "relative to the result folder (e.g. \"solve.log\"), without '..'", file)
    if not p.parts:
        raise ConfigError(where, f"{value!r} names no file (a file inside the result folder, e.g. \"solve.log\")",
                          file)
    return str(p)


def solver_table(table, file) -> SolverOptions:
    kw = typed_table(table, SolverOptions, "solver", file)
    for k in FILE_OPTIONS:   # files IPOPT writes: inside the result folder
        if k in kw.get("extra", {}):
            kw["extra"][k] = result_file(kw["extra"][k], f"solver.extra.{k}", file)
    check_ipopt_options(kw.get("extra", {}), file)
    checks = {"mu_strategy": MU_STRATEGIES, "linear_solver": LINEAR_SOLVERS}
    for k, choices in checks.items():
        if k in kw:
            choice(kw[k], choices, f"solver.{k}", file)
    if kw.get("max_iter", 0) < 0:
        raise ConfigError("solver.max_iter", f"must be >= 0, got {kw['max_iter']}", file)
    if not 0 <= kw.get("print_level", 0) <= 12:
        raise ConfigError("solver.print_level", f"must be 0..12, got {kw['print_level']}", file)
    if kw.get("n_threads", 1) < 1:
        raise ConfigError("solver.n_threads", f"must be >= 1, got {kw['n_threads']}", file)
    if "max_wall_time_s" in kw and not kw["max_wall_time_s"] > 0:
        raise ConfigError("solver.max_wall_time_s", f"must be > 0 s, got {kw['max_wall_time_s']}", file)
    if not kw.get("tol", 1.0) > 0:
        raise ConfigError("solver.tol", f"must be > 0, got {kw['tol']}", file)
    try:
        return SolverOptions(**kw)
    except ConfigError as e:
        raise relocated(e, "solver", file) from None
