"""Symmetric half gait cycle: left/right pairs swap between the start and the end.

A half cycle of a left/right symmetric gait ends where the other leg starts:
``x_end[mirror(label)] = ±x_start[label]`` for every state entry, with the pairs named by
their side suffixes (``hip_flexion_r`` ↔ ``hip_flexion_l``, ``soleus_r`` ↔ ``soleus_l``).
Entries without a side suffix map to themselves (``pelvis_tilt``, ``lumbar_extension``);
``antisymmetric`` entries change sign (for a 3-D model: ``pelvis_list``, ``pelvis_rotation``,
``pelvis_tz``, lumbar bending and rotation); ``exclude`` entries are left free (the forward
translation, which advances by the stride).

Nothing here is specific to one model: :func:`mirror_name` works on any naming that uses side
suffixes, and :class:`SymmetricPeriodicity` on any set of state blocks. Plain periodicity
(:attr:`~predgait.problem.ocp.Var.periodic`) must be off for the blocks it covers; wrap the
pieces that declare it with :class:`WithoutPeriodicity`.
"""
from __future__ import annotations

from dataclasses import replace
from typing import Sequence

import casadi as ca
import numpy as np

from .ocp import STATE, Constraint, Piece, Var

SIDE_SUFFIXES = ("_l", "_r")


def mirror_name(name: str, suffixes: tuple[str, str] = SIDE_SUFFIXES) -> str:
    """The contralateral name: swaps a trailing ``suffixes[0]`` ↔ ``suffixes[1]``; other names map
    to themselves. A side marker inside a label (``hip_flexion_r|syn1``) is found before ``|``."""
    head, sep, tail = name.partition("|")
    a, b = suffixes
    if head.endswith(a):
        head = head[: -len(a)] + b
    elif head.endswith(b):
        head = head[: -len(b)] + a
    return head + sep + tail


def side_of(name: str, suffixes: tuple[str, str] = SIDE_SUFFIXES) -> str | None:
    """``'l'``/``'r'`` (the suffix without its underscore) or None for a midline name."""
    head = name.partition("|")[0]
    for s in suffixes:
        if head.endswith(s):
            return s.lstrip("_")
    return None


def mirror_pairs(labels: Sequence[str], exclude: Sequence[str] = (),
                 suffixes: tuple[str, str] = SIDE_SUFFIXES) -> list[tuple[str, str]]:
    """``(label, mirror(label))`` for every label not excluded; raises if a mirror is missing."""
    labels = tuple(labels)
    missing = [lab for lab in labels if lab not in exclude and mirror_name(lab, suffixes) not in labels]
    if missing:
        raise ValueError(f"no contralateral partner for {missing}")
    return [(lab, mirror_name(lab, suffixes)) for lab in labels if lab not in exclude]


class WithoutPeriodicity(Piece):
    """``piece`` with the plain periodicity of its variable blocks switched off; everything else
    is delegated unchanged (the symmetric constraints replace it)."""

    def __init__(self, piece: Piece):
        self.inner = piece
        self.name = piece.name

    def variables(self):
        return [replace(v, periodic=()) for v in self.inner.variables()]

    def provide(self, ctx):
        return self.inner.provide(ctx)

    def dynamics(self, ctx):
        return self.inner.dynamics(ctx)

    def path(self, ctx):
        return self.inner.path(ctx)

    def cost(self, ctx):
        return self.inner.cost(ctx)

    def boundary(self, bctx):
        return self.inner.boundary(bctx)

    def __getattr__(self, item):  # outputs(), distance(), ... of the wrapped piece
        if item == "inner":
            raise AttributeError(item)
        return getattr(self.inner, item)


class SymmetricPeriodicity(Piece):
    """``x_N[mirror(l)] = s_l · x_0[l]`` for the labels of the given state blocks, scaled by the
    block scales (dimensionless residuals); ``s_l = −1`` for ``antisymmetric`` labels, else 1.

    ``exclude`` maps block name → labels left free (e.g. ``{"q": ("pelvis_tx",)}``).
    Each unordered pair is constrained once per direction (x_N[l] from x_0[mirror l] and
    x_N[mirror l] from x_0[l]), so a self-mapped label gives one row.
    """

    name = "symmetric_periodicity"

    def __init__(self, blocks: Sequence[Var], exclude: dict[str, Sequence[str]] | None = None,
                 antisymmetric: Sequence[str] = (), suffixes: tuple[str, str] = SIDE_SUFFIXES):
        self.blocks = [b for b in blocks if b.kind == STATE]
        self.exclude = {k: tuple(v) for k, v in (exclude or {}).items()}
        self.antisymmetric = set(antisymmetric)
        self.suffixes = suffixes
        self.pairs = {b.name: mirror_pairs(b.labels, self.exclude.get(b.name, ()), suffixes) for b in self.blocks}

    def boundary(self, bctx):
        out = []
        for b in self.blocks:
            pairs = self.pairs[b.name]
            if not pairs:
                continue
            X = bctx.mesh(b.name)
            n = X.shape[1]
            i_src = [b.labels.index(a) for a, _ in pairs]
            i_dst = [b.labels.index(m) for _, m in pairs]
            sign = ca.DM([-1.0 if a in self.antisymmetric else 1.0 for a, _ in pairs])
            scale = ca.DM(np.asarray(b.scale)[i_dst])
            res = (X[i_dst, n - 1] - sign * X[i_src, 0]) / scale
            out.append(Constraint(f"symmetry.{b.name}", res))
        return out
