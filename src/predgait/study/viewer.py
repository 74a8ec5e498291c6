"""The 3D viewer of result folders: each folder's ``scenario.toml`` names its model
(:func:`predgait.study.prepare.viewer_model`), :func:`predgait.analysis.viewer.write_viewer` draws it."""
from __future__ import annotations

import os
from pathlib import Path
from typing import Sequence

from ..errors import DataError

__all__ = ["view_results", "VIEWER_FILE"]

#: The viewer page ``simulate`` writes into each result folder.
VIEWER_FILE = "viewer.html"


def _model_of(folder: Path):
    from ..scenario import load_scenario
    from .prepare import viewer_model

    scen = folder / "scenario.toml"
    if not (folder / "trajectories.nc").is_file():
        raise DataError(folder, "not a result folder (no trajectories.nc)", field="trajectories.nc")
    if not scen.is_file():
        raise DataError(folder, "has no scenario.toml naming its model", field="scenario.toml")
    return viewer_model(load_scenario(scen))


def view_results(folders: Sequence[str | os.PathLike], out: str | os.PathLike,
                 labels: Sequence[str] | None = None, max_triangles: int = 2500) -> Path:
    """Write one viewer page ``out`` that plays the results in ``folders`` side by side."""
    from dataclasses import replace

    from ..analysis.viewer import write_viewer

    paths = [Path(f) for f in folders]
    models = [_model_of(p) for p in paths]
    names = list(labels) if labels else [p.name for p in paths]
    models = [replace(m, label=n) for m, n in zip(models, names)]
    return write_viewer(paths, models, out, max_triangles=max_triangles,
                        title="predgait: " + " | ".join(names))
