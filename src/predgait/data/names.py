"""Name lists and unit tags of the predictcpgait subject
(docs/formulation.md, "Coordinates and muscles").

Units are plain strings used throughout :mod:`predgait.data`: ``"deg"``, ``"rad"``, ``"m"``,
``"deg/s"``, ``"rad/s"``, ``"m/s"``, ``"deg/s^2"``, ``"rad/s^2"``, ``"m/s^2"``, ``"N"``, ``"N*m"``,
``"%BW"``, ``"s"`` and ``"a.u."`` (arbitrary units).
"""
from __future__ import annotations

#: The 21 generalized coordinates of the external-function model, in the order of
#: docs/formulation.md, "Coordinates and muscles" (OpenSim names).
DOF_NAMES: tuple[str, ...] = (
    "lower_torso_RX", "lower_torso_RY", "lower_torso_RZ",
    "lower_torso_TX", "lower_torso_TY", "lower_torso_TZ",
    "hip_flex_l", "hip_add_l", "hip_rot_l",
    "hip_flex_r", "hip_add_r", "hip_rot_r",
    "knee_flex_l", "knee_flex_r",
    "ankle_flex_l", "ankle_flex_r",
    "subt_angle_l", "subt_angle_r",
    "lumbar_pitch", "lumbar_roll", "lumbar_yaw",
)

#: The three translational coordinates (metres); every other DOF is a rotation (radians).
TRANSLATION_DOFS: frozenset[str] = frozenset({"lower_torso_TX", "lower_torso_TY", "lower_torso_TZ"})

#: The three trunk DOFs, absent from the TD reference (ReferenceTracking.mat holds 18 DOFs).
TRUNK_DOFS: tuple[str, ...] = ("lumbar_pitch", "lumbar_roll", "lumbar_yaw")

#: The 43-muscle list of one leg (docs/formulation.md, "Coordinates and muscles"), without side
#: suffix.
MUSCLES_43: tuple[str, ...] = (
    "glut_max1", "glut_max2", "glut_max3", "glut_med1", "glut_med2", "glut_med3",
    "glut_min1", "glut_min2", "glut_min3", "add_long", "add_brev", "add_mag1", "add_mag2",
    "add_mag3", "pectineus", "iliacus", "psoas", "quad_fem", "gemellus", "piri", "TFL",
    "gracilis", "semimem", "semiten", "bi_fem_lh", "bi_fem_sh", "sartorius", "rectus_fem",
    "vas_med", "vas_int", "vas_lat", "gas_med", "gas_lat", "soleus", "tib_post", "tib_ant",
    "ext_dig", "ext_hal", "flex_dig", "flex_hal", "per_brev", "per_long", "per_tert",
)

#: The 86 muscles: 43 left (``_l``) then 43 right (``_r``).
MUSCLE_NAMES: tuple[str, ...] = tuple(f"{m}_l" for m in MUSCLES_43) + tuple(f"{m}_r" for m in MUSCLES_43)

#: Body mass of the external-function model (docs/formulation.md, "Coordinates and muscles"), kg,
#: and the gravity used with it, m/s².
BODY_MASS_KG: float = 33.01394
GRAVITY: float = 9.81
#: Body weight used by ExperimentalData to normalize GRFs (docs/formulation.md, "Data files"), N.
BODY_WEIGHT_N: float = BODY_MASS_KG * GRAVITY


def is_translation(name: str) -> bool:
    """True for a translational coordinate (metres), by name (``lower_torso_T*`` or ``pelvis_t*``)."""
    return name in TRANSLATION_DOFS or name.lower() in {"pelvis_tx", "pelvis_ty", "pelvis_tz"}


def coordinate_units(names, rotation: str = "deg", translation: str = "m", derivative: int = 0) -> tuple[str, ...]:
    """Unit tag per coordinate name: ``rotation``/``translation`` with ``/s`` (``derivative=1``) or ``/s^2`` (2)."""
    suffix = ("", "/s", "/s^2")[derivative]
    return tuple((translation if is_translation(n) else rotation) + suffix for n in names)


def side_pair_key(name: str) -> str | None:
    """The side-free key of a leg name (``hip_flex_l`` → ``hip_flex``), None if it has no ``_l``/``_r`` suffix."""
    if name.endswith("_l") or name.endswith("_r"):
        return name[:-2]
    return None
