"""Client of the OpenSim bridge: ask OpenSim questions from a process that must not import it.

pip's ``opensim`` and pip's ``casadi`` cannot live in one process, so OpenSim (the ground truth)
runs in a subprocess (:mod:`predgait.bridge.server`) and this module only pickles requests and
responses. It imports neither opensim nor casadi.

The subprocess python is ``$PREDGAIT_OPENSIM_PYTHON`` if set, else ``sys.executable``.

Usage::

    from predgait import bridge
    if bridge.available():
        info = bridge.call("model_info", model=path)
        out = bridge.call("inverse_dynamics", model=path, coordinates=names, q=Q, qd=QD, qdd=QDD)

Results are cached under ``predgait.cache.cache_dir()/bridge/`` keyed by the sha256 of
(method, the model file's content hash, the canonical params, the handler version string);
pass file paths in params as :class:`pathlib.Path` so their *content* enters the key too.
Batch many states in one call with arrays of leading sample dimension ``S``, or several
calls in one subprocess with :func:`call_many`. The cache key does not include the OpenSim
version: clear ``cache_dir()/bridge`` after changing OpenSim.

Methods (see each handler's docstring for keys and units): ``ping``, ``echo``, ``fail``
(handlers_core); ``model_info``, ``inverse_dynamics``, ``point_kinematics``,
``coupled_coordinates`` (handlers_model); ``path_geometry`` (handlers_path); ``load_motion``,
``load_grf`` (handlers_files). Writing a new handler: see :mod:`predgait.bridge.registry`.
"""
from __future__ import annotations

import ast
import functools
import hashlib
import os
import pickle
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from ..cache import cache_dir
from ._io import atomic_pickle
from ..errors import BridgeError

__all__ = ["available", "call", "call_many", "python_executable", "cache_key", "handler_versions", "BridgeError"]

_HERE = Path(__file__).resolve().parent
_SRC = _HERE.parents[1]
# import opensim before anything of predgait so a stray casadi import fails loudly, not opensim
_LAUNCH = ("import sys, opensim, runpy; sys.argv = ['predgait.bridge.server'] + sys.argv[1:]; "
           "runpy.run_module('predgait.bridge.server', run_name='__main__', alter_sys=True)")
DEFAULT_TIMEOUT = 1800.0  # s


def python_executable() -> str:
    """The python that runs the bridge server: ``$PREDGAIT_OPENSIM_PYTHON`` or ``sys.executable``."""
    return os.environ.get("PREDGAIT_OPENSIM_PYTHON") or sys.executable


@functools.lru_cache(maxsize=None)
def _available(python: str) -> bool:
    code = "import importlib.util, sys; sys.exit(0 if importlib.util.find_spec('opensim') else 1)"
    try:
        return subprocess.run([python, "-c", code], capture_output=True, timeout=60).returncode == 0
    except (OSError, subprocess.SubprocessError):
        return False


def available() -> bool:
    """True if the bridge python can find the ``opensim`` package (checked without importing it)."""
    return _available(python_executable())


# --------------------------------------------------------------------------- cache keys
@functools.lru_cache(maxsize=256)
def _file_hash(path: str, mtime_ns: int, size: int) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def file_hash(path: str | os.PathLike) -> str:
    """sha256 of a file's content (memoized on path, mtime and size)."""
    st = os.stat(path)
    return _file_hash(str(Path(path).resolve()), st.st_mtime_ns, st.st_size)


def _canonical(obj: Any):
    """A deterministic, picklable form of ``obj`` for hashing."""
    if isinstance(obj, np.ndarray):
        a = np.ascontiguousarray(obj)
        if a.dtype == object:
            return ("ndo", a.shape, tuple(_canonical(x) for x in a.ravel()))
        return ("nd", a.dtype.str, a.shape, a.tobytes())
    if isinstance(obj, np.generic):
        return _canonical(obj.item())
    if isinstance(obj, os.PathLike):
        p = Path(obj).resolve()
        return ("path", str(p), file_hash(p) if p.is_file() else None)
    if isinstance(obj, dict):
        return ("dict", tuple(sorted((str(k), _canonical(v)) for k, v in obj.items())))
    if isinstance(obj, (list, tuple)):
        return (type(obj).__name__, tuple(_canonical(x) for x in obj))
    if isinstance(obj, float):
        return ("f", obj.hex())
    if obj is None or isinstance(obj, (bool, int, str, bytes)):
        return obj
    return ("pickle", pickle.dumps(obj, protocol=4))


