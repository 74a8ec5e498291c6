"""OpenSim ``.mot``/``.sto`` storage files: read into a typed :class:`Motion`, write atomically.

Header forms accepted (any mix, one entry per line, up to ``endheader``):

* OpenSim 4 / version 1: an optional name line, ``version=1``, ``nRows=N``, ``nColumns=C``,
  ``inDegrees=yes|no``, free comment lines;
* the old SIMM form: ``name ...``, ``datacolumns C``, ``datarows N``, ``range t0 t1``.

The line after ``endheader`` (blank lines skipped) holds the column labels, the first of which
must be ``time``. Values are separated by tabs or any whitespace. ``nColumns``/``datacolumns``
count the time column. Every problem is a :class:`~predgait.errors.DataError` naming the file and
the header field, line or column at fault.

Units: ``time`` is in s. ``in_degrees`` says whether the *rotational* columns are in degrees
(translations are in m either way, as in OpenSim). It is ``None`` when the file does not say.
"""
from __future__ import annotations

import math
import os
import tempfile
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from ..errors import DataError
from .names import is_translation

__all__ = ["Motion", "read_motion", "write_motion", "write_kinematics", "atomic_write_text",
           "atomic_write_bytes"]


@dataclass(frozen=True)
class Motion:
    """A table of time series.

    Attributes:
        time: (T,) sample times, s, strictly increasing.
        labels: (C,) column names, time excluded.
        values: (T, C) data; rotational columns in deg if ``in_degrees`` else rad.
        in_degrees: True/False as stated by the header (or the caller); None if unknown.
        source: the file it was read from (None if built in memory).
    """

    time: np.ndarray
    labels: tuple[str, ...]
    values: np.ndarray
    in_degrees: bool | None = None
    source: str | None = None
    name: str = field(default="", compare=False)

    def __post_init__(self):
        time = np.asarray(self.time, dtype=float).reshape(-1)
        values = np.asarray(self.values, dtype=float)
        if values.ndim == 1:
            values = values.reshape(-1, 1)
        labels = tuple(str(s) for s in self.labels)
        src = self.source or "<memory>"
        if values.shape != (time.size, len(labels)):
            raise DataError(src, f"values have shape {values.shape}, expected ({time.size}, {len(labels)})",
                            field="values")
        if len(set(labels)) != len(labels):
            dup = sorted({s for s in labels if labels.count(s) > 1})
            raise DataError(src, f"duplicate column labels {dup}", field="labels")
        object.__setattr__(self, "time", time)
        object.__setattr__(self, "values", values)
        object.__setattr__(self, "labels", labels)

    @property
    def n_rows(self) -> int:
        return self.time.size

    def column(self, name: str) -> np.ndarray:
        """The (T,) column ``name`` (``"time"`` gives the time vector, s)."""
        if name == "time":
            return self.time.copy()
        try:
            return self.values[:, self.labels.index(name)].copy()
        except ValueError:
            raise DataError(self.source or "<memory>", f"no column '{name}' (have {len(self.labels)} columns)",
                            field=name) from None

    def with_coordinate_labels(self) -> "Motion":
        """This motion with OpenSim's absolute state names of coordinate values
        (``/jointset/<joint>/<coordinate>/value``, as Moco writes them) renamed to the coordinate
        names; other labels are kept."""
        def plain(label: str) -> str:
            parts = label.split("/")
            return parts[-2] if label.startswith("/jointset/") and len(parts) >= 4 and parts[-1] == "value" else label
        return replace(self, labels=tuple(plain(x) for x in self.labels))

    def columns(self, names: Sequence[str]) -> np.ndarray:
        """The (T, len(names)) block of the named columns, in that order."""
        return np.column_stack([self.column(n) for n in names]) if names else np.empty((self.n_rows, 0))

    def _convert(self, rotational_columns: Iterable[str], factor: float, to_degrees: bool) -> "Motion":
        src = self.source or "<memory>"
        if self.in_degrees is None:
            raise DataError(src, "angle units unknown (no inDegrees in header); pass in_degrees when reading",
                            field="inDegrees")
        if self.in_degrees == to_degrees:
            return self
        idx = []
        for n in rotational_columns:
            if n not in self.labels:
                raise DataError(src, f"no column '{n}' to convert", field=n)
            idx.append(self.labels.index(n))
        vals = self.values.copy()
        vals[:, idx] *= factor
        return replace(self, values=vals, in_degrees=to_degrees)

    def to_radians(self, rotational_columns: Iterable[str]) -> "Motion":
        """A copy with ``rotational_columns`` converted deg → rad (others, e.g. translations in m, kept)."""
        return self._convert(rotational_columns, math.pi / 180.0, to_degrees=False)

    def to_degrees(self, rotational_columns: Iterable[str]) -> "Motion":
        """A copy with ``rotational_columns`` converted rad → deg."""
        return self._convert(rotational_columns, 180.0 / math.pi, to_degrees=True)

    def select(self, names: Sequence[str]) -> "Motion":
        """A copy holding only ``names``, in that order."""
        return replace(self, labels=tuple(names), values=self.columns(names))


