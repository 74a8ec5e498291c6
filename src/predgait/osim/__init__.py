"""predgait.osim: read OpenSim .osim model files into typed data, without importing opensim.

Public API: :func:`read_osim` (optionally merging extra set files as Moco's examples do), the
dataclasses of :mod:`.model`, the functions of
:mod:`.functions`, and :func:`summarize` / :func:`format_summary`. The joint transform
convention is documented in :mod:`predgait.osim.model`.
"""
from .model import (Body, ContactForce, ContactGeometry, Coordinate, CoordinateCoupler, CoordinateForce,
                    FrameOffset, FunctionPath, Joint, Marker, Model, Muscle, PathPoint, TransformAxis)
from .reader import read_osim
from .summary import format_summary, summarize

__all__ = ["read_osim", "summarize", "format_summary", "Model", "Body", "Joint", "TransformAxis",
           "FrameOffset", "Coordinate", "CoordinateCoupler", "PathPoint", "Muscle",
           "ContactGeometry", "ContactForce", "Marker", "FunctionPath", "CoordinateForce"]
