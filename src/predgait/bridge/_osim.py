"""Shared OpenSim helpers of the bridge handlers (server side only: imports opensim).

- :func:`load_model`: read an .osim, optionally unlock all coordinates and switch muscles off,
  ``initSystem()``.
- :class:`CoordinateMap`: where each coordinate (CoordinateSet order) sits in the SimTK state
  vectors Q and U. SimTK orders Q/U by mobilized body (tree order), which in general is not
  the CoordinateSet order (e.g. gait10dof18musc: hip_flexion_l's body precedes knee_angle_r's).
  The map is found by writing distinct values into Q (and U) and reading every coordinate's
  ``getValue``/``getSpeedValue`` back, so it needs no assumption about mobilizer layout.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np
import opensim as osim


def load_model(path: str, *, unlock: bool = False, muscles: bool = True):
    """``(model, state)`` after ``initSystem()``.

    ``unlock``: set ``default_locked`` false on every coordinate first. ``muscles=False``: set
    ``appliesForce`` false on every muscle (they then add no force to dynamics).
    """
    if path is None:
        raise ValueError("this bridge method needs a model (call(..., model=path))")
    model = osim.Model(str(path))
    if unlock:
        cs = model.updCoordinateSet()
        for i in range(cs.getSize()):
            cs.get(i).setDefaultLocked(False)
    if not muscles:
        ms = model.updMuscles()
        for i in range(ms.getSize()):
            ms.get(i).set_appliesForce(False)
    state = model.initSystem()
    return model, state


class CoordinateMap:
    """Coordinate (CoordinateSet order) ↔ SimTK Q/U index map of an initialized model."""

    def __init__(self, model, state):
        cs = model.getCoordinateSet()
        self.model = model
        self.coords = [cs.get(i) for i in range(cs.getSize())]
        self.names = [c.getName() for c in self.coords]
        self.nq, self.nu = state.getNQ(), state.getNU()
        self.q_index = self._probe(state, "Q")
        self.u_index = self._probe(state, "U")

    def _probe(self, state, which: str) -> np.ndarray:
        n = self.nq if which == "Q" else self.nu
        saved = (state.getQ() if which == "Q" else state.getU()).to_numpy().copy()
        probe = 1e-3 * (np.arange(n) + 1.0)
        vec = osim.Vector.createFromMat(probe)
        state.setQ(vec) if which == "Q" else state.setU(vec)
        out = np.empty(len(self.coords), dtype=int)
        for i, c in enumerate(self.coords):
            v = c.getValue(state) if which == "Q" else c.getSpeedValue(state)
            k = int(round(v / 1e-3)) - 1
            if not (0 <= k < n and abs(probe[k] - v) < 1e-9):
                raise RuntimeError(f"cannot locate coordinate '{c.getName()}' in state {which} "
                                   f"(read {v}); quaternion mobilizers are not supported")
            out[i] = k
        back = osim.Vector.createFromMat(saved)
        state.setQ(back) if which == "Q" else state.setU(back)
        return out

    def order(self, coordinates: Sequence[str], *, complete: bool) -> np.ndarray:
        """CoordinateSet indices of ``coordinates``; ``complete``: they must be all of them."""
        coordinates = [str(c) for c in coordinates]
        idx = {n: i for i, n in enumerate(self.names)}
        unknown = [c for c in coordinates if c not in idx]
        if unknown:
            raise ValueError(f"coordinates not in the model: {unknown}; model has {self.names}")
        if len(set(coordinates)) != len(coordinates):
            raise ValueError(f"duplicate coordinate names in {coordinates}")
        if complete:
            missing = [n for n in self.names if n not in set(coordinates)]
            if missing:
                raise ValueError(f"values needed for all model coordinates; missing {missing}")
        return np.array([idx[c] for c in coordinates], dtype=int)

    def to_q(self, values_cs: np.ndarray) -> np.ndarray:
        """Q vector from values in CoordinateSet order."""
        q = np.zeros(self.nq)
        q[self.q_index] = values_cs
        return q

    def to_u(self, values_cs: np.ndarray) -> np.ndarray:
        """U (or U-dot) vector from values in CoordinateSet order."""
        u = np.zeros(self.nu)
        u[self.u_index] = values_cs
        return u


def as_batch(a, name: str, ncols: int | None = None) -> np.ndarray:
    """``a`` as a float S×n array (1-D input becomes one sample); checks the column count."""
    a = np.asarray(a, dtype=float)
    if a.ndim == 1:
        a = a[None, :]
    if a.ndim != 2:
        raise ValueError(f"'{name}' must be S×n, got shape {a.shape}")
    if ncols is not None and a.shape[1] != ncols:
        raise ValueError(f"'{name}' has {a.shape[1]} columns, expected {ncols}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"'{name}' holds NaN or inf")
    return a


def vec(a) -> "osim.Vector":
    """numpy 1-D array → SimTK Vector."""
    return osim.Vector.createFromMat(np.ascontiguousarray(a, dtype=float))


MOTION_TYPES = {1: "rotational", 2: "translational", 3: "coupled"}
