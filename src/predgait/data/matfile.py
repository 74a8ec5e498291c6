"""Robust access to MATLAB ``.mat`` structs loaded with ``squeeze_me=True, struct_as_record=False``.

Squeezing turns 1-element structs into ``mat_struct`` objects, struct arrays and cell arrays into
object ndarrays, 1×n numeric arrays into (n,) and 1×1 into Python scalars; these helpers undo
the ambiguity and raise :class:`~predgait.errors.DataError` naming the file and the field path.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import scipy.io as sio

from ..errors import DataError

_STRUCT = sio.matlab.mat_struct


def load_mat(path: str | os.PathLike, variable: str | None = None):
    """Load a ``.mat`` file; with ``variable``, return that top-level variable only."""
    p = Path(path)
    if not p.is_file():
        raise DataError(p, "file not found", field="path")
    try:
        d = sio.loadmat(str(p), squeeze_me=True, struct_as_record=False,
                        variable_names=None if variable is None else [variable])
    except Exception as exc:  # scipy raises several types for corrupt files
        raise DataError(p, f"cannot read MATLAB file: {exc}", field=variable) from None
    if variable is None:
        return {k: v for k, v in d.items() if not k.startswith("__")}
    if variable not in d:
        raise DataError(p, f"variable '{variable}' not in file", field=variable)
    return d[variable]


def _unwrap(obj):
    """A 1-element object array (1×1 struct array or cell) → its element."""
    while isinstance(obj, np.ndarray) and obj.dtype == object and obj.size == 1:
        obj = obj.reshape(-1)[0]
    return obj


def get(obj, dotted: str, file, root: str = ""):
    """Follow ``a.b.c`` through nested structs; ``a(1)`` style indices are not needed (unwrapped)."""
    cur = obj
    walked = root
    for part in dotted.split("."):
        cur = _unwrap(cur)
        walked = f"{walked}.{part}" if walked else part
        if not isinstance(cur, _STRUCT) or part not in cur._fieldnames:
            raise DataError(file, "missing struct field", field=walked)
        cur = getattr(cur, part)
    return _unwrap(cur)


def fields(obj) -> tuple[str, ...]:
    obj = _unwrap(obj)
    return tuple(obj._fieldnames) if isinstance(obj, _STRUCT) else ()


def as_array(value, file, field: str, ndim: int | None = None, shape: tuple | None = None,
             allow_nan: bool = False) -> np.ndarray:
    """A float ndarray, promoted to ``ndim`` dims (leading singleton dims kept at the end for 2-D→1)."""
    value = _unwrap(value)
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise DataError(file, f"not numeric ({type(value).__name__})", field=field) from None
    if ndim is not None:
        while a.ndim < ndim:
            a = a[..., np.newaxis]
        if a.ndim != ndim:
            raise DataError(file, f"expected {ndim}-D array, got shape {a.shape}", field=field)
    if shape is not None:
        want = tuple(s if s is not None else a.shape[i] for i, s in enumerate(shape))
        if a.shape != want:
            raise DataError(file, f"expected shape {want}, got {a.shape}", field=field)
    if not allow_nan and np.isnan(a).any():
        idx = tuple(int(i) for i in np.argwhere(np.isnan(a))[0])
        raise DataError(file, f"NaN at index {idx}", field=field)
    return a


def as_str_tuple(value, file, field: str) -> tuple[str, ...]:
    """A cell array of strings (or one string) → tuple of str."""
    value = _unwrap(value)
    if isinstance(value, str):
        return (value,)
    if isinstance(value, np.ndarray) and value.dtype.kind in "OUS":
        out = []
        for v in value.reshape(-1):
            v = _unwrap(v)
            if not isinstance(v, str):
                raise DataError(file, f"non-string entry {v!r}", field=field)
            out.append(v)
        return tuple(out)
    raise DataError(file, f"expected a cell array of strings, got {type(value).__name__}", field=field)


def as_list(value) -> list:
    """A cell/struct array (possibly squeezed to one element) → Python list of its elements."""
    if isinstance(value, np.ndarray) and value.dtype == object:
        return list(value.reshape(-1))
    return [value]
