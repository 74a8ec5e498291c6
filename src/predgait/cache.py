"""predgait's on-disk cache: bridge results, compiled functions and fetched data files.

``$PREDGAIT_CACHE`` or ``~/.cache/predgait``; fetched files go to ``<cache>/data`` in each source
repository's own layout (:mod:`predgait.fetch`).
"""
from __future__ import annotations

import os
from pathlib import Path


def cache_dir() -> Path:
    """On-disk cache (bridge results, compiled functions, fetched data under ``data/``):
    ``$PREDGAIT_CACHE`` or ``~/.cache/predgait`` (created)."""
    env = os.environ.get("PREDGAIT_CACHE")
    p = Path(env).expanduser() if env else Path.home() / ".cache" / "predgait"
    p.mkdir(parents=True, exist_ok=True)
    return p


def cache_data() -> Path:
    """Where fetched files go, ``<cache>/data`` (not created)."""
    return cache_dir().resolve() / "data"


def cache_data_root() -> Path:
    """The data root of fetched files, ``<cache>/data`` (created)."""
    p = cache_data()
    p.mkdir(parents=True, exist_ok=True)
    return p
