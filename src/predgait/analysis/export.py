"""OpenSim files of a predicted cycle: kinematics ``.mot``, GRF ``.mot`` and ExternalLoads ``.xml``.

Both ``.mot`` files hold the full cycle (N rows, t = 0 … (N−1)h, s) re-ordered to start at
right heel strike (docs/formulation.md, "Gait measures"), with the forward translation made
continuous and zero at heel strike; the centre of pressure and foot positions get the same forward shift so kinematics and
loads stay consistent. The ExternalLoads apply the forces to the bodies carrying the contact
spheres (default: the child model's calcaneus bodies ``foot_r``/``foot_l``), forces and points
expressed in ground.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..data.grf import write_external_loads, write_grf_motion
from ..data.motion import write_kinematics
from .metrics import CycleReconstruction
from .trajectory import GaitTrajectory

__all__ = ["centre_of_pressure", "write_kinematics_mot", "write_grf_files", "FOOT_BODIES", "MIN_COP_FORCE_N"]

#: Bodies of the child model that carry the contact spheres (the calcaneus), per side.
FOOT_BODIES = {"r": "foot_r", "l": "foot_l"}
#: Below this vertical force (N) the centre of pressure is not computed from M/F.
MIN_COP_FORCE_N = 1.0


def centre_of_pressure(grf, grm, fallback=None, plane_height: float = 0.0,
                       min_force: float = MIN_COP_FORCE_N) -> tuple[np.ndarray, np.ndarray]:
    """Centre of pressure on the ground plane y = ``plane_height`` and the free torque.

    For a force F applied at p = (p_x, h, p_z) with free torque T, the moment about the ground
    origin is M = p × F + T; with T along y only, M_z = p_x·F_y − h·F_x and
    M_x = h·F_z − p_z·F_y, so p_x = (M_z + h·F_x)/F_y and p_z = (h·F_z − M_x)/F_y.

    Where |F_y| < ``min_force`` (swing) p is the ``fallback`` point (e.g. the calcaneus origin)
    projected on the plane, or the origin when none is given. The returned torque
    T = M − p × F is exact in all cases, so (F, p, T) is equivalent to (F, M) about the origin.

    Args:
        grf: (N, 3) force, N, ground frame (y up). grm: (N, 3) moment about the ground origin, N·m.
        fallback: (N, 3) m or None. plane_height: m. min_force: N.
    Returns:
        cop (N, 3) m and free torque (N, 3) N·m, ground frame.
    """
    F = np.asarray(grf, dtype=float)
    Mo = np.asarray(grm, dtype=float)
    if F.ndim != 2 or F.shape[1] != 3 or Mo.shape != F.shape:
        raise ValueError(f"grf {F.shape} and grm {Mo.shape} must both be (N, 3)")
    h = float(plane_height)
    fy = F[:, 1]
    ok = np.abs(fy) >= min_force
    safe = np.where(ok, fy, 1.0)
    p = np.zeros_like(F)
    p[:, 1] = h
    if fallback is not None:
        fb = np.asarray(fallback, dtype=float)
        if fb.shape != F.shape:
            raise ValueError(f"fallback must be {F.shape}, got {fb.shape}")
        p[:, 0], p[:, 2] = fb[:, 0], fb[:, 2]
    p[:, 0] = np.where(ok, (Mo[:, 2] + h * F[:, 0]) / safe, p[:, 0])
    p[:, 2] = np.where(ok, (h * F[:, 2] - Mo[:, 0]) / safe, p[:, 2])
    torque = Mo - np.cross(p, F)
    return p, torque


def _check_cycle(traj: GaitTrajectory, cycle: CycleReconstruction | None) -> CycleReconstruction:
    cycle = traj.cycle("r") if cycle is None else cycle
    if cycle.n != traj.n:
        raise ValueError(f"cycle has {cycle.n} samples, the trajectory {traj.n}")
    return cycle


def write_kinematics_mot(path: str | os.PathLike, traj: GaitTrajectory,
                         cycle: CycleReconstruction | None = None, translations=None,
                         time_origin_s: float = 0.0) -> Path:
    """Kinematics ``.mot`` (rotations deg, translations m; the model's coordinate names), from
    right heel strike unless another ``cycle`` is given; time ``time_origin_s`` + 0 … (N−1)h, s
    (a tracked window keeps the data's time). ``translations``: the coordinates in m (default: by name)."""
    cycle = _check_cycle(traj, cycle)
    q = cycle.rotate(traj["q"])
    i = traj.coordinates.index(traj.forward_coordinate)
    q[:, i] = cycle.rotate_forward(traj["q"][:, i])
    return write_kinematics(path, traj.time + time_origin_s, q, traj.coordinates, translations=translations)


def grf_tables(traj: GaitTrajectory, cycle: CycleReconstruction | None = None, heel_points=None):
    """Rotated forces (N), centres of pressure (m) and free torques (N·m), side → (N, 3).
    ``heel_points``: side → quantity of the calcaneus position used as the swing-phase centre of
    pressure (default ``point_calcn_<side>``; skipped when absent)."""
    cycle = _check_cycle(traj, cycle)
    heel_points = heel_points or {s: f"point_calcn_{s}" for s in ("r", "l")}
    forces, points, torques = {}, {}, {}
    for s in ("r", "l"):
        fb = traj[heel_points[s]] if heel_points.get(s) in traj else None
        cop, tq = centre_of_pressure(traj[f"grf_{s}"], traj[f"grm_{s}"], fb)
        forces[s] = cycle.rotate(traj[f"grf_{s}"])
        points[s] = cycle.rotate_forward(cop)
        torques[s] = cycle.rotate(tq)
    return forces, points, torques


def write_grf_files(mot_path: str | os.PathLike, xml_path: str | os.PathLike, traj: GaitTrajectory,
                    cycle: CycleReconstruction | None = None,
                    bodies: dict[str, str] | None = None, heel_points=None,
                    time_origin_s: float = 0.0) -> tuple[Path, Path]:
    """GRF ``.mot`` (forces N, centre of pressure m, free torque N·m; ground frame; time from
    ``time_origin_s``, s) and the ExternalLoads ``.xml`` that applies them to ``bodies`` (side → body; default
    :data:`FOOT_BODIES`). ``heel_points``: see :func:`grf_tables`. Both atomic. Returns (mot path, xml path)."""
    forces, points, torques = grf_tables(traj, cycle, heel_points)
    mot = write_grf_motion(mot_path, traj.time + time_origin_s, forces, points, torques)
    xml = write_external_loads(xml_path, Path(mot_path).resolve(), bodies or FOOT_BODIES)
    return mot, xml
