"""What the results folder needs to know about a model, passed as data (no model-kind switches).

:class:`ReportSpec` gathers everything that differs between models in
:func:`predgait.analysis.report.write_results`: the experimental reference (or None), the
bodies carrying the contact spheres (ExternalLoads), the calcaneus points (stride length, step
width, centre-of-pressure fallback), the knee coordinates (stance knee flexion), the joint and
muscle panels of the figures, EMG channels, which coordinates are translations, and whether the
solution is a symmetric half cycle to unfold into a full cycle.

Builders:

* :func:`system_report` — any :class:`~predgait.problem.system.GaitSystem` with contact spheres
  (e.g. gait10dof18musc, the predictcpgait child): panels from its side-suffixed coordinate and
  muscle names, foot points computed from the skeleton, the scenario's measured cycle (if any) as
  the experimental data;
* :func:`with_lab` — a spec drawn against a subject's processed gait-lab data (mean ± SD bands,
  EMG channels, reference synergies).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Mapping

import numpy as np

from ..problem.symmetry import side_of

__all__ = ["ReportSpec", "system_report", "with_lab", "lab_experimental", "contact_feet", "side_stems", "point_function"]

SIDES = ("r", "l")


@dataclass(frozen=True)
class ReportSpec:
    """Model-specific data of a results folder.

    Attributes:
        experimental: side ('r'/'l') → ExperimentalData (mean ± SD bands, knee RMSE) or None.
        contact_bodies: side → body the ground reaction loads are applied to (ExternalLoads).
        heel_points: side → trajectory quantity holding the calcaneus position (m, ground), used
            for stride length, step width and the centre-of-pressure fallback.
        knee: side → knee coordinate name (None: no stance knee metrics).
        knee_flexion_sign: +1 when the knee coordinate is positive in flexion, −1 when negative.
        joints: figure panels (coordinate stem, title); the coordinate is ``f"{stem}_{side}"``.
        muscles: activation panels (muscle stems, ``f"{stem}_{side}"``).
        emg: muscle stem → EMG channel stem of ``experimental`` (side letter prefixed), or {}.
        translations: coordinates in m (the rest rad); None: decided by name.
        half_cycle: the solution is a symmetric half cycle (left/right swap at the end): it is
            unfolded into a full cycle for the .mot files, figures and gait metrics.
        antisymmetric: labels that change sign between the halves (3-D models).
        points: callable ``q (n_coordinates,) → {quantity name: (3,) m}`` computing the
            ``heel_points`` a problem does not output (None: the problem outputs them).
        synergies: reference muscle synergies (:class:`~predgait.data.neuro.Synergies`) the
            predicted activations' synergies are compared with, or None.
        synergy_count: synergies per leg extracted for that comparison when the problem has
            none of its own.
        mass_kg: the body mass (kg) the measured gait is normalized with (None: the child's).
        forward_coordinate: the coordinate of forward progression (m) in ``experimental``
            (None: the child's).
        stride_end_offset: the stride is measured to mesh point N − offset, as the problem
            measures its distance (docs/formulation.md, "Gait measures"; the reference's 1).
    """

    experimental: Mapping | None
    contact_bodies: Mapping[str, str]
    heel_points: Mapping[str, str]
    knee: Mapping[str, str] | None
    knee_flexion_sign: float = 1.0
    joints: tuple[tuple[str, str], ...] = ()
    muscles: tuple[str, ...] = ()
    emg: Mapping[str, str] = field(default_factory=dict)
    translations: tuple[str, ...] | None = None
    half_cycle: bool = False
    synergies: object | None = None
    synergy_count: int = 4
    antisymmetric: tuple[str, ...] = ()
    points: Callable | None = None
    mass_kg: float | None = None
    forward_coordinate: str | None = None
    stride_end_offset: int = 0


#: The child's joint panels: (coordinate stem, title).
CP_JOINTS = (("hip_flex", "hip flexion"), ("hip_add", "hip adduction"), ("hip_rot", "hip rotation"),
             ("knee_flex", "knee flexion"), ("ankle_flex", "ankle dorsiflexion"), ("subt_angle", "subtalar"))
#: The child's muscles with an EMG channel: muscle stem → channel stem (side letter prefixed: R/L).
CP_EMG = {"rectus_fem": "REF", "vas_lat": "VAL", "bi_fem_lh": "BIF", "semiten": "MEH",
          "tib_ant": "TIA", "gas_med": "GAS", "soleus": "SOL", "glut_med2": "GLU"}


def side_stems(names) -> tuple[str, ...]:
    """Stems of the names present on both sides (``hip_flexion_r`` + ``hip_flexion_l`` → ``hip_flexion``),
    in first-appearance order."""
    names = tuple(names)
    out: list[str] = []
    for n in names:
        if side_of(n) and n[:-2] not in out and f"{n[:-2]}_r" in names and f"{n[:-2]}_l" in names:
            out.append(n[:-2])
    return tuple(out)


def point_function(skeleton, points: Mapping[str, tuple[str, tuple]]) -> Callable:
    """``q → {name: (3,) m}`` for body points ``name → (body, point in the body frame, m)`` of a
    :class:`~predgait.physics.skeleton.Skeleton` (``q`` in its coordinate order, rad | m)."""
    import casadi as ca

    names = list(points)
    fn = ca.Function("report_points", [skeleton.q],
                     [skeleton.point_position(b, p) for b, p in (points[n] for n in names)])

    def evaluate(q) -> dict:
        r = fn(np.asarray(q, dtype=float))
        r = r if isinstance(r, (list, tuple)) else [r]
        return {n: np.asarray(v, dtype=float).reshape(3) for n, v in zip(names, r)}

    return evaluate


def contact_feet(system) -> dict[str, str]:
    """Side ('r'/'l') → the first body of that side bearing contact spheres (``system.extras["spheres"]``)."""
    bodies: dict[str, str] = {}
    for sph in (getattr(system, "extras", {}) or {}).get("spheres", ()):
        side = side_of(sph.body)
        if side in SIDES:
            bodies.setdefault(side, sph.body)
    if set(bodies) != set(SIDES):
        raise ValueError(f"need contact spheres on a right and a left body, got {bodies}")
    return bodies


def system_report(gp, experimental=None) -> ReportSpec:
    """Report data derived from a GaitProblem's system (``experimental``: side → the measured
    cycle, e.g. :func:`~predgait.data.measured_cycle.measured_cycles`, or None): contact bodies from its contact spheres
    (``system.extras["spheres"]``, one body per side), their origins as heel points (computed
    from the skeleton), the knee from the coordinate stem containing ``knee`` (flexion sign: the
    direction of the larger range of motion), panels for every left/right coordinate and muscle
    pair, translations from the model's motion types, half cycle when the problem is symmetric."""
    s = gp.system
    ex = getattr(s, "extras", {}) or {}
    bodies = contact_feet(s)
    heel = {side: f"point_{b}" for side, b in bodies.items()}
    skel = ex.get("skeleton")
    points = None if skel is None else point_function(skel, {heel[side]: (bodies[side], (0.0, 0.0, 0.0))
                                                             for side in SIDES})
    stems = side_stems(s.coordinates)
    knee_stem = next((st for st in stems if "knee" in st), None)
    model = ex.get("model")
    sign, trans = 1.0, None
    if model is not None:
        trans = tuple(c for c in s.coordinates if model.coordinates[c].motion_type == "translational")
        if knee_stem:
            lo, up = model.coordinates[f"{knee_stem}_r"].range
            sign = -1.0 if abs(lo) > abs(up) else 1.0
    spec = gp.extras.get("predictive_spec")
    mass = None if skel is None or not hasattr(skel, "total_mass") else float(skel.total_mass())
    return ReportSpec(experimental=experimental, contact_bodies=bodies, heel_points=heel,
                      knee=None if knee_stem is None else {side: f"{knee_stem}_{side}" for side in SIDES},
                      knee_flexion_sign=sign, joints=tuple((st, st.replace("_", " ")) for st in stems),
                      muscles=side_stems(s.muscles), translations=trans,
                      half_cycle=bool(gp.extras.get("symmetric", False)),
                      antisymmetric=tuple(getattr(spec, "antisymmetric", ())), points=points,
                      mass_kg=mass, forward_coordinate=getattr(s, "forward_coordinate", None),
                      stride_end_offset=int(getattr(spec, "speed_end_offset", 0) or 0))


def lab_experimental(lab: Mapping) -> dict:
    """Side ('r'/'l') → the ExperimentalData of an ``[analysis.lab]`` table (absolute ``right``/``left`` files)."""
    from ..data.predictcpgait import load_experimental_data

    return {"r": load_experimental_data(lab["right"]), "l": load_experimental_data(lab["left"])}


def _check_lab_names(spec: ReportSpec, experimental: Mapping, emg: Mapping, joints: Mapping, file) -> None:
    """Every ``emg`` muscle stem a left/right muscle pair of the model, its channel in both sides'
    EMG, every ``joints`` stem a left/right coordinate pair (ConfigError naming ``file`` and field)."""
    from ..errors import ConfigError

    muscles, stems = set(spec.muscles), {st for st, _ in spec.joints}
    for m, ch in emg.items():
        if muscles and m not in muscles:
            raise ConfigError(f"analysis.lab.emg.{m}", f"no muscles {m}_r and {m}_l in the model", file)
        for side, e in experimental.items():
            if f"{side.upper()}{ch}" not in e.EMG.colheaders:
                raise ConfigError(f"analysis.lab.emg.{m}", f"no EMG channel {side.upper()}{ch!s} in the "
                                  f"lab's {side} data (have: {', '.join(e.EMG.colheaders)})", file)
    for st in joints:
        if stems and st not in stems:
            raise ConfigError(f"analysis.lab.joints.{st}", f"no coordinates {st}_r and {st}_l in the model", file)


def with_lab(spec: ReportSpec, lab: Mapping, file=None) -> ReportSpec:
    """``spec`` drawn and measured against a subject's processed gait-lab data ``lab`` (an
    ``[analysis.lab]`` table with absolute files: ``right``/``left`` ExperimentalData .mat, optional
    ``synergies``, ``emg`` muscle stem → channel stem, ``joints`` coordinate stem → title): its
    mean ± SD bands, EMG panels of the ``emg`` muscles and reference synergies. A muscle, channel or
    coordinate the model or the lab's data lack is a ConfigError naming ``file`` and the field."""
    from dataclasses import replace

    from ..data.neuro import load_synergies

    emg = dict(lab.get("emg") or {})
    joints = dict(lab.get("joints") or {})
    experimental = lab_experimental(lab)
    _check_lab_names(spec, experimental, emg, joints, file)
    return replace(spec, experimental=experimental, emg=emg, muscles=tuple(emg) or spec.muscles,
                   joints=tuple(joints.items()) or spec.joints,
                   synergies=load_synergies(lab["synergies"]) if lab.get("synergies") else None)
