"""Where a run writes: inside its output folder, whatever its configuration says.

Input paths of a configuration (the model, the data, earlier results) may point anywhere; what a
run *writes* stays inside ``--out``:

* ``predgait simulate --out DIR`` writes into its staging folder ``DIR.partial`` (moved into place
  as ``DIR``): the result files, ``figures/``, ``solver_states/<guess>.npz`` (checkpoints and
  final states) and the files IPOPT writes (``solver.extra.output_file``, relative to the result
  folder; :func:`predgait.scenario_checks.result_file` refuses absolute paths and ``..``);
* ``predgait study --out OUT`` writes ``OUT/runs/<run>`` (and ``<run>.partial``) for each run
  name, and the study's own files.

:func:`inside` resolves a target (symbolic links included) and raises ConfigError naming the
file and field that gave it when it lands outside its folder.
"""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from ..analysis.folders import staging_folder
from ..errors import ConfigError
from ..solve.options import FILE_OPTIONS
from ..solve.state import STATE_DIR

__all__ = ["inside", "check_staging", "run_targets", "check_run_folders"]

#: folders a run writes in its staging folder
RUN_FOLDERS = ("figures", STATE_DIR)


def inside(root, relative, field: str, file=None, what: str = "the output folder") -> Path:
    """``root / relative`` resolved; ConfigError naming ``field`` (and ``file``) when it lies
    outside ``root`` (resolved): an absolute path, ``..`` or a symbolic link pointing elsewhere."""
    base = Path(root).resolve()
    target = (base / relative).resolve()
    if target != base and base not in target.parents:
        raise ConfigError(field, f"{str(relative)!r} would be written at {target}, outside {what} {base}", file)
    return target


def check_staging(out) -> Path:
    """The staging folder of ``out`` (``out.partial``); ConfigError naming --out when it is a
    symbolic link, which would take the run's writing elsewhere."""
    stage = staging_folder(Path(out).resolve())
    if stage.is_symlink():
        raise ConfigError("--out", f"{stage} is a symbolic link (to {stage.resolve()}): the run works in that "
                                   "folder, beside --out; remove the link")
    return stage


def run_targets(scenario, stage):
    """``scenario`` as the run into ``stage`` solves it: each IPOPT file option
    (:data:`~predgait.solve.options.FILE_OPTIONS`) made the path inside ``stage``, its folder
    created. ConfigError naming the scenario file and field when a target, or one of the
    run's folders (:data:`RUN_FOLDERS`), resolves outside ``stage`` (a symbolic link)."""
    file = getattr(scenario, "file", None)
    for name in RUN_FOLDERS:
        inside(stage, name, "--out", None, "the run's staging folder")
    extra = dict(scenario.solver.extra)
    for key in FILE_OPTIONS:
        if key in extra:
            target = inside(stage, extra[key], f"solver.extra.{key}", file, "the result folder")
            target.parent.mkdir(parents=True, exist_ok=True)
            extra[key] = str(target)
    if extra == scenario.solver.extra:
        return scenario
    return replace(scenario, solver=replace(scenario.solver, extra=extra))


def check_run_folders(study, out) -> None:
    """ConfigError naming the study file and run when a run's folder ``out/runs/<run>`` (or its
    staging folder) resolves outside the study folder ``out`` (a symbolic link)."""
    for r in study.runs:
        for name in (r.name, staging_folder(r.name).name):
            inside(Path(out), Path("runs") / name, f"run '{r.name}'", study.file, "the study folder")
