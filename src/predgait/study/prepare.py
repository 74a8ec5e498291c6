"""Preparation of a run: problem, transcription, guesses and report data.

:func:`prepare` turns a validated scenario into a :class:`PreparedRun`, the only model-specific
step of ``predgait simulate``; solving (:mod:`predgait.study.solving`), selecting the best guess
and writing the results folder (:func:`predgait.study.simulate.run_scenario`) are the same for
every model. A guess (:class:`~predgait.scenario.GuessSpec`) is built from the scenario's data,
from an earlier result (:func:`previous_guess`, :func:`earlier_guess`) or from a saved solver state
(:func:`resume_file`). :func:`viewer_model` is what the 3D viewer draws of a scenario's model.
"""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from ..errors import ConfigError, DataError
from ..problem.nlp import TranscribedNLP
from ..problem.ocp import PARAMETER, STATE
from ..problem.transcribed import COLLOCATION, interp_rows, resample_mesh
from ..scenario import TRAJECTORIES_FILE, GuessSpec
from ..solve.state import STATE_DIR, load_state, state_file

__all__ = ["PreparedRun", "prepare", "viewer_model", "earlier_guess", "previous_guess", "resume_file"]

KINEMATICS_FILE = "kinematics.mot"   # a result folder's kinematics from right heel strike (analysis.report)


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


def previous_guess(folder, nlp: TranscribedNLP) -> tuple[dict[str, np.ndarray], float]:
    """Guess from an earlier result's ``trajectories.nc`` (an earlier solution as in
    docs/formulation.md, "Initial guesses", but every variable, not only the kinematics): each NLP state and control block the file holds, resampled in
    normalized time t/tf to this mesh, static parameters (synergy weights) when their sizes match,
    and the final time tf (s).

    Blocks the file lacks keep their default guesses; a block whose labels the file does not all
    hold raises DataError (the result is of another model).
    """
    import json

    from ..analysis.trajectory import read_netcdf

    path = Path(folder) / TRAJECTORIES_FILE
    if not path.is_file():
        raise DataError(path, "previous result has no trajectories file")
    try:
        traj = read_netcdf(path)
    except (OSError, ValueError, KeyError) as e:
        raise DataError(path, f"cannot read the previous result: {e}") from None
    N = nlp.layout.N
    params = json.loads(traj.attrs.get("parameters", "{}")) if isinstance(traj.attrs.get("parameters"), str) else {}
    out: dict[str, np.ndarray] = {}
    col: dict[str, np.ndarray] = {}
    for name, var in nlp.layout.blocks.items():
        if var.kind == PARAMETER:
            vals = np.asarray(params.get(name, []), dtype=float).reshape(-1)
            if vals.size == var.size:
                out[name] = vals
            continue
        if name not in traj.quantities:
            continue
        qn = traj.quantities[name]
        labels = traj.labels.get(qn.dim, ())
        missing = [lab for lab in var.labels if lab not in labels]
        if missing:
            raise DataError(path, f"lacks labels {missing[:5]} of the problem", field=name)
        cols = [labels.index(lab) for lab in var.labels]
        vals = np.asarray(qn.values, dtype=float).reshape(traj.n, -1)[:, cols]
        if var.kind == STATE and qn.end is not None:
            vals = np.vstack([vals, np.asarray(qn.end, dtype=float).reshape(-1)[cols]])
            out[name] = resample_mesh(vals, traj.n, N, with_end=True)
            if name not in nlp.layout.chains:   # collocation points: linear between the samples
                t_to = nlp.collocation_times(N)
                col[name] = interp_rows(t_to, np.arange(traj.n + 1) / traj.n, vals.T)
        else:
            out[name] = resample_mesh(vals, traj.n, N, with_end=False)
            if var.kind == STATE:
                out[name] = np.hstack([out[name], out[name][:, -1:]])
    if not any(n in out for n, v in nlp.layout.blocks.items() if v.kind != PARAMETER):
        raise DataError(path, f"holds none of the problem's variables {list(nlp.layout.blocks)}")
    if col:
        out[COLLOCATION] = col
    return out, float(traj.tf)


