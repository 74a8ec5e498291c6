"""Fetch the data files from their public GitHub repositories into the user cache.

The last step of the data lookup (:mod:`predgait.paths`): when no local copy of a repository is
found, the files the scenarios read are downloaded from ``raw.githubusercontent.com`` at pinned
commits and checked against their sha256, into ``<cache>/data/<repository>/`` in the repository's
own layout (``<cache>`` is :func:`predgait.cache.cache_dir`), so the rest of the package reads
them like any data root. The list of files, commits and hashes is the package's
``data_registry.txt`` (its hashes were taken from the project's reference copy of the data);
`pooch <https://www.fatiando.org/pooch>`_ downloads and verifies them.

Groups of files (``GROUPS``):

* ``predictcpgait``: every file of antoinefalisse/predictcpgait a solve of the child reads;
* ``predictcpgait-geometry``: the child's bone meshes (``Geometry/*.vtp``, 14 MB), only for the
  3D viewer;
* ``opensim-models``: the planar gait10dof18musc model and its walking trial
  (opensim-org/opensim-models).

``$PREDGAIT_DATA_URL`` replaces the base URL ``https://raw.githubusercontent.com/``; files are
fetched from ``<base>/<owner>/<repo>/<commit>/<path>``.
"""
from __future__ import annotations

import contextlib
import functools
import hashlib
import logging
import os
import sys
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Callable, Iterable
from urllib.parse import quote, urlsplit

from .cache import cache_data_root
from .errors import DataError

__all__ = ["GROUPS", "DEFAULT_GROUPS", "DEFAULT_BASE_URL", "Entry", "registry", "group_entries",
           "resolve_base_url", "fetch_data", "fetch_group", "missing"]

DEFAULT_BASE_URL = "https://raw.githubusercontent.com/"
REGISTRY_FILE = "data_registry.txt"
GROUPS = ("predictcpgait", "predictcpgait-geometry", "opensim-models")
#: what a solve needs (the geometry group only serves the 3D viewer)
DEFAULT_GROUPS = ("predictcpgait", "opensim-models")
#: seconds without data before a download gives up
TIMEOUT_S = 60.0
#: extra attempts per file after a failed download (pooch waits 1 s, 2 s, ... between them)
RETRIES = 2


@dataclass(frozen=True)
class Entry:
    """One registry line: a file of ``repo`` (GitHub ``owner/name``) at ``commit``."""

    group: str
    repo: str
    commit: str
    sha256: str
    size: int       # bytes
    path: str       # in the repository's own layout

    @property
    def folder(self) -> str:
        """The repository's folder in a data root (its name without the owner)."""
        return self.repo.split("/", 1)[1]

    def url(self, base: str) -> str:
        """``<base><owner>/<repo>/<commit>/<path>`` (the path percent-encoded)."""
        return f"{base}{self.repo}/{self.commit}/{quote(self.path)}"

    def local(self, root: Path) -> Path:
        """Where the file lies under the data root ``root``."""
        return root / self.folder / self.path


def _parse_line(text: str, lineno: int, source: str) -> Entry:
    parts = text.split(None, 5)
    if len(parts) != 6:
        raise DataError(source, f"line {lineno}: expected 6 columns (group repo commit sha256 size path), "
                                f"got {len(parts)}", field="registry")
    group, repo, commit, sha, size, path = parts
    if group not in GROUPS or "/" not in repo or len(commit) != 40 or len(sha) != 64 or not size.isdigit():
        raise DataError(source, f"line {lineno}: malformed entry {text.strip()!r}", field="registry")
    return Entry(group, repo, commit, sha.lower(), int(size), path.rstrip("\r\n"))


@lru_cache(maxsize=1)
def registry() -> tuple[Entry, ...]:
    """Every entry of the package's ``data_registry.txt``, in file order."""
    res = resources.files("predgait") / REGISTRY_FILE
    out = []
    for i, line in enumerate(res.read_text(encoding="utf-8").splitlines(), 1):
        if line.strip() and not line.lstrip().startswith("#"):
            out.append(_parse_line(line, i, str(res)))
    return tuple(out)


def group_entries(group: str) -> tuple[Entry, ...]:
    """The registry entries of ``group`` (one of :data:`GROUPS`)."""
    if group not in GROUPS:
        raise DataError(REGISTRY_FILE, f"unknown data group {group!r}; expected one of {', '.join(GROUPS)}",
                        field="group")
    return tuple(e for e in registry() if e.group == group)


def resolve_base_url(base: str | None = None) -> str:
    """``base``, else ``$PREDGAIT_DATA_URL``, else :data:`DEFAULT_BASE_URL`; with a trailing '/'."""
    b = base or os.environ.get("PREDGAIT_DATA_URL") or DEFAULT_BASE_URL
    return b if b.endswith("/") else b + "/"