_TRUE = {"yes", "true", "1"}
_FALSE = {"no", "false", "0"}


def _parse_header(path: str, lines: list[str]):
    """Return (header dict, index of the label line)."""
    hdr: dict[str, object] = {}
    for i, raw in enumerate(lines):
        line = raw.strip()
        if line.lower() == "endheader":
            j = i + 1
            while j < len(lines) and not lines[j].strip():
                j += 1
            if j >= len(lines):
                raise DataError(path, "no column-label line after endheader", field=f"line {i + 2}")
            return hdr, j
        if not line:
            continue
        key, sep, val = line.partition("=")
        if sep:
            key, val = key.strip().lower(), val.strip()
        else:
            parts = line.split(None, 1)
            key, val = parts[0].lower(), (parts[1].strip() if len(parts) > 1 else "")
        try:
            if key in ("nrows", "datarows"):
                hdr["nrows"] = int(val)
            elif key in ("ncolumns", "datacolumns"):
                hdr["ncolumns"] = int(val)
            elif key == "version":
                hdr["version"] = int(val)
            elif key == "indegrees":
                if val.lower() in _TRUE:
                    hdr["indegrees"] = True
                elif val.lower() in _FALSE:
                    hdr["indegrees"] = False
                else:
                    raise ValueError(val)
            elif key == "range":
                try:
                    hdr["range"] = tuple(float(v) for v in val.split())
                except ValueError:  # a free comment line starting with "range"
                    pass
            elif key == "name" and val:
                hdr["name"] = val
            elif i == 0 and "name" not in hdr:
                hdr["name"] = line
        except ValueError:
            raise DataError(path, f"bad header value '{val}' on line {i + 1}", field=key) from None
    raise DataError(path, "no 'endheader' line", field="endheader")


def read_motion(path: str | os.PathLike, in_degrees: bool | None = None, allow_nan: bool = False) -> Motion:
    """Read an OpenSim ``.mot``/``.sto`` file.

    Args:
        path: the file.
        in_degrees: angle units to assume when the header has no ``inDegrees`` entry
            (the header wins when present).
        allow_nan: accept NaN values (else a DataError names the first NaN's line and column).
    Returns:
        :class:`Motion` with time in s.
    """
    p = Path(path)
    src = str(p)
    if not p.is_file():
        raise DataError(src, "file not found", field="path")
    lines = p.read_text(errors="replace").splitlines()
    hdr, li = _parse_header(src, lines)
    label_line = lines[li].rstrip("\r\n")
    labels = [s.strip() for s in (label_line.split("\t") if "\t" in label_line else label_line.split())]
    while labels and not labels[-1]:
        labels.pop()
    if not labels or labels[0].lower() != "time":
        raise DataError(src, f"first column label must be 'time', got '{labels[0] if labels else ''}'",
                        field=f"line {li + 1}")
    if any(not s for s in labels):
        raise DataError(src, "empty column label", field=f"line {li + 1}")
    ncol = len(labels)   # the label line, not the header's nColumns, says how many: as OpenSim reads it
    # (Moco's example3DWalking/coordinates.sto says nColumns=40 over 32 labels); each row is checked
    rows = []
    for k in range(li + 1, len(lines)):
        tok = lines[k].split()
        if not tok:
            continue
        if len(tok) != ncol:
            raise DataError(src, f"row has {len(tok)} values, expected {ncol}", field=f"line {k + 1}")
        try:
            row = [float(t) for t in tok]
        except ValueError as exc:
            raise DataError(src, f"non-numeric value ({exc})", field=f"line {k + 1}") from None
        if not allow_nan and any(math.isnan(v) for v in row):
            c = next(j for j, v in enumerate(row) if math.isnan(v))
            raise DataError(src, f"NaN in column '{labels[c]}'", field=f"line {k + 1}")
        if any(math.isinf(v) for v in row):
            c = next(j for j, v in enumerate(row) if math.isinf(v))
            raise DataError(src, f"infinite value in column '{labels[c]}'", field=f"line {k + 1}")
        rows.append((k + 1, row))
    if not rows:
        raise DataError(src, "no data rows", field="data")
    if "nrows" in hdr and hdr["nrows"] != len(rows):
        raise DataError(src, f"header says {hdr['nrows']} rows, file has {len(rows)}", field="nRows")
    data = np.array([r for _, r in rows], dtype=float)
    time = data[:, 0]
    bad = np.nonzero(np.diff(time) <= 0)[0]
    if bad.size:
        raise DataError(src, "time is not strictly increasing", field=f"line {rows[bad[0] + 1][0]}")
    return Motion(time=time, labels=tuple(labels[1:]), values=data[:, 1:],
                  in_degrees=hdr.get("indegrees", in_degrees), source=src, name=str(hdr.get("name", "")))