def resume_file(spec: GuessSpec) -> Path:
    """The solver-state file a ``{resume = folder, guess = label}`` guess continues: that
    guess's state in the folder; without ``guess``, the folder's selected guess (its
    ``summary.json``), else its only state. Raises DataError naming the folder otherwise."""
    import json

    from ..analysis.folders import staging_folder

    folder = Path(spec.path)
    if spec.guess:   # the staging folder's state first (a later, unfinished run), as continue_saved does
        staged = state_file(staging_folder(folder), spec.guess)
        return staged if staged.is_file() else state_file(folder, spec.guess)
    if not (folder / "summary.json").is_file() and staging_folder(folder).is_dir():
        folder = staging_folder(folder)   # the run into that folder did not converge: its files are there
    summary = folder / "summary.json"
    if summary.is_file():
        try:
            label = json.loads(summary.read_text(encoding="utf-8")).get("scenario", {}).get("selected_guess")
        except (OSError, ValueError) as e:
            raise DataError(summary, f"cannot read it: {e}") from None
        if label:
            return state_file(folder, label)
    found = sorted(f for f in (folder / STATE_DIR).glob("*.npz") if ".tmp." not in f.name)
    if len(found) == 1:
        return found[0]
    raise DataError(folder / STATE_DIR, f"name the guess to resume (guess = \"label\"); states found: "
                                        f"{[f.stem for f in found]}")



def earlier_guess(spec: GuessSpec, nlp: TranscribedNLP, warm_kinematics: Callable[[Path], tuple],
                  field: str = "guesses", file=None):
    """(block overrides | WarmStart, tf or None) of a guess that continues a saved solve or starts
    from an earlier result, else None (a guess the scenario builds from its data).
    ``warm_kinematics``: the model's seed warm start from an earlier result's kinematics file;
    ``field``, ``file``: the scenario's list of guesses, for a ConfigError."""
    if spec.state is not None:
        try:
            return load_state(spec.state, nlp), None
        except DataError as e:
            sys.stderr.write(f"[{spec.label}] not continuing the saved solve ({e}); starting over\n")
    if spec.kind == "previous" and spec.warm == "kinematics":
        return warm_kinematics(Path(spec.path) / KINEMATICS_FILE)
    if spec.kind == "previous":
        return previous_guess(spec.path, nlp)
    if spec.kind == "run":
        raise ConfigError(field, f"guess {{run = {spec.run!r}}} names a study run: it works only in a study", file)
    if spec.kind == "resume":
        return load_state(resume_file(spec), nlp), None
    return None


def prepare(sc) -> PreparedRun:
    """The :class:`PreparedRun` of a validated scenario. Raises DataError for missing data,
    ConfigError for names the model lacks."""
    from ..scenario_setup import setup_from_scenario, model_description
    from ..problem.nlp import check_memory, transcribe
    from ..problem.guesses import solution_kinematics_guess
    from ..problem.systems import skeleton_model
    from ..scenario_osim import check_against_model

    model = skeleton_model(model_description(sc.raw["model"], sc.data_root), sc.data_root)
    check_against_model(sc, model.independent_coordinates(), model.bodies)
    t0 = time.perf_counter()
    own = [g.kind for g in sc.guesses if g.path is None and g.kind != "run"]   # built from the scenario's data
    try:
        setup = setup_from_scenario(sc.raw, data_root=sc.data_root, guess=own[0] if own else None)
    except ConfigError as e:   # attach the scenario file to the builder's errors that name none
        field = e.field
        if field.startswith("muscle_edits"):   # the scenario's edits, applied to its model description
            field = "model.muscles.edits" + field[len("muscle_edits"):]
        elif e.file is not None:
            raise
        raise ConfigError(field, str(e).split(f"field '{e.field}': ", 1)[-1], sc.file) from None
    measured = measured_cycles_of(sc, setup.system)   # a bad measured file stops the run before it is built
    opts = sc.solver
    check_memory(setup.problem.ocp, setup.spec.mesh_intervals, setup.spec.collocation_degree)
    nlp = transcribe(setup.problem.ocp, setup.spec.mesh_intervals, degree=setup.spec.collocation_degree,
                     parallelization=opts.parallelization, n_threads=opts.n_threads, compiled=opts.compiled)
    build_s = time.perf_counter() - t0
    N, zero = setup.spec.mesh_intervals, tuple(sc.raw["guess"].get("warm_start_zero", ()))

    def warm_kinematics(mot: Path):
        if getattr(setup.spec, "symmetric", False):
            raise ConfigError("guess.kinds", "a kinematics warm start is a full stride: set problem.mode = "
                                             "'full_cycle', or use warm = 'full'", sc.file)
        return solution_kinematics_guess(setup.system, mot, N, zero), None

    guesses = []
    for g in sc.guesses:
        got = earlier_guess(g, nlp, warm_kinematics, "guess.kinds", sc.file)
        if got is None:
            built = setup.guess if g.kind == own[0] else setup.make_guess(g.kind)
            got = (built.overrides(), built.tf)
        guesses.append((g.label, *got))
    return PreparedRun(sc.name, setup.problem, nlp, guesses, opts, _report(sc, setup.problem, measured), build_s)


