"""Where data lives.

The data root holds the source repositories in their own layouts::

    <root>/predictcpgait/OpenSimModel/subject1/...      (antoinefalisse/predictcpgait)
    <root>/opensim-models/Models/Gait10dof18musc/...    (opensim-org/opensim-models)

It is ``$PREDGAIT_DATA`` when set, else ``../shared/data`` beside the checkout. A plain clone of
the predictcpgait repository can be given directly: :func:`predictcpgait_root` accepts either
the data root or the clone itself.
"""
from __future__ import annotations

import os
from pathlib import Path

from .errors import DataError

_CHECKOUT = Path(__file__).resolve().parents[2]


def data_root(root: str | os.PathLike | None = None) -> Path:
    """The data root: ``root`` if given, else ``$PREDGAIT_DATA``, else ``../shared/data``."""
    if root is not None:
        return Path(root).expanduser().resolve()
    env = os.environ.get("PREDGAIT_DATA")
    if env:
        return Path(env).expanduser().resolve()
    return (_CHECKOUT.parent / "shared" / "data").resolve()


def predictcpgait_root(root: str | os.PathLike | None = None) -> Path:
    """The predictcpgait repository folder (the one holding ``OpenSimModel/``)."""
    base = data_root(root)
    for cand in (base, base / "predictcpgait"):
        if (cand / "OpenSimModel").is_dir():
            return cand
    raise DataError(base, "no predictcpgait data here (expected OpenSimModel/ in it or in predictcpgait/)",
                    field="data_root")


def opensim_models_root(root: str | os.PathLike | None = None) -> Path:
    """The opensim-models repository folder (the one holding ``Models/``)."""
    base = data_root(root)
    for cand in (base, base / "opensim-models"):
        if (cand / "Models").is_dir():
            return cand
    raise DataError(base, "no opensim-models data here (expected Models/ in it or in opensim-models/)",
                    field="data_root")


def cache_dir() -> Path:
    """On-disk cache (bridge results, compiled functions): ``$PREDGAIT_CACHE`` or ``~/.cache/predgait``."""
    env = os.environ.get("PREDGAIT_CACHE")
    p = Path(env).expanduser() if env else Path.home() / ".cache" / "predgait"
    p.mkdir(parents=True, exist_ok=True)
    return p
