"""Where data lives.

A data root holds the source repositories in their own layouts::

    <root>/predictcpgait/OpenSimModel/subject1/...      (antoinefalisse/predictcpgait)
    <root>/opensim-models/Models/Gait10dof18musc/...    (opensim-org/opensim-models)

Each repository is looked for, in this order:

1. in ``$PREDGAIT_DATA`` when set (only there: ``../shared/data`` is then not looked at);
2. else in ``../shared/data`` beside the checkout;
3. in the user cache, ``<cache>/data`` (:func:`cache_dir`), where step 4 puts it;
4. fetched from its public GitHub repository at pinned commits, sha256-checked
   (:mod:`predgait.fetch`), with one log line per file.

Steps 3 and 4 serve the default data root only: a root given explicitly (an argument, a
scenario's ``data_root``) that lacks a repository is an error. A plain clone of the predictcpgait
repository can be given directly: :func:`predictcpgait_root` accepts either the data root or the
clone itself.
"""
from __future__ import annotations

import os
from pathlib import Path

from .cache import cache_data, cache_data_root
from .errors import DataError

_CHECKOUT = Path(__file__).resolve().parents[2]


def _shared_data() -> Path:
    return (_CHECKOUT.parent / "shared" / "data").resolve()


def data_root(root: str | os.PathLike | None = None) -> Path:
    """The data root: ``root`` if given, else ``$PREDGAIT_DATA``, else ``../shared/data`` when it
    is a folder, else the cache's data root ``<cache>/data`` (where fetched files go)."""
    if root is not None:
        return Path(root).expanduser().resolve()
    env = os.environ.get("PREDGAIT_DATA")
    if env:
        return Path(env).expanduser().resolve()
    shared = _shared_data()
    return shared if shared.is_dir() else cache_data_root()


def _may_fetch(root, base: Path) -> bool:
    """Whether a repository missing from ``base`` may come from the cache (or be fetched): only
    for the default data root (``root`` None, or naming the default root or the cache's)."""
    return root is None or base == data_root() or base == cache_data()


def _repository_root(folder: str, marker: str, root) -> Path:
    """The folder of repository ``folder`` (the one holding ``marker/``): in the data root, or
    the data root itself (a plain clone), else from the cache, completed by a fetch if need be
    (the cache's copy is checked file by file against the registry's sha256)."""
    base = data_root(root)
    cache = cache_data()
    if base != cache:
        for cand in (base, base / folder):
            if (cand / marker).is_dir():
                return cand
        if not _may_fetch(root, base):
            raise DataError(base, f"no {folder} data here (expected {marker}/ in it or in {folder}/)",
                            field="data_root")
    from . import fetch

    where = f"no {folder}/ in {base}" if base != cache else f"no local copy of {folder}/"
    return fetch.fetch_group(folder, reason=where,
                             hint=f"{where}: set $PREDGAIT_DATA to a folder holding {folder}/")


def predictcpgait_root(root: str | os.PathLike | None = None) -> Path:
    """The predictcpgait repository folder (the one holding ``OpenSimModel/``)."""
    return _repository_root("predictcpgait", "OpenSimModel", root)


def opensim_models_root(root: str | os.PathLike | None = None) -> Path:
    """The opensim-models repository folder (the one holding ``Models/``)."""
    return _repository_root("opensim-models", "Models", root)


_REPOSITORIES = {"predictcpgait": predictcpgait_root, "opensim-models": opensim_models_root}


def data_file(path: str | os.PathLike, root: str | os.PathLike | None = None) -> Path:
    """A file named relative to the data root (an absolute path is returned as is).

    ``<root>/<path>`` when it exists; else, when ``path`` starts with a repository folder
    (``predictcpgait/``, ``opensim-models/``) and the root is the default one, that file in the
    repository's folder as :func:`predictcpgait_root` / :func:`opensim_models_root` find it
    (from the cache, fetched if need be). Otherwise ``<root>/<path>``, whether or not it exists."""
    p = Path(path).expanduser()
    if p.is_absolute():
        return p
    base = data_root(root)
    find = _REPOSITORIES.get(p.parts[0]) if p.parts else None
    if (base / p).exists() or find is None or not _may_fetch(root, base):
        return base / p
    return find(root).joinpath(*p.parts[1:])
