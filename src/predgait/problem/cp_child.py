"""The predictcpgait child: system, bounds, guesses and impairment inputs from its data.

Everything is read from the subject's files (:class:`~predgait.data.subject.SubjectFiles`),
in the repository's own layout; nothing is typed in but the reference's model choices of
spec §2.7 (contact spheres, separations) and §1.14 (which muscles are spastic).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..data.names import DOF_NAMES, MUSCLE_NAMES, TRUNK_DOFS
from ..data.motion import read_motion
from ..data.predictcpgait import load_gait_bounds, load_mt_parameters, motion_kinematics, reference_kinematics
from ..data.subject import SubjectFiles
from ..errors import ConfigError, DataError
from ..osim.edit import reference_skeleton_model
from ..osim.reader import read_osim
from ..physics.contact import ContactParameters
from ..physics.muscle import MuscleParameters
from ..physics.passive import passive_torques
from ..physics.polynomials import load_reference_polynomials
from ..physics.skeleton import Skeleton
from .gait import GaitProblem, SpasticitySpec, TrackingSpec, build_gait_problem
from .musculoskeletal import ContactSphere, GeometryBlock, polynomial_muscle_model, skeleton_with_contact
from .pieces import JointBounds
from .settings import ProblemSettings
from .system import GaitSystem, Separation

SIDES = ("l", "r")
LEG_DOFS = ("hip_flex", "hip_add", "hip_rot", "knee_flex", "ankle_flex", "subt_angle")
PELVIS_DOFS = tuple(n for n in DOF_NAMES if n.startswith("lower_torso"))
FORWARD = "lower_torso_TX"
TRUNK_TORQUE = 150.0  # N·m, optimal torque of the trunk actuators (§2.3)
#: Data trajectories are preprocessed on the reference's 150-sample grid (§1.10), then
#: resampled to the mesh when it differs, so bounds do not depend on the mesh size.
REFERENCE_SAMPLES = 150

#: Sphere centres on the right calcaneus (m, calcn frame; spec §2.7); the left mirrors z.
CALCN_SPHERES_R = ((-0.023098, -0.021859, -0.0029017), (0.16997, -0.021859, -0.0038755),
                   (0.10809, -0.021859, 0.055221), (0.0912, -0.021859, 0.051336))


def contact_spheres(params: ContactParameters, foot: str = "foot_{s}") -> list[ContactSphere]:
    """The 8 calcaneus spheres of the reference (4 per foot, left mirrored in z)."""
    out = []
    for s in SIDES:
        for i, (x, y, z) in enumerate(CALCN_SPHERES_R):
            out.append(ContactSphere(f"s{i + 1}_{s}", foot.format(s=s), (x, y, z if s == "r" else -z), s, params))
    return out


def mt_parameters(files: SubjectFiles, variant: str) -> MuscleParameters:
    """MT parameters: 'generic', 'personalized' or a path to an MTParameters .mat file."""
    path = Path(variant) if variant not in ("generic", "personalized") else files.mt_parameters(variant)
    t = load_mt_parameters(path)
    return MuscleParameters(t.names, t.FMo, t.lMo, t.lTs, t.alpha0, t.vmax)


def cp_child_system(files: SubjectFiles, mt_variant: str = "personalized",
                    contact: ContactParameters | None = None, min_separation_calcn: float = 0.09,
                    min_separation_tibia: float = 0.11, muscle_edits=None) -> GaitSystem:
    """The child's :class:`GaitSystem`: reference skeleton (§2.7), 8 contact spheres, 86 muscles
    with the reference polynomials (§2.5), passive torques (§2.4), trunk actuators (§2.3);
    calcaneus and tibia origins kept ``min_separation_*`` (m) apart in the transverse plane.
    ``muscle_edits``: parameter factors per muscle (:meth:`MuscleParameters.edited`)."""
    model = reference_skeleton_model(read_osim(files.model))
    skel = Skeleton(model)
    coords = skel.coordinate_names
    if set(coords) != set(DOF_NAMES):
        raise ConfigError("model", f"reference skeleton has coordinates {coords}, expected the 21 of spec §1.2")
    points = {f"calcn_{s}": (f"foot_{s}", (0.0, 0.0, 0.0)) for s in SIDES}
    points.update({f"tibia_{s}": (f"tibia_{s}", (0.0, 0.0, 0.0)) for s in SIDES})
    sk = skeleton_with_contact(skel, contact_spheres(contact or ContactParameters()), points)

    params = mt_parameters(files, mt_variant).edited(muscle_edits)
    if tuple(params.names) != MUSCLE_NAMES:
        raise ConfigError("muscle_parameters", "MTParameters must hold the 86 muscles, left then right")
    blocks, legs = [], {}
    for s in SIDES:
        poly = load_reference_polynomials(s, files.root)
        idx = tuple(params.names.index(m) for m in poly.muscle_names)
        legs[s] = idx
        blocks.append(GeometryBlock(poly, idx, tuple(coords.index(c) for c in poly.coordinates)))
    muscles = polynomial_muscle_model(params, blocks, len(coords))
    passive_coords = tuple(f"{d}_{s}" for d in LEG_DOFS for s in SIDES) + TRUNK_DOFS
    pidx = [coords.index(c) for c in passive_coords]

    def passive(q, qd):
        return passive_torques(q[pidx], qd[pidx], passive_coords)

    return GaitSystem(
        name=f"cp_child_{mt_variant}", coordinates=coords, muscles=tuple(params.names),
        mass=skel.total_mass(), skeleton=sk, muscle_model=muscles, passive_torques=passive,
        passive_coordinates=passive_coords, residual_coordinates=PELVIS_DOFS,
        muscle_coordinates=tuple(f"{d}_{s}" for d in LEG_DOFS for s in SIDES),
        torque_actuators={c: TRUNK_TORQUE for c in TRUNK_DOFS}, forward_coordinate=FORWARD, legs=legs,
        separations=(Separation("calcn_r", "calcn_l", min_separation_calcn),
                     Separation("tibia_r", "tibia_l", min_separation_tibia)))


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
    """'td' or 'cp' kinematics preprocessed as the reference (§1.10/§1.11), on N samples."""
    return _on_mesh(reference_kinematics(which, files, REFERENCE_SAMPLES), N)


def joint_bounds(files: SubjectFiles, system: GaitSystem, N: int) -> JointBounds:
    """§1.10 bounds in the system's coordinate order (computed on the 150-sample grid)."""
    gb = load_gait_bounds(files, n_points=REFERENCE_SAMPLES)
    idx = [gb.names.index(c) for c in system.coordinates]
    return JointBounds(q=(gb.q_lower[idx], gb.q_upper[idx]), qd=(gb.qdot_lower[idx], gb.qdot_upper[idx]),
                       qdd=(gb.qddot_lower[idx], gb.qddot_upper[idx]))


def kinematic_guess(system: GaitSystem, kin, N: int) -> dict[str, np.ndarray]:
    """q, q̇, q̈ guesses (coordinates × N+1) from a preprocessed trajectory of N samples; trunk
    zero; mesh point N repeats sample N−1 (§1.11)."""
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
    """The TD reference (20 Hz, N samples), all coordinates but pelvis height (§1.15)."""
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
    """The full-cycle problem of spec §1 for the child with the given settings (and muscle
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
