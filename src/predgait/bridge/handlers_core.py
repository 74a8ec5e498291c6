"""Bridge handlers about the bridge itself: ``ping`` (OpenSim version) and ``echo`` (round trip)."""
from __future__ import annotations

import os
import sys

import opensim

from .registry import handler


@handler("ping", version="1")
def ping(model_path: str | None) -> dict:
    """OpenSim version string, python executable and pid of the server process."""
    return {"opensim_version": opensim.__version__, "python": sys.executable, "pid": os.getpid(),
            "casadi_loaded": "casadi" in sys.modules}


@handler("echo", version="1")
def echo(model_path: str | None, **params) -> dict:
    """Return ``params`` unchanged (plus ``model_path``) -- tests the pickling round trip."""
    return {"model_path": model_path, "params": params}


@handler("fail", version="1")
def fail(model_path: str | None, message: str = "requested failure") -> dict:
    """Raise ``RuntimeError(message)`` -- tests structured errors."""
    raise RuntimeError(message)