def _sha256(path: Path) -> str:
    """The file's sha256, hashed once per (path, size, modification time) in a process."""
    st = path.stat()
    return _sha256_of(str(path), st.st_size, st.st_mtime_ns)


@functools.lru_cache(maxsize=4096)
def _sha256_of(path: str, size: int, mtime_ns: int) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _current(e: Entry, root: Path) -> bool:
    p = e.local(root)
    return p.is_file() and p.stat().st_size == e.size and _sha256(p) == e.sha256


def missing(group: str, root: Path | None = None) -> list[Entry]:
    """Entries of ``group`` absent from ``root`` (default :func:`predgait.cache.cache_data_root`)
    or whose sha256 differs from the registry's."""
    root = cache_data_root() if root is None else Path(root)
    return [e for e in group_entries(group) if not _current(e, root)]


def _stderr(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _size(n: int) -> str:
    """``n`` bytes as a short text (B, kB, MB)."""
    return f"{n / 1e6:.1f} MB" if n >= 1e5 else f"{n / 1e3:.0f} kB" if n >= 1e3 else f"{n} B"


@contextlib.contextmanager
def _quiet_pooch():
    """predgait logs its own line per file: silence pooch's logger meanwhile."""
    import pooch

    log = pooch.get_logger()
    level = log.level
    log.setLevel(logging.WARNING)
    try:
        yield
    finally:
        log.setLevel(level)


def _reason(exc: BaseException, url: str) -> str:
    """One line saying why a download failed."""
    import requests

    if isinstance(exc, ValueError) and "hash" in str(exc).lower():
        return f"the sha256 of {url} differs from the registry's (not the pinned version, or a corrupted " \
               f"download); nothing was kept"
    if isinstance(exc, requests.HTTPError) and exc.response is not None:
        return f"HTTP {exc.response.status_code} {exc.response.reason or ''} for {url}".replace("  ", " ")
    if isinstance(exc, (requests.ConnectionError, requests.Timeout)):
        return f"cannot reach {urlsplit(url).netloc} (no network, or the server is down) for {url}"
    return " ".join(f"{type(exc).__name__}: {exc}".split())


def _fetch_one(e: Entry, root: Path, base: str, retries: int, hint: str = "") -> Path:
    import pooch

    url = e.url(base)
    store = pooch.create(path=root / e.folder, base_url=base, registry={e.path: f"sha256:{e.sha256}"},
                         urls={e.path: url}, retry_if_failed=retries)
    try:
        with _quiet_pooch():
            store.fetch(e.path, downloader=pooch.HTTPDownloader(timeout=TIMEOUT_S, progressbar=False))
    except (ValueError, OSError) as exc:   # hash mismatch; requests' errors are OSErrors
        more = f" ({hint})" if hint else ""
        raise DataError(f"{e.folder}/{e.path}", f"could not fetch: {_reason(exc, url)}{more}", field="fetch") from None
    return e.local(root)


def fetch_group(group: str, *, base: str | None = None, retries: int | None = None,
                log: Callable[[str], None] | None = _stderr, reason: str = "", hint: str = "") -> Path:
    """Download the files of ``group`` that the cache lacks (or holds with another hash); return
    the repository's folder in the cache. One log line for the group, one per file fetched.

    ``retries``: extra attempts per file after a failed one (default :data:`RETRIES`).
    ``reason`` is put in the group's log line (e.g. where the data were looked for), ``hint`` in
    the error. Raises :class:`DataError` naming the file on a network failure or a hash mismatch."""
    root = cache_data_root()
    todo = missing(group, root)
    entries = group_entries(group)
    if todo:
        b = resolve_base_url(base)
        repo = entries[0].repo
        if log:
            why = f"{reason}; " if reason else ""
            log(f"predgait: {why}fetching {len(todo)} file(s) ({_size(sum(e.size for e in todo))}) of {repo} "
                f"into {root / entries[0].folder} (pinned commits, sha256-checked)")
        for e in todo:
            if log:
                log(f"predgait:   {e.path} ({_size(e.size)}) @ {e.commit[:7]}")
            _fetch_one(e, root, b, RETRIES if retries is None else retries, hint)
    return root / entries[0].folder


def fetch_data(groups: Iterable[str] = DEFAULT_GROUPS, base_url: str | None = None, *, retries: int | None = None,
               log: Callable[[str], None] | None = _stderr) -> dict[str, Path]:
    """Fetch ``groups`` (see :data:`GROUPS`) into the cache; return group → repository folder.

    ``base_url`` replaces ``$PREDGAIT_DATA_URL`` / ``https://raw.githubusercontent.com/``. Files
    already in the cache with the registry's sha256 are not downloaded again; an unknown group is
    a :class:`DataError` before anything is fetched."""
    groups = tuple(groups)
    for g in groups:
        group_entries(g)
    return {g: fetch_group(g, base=base_url, retries=retries, log=log) for g in groups}
