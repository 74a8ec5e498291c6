"""The predictcpgait child: its model description, bounds, guesses and impairment inputs from its data.

The model is the packaged description ``predgait/models/cp_child.toml`` built by
:func:`~predgait.problem.systems.build_system` (docs/model-description.md); everything else is
read from the subject's files (:class:`~predgait.data.subject.SubjectFiles`), in the
repository's own layout.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..data.names import DOF_NAMES, MUSCLE_NAMES, TRUNK_DOFS
from ..data.motion import read_motion
from ..data.predictcpgait import load_gait_bounds, motion_kinematics, reference_kinematics
from ..data.subject import SubjectFiles
from ..errors import ConfigError, DataError
from ..physics.contact import ContactParameters
from ..physics.muscle import MuscleParameters
from .gait import GaitProblem, SpasticitySpec, TrackingSpec, build_gait_problem
from .model_description import ContactSection, ModelDescription, packaged_description
from .pieces import JointBounds
from .settings import ProblemSettings
from .system import GaitSystem
from .systems import build_system, muscle_parameters_of

#: Data trajectories are preprocessed on the reference's 150-sample grid
#: (docs/formulation.md, "Bounds"), then
#: resampled to the mesh when it differs, so bounds do not depend on the mesh size.
REFERENCE_SAMPLES = 150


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


def _on_mesh(kin, N: int):
    """A preprocessed trajectory resampled (linearly, by sample index) to N samples."""
    if kin.q.shape[0] == N:
        return kin
    x0 = np.linspace(0.0, 1.0, kin.q.shape[0])
    x1 = np.linspace(0.0, 1.0, N)
    res = {a: np.column_stack([np.interp(x1, x0, getattr(kin, a)[:, j]) for j in range(len(kin.names))])
           for a in ("q", "qdot", "qddot")}
    return type(kin)(time=np.interp(x1, x0, kin.time), names=kin.names, **res)


def mesh_kinematics(files: SubjectFiles, which: str, N: int):
    """'td' or 'cp' kinematics preprocessed as the reference
    (docs/formulation.md, "Bounds" and "Initial guesses"), on N samples."""
    return _on_mesh(reference_kinematics(which, files, REFERENCE_SAMPLES), N)


def joint_bounds(files: SubjectFiles, system: GaitSystem, N: int) -> JointBounds:
    """Bounds (docs/formulation.md, "Bounds") in the system's coordinate order (computed on the
    150-sample grid)."""
    gb = load_gait_bounds(files, n_points=REFERENCE_SAMPLES)
    idx = [gb.names.index(c) for c in system.coordinates]
    return JointBounds(q=(gb.q_lower[idx], gb.q_upper[idx]), qd=(gb.qdot_lower[idx], gb.qdot_upper[idx]),
                       qdd=(gb.qddot_lower[idx], gb.qddot_upper[idx]))


def kinematic_guess(system: GaitSystem, kin, N: int) -> dict[str, np.ndarray]:
    """q, q̇, q̈ guesses (coordinates × N+1) from a preprocessed trajectory of N samples; trunk
    zero; mesh point N repeats sample N−1 (docs/formulation.md, "Initial guesses")."""
    out = {}
    for key, attr in (("q", "q"), ("qd", "qdot"), ("qdd", "qddot")):
        arr = np.zeros((len(system.coordinates), N + 1))
        data = getattr(kin, attr)
        if data.shape[0] != N:
            raise ValueError(f"guess trajectory has {data.shape[0]} samples, need {N}")
        for i, c in enumerate(system.coordinates):
            if c in TRUNK_DOFS or c not in kin.names:
                continue
            col = data[:, kin.names.index(c)]
            arr[i, :N] = col
            arr[i, N] = col[-1]
        out[key] = arr
    return out


def data_guess(files: SubjectFiles, system: GaitSystem, which: str, N: int) -> dict[str, np.ndarray]:
    """Data-informed guess: 'cp' (the child's mean IK) or 'td' (the TD tracking result)."""
    return kinematic_guess(system, mesh_kinematics(files, which, N), N)


#: Cut-off frequency (Hz) of the filter applied to an earlier solution's kinematics (seed IG = 3)
SOLUTION_CUTOFF_HZ = 6.0


def solution_guess(system: GaitSystem, kinematics_mot, N: int) -> dict[str, np.ndarray]:
    """The seed's warm start from an earlier solution (docs/formulation.md, "Initial guesses"):
    its kinematics file (from right heel strike, pelvis forward translation re-zeroed; rotations
    deg, translations m) filtered at :data:`SOLUTION_CUTOFF_HZ`, resampled to N samples and
    differentiated by splines like the CP guess; trunk zero. Every other variable keeps its
    default guess (the caller's tf too)."""
    path = Path(kinematics_mot)
    if not path.is_file():
        raise DataError(path, "earlier solution has no kinematics file")
    motion = read_motion(path, in_degrees=True)
    names = tuple(c for c in system.coordinates if c in motion.labels)
    missing = [c for c in system.coordinates if c not in motion.labels and c not in TRUNK_DOFS]
    if missing:
        raise DataError(path, f"lacks coordinates {missing[:5]} of the problem", field=missing[0])
    return kinematic_guess(system, motion_kinematics(motion, SOLUTION_CUTOFF_HZ, N, names=names), N)


def tracking_reference(files: SubjectFiles, system: GaitSystem, N: int) -> TrackingSpec:
    """The TD reference (20 Hz, N samples), all coordinates but pelvis height (docs/formulation.md, "Cost")."""
    kin = mesh_kinematics(files, "td", N)
    coords = tuple(c for c in DOF_NAMES if c != "lower_torso_TY")
    q = np.vstack([kin.q[:, kin.names.index(c)] for c in coords])
    return TrackingSpec(coordinates=coords, q=q)


def spasticity_spec(files: SubjectFiles, system: GaitSystem, gains_file=None) -> SpasticitySpec:
    """Gains and gait thresholds (minimum over the trials) of the estimation outputs, applied to
    both legs (docs/formulation.md, "Impairments"), in the order [left muscles, right muscles];
    ``gains_file``: a ``gains.json`` of ``predgait estimate spasticity`` instead of the stored gains."""
    from ..data.predictcpgait import load_spasticity_gains

    if gains_file is not None:
        from ..data.neuro import load_gains_json

        names, g_force, g_rate, theta_force = load_gains_json(gains_file).bilateral()
    else:
        names, g_force, g_rate, theta_force = load_spasticity_gains(files.spasticity_dir).bilateral()
    missing = [m for m in names if m not in system.muscles]
    if missing:
        raise ConfigError("problem.spasticity", f"spastic muscles {missing} are not in the model")
    return SpasticitySpec(tuple(names), np.asarray(g_force), np.asarray(theta_force), np.asarray(g_rate))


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
