"""The predictcpgait child: its model description, bounds, guesses and impairment inputs from its data.

The model is the packaged description ``predgait/models/cp_child.toml`` built by
:func:`~predgait.problem.systems.build_system` (docs/model-description.md). Its bounds, data
guesses and TD-tracking reference are declared in ``predgait/models/problems/cp_child.toml``
over the subject's files (:class:`~predgait.data.subject.SubjectFiles`, the repository's own
layout) and computed by the general functions of :mod:`predgait.problem.bounds` and
:mod:`predgait.problem.guesses`; its spasticity gains are read from the estimation outputs.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..data.names import MUSCLE_NAMES
from ..data.subject import SubjectFiles
from ..errors import ConfigError
from ..physics.contact import ContactParameters
from ..physics.muscle import MuscleParameters
from ..tomlfile import read_toml
from .bounds import joint_bounds as declared_bounds
from .gait import GaitProblem, SpasticitySpec, TrackingSpec, build_gait_problem, spasticity_of
from .guesses import kinematic_guess, kinematics_reference, solution_kinematics_guess, trajectory_on_mesh
from .model_description import PACKAGED, ContactSection, ModelDescription, packaged_description
from .pieces import JointBounds
from .settings import ProblemSettings
from .system import GaitSystem
from .systems import build_system, muscle_parameters_of


def mt_parameters(files: SubjectFiles, variant: str) -> MuscleParameters:
    """MT parameters: 'generic', 'personalized' or a path to an MTParameters .mat file."""
    desc = packaged_description("cp_child").with_updates(muscles={"parameters": str(variant)})
    return muscle_parameters_of(desc, None, files.root)


def cp_child_description(mt_variant: str = "personalized", contact: ContactParameters | None = None,
                         min_separation_calcn: float = 0.09, min_separation_tibia: float = 0.11,
                         muscle_edits=None) -> ModelDescription:
    """The child's packaged description (``predgait/models/cp_child.toml``) with a scenario's
    choices: MT parameters ``mt_variant`` ('personalized', 'generic' or a .mat path), the contact
    parameters, the minimum separations (m) and the muscle edits."""
    desc = packaged_description("cp_child")
    given = {("calcn_r", "calcn_l"): min_separation_calcn, ("tibia_r", "tibia_l"): min_separation_tibia}
    seps = [s.model_copy(update={"min_distance": given.get((s.point_a, s.point_b), s.min_distance)})
            for s in desc.separations]
    update = {"muscles": {"parameters": str(mt_variant), "edits": dict(muscle_edits or {})}, "separations": seps}
    if contact is not None:
        update["contact"] = {k: getattr(contact, k) for k in ContactSection.model_fields
                             if k not in ("spheres", "points") and hasattr(contact, k)}
    return desc.with_updates(**update)


def cp_child_system(files: SubjectFiles, mt_variant: str = "personalized",
                    contact: ContactParameters | None = None, min_separation_calcn: float = 0.09,
                    min_separation_tibia: float = 0.11, muscle_edits=None) -> GaitSystem:
    """The child's :class:`GaitSystem`: reference skeleton, 8 contact spheres, 86 muscles
    with the reference polynomials, passive torques, trunk actuators (docs/formulation.md, "Model");
    calcaneus and tibia origins kept ``min_separation_*`` (m) apart in the transverse plane.
    ``muscle_edits``: parameter factors per muscle (:meth:`MuscleParameters.edited`)."""
    desc = cp_child_description(mt_variant, contact, min_separation_calcn, min_separation_tibia, muscle_edits)
    system = build_system(desc, files.root, name=f"cp_child_{mt_variant}")
    if tuple(system.muscles) != MUSCLE_NAMES:
        raise ConfigError("muscle_parameters", "MTParameters must hold the 86 muscles, left then right")
    return system


#: The child's problem data, declared: bounds (the keys of a scenario's ``[problem.bounds]``), data
#: guesses and the TD-tracking reference (paths relative to the subject's folder)
PROBLEM_FILE = PACKAGED / "problems" / "cp_child.toml"


def problem_data() -> dict:
    """The table of :data:`PROBLEM_FILE`, its guesses and tracking reference checked (ConfigError
    naming the file and field)."""
    data = read_toml(PROBLEM_FILE, "problem data")
    g = data.get("guesses", {})
    for key in ("samples", "zero"):
        if key not in g:
            raise ConfigError(f"guesses.{key}", "missing", PROBLEM_FILE)
    for name, src in g.items():
        if isinstance(src, dict):
            unknown = set(src) - {"file", "cutoff_hz", "in_degrees", "start_time", "end_time"}
            missing = {"file", "cutoff_hz"} - set(src)
            if unknown or missing:
                raise ConfigError(f"guesses.{name}", f"unknown keys {sorted(unknown)}" if unknown else
                                  f"missing {sorted(missing)}", PROBLEM_FILE)
    t = data.get("tracking", {})
    if not isinstance(g.get(t.get("guess")), dict) or not t.get("coordinates"):
        raise ConfigError("tracking", "needs the guess whose q it tracks and its coordinates", PROBLEM_FILE)
    return data


def _guess_source(which: str) -> tuple[dict, dict]:
    g = problem_data()["guesses"]
    if which not in g or not isinstance(g[which], dict):
        raise ConfigError("guesses", f"no data guess {which!r} of the child (have: "
                                     f"{sorted(k for k, v in g.items() if isinstance(v, dict))})", PROBLEM_FILE)
    return g[which], g


def mesh_kinematics(files: SubjectFiles, system: GaitSystem, which: str, N: int):
    """'td' or 'cp' kinematics preprocessed as the reference (docs/formulation.md, "Bounds" and
    "Initial guesses"), on N samples, as :data:`PROBLEM_FILE` declares them."""
    src, g = _guess_source(which)
    return trajectory_on_mesh(system, {**src, "file": files.subject_dir / src["file"]}, N, int(g["samples"]),
                              tuple(g["zero"]), f"guesses.{which}")


def joint_bounds(files: SubjectFiles, system: GaitSystem, N: int) -> JointBounds:
    """Bounds (docs/formulation.md, "Bounds") in the system's coordinate order, as
    :data:`PROBLEM_FILE` declares them over the subject's files (on the reference's 150-sample
    grid whatever the mesh ``N``)."""
    return declared_bounds(problem_data()["bounds"], system, files.subject_dir)


def data_guess(files: SubjectFiles, system: GaitSystem, which: str, N: int) -> dict[str, np.ndarray]:
    """Data-informed guess: 'cp' (the child's mean IK) or 'td' (the TD tracking result), as
    :data:`PROBLEM_FILE` declares them (:func:`~predgait.problem.guesses.kinematic_guess`)."""
    g = problem_data()["guesses"]
    return kinematic_guess(system, mesh_kinematics(files, system, which, N), N, tuple(g["zero"]))


def solution_guess(system: GaitSystem, kinematics_mot, N: int) -> dict[str, np.ndarray]:
    """The seed's warm start from an earlier solution (:func:`~predgait.problem.guesses.solution_kinematics_guess`),
    the trunk at zero as :data:`PROBLEM_FILE` declares."""
    return solution_kinematics_guess(system, kinematics_mot, N, tuple(problem_data()["guesses"]["zero"]))


def tracking_reference(files: SubjectFiles, system: GaitSystem, N: int) -> TrackingSpec:
    """The TD-tracking reference (docs/formulation.md, "Cost"): q (rad, m) of the guess
    :data:`PROBLEM_FILE` names (the TD result at 20 Hz), on N samples, of the coordinates it lists."""
    t = problem_data()["tracking"]
    src, g = _guess_source(t["guess"])
    try:
        return kinematics_reference(system, {**src, "file": files.subject_dir / src["file"]}, N, t["coordinates"],
                                    int(g["samples"]), tuple(g["zero"]), f"guesses.{t['guess']}")
    except ConfigError as e:
        raise ConfigError("tracking.coordinates", str(e).split(f"field '{e.field}': ", 1)[-1], PROBLEM_FILE) from None


def spasticity_spec(files: SubjectFiles, system: GaitSystem, gains_file=None) -> SpasticitySpec:
    """Gains and gait thresholds (minimum over the trials) of the estimation outputs, applied to
    both legs (docs/formulation.md, "Impairments"), in the order [left muscles, right muscles];
    ``gains_file``: a ``gains.json`` of ``predgait estimate spasticity`` instead of the stored gains."""
    return spasticity_of(system, files.spasticity_dir if gains_file is None else gains_file)


@dataclass
class CpChildProblem:
    problem: GaitProblem
    files: SubjectFiles


def cp_child_problem(files: SubjectFiles, settings: ProblemSettings, mt_variant: str = "personalized",
                     contact: ContactParameters | None = None, muscle_edits=None,
                     spasticity_gains=None) -> GaitProblem:
    """The full-cycle problem (docs/formulation.md) for the child with the given settings (and muscle
    parameter edits, see :func:`cp_child_system`; ``spasticity_gains``: a gains.json file)."""
    system = cp_child_system(files, mt_variant, contact, settings.min_separation_calcn,
                             settings.min_separation_tibia, muscle_edits)
    N = settings.mesh_intervals
    bounds = joint_bounds(files, system, N)
    spas = spasticity_spec(files, system, spasticity_gains) if settings.spasticity else None
    track = tracking_reference(files, system, N) if settings.track_td else None
    gp = build_gait_problem(system, settings, bounds, spasticity=spas, tracking=track)
    gp.extras["files"] = files
    return gp
