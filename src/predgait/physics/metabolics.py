"""Smooth Bhargava et al. 2004 metabolic energy model (docs/formulation.md, "Model").

All rates are in W per muscle (n-vectors, casadi columns or numpy arrays); masses in kg,
forces in N, fiber velocity in m/s (positive = lengthening), l̃M dimensionless.

``variant="spec"`` is predictcpgait's ``getMetabolicEnergySmooth2004all.m`` exactly.
``variant="opensim"`` reproduces OpenSim 4.6's ``Bhargava2004SmoothedMuscleMetabolics`` with
``use_smoothing=true, smoothing_type="tanh", use_force_dependent_shortening_prop_constant=true,
include_negative_mechanical_work=false`` (piecewise-linear maintenance length dependence, heat
floor smoothed in W rather than W/kg, and ``fiber_velocity + 1e-16`` in the velocity switches).
See ``docs/physics-vs-opensim.md``.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Literal, Sequence

import numpy as np

from .activation import xp

__all__ = ["SLOW_TWITCH_FRACTION", "SPECIFIC_TENSION_MPA", "base_muscle_name", "slow_twitch_fractions",
           "specific_tensions", "MetabolicRates", "bhargava2004_smooth", "total_metabolic_rate",
           "BASAL_COEFFICIENT"]

BASAL_COEFFICIENT = 1.2  #: basal metabolic rate (W/kg of body mass), exponent 1 (docs/formulation.md, "Model constants")

_GROUPS = {
    0.55: ["glut_med1", "glut_med2", "glut_med3", "glut_min1", "glut_min2", "glut_min3",
           "glut_max1", "glut_max2", "glut_max3"],
    0.4925: ["semimem"], 0.425: ["semiten"], 0.5425: ["bi_fem_lh"], 0.529: ["bi_fem_sh"],
    0.50: ["sartorius", "TFL", "pectineus", "gracilis", "iliacus", "psoas", "quad_fem", "gemellus", "piri",
           "add_long", "add_brev"],
    0.552: ["add_mag1", "add_mag2", "add_mag3"], 0.3865: ["rectus_fem"], 0.503: ["vas_med"],
    0.543: ["vas_int"], 0.455: ["vas_lat"], 0.566: ["gas_med"], 0.507: ["gas_lat"], 0.803: ["soleus"],
    0.60: ["tib_post", "flex_dig", "flex_hal", "per_brev", "per_long"], 0.70: ["tib_ant"],
    0.75: ["per_tert", "ext_dig", "ext_hal"],
}
#: Slow-twitch fiber fraction by muscle base name (Uchida 2016 via ``getSlowTwitchRatios.m``).
SLOW_TWITCH_FRACTION: dict[str, float] = {m: f for f, ms in _GROUPS.items() for m in ms}

#: Specific tension σ (MPa) by muscle base name (``getSpecificTensions.m``).
SPECIFIC_TENSION_MPA: dict[str, float] = {
    "glut_med1": 0.74455, "glut_med2": 0.75395, "glut_med3": 0.75057, "glut_min1": 0.75, "glut_min2": 0.75,
    "glut_min3": 0.75116, "semimem": 0.62524, "semiten": 0.62121, "bi_fem_lh": 0.62222, "bi_fem_sh": 1.00500,
    "sartorius": 0.74286, "add_mag1": 0.55217, "add_mag2": 0.55323, "add_mag3": 0.54831, "TFL": 0.75161,
    "pectineus": 0.76000, "gracilis": 0.73636, "glut_max1": 0.75395, "glut_max2": 0.74455,
    "glut_max3": 0.74595, "iliacus": 1.2477, "psoas": 1.5041, "quad_fem": 0.74706, "gemellus": 0.74545,
    "piri": 0.75254, "rectus_fem": 0.74936, "vas_med": 0.49961, "vas_int": 0.55263, "vas_lat": 0.50027,
    "gas_med": 0.69865, "gas_lat": 0.69694, "soleus": 0.62703, "tib_post": 0.62520, "flex_dig": 0.5,
    "flex_hal": 0.50313, "tib_ant": 0.75417, "per_brev": 0.62143, "per_long": 0.62450, "per_tert": 1.0,
    "ext_dig": 0.75294, "ext_hal": 0.73636, "add_long": 0.74643, "add_brev": 0.75263,
}

_SIDE = re.compile(r"_(l|r)$")


def base_muscle_name(name: str) -> str:
    """``"soleus_r"`` -> ``"soleus"`` (strips one trailing ``_l``/``_r``)."""
    return _SIDE.sub("", name)


def _lookup(table: dict[str, float], names: Sequence[str], what: str) -> np.ndarray:
    missing = [n for n in names if base_muscle_name(n) not in table]
    if missing:
        raise KeyError(f"no {what} for muscles {missing} (known base names: {sorted(table)})")
    return np.array([table[base_muscle_name(n)] for n in names], dtype=float)


def slow_twitch_fractions(names: Sequence[str]) -> np.ndarray:
    """Slow-twitch fractions (–) for muscle names (side suffix ignored); KeyError if unknown."""
    return _lookup(SLOW_TWITCH_FRACTION, names, "slow-twitch fraction")


def specific_tensions(names: Sequence[str]) -> np.ndarray:
    """Specific tensions (MPa) for muscle names (side suffix ignored); KeyError if unknown."""
    return _lookup(SPECIFIC_TENSION_MPA, names, "specific tension")


@dataclass
class MetabolicRates:
    """Per-muscle rates (W): ``activation`` Ȧ, ``maintenance`` Ṁ, ``shortening`` Ṡ (after the
    non-negative-power correction), ``work`` Ẇ, ``heat`` (after the 1 W/kg floor) and
    ``total`` = heat + work."""

    activation: object
    maintenance: object
    shortening: object
    work: object
    heat: object
    total: object


def _opensim_length_dependence(m, l):
    """OpenSim's piecewise-linear fiber-length dependence through (0, .5), (.5, .5), (1, 1),
    (1.5, 0), (10, 0): ``min(max(l, 0.5), max(3 - 2l, 0))`` (non-smooth at 0.5, 1 and 1.5)."""
    return m.fmin(m.fmax(l, 0.5), m.fmax(3.0 - 2.0 * l, 0.0))


def bhargava2004_smooth(u, a, lM_tilde, vM, Fce, Fpass, f_L, fmax, muscle_mass, slow_twitch_fraction,
                        b: float = 10.0, variant: Literal["spec", "opensim"] = "spec") -> MetabolicRates:
    """Smooth Bhargava 2004 metabolic rates (docs/formulation.md, "Model").

    ``u`` excitation (the reference passes the activation here), ``a`` activation, ``lM_tilde``
    normalized fiber length, ``vM`` fiber velocity (m/s), ``Fce`` contractile force (N; the
    reference's includes the fiber damping term), ``Fpass`` passive elastic fiber force (N), ``f_L``
    active force-length multiplier, ``fmax`` (N), ``muscle_mass`` (kg), ``slow_twitch_fraction``
    (–); ``b`` is the tanh smoothing constant. Parameters may be numpy vectors; they are
    shaped like the inputs.
    """
    if variant not in ("spec", "opensim"):
        raise ValueError(f"bhargava2004_smooth: variant must be 'spec' or 'opensim', got {variant!r}")
    m = xp(u, a, lM_tilde, vM, Fce, Fpass, f_L)
    if m is np:
        nd = max(np.ndim(x) for x in (u, a, lM_tilde, vM, Fce, Fpass, f_L))
        shp = lambda p: np.asarray(p, float).reshape((-1,) + (1,) * max(nd - 1, 0)) if np.ndim(p) else p  # noqa: E731
    else:
        import casadi as ca
        shp = lambda p: ca.DM(np.asarray(p, float).reshape(-1, 1)) if np.ndim(p) else p  # noqa: E731
    fmax, mm, fst = shp(fmax), shp(muscle_mass), shp(slow_twitch_fraction)
    v = vM + 1e-16 if variant == "opensim" else vM
    st = fst * m.sin(np.pi / 2 * u)
    ft = (1 - fst) * (1 - m.cos(np.pi / 2 * u))
    Adot = mm * (40 * st + 133 * ft)
    length_dep = _opensim_length_dependence(m, lM_tilde) if variant == "opensim" else lM_tilde
    Mdot = mm * length_dep * (74 * st + 111 * ft)
    Fiso = a * f_L * fmax
    Ftot = Fce + Fpass
    alpha_s = 0.16 * Fiso + 0.18 * Ftot
    H = 0.5 + 0.5 * m.tanh(b * v)
    alpha = alpha_s + (0.157 * Ftot - alpha_s) * H
    Sdot = -alpha * v
    Wdot = -Fce * vM * (1 - H)
    E0 = Adot + Mdot + Sdot + Wdot
    Sdot = Sdot - E0 * (0.5 + 0.5 * m.tanh(-b * E0))
    heat = Adot + Mdot + Sdot
    if variant == "opensim":
        heat = heat + (mm - heat) * (0.5 + 0.5 * m.tanh(b * (mm - heat)))
    else:
        q = heat / mm
        q = q + (1 - q) * (0.5 + 0.5 * m.tanh(b * (1 - q)))
        heat = q * mm
    return MetabolicRates(activation=Adot, maintenance=Mdot, shortening=Sdot, work=Wdot, heat=heat,
                          total=heat + Wdot)


def total_metabolic_rate(edot_muscles, body_mass: float, basal_coefficient: float = BASAL_COEFFICIENT,
                         basal_exponent: float = 1.0):
    """Whole-body rate (W): ``basal_coefficient*body_mass**basal_exponent + sum(edot_muscles)``.

    ``edot_muscles``: per-muscle rates (W) along the first axis (casadi: rows); ``body_mass`` kg.
    """
    m = xp(edot_muscles)
    s = m.sum1(edot_muscles) if m is not np else np.sum(edot_muscles, axis=0)
    return basal_coefficient * body_mass ** basal_exponent + s
