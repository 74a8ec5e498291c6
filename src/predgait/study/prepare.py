"""Per-kind preparation of a run: problem, transcription, guesses and report data.

:func:`prepare` turns a validated scenario into a :class:`PreparedRun`, the only model-specific
step of ``predgait simulate``; solving, selecting the best guess and writing the results folder
(:func:`predgait.study.simulate.run_scenario`) are the same for every kind.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from ..errors import ConfigError

__all__ = ["PreparedRun", "prepare", "viewer_model"]


@dataclass
class PreparedRun:
    """What the generic run needs. ``guesses``: (label, block overrides, tf s or None) per
    initial guess; ``report``: :class:`~predgait.analysis.spec.ReportSpec`; ``build_s``: problem
    building and transcription time (s)."""

    name: str
    gp: object
    nlp: object
    guesses: list[tuple[str, dict, float | None]]
    solver: object
    report: object
    build_s: float


def _cp_child(sc) -> PreparedRun:
    from ..analysis.spec import cp_child_report
    from ..data.subject import SubjectFiles
    from ..physics.contact import ContactParameters
    from ..problem.cp_child import cp_child_problem
    from ..problem.nlp import check_memory, transcribe
    from .simulate import build_guess

    files = SubjectFiles.locate(sc.data_root).check()
    t0 = time.perf_counter()
    contact = ContactParameters(friction_law=sc.model.contact_friction)
    gp = cp_child_problem(files, sc.problem, sc.model.muscle_parameters, contact, sc.model.muscle_edits,
                          sc.model.spasticity_gains)
    opts = sc.solver
    check_memory(gp.ocp, sc.problem.mesh_intervals, sc.problem.collocation_degree)
    nlp = transcribe(gp.ocp, sc.problem.mesh_intervals, degree=sc.problem.collocation_degree,
                     parallelization=opts.parallelization, n_threads=opts.n_threads, compiled=opts.compiled)
    build_s = time.perf_counter() - t0
    guesses = [(g.label, *build_guess(g, files, gp, nlp)) for g in sc.guesses]
    return PreparedRun(sc.name, gp, nlp, guesses, opts, cp_child_report(files), build_s)


def _gait2d(sc) -> PreparedRun:
    from ..analysis.spec import system_report
    from ..osim.reader import read_osim
    from ..problem.nlp import check_memory, transcribe
    from ..planar_config import gait2d_from_scenario
    from ..scenario_gait2d import check_against_model

    model = read_osim(sc.raw["model"]["file"])
    check_against_model(sc, model.independent_coordinates(), model.bodies)
    t0 = time.perf_counter()
    raw = {**sc.raw, "guess": {**sc.raw["guess"], "kind": sc.guesses[0]}}
    try:
        setup = gait2d_from_scenario(raw, data_root=sc.data_root)
    except ConfigError as e:   # attach the scenario file to the builder's errors
        raise ConfigError(e.field, str(e).split(f"field '{e.field}': ", 1)[-1], sc.file) from None
    opts = sc.solver
    check_memory(setup.problem.ocp, setup.spec.mesh_intervals, setup.spec.collocation_degree)
    nlp = transcribe(setup.problem.ocp, setup.spec.mesh_intervals, degree=setup.spec.collocation_degree,
                     parallelization=opts.parallelization, n_threads=opts.n_threads, compiled=opts.compiled)
    build_s = time.perf_counter() - t0
    guesses = []
    for kind in sc.guesses:
        g = setup.guess if kind == sc.guesses[0] else setup.make_guess(kind)
        guesses.append((kind, g.overrides(), g.tf))
    return PreparedRun(sc.name, setup.problem, nlp, guesses, opts, system_report(setup.problem), build_s)


#: model kind → preparation.
PREPARE: dict[str, Callable] = {"cp_child": _cp_child, "gait2d": _gait2d}


def prepare(scenario) -> PreparedRun:
    """The :class:`PreparedRun` of a validated scenario (``scenario.kind`` selects the builder).
    Raises DataError for missing data, ConfigError for names the model lacks."""
    try:
        fn = PREPARE[scenario.kind]
    except KeyError:
        raise ConfigError("model.kind", f"unsupported model kind {scenario.kind!r}", scenario.file) from None
    return fn(scenario)


def _cp_child_display(sc):
    from ..analysis.viewer import ViewerModel
    from ..data.subject import SubjectFiles
    from ..problem.model_description import packaged_description

    files = SubjectFiles.locate(sc.data_root)
    contact = packaged_description("cp_child").contact
    radius = contact.parameters().radius
    spheres = tuple((s.body, tuple(s.center), s.radius or radius) for s in contact.spheres)
    return ViewerModel(files.model, spheres, sc.name)


def _gait2d_display(sc):
    from ..analysis.viewer import ViewerModel

    spheres = tuple((s["body"], tuple(float(x) for x in s["center"]), float(s["radius"]))
                    for s in sc.raw["model"]["contact"]["spheres"])
    return ViewerModel(Path(sc.raw["model"]["file"]), spheres, sc.name)


#: model kind → what the 3D viewer draws of it.
DISPLAY: dict[str, Callable] = {"cp_child": _cp_child_display, "gait2d": _gait2d_display}


def viewer_model(scenario):
    """The :class:`~predgait.analysis.viewer.ViewerModel` of a validated scenario."""
    try:
        fn = DISPLAY[scenario.kind]
    except KeyError:
        raise ConfigError("model.kind", f"unsupported model kind {scenario.kind!r}", scenario.file) from None
    return fn(scenario)
