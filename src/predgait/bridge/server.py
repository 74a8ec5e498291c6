"""OpenSim bridge server: ``python -m predgait.bridge.server REQUEST.pkl RESPONSE.pkl``.

Runs in a subprocess that imports opensim (never casadi). The request pickle is a dict::

    {"calls": [{"method": str, "model": str | None, "params": dict}, ...]}

(a single ``{"method", "model", "params"}`` dict is accepted too). Every ``bridge/handlers_*.py``
module is imported, then each call is dispatched to its registered handler (see
:mod:`predgait.bridge.registry` for the handler signature). The response pickle is::

    {"results": [{"ok": True, "result": dict} |
                 {"ok": False, "error": {"type": str, "message": str, "traceback": str}}, ...]}

written atomically (temp file + ``os.replace``). Exit status is 0 whenever a response was
written (handler errors are reported inside it), 2 on bad command-line use.
"""
from __future__ import annotations

import importlib
import pickle
import sys
import traceback
from pathlib import Path

import opensim  # noqa: F401  (first, before anything that could load casadi)

from ._io import atomic_pickle
from .registry import HANDLERS

try:  # no opensim.log in the caller's working directory; warnings still go to stderr
    opensim.Logger.removeFileSink()
    opensim.Logger.setLevelString("warn")
except Exception:  # noqa: BLE001 - older bindings
    pass

_HERE = Path(__file__).resolve().parent
_IMPORT_ERRORS: dict[str, str] = {}


def discover() -> None:
    """Import every ``handlers_*.py`` module of this folder (errors kept per module)."""
    for f in sorted(_HERE.glob("handlers_*.py")):
        mod = f"{__package__}.{f.stem}"
        try:
            importlib.import_module(mod)
        except Exception:  # noqa: BLE001 - reported when one of its methods is called
            _IMPORT_ERRORS[mod] = traceback.format_exc()


def _error(exc_type: str, message: str, tb: str = "") -> dict:
    return {"ok": False, "error": {"type": exc_type, "message": message, "traceback": tb}}


def dispatch(call: dict) -> dict:
    """Run one call; never raises (errors become structured error entries)."""
    method = call.get("method")
    entry = HANDLERS.get(method)
    if entry is None:
        msg = f"unknown bridge method '{method}'; known: {sorted(HANDLERS)}"
        if _IMPORT_ERRORS:
            msg += "; handler modules that failed to import: " + ", ".join(_IMPORT_ERRORS)
        return _error("UnknownMethod", msg, "\n".join(_IMPORT_ERRORS.values()))
    fn, _version = entry
    model = call.get("model")
    if model is not None and not Path(model).is_file():
        return _error("FileNotFoundError", f"model file not found: {model}")
    try:
        result = fn(model, **(call.get("params") or {}))
        if not isinstance(result, dict):
            raise TypeError(f"handler '{method}' returned {type(result).__name__}, expected dict")
        return {"ok": True, "result": result}
    except Exception as exc:  # noqa: BLE001
        return _error(type(exc).__name__, str(exc), traceback.format_exc())


write_atomic = atomic_pickle


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 2:
        print("usage: python -m predgait.bridge.server REQUEST.pkl RESPONSE.pkl", file=sys.stderr)
        return 2
    req_path, resp_path = argv
    try:
        with open(req_path, "rb") as fh:
            req = pickle.load(fh)
        calls = req["calls"] if "calls" in req else [req]
    except Exception as exc:  # noqa: BLE001
        write_atomic(resp_path, {"results": [_error("BadRequest", f"cannot read request {req_path}: {exc}",
                                                    traceback.format_exc())]})
        return 0
    discover()
    write_atomic(resp_path, {"results": [dispatch(c) for c in calls]})
    return 0


if __name__ == "__main__":
    sys.exit(main())