def _report(sc, problem, measured):
    """The ReportSpec of an OpenSim-model scenario's problem, against its ``[analysis.measured]`` cycle
    or its ``[analysis.lab]`` data."""
    from ..analysis.spec import system_report, with_lab

    spec = system_report(problem, measured)
    lab = (sc.raw.get("analysis") or {}).get("lab")
    return with_lab(spec, lab, sc.file) if lab else spec


def osim_report(sc):
    """The :class:`~predgait.analysis.spec.ReportSpec` of an OpenSim-model scenario, with its
    measured cycle (``[analysis.measured]``), from its problem without a guess or a transcription:
    what a results folder's report is rebuilt with."""
    from ..scenario_setup import problem_from_scenario

    _, system, _, problem = problem_from_scenario(sc.raw, data_root=sc.data_root)
    return _report(sc, problem, measured_cycles_of(sc, system))


def osim_measured(sc) -> dict | None:
    """:func:`measured_cycles_of` an OpenSim-model scenario, from its model's system alone (no
    problem): the measured gait a comparison draws."""
    analysis = sc.raw.get("analysis") or {}
    if analysis.get("lab"):
        from ..analysis.spec import lab_experimental

        return lab_experimental(analysis["lab"])
    if not analysis.get("measured"):
        return None
    from ..problem.systems import build_system
    from ..scenario_setup import model_description

    return measured_cycles_of(sc, build_system(model_description(sc.raw["model"], sc.data_root), sc.data_root))


def osim_subject_polynomials(sc) -> dict | None:
    """Side → the subject's muscle-path polynomials of an OpenSim-model scenario whose model reads
    its geometry from them (``[geometry] source = "subject_polynomials"``), else None: what the
    measured muscle-tendon lengths are computed with."""
    from ..physics.polynomials import load_reference_polynomials
    from ..scenario_setup import model_description

    desc = model_description(sc.raw["model"], sc.data_root)
    if desc.geometry.source != "subject_polynomials":
        return None
    return {s: load_reference_polynomials(s, sc.data_root) for s in desc.geometry.sides}


def measured_cycles_of(sc, system) -> dict | None:
    """The measured gait cycle of each leg of an OpenSim-model scenario's ``[analysis.measured]``
    (:func:`~predgait.data.measured_cycle.measured_cycles`), or None without one."""
    from ..data.measured_cycle import measured_cycles

    m = (sc.raw.get("analysis") or {}).get("measured")
    if not m:
        return None
    from ..analysis.spec import contact_feet

    model = system.extras["model"]
    rot = [c for c in system.coordinates if model.coordinates[c].motion_type == "rotational"]
    return measured_cycles(m["coordinates"], m["external_loads"], system.coordinates, rot, system.forward_coordinate,
                           m["start_time"], m["end_time"], contact_feet(system))


def viewer_model(sc):
    """The :class:`~predgait.analysis.viewer.ViewerModel` of a validated scenario: its model file
    and contact spheres."""
    from ..analysis.viewer import ViewerModel

    from ..scenario_setup import model_description
    from ..problem.systems import contact_spheres, model_file, skeleton_model

    desc = model_description(sc.raw["model"], sc.data_root)
    spheres = tuple((s.body, tuple(s.center), s.params.radius)
                    for s in contact_spheres(desc, skeleton_model(desc, sc.data_root)))
    return ViewerModel(model_file(desc, sc.data_root), spheres, sc.name)
