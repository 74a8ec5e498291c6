"""Result folders that hold one run each, complete or marked partial.

A run works in the staging folder ``<out>.partial`` beside ``--out``: its solver states and
checkpoints, and at the end its result files. Only a converged run's folder is then moved into
place as ``<out>`` (the earlier ``<out>``, if any, removed once the new one is there); a failed or
interrupted run stays ``<out>.partial``, with its status in its ``summary.json``, and an earlier
complete ``<out>`` is never touched. ``summary.json`` carries a ``fingerprint``: the SHA-256 of
the result files, which :func:`check_result_folder` verifies, so a folder that mixes two runs'
files is refused.
"""
from __future__ import annotations

import hashlib
import json
import os
import shutil
from pathlib import Path

from ..errors import ConfigError, DataError

__all__ = ["check_writable", "staging_folder", "fingerprint_files", "check_result_folder", "preflight_output", "move_into_place",
           "FINGERPRINTED", "PARTIAL_SUFFIX"]

PARTIAL_SUFFIX = ".partial"
#: what a run's folder may hold (anything else: the folder is not a run's and is never replaced)
RESULT_ENTRIES = ("summary.json", "trajectories.nc", "kinematics.mot", "grf.mot", "external_loads.xml",
                  "scenario.toml", "figures", "solver_states", "run.json", "attempt.json", "solve.log", "notes.md", "report.md",
                  "report.html", "summary_schema.json", "viewer.html")
#: the result files the fingerprint covers (those present)
FINGERPRINTED = ("trajectories.nc", "kinematics.mot", "grf.mot", "external_loads.xml")


def staging_folder(out) -> Path:
    """``<out>.partial``: where a run into ``out`` works and where a run that did not converge stays."""
    out = Path(out)
    return out.with_name(out.name + PARTIAL_SUFFIX)


def fingerprint_files(folder) -> str:
    """SHA-256 over the names and contents of the :data:`FINGERPRINTED` files of ``folder``."""
    h = hashlib.sha256()
    for name in FINGERPRINTED:
        p = Path(folder) / name
        if p.is_file():
            h.update(name.encode())
            with open(p, "rb") as f:
                for chunk in iter(lambda: f.read(1 << 20), b""):
                    h.update(chunk)
    return h.hexdigest()


def check_result_folder(folder, summary: dict | None = None) -> None:
    """DataError naming ``folder`` when it is a partial result (its name or its summary says so)
    or when its files do not match its summary's fingerprint (two runs mixed)."""
    folder = Path(folder)
    if folder.name.endswith(PARTIAL_SUFFIX):
        raise DataError(folder, "is a partial result (a run that did not converge or was interrupted), not a result")
    if summary is None:
        try:
            summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return   # the readers report an unreadable summary themselves
    fp = summary.get("fingerprint") if isinstance(summary, dict) else None
    present = any((folder / n).is_file() for n in FINGERPRINTED)   # a summary-only record has nothing to mix
    if fp is not None and present and fp != fingerprint_files(folder):
        raise DataError(folder / "summary.json", "the result files do not match its fingerprint: the folder mixes "
                                                 "files of different runs", field="fingerprint")


def check_writable(folder: Path, what: str = "--out must be a folder") -> None:
    """ConfigError naming --out when ``folder`` (or a parent) is a file or cannot be written."""
    _writable(Path(folder), what)


def _writable(folder: Path, what: str) -> None:
    above = next((p for p in (folder, *folder.parents) if p.exists()), None)
    if above is not None and not above.is_dir():
        raise ConfigError("--out", f"{folder}: {'is a file' if above == folder else f'{above} is a file'}; {what}")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / f".write-probe-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError as e:
        raise ConfigError("--out", f"{folder}: cannot write there ({e.strerror or e})") from None


def preflight_output(out, overwrite: bool = False, continuing: bool = False) -> Path:
    """Check, before any work, that a run can write its result for ``out``: the staging folder
    can be created and written, and ``out`` is not a complete result unless ``overwrite`` (or the
    run ``continuing`` one of its solves). Returns the staging folder. ConfigError names --out."""
    out = Path(out).resolve()
    if not out.name or out == out.parent:
        raise ConfigError("--out", f"{out} cannot be a result folder (name a folder of its own)")
    if out.exists() and not out.is_dir():
        raise ConfigError("--out", f"{out} is a file, not a result folder")
    foreign = sorted(p.name for p in out.iterdir() if p.name not in RESULT_ENTRIES) if out.is_dir() else []
    if foreign:
        raise ConfigError("--out", f"{out} holds files that are not a run's ({', '.join(foreign[:4])}"
                                   f"{', ...' if len(foreign) > 4 else ''}): a result would replace the whole "
                                   "folder; choose a folder of its own")
    summary = out / "summary.json"
    if summary.is_file() and not (overwrite or continuing):
        raise ConfigError("--out", f"{out} holds a result; pass --overwrite to replace it (it stays until the new "
                                   "run has converged) or choose another --out")
    stage = staging_folder(out)
    _writable(stage, "the run's staging folder goes there")
    return stage


def move_into_place(stage, out) -> Path:
    """Replace ``out`` by the complete result in ``stage``: ``out`` is renamed aside, ``stage``
    renamed to ``out``, then the old folder removed (a crash in between leaves both folders)."""
    stage, out = Path(stage), Path(out)
    old = out.with_name(f".{out.name}.old-{os.getpid()}")
    if out.exists():
        os.replace(out, old)
    os.replace(stage, out)
    if old.exists():
        shutil.rmtree(old, ignore_errors=True)
    return out
