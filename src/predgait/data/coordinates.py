"""Coordinate trajectories from any file that holds them: OpenSim's .sto/.mot, or the
predictcpgait repository's ``ReferenceTracking.mat`` (docs/formulation.md, "Data files")."""
from __future__ import annotations

from .motion import Motion, read_motion
from .predictcpgait import load_reference_tracking

__all__ = ["read_coordinates"]


def read_coordinates(path, in_degrees: bool | None = None):
    """The coordinate trajectories of ``path`` as a :class:`~predgait.data.motion.Motion`: an
    OpenSim .sto/.mot (plain coordinate names; ``in_degrees`` where its header does not say), or
    a predictcpgait ``ReferenceTracking.mat`` (rad, m; docs/formulation.md, "Data files")."""
    if str(path).lower().endswith(".mat"):
        rt = load_reference_tracking(path)
        return Motion(rt.time, rt.joint_names, rt.q, in_degrees=False, source=str(path))
    return read_motion(path, in_degrees=in_degrees).with_coordinate_labels()