def _umask() -> int:
    """The process's file-creation mask (read by setting it and putting it back)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same folder, ``fsync`` and
    ``os.replace``: ``path`` holds its old content or the new one, never a part. An OS error
    (a full disk, a file-size limit) is raised with ``path`` as its filename, the temporary
    file removed."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
            os.fchmod(fh.fileno(), 0o666 & ~_umask())   # a new file's usual mode, not mkstemp's 0600
        os.replace(tmp, p)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        if isinstance(exc, OSError) and exc.errno is not None and exc.filename is None:
            raise OSError(exc.errno, exc.strerror, str(p)) from exc
        raise
    return p


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8, ``\\n`` line ends) to ``path`` atomically (:func:`atomic_write_bytes`)."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def format_storage(motion: Motion, name: str | None = None, precision: int = 8) -> str:
    """The text of an OpenSim version-1 storage file for ``motion`` (tab separated)."""
    src = motion.source or "<memory>"
    if motion.in_degrees is None:
        raise DataError(src, "cannot write a storage file with unknown angle units", field="inDegrees")
    if not np.all(np.isfinite(motion.values)) or not np.all(np.isfinite(motion.time)):
        raise DataError(src, "non-finite values cannot be written", field="values")
    if motion.n_rows > 1 and np.any(np.diff(motion.time) <= 0):
        raise DataError(src, "time is not strictly increasing", field="time")
    title = name or motion.name or "predgait"
    out = [title, "version=1", f"nRows={motion.n_rows}", f"nColumns={len(motion.labels) + 1}",
           f"inDegrees={'yes' if motion.in_degrees else 'no'}", "endheader",
           "\t".join(("time",) + motion.labels)]
    fmt = f"%.{precision}f"
    block = np.column_stack([motion.time, motion.values])
    out.extend("\t".join(fmt % v for v in row) for row in block)
    return "\n".join(out) + "\n"


def write_motion(path: str | os.PathLike, motion: Motion, name: str | None = None, precision: int = 8) -> Path:
    """Write ``motion`` as an OpenSim-loadable ``.mot``/``.sto`` (atomic; header states ``inDegrees``).

    For kinematics, convert to degrees first (``motion.to_degrees(rotational_columns)``): OpenSim's
    tools expect IK-style files in degrees.
    """
    return atomic_write_text(path, format_storage(motion, name=name or Path(path).name, precision=precision))


def write_kinematics(path: str | os.PathLike, time, q, names: Sequence[str], extra: dict | None = None,
                     translations: Iterable[str] | None = None) -> Path:
    """Write joint kinematics given in rad (m) as an OpenSim ``.mot`` in degrees (atomic).

    Args:
        time: (T,) s. q: (T, len(names)) rad for rotations, m for translations.
        names: coordinate names. translations: names kept in m (default: by name,
            ``lower_torso_T*``/``pelvis_t*``).
        extra: further columns written unchanged, name → (T,) (e.g. muscle activations).
    """
    q = np.asarray(q, dtype=float)
    trans = set(translations) if translations is not None else {n for n in names if is_translation(n)}
    extra = extra or {}
    labels = tuple(names) + tuple(extra)
    values = np.column_stack([q] + [np.asarray(v, dtype=float).reshape(-1) for v in extra.values()]) \
        if extra else q
    m = Motion(time=time, labels=labels, values=values, in_degrees=False, source=str(path))
    return write_motion(path, m.to_degrees([n for n in names if n not in trans]))
