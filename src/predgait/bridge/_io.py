"""Atomic pickle writing shared by the bridge client (cache) and server (responses).

Imports neither opensim nor casadi, so both sides of the bridge can use it.
"""
from __future__ import annotations

import os
import pickle
import tempfile
from pathlib import Path


def atomic_pickle(path: str | os.PathLike, obj) -> None:
    """Pickle ``obj`` to ``path`` through a temp file in the same folder and ``os.replace``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            pickle.dump(obj, fh, protocol=pickle.HIGHEST_PROTOCOL)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