def _sendable(obj: Any):
    """Params as sent to the server: Paths become str, containers recursed."""
    if isinstance(obj, os.PathLike):
        return str(Path(obj).resolve())
    if isinstance(obj, dict):
        return {k: _sendable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return type(obj)(_sendable(x) for x in obj)
    return obj


def _decorator_version(dec: ast.expr) -> tuple[str, str] | None:
    if not isinstance(dec, ast.Call):
        return None
    f = dec.func
    fname = f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else None
    if fname != "handler" or not dec.args or not isinstance(dec.args[0], ast.Constant):
        return None
    version = "1"
    if len(dec.args) > 1 and isinstance(dec.args[1], ast.Constant):
        version = str(dec.args[1].value)
    for kw in dec.keywords:
        if kw.arg == "version" and isinstance(kw.value, ast.Constant):
            version = str(kw.value.value)
    return str(dec.args[0].value), version


def handler_versions() -> dict[str, str]:
    """method -> version string, read statically from ``bridge/handlers_*.py`` (no import)."""
    out: dict[str, str] = {}
    for f in sorted(_HERE.glob("handlers_*.py")):
        st = f.stat()
        out.update(_versions_of(str(f), st.st_mtime_ns, st.st_size))
    return out


@functools.lru_cache(maxsize=None)
def _versions_of(path: str, mtime_ns: int, size: int) -> dict[str, str]:
    try:
        tree = ast.parse(Path(path).read_text())
    except (OSError, SyntaxError):
        return {}
    out = {}
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            for dec in node.decorator_list:
                mv = _decorator_version(dec)
                if mv:
                    out[mv[0]] = mv[1]
    return out


def cache_key(method: str, model: str | os.PathLike | None, params: dict, version: str) -> str:
    """sha256 hex of (method, model content hash, canonical params, handler version)."""
    mhash = file_hash(model) if model is not None else None
    blob = pickle.dumps(("predgait-bridge-v1", method, mhash, _canonical(params), version), protocol=4)
    return hashlib.sha256(blob).hexdigest()


def _cache_file(key: str) -> Path:
    return cache_dir() / "bridge" / key[:2] / f"{key}.pkl"


_atomic_pickle = atomic_pickle


def _cache_read(path: Path):
    try:
        with open(path, "rb") as fh:
            return pickle.load(fh)
    except (OSError, pickle.UnpicklingError, EOFError, AttributeError, ValueError):
        return None


# --------------------------------------------------------------------------- running
def _run(calls: list[dict], timeout: float) -> list[dict]:
    python = python_executable()
    env = dict(os.environ)
    env["PYTHONPATH"] = str(_SRC) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    with tempfile.TemporaryDirectory(prefix="predgait-bridge-") as tmp:
        req, resp = Path(tmp) / "request.pkl", Path(tmp) / "response.pkl"
        with open(req, "wb") as fh:
            pickle.dump({"calls": calls}, fh, protocol=pickle.HIGHEST_PROTOCOL)
        try:
            proc = subprocess.run([python, "-c", _LAUNCH, str(req), str(resp)], env=env,
                                  capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired as exc:
            raise BridgeError(f"bridge call {[c['method'] for c in calls]} timed out after {timeout} s") from exc
        except OSError as exc:
            raise BridgeError(f"cannot start bridge python {python}: {exc}") from exc
        if not resp.is_file():
            tail = (proc.stderr or "").strip().splitlines()
            e = BridgeError(f"the OpenSim subprocess ({python}) exited with status {proc.returncode} without an "
                            f"answer" + (f": {tail[-1][:300]}" if tail else ""))
            e.remote_traceback = "\n".join(tail[-60:])
            raise e
        with open(resp, "rb") as fh:
            return pickle.load(fh)["results"]


def _raise(method: str, err: dict, model=None):
    """BridgeError of a failed call: one line naming the model file, OpenSim's error type and
    the first line of its message (the whole message and traceback kept as attributes)."""
    first = str(err.get("message") or "").strip().splitlines()[:1]
    where = f"{model}: " if model is not None else ""
    e = BridgeError(f"{where}OpenSim failed in '{method}': {err.get('type')}: {first[0] if first else ''}".rstrip())
    e.remote_type = err.get("type")
    e.remote_message = err.get("message")
    e.remote_traceback = err.get("traceback", "")
    raise e


def call_many(calls: Iterable[dict], *, cache: bool = True, timeout: float = DEFAULT_TIMEOUT) -> list[dict]:
    """Run several calls ``{"method", "model" (optional), "params" (optional)}`` in one subprocess.

    Returns the result dicts in order; cached ones are not recomputed. Raises
    :class:`BridgeError` for the first failing call.
    """
    calls = [dict(c) for c in calls]
    versions = handler_versions()
    results: list[dict | None] = [None] * len(calls)
    todo, keys = [], {}
    for i, c in enumerate(calls):
        model = c.get("model")
        if model is not None:
            model = Path(model).expanduser().resolve()
            if not model.is_file():
                raise BridgeError(f"bridge method '{c['method']}': model file not found: {model}")
        params = c.get("params") or {}
        version = versions.get(c["method"])
        if cache and version is not None:
            keys[i] = cache_key(c["method"], model, params, version)
            hit = _cache_read(_cache_file(keys[i]))
            if hit is not None:
                results[i] = hit
                continue
        todo.append(i)
        calls[i] = {"method": c["method"], "model": None if model is None else str(model),
                    "params": _sendable(params)}
    if todo:
        if not available():
            raise BridgeError(f"opensim is not importable by the bridge python {python_executable()} "
                              "(set $PREDGAIT_OPENSIM_PYTHON or pip install opensim)")
        answers = _run([calls[i] for i in todo], timeout)
        for i, ans in zip(todo, answers):
            if not ans.get("ok"):
                _raise(calls[i]["method"], ans.get("error", {}), calls[i].get("model"))
            results[i] = ans["result"]
            if i in keys:
                _atomic_pickle(_cache_file(keys[i]), ans["result"])
    return results  # type: ignore[return-value]


def call(method: str, /, *, model: str | os.PathLike | None = None, cache: bool = True,
         timeout: float = DEFAULT_TIMEOUT, **params) -> dict:
    """Call bridge ``method`` on ``model`` (an .osim path) with keyword ``params``; see module doc.

    ``model``, ``cache`` and ``timeout`` are the client's own keywords (a handler cannot take
    params of those names); ``method`` is positional-only, so handlers may take a ``method``
    param. ``timeout`` in seconds. Handler errors are not cached. Raises :class:`predgait.errors.BridgeError` with the handler's
    error type and message (``.remote_traceback`` holds the server-side traceback).
    """
    return call_many([{"method": method, "model": model, "params": params}], cache=cache, timeout=timeout)[0]


def combined_model(base: str | os.PathLike, extra_sets: Iterable[str | os.PathLike] = (),
                   sphere_shift=None) -> Path:
    """The ``.osim`` file OpenSim writes for ``base`` plus the ``extra_sets`` files, combined the
    way Moco's examples do it (handler ``moco_combine_model``): each file's root element says what
    it holds (ForceSet, ContactGeometrySet, a Set of FunctionBasedPath). Made once per content and
    kept in the cache; ``base`` itself when there is nothing to add."""
    import xml.etree.ElementTree as ET

    sets = [Path(f) for f in extra_sets]
    if not sets and sphere_shift is None:
        return Path(base)
    params: dict = {"force_sets": [], "contact_geometry_sets": [], "function_based_paths": None}
    for f in sets:
        tag = ET.parse(f).getroot()
        tag = next(iter(tag)).tag if tag.tag == "OpenSimDocument" and len(tag) else tag.tag
        if tag == "ForceSet":
            params["force_sets"].append(str(f))
        elif tag == "ContactGeometrySet":
            params["contact_geometry_sets"].append(str(f))
        elif "FunctionBasedPath" in tag:
            params["function_based_paths"] = str(f)
        else:
            raise BridgeError(f"{f}: <{tag}> is not a ForceSet, ContactGeometrySet or FunctionBasedPath set")
    if sphere_shift is not None:
        params["sphere_shift"] = [float(x) for x in sphere_shift]
    key = cache_key("moco_combine_model", base, params, handler_versions()["moco_combine_model"])
    out = cache_dir() / "moco" / f"{Path(base).stem}_combined_{key[:16]}.osim"
    if not out.is_file():
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_suffix(f".{os.getpid()}.tmp.osim")
        call("moco_combine_model", model=base, cache=False, out=str(tmp), **params)
        os.replace(tmp, out)
    return out
