"""Full gait cycle from a symmetric half cycle, and body points a problem does not output.

A symmetric half cycle (``predgait.problem.symmetry``) ends where the contralateral leg starts:
the second half of the stride is the first half with every left/right pair swapped
(``hip_flexion_r`` ↔ ``hip_flexion_l``, ``grf_r`` ↔ ``grf_l``) and shifted forward by the
half-cycle displacement d = x(tf) − x(0) (m) of the forward coordinate. :func:`unfold_half_cycle`
builds that 2N-point cycle (duration 2·tf, s) so the heel-strike reconstruction, the .mot
files, figures and metrics work as for a full-cycle problem. Ground positions (``point_*``) get
+d along x; moments about the ground origin (``grm_*``) get + (d·e_x) × F (N·m). Lateral (z)
components are copied, not reflected: exact for planar models whose legs share the plane.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..problem.symmetry import mirror_name
from .trajectory import GaitTrajectory, Quantity

__all__ = ["add_points", "unfold_half_cycle"]


def add_points(traj: GaitTrajectory, points) -> GaitTrajectory:
    """``traj`` with the body points of ``points`` (``q → {name: (3,) m}``, see
    :func:`predgait.analysis.spec.point_function`) as (N, 3) quantities on dim ``axis``,
    with their end-point value (mesh point N) from the end state. Existing quantities are kept."""
    if points is None:
        return traj
    q = traj.quantities["q"]
    rows = [points(qk) for qk in q.values]
    end = points(q.end) if q.end is not None else None
    quantities = dict(traj.quantities)
    for name in rows[0]:
        if name in quantities:
            continue
        quantities[name] = Quantity(np.vstack([r[name] for r in rows]), "m", "axis",
                                    f"ground position of body point {name[6:]}",
                                    None if end is None else end[name])
    return replace(traj, quantities=quantities)


def _mirror_columns(labels, antisymmetric) -> tuple[np.ndarray, np.ndarray]:
    labels = tuple(labels)
    perm, sign = [], []
    for lab in labels:
        m = mirror_name(lab)
        if m not in labels:
            raise ValueError(f"label {lab!r} has no contralateral partner {m!r}")
        perm.append(labels.index(m))
        sign.append(-1.0 if lab in antisymmetric else 1.0)
    return np.array(perm, dtype=int), np.array(sign)


def _second_half(name: str, traj: GaitTrajectory, d: float, antisymmetric) -> tuple[np.ndarray, np.ndarray | None]:
    """Values (N, …) and end of quantity ``name`` over the second half of the stride."""
    src = traj.quantities[mirror_name(name)] if mirror_name(name) in traj.quantities else traj.quantities[name]
    vals = np.array(src.values, dtype=float)
    end = None if src.end is None else np.array(src.end, dtype=float)
    if src.dim == "axis":
        if name.startswith("point_"):
            vals[:, 0] += d
            if end is not None:
                end[0] += d
        elif name.startswith("grm_"):
            f = traj.quantities[mirror_name("grf_" + name[4:])].values
            vals += np.cross(np.array([d, 0.0, 0.0]), f)
        return vals, end
    if src.dim is None or vals.ndim == 1:
        return vals, end
    perm, sign = _mirror_columns(traj.labels[src.dim], antisymmetric)
    vals = vals[:, perm] * sign
    end = None if end is None else end[perm] * sign
    if src.dim == "coordinate" and name == "q":
        i = traj.coordinates.index(traj.forward_coordinate)
        vals[:, i] += d
        if end is not None:
            end[i] += d
    return vals, end


def unfold_half_cycle(traj: GaitTrajectory, antisymmetric=()) -> GaitTrajectory:
    """The full stride (2N mesh points, t = 0 … (2N−1)h, duration 2·tf s) of a symmetric half
    cycle ``traj`` (module docstring). State end values become the end of the second half.
    ``antisymmetric``: labels that change sign between the halves."""
    x = traj.forward_position()
    d = float(x[-1] - x[0])
    quantities = {}
    for name, qn in traj.quantities.items():
        second, end = _second_half(name, traj, d, tuple(antisymmetric))
        quantities[name] = Quantity(np.concatenate([np.asarray(qn.values, float), second], axis=0), qn.units,
                                    qn.dim, qn.description, end if qn.end is not None else None)
    attrs = {**traj.attrs, "unfolded_from_half_cycle": True, "half_cycle_s": float(traj.tf)}
    return replace(traj, time=np.concatenate([traj.time, traj.time + traj.tf]), tf=2.0 * traj.tf,
                   quantities=quantities, attrs=attrs)
