"""De Groote et al. 2016 Hill-type muscle with normalized tendon force as state
(docs/formulation.md, "Model").

Conventions: vectors run over muscles (casadi column vectors ``n x 1``; numpy arrays of
shape ``(n,)`` or ``(n, S)`` for S samples). Lengths in m, velocities in m/s (positive =
lengthening), forces in N; a tilde (``_tilde``) marks a normalized, dimensionless quantity
(lengths by ``lopt`` or ``ltslack``, velocities by ``vmax``, forces by ``fmax``).

The curve constants are grouped in :class:`CurveConstants`; :data:`SPEC_CURVES` holds the
reference's (predictcpgait) values and :data:`OPENSIM_CURVES` those of OpenSim 4.6's
``DeGrooteFregly2016Muscle`` (see ``docs/physics-vs-opensim.md`` for the differences).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Literal, Sequence

import casadi as ca
import numpy as np

from ..errors import ConfigError
from .activation import xp

__all__ = [
    "CurveConstants", "SPEC_CURVES", "OPENSIM_CURVES", "MuscleParameters", "MuscleOptions", "HillState",
    "active_force_length", "passive_force_length", "force_velocity", "tendon_force_length",
    "tendon_length_from_force", "tendon_shift", "hill_equilibrium", "static_equilibrium", "muscle_mass",
    "MUSCLE_DENSITY",
]

MUSCLE_DENSITY = 1059.7  #: muscle density (kg/m^3) used for the muscle mass (docs/formulation.md, "Model constants")


@dataclass(frozen=True)
class CurveConstants:
    """Constants of the De Groote 2016 curves.

    ``fl``: three rows ``(b1, b2, b3, b4)`` of the active force-length Gaussians.
    ``fv``: ``(e1, e2, e3, e4)`` of the force-velocity curve.
    ``kpe, e0``: passive shape factor and strain at one normalized force; the passive curve is
    ``(exp(kpe*(l - 1)/e0) - pe_offset)/pe_denominator``.
    ``c1, c2, c3``: tendon curve ``c1*exp(kT*(lT - c2)) - c3``.
    """

    fl: tuple[tuple[float, float, float, float], ...]
    fv: tuple[float, float, float, float]
    kpe: float
    e0: float
    pe_offset: float
    pe_denominator: float
    c1: float
    c2: float
    c3: float


_PE_OFFSET = math.exp(4.0 * (0.2 - 1.0) / 0.6)  # both: the passive curve is 0 at l = 0.2

#: The reference's constants (``Faparam.mat``, ``Fvparam.mat``, ``Fpparam.mat``;
#: docs/physics-vs-opensim.md, "Muscle: DeGroote 2016 curves").
SPEC_CURVES = CurveConstants(
    fl=((0.8144834783430084, 1.0550334289705745, 0.16238457359957373, 0.06330344846546464),
        (0.43300498439264734, 0.7167754133977603, -0.029947116970695593, 0.20035684729618783),
        (0.1, 1.0, 0.5 * math.sqrt(0.5), 0.0)),
    fv=(-0.31832343689912745, -8.14915604347525, -0.3741215086478631, 0.8856440599150038),
    kpe=4.0, e0=0.6, pe_offset=_PE_OFFSET, pe_denominator=math.exp(4.0) - 1.0,
    c1=0.2, c2=0.995, c3=0.25,
)

#: OpenSim 4.6 ``DeGrooteFregly2016Muscle`` constants (header of that class).
OPENSIM_CURVES = CurveConstants(
    fl=((0.8150671134243542, 1.055033428970575, 0.162384573599574, 0.063303448465465),
        (0.433004984392647, 0.716775413397760, -0.029947116970696, 0.200356847296188),
        (0.1, 1.0, 0.353553390593274, 0.0)),
    fv=(-0.3211346127989808, -8.149, -0.374, 0.8825327733249912),
    kpe=4.0, e0=0.6, pe_offset=_PE_OFFSET, pe_denominator=math.exp(4.0) - _PE_OFFSET,
    c1=0.2, c2=1.0, c3=0.2,
)


def _err(field_name: str, msg: str):
    return ConfigError(field_name, msg)


@dataclass(frozen=True)
class MuscleOptions:
    """Modelling options of :func:`hill_equilibrium`.

    - ``tendon``: ``"compliant"`` (normalized tendon force state, default) or ``"rigid"``.
    - ``tendon_stiffness``: kT (dimensionless), 35 in the reference.
    - ``tendon_shift``: added to the normalized tendon force curve; ``None`` = PredSim's
      ``getShift(kT)`` convention (:func:`tendon_shift`), which is 0 for kT = 35.
    - ``ignore_passive_fiber_force``: F̃pe = 0.
    - ``active_force_width_scale`` (>= 1): as OpenSim's property of that name, f_L is evaluated
      at ``(l̃M - 1)/scale + 1``.
    - ``fiber_damping``: linear fiber damping d (normalized force per normalized velocity).
    - ``curves``: :data:`SPEC_CURVES` (default) or :data:`OPENSIM_CURVES`.
    """

    tendon: Literal["compliant", "rigid"] = "compliant"
    tendon_stiffness: float = 35.0
    tendon_shift: float | None = None
    ignore_passive_fiber_force: bool = False
    active_force_width_scale: float = 1.0
    fiber_damping: float = 0.01
    curves: CurveConstants = SPEC_CURVES

    def __post_init__(self):
        if self.tendon not in ("compliant", "rigid"):
            raise _err("MuscleOptions.tendon", f"must be 'compliant' or 'rigid', got {self.tendon!r}")
        if not (np.isfinite(self.tendon_stiffness) and self.tendon_stiffness > 0):
            raise _err("MuscleOptions.tendon_stiffness", f"must be finite and > 0, got {self.tendon_stiffness}")
        if not (np.isfinite(self.active_force_width_scale) and self.active_force_width_scale >= 1):
            raise _err("MuscleOptions.active_force_width_scale",
                       f"must be finite and >= 1 (as in OpenSim), got {self.active_force_width_scale}")
        if not (np.isfinite(self.fiber_damping) and self.fiber_damping >= 0):
            raise _err("MuscleOptions.fiber_damping", f"must be finite and >= 0, got {self.fiber_damping}")
        if self.tendon_shift is not None and not np.isfinite(self.tendon_shift):
            raise _err("MuscleOptions.tendon_shift", f"must be finite or None, got {self.tendon_shift}")

    @property
    def shift(self) -> float:
        """The tendon-curve shift actually used (dimensionless)."""
        if self.tendon_shift is not None:
            return float(self.tendon_shift)
        return tendon_shift(self.tendon_stiffness, self.curves)


@dataclass(frozen=True)
class MuscleParameters:
    """Musculotendon parameters of ``n`` muscles (1-D float arrays of length n).

    ``fmax`` maximal isometric force (N), ``lopt`` optimal fiber length (m), ``ltslack``
    tendon slack length (m), ``alpha0`` pennation at optimal length (rad, in [0, π/2)),
    ``vmax`` maximal contraction velocity (m/s; the reference uses 10·lopt).
    """

    names: tuple[str, ...]
    fmax: np.ndarray
    lopt: np.ndarray
    ltslack: np.ndarray
    alpha0: np.ndarray
    vmax: np.ndarray = field(default=None)  # type: ignore[assignment]

    def __post_init__(self):
        names = tuple(str(s) for s in ([self.names] if isinstance(self.names, str) else self.names))
        object.__setattr__(self, "names", names)
        n = len(names)
        if self.vmax is None:
            object.__setattr__(self, "vmax", 10.0 * np.atleast_1d(np.asarray(self.lopt, dtype=float)))
        for f in fields(self):
            if f.name == "names":
                continue
            try:
                arr = np.atleast_1d(np.asarray(getattr(self, f.name), dtype=float)).copy()
            except (TypeError, ValueError) as exc:
                raise _err(f"MuscleParameters.{f.name}", f"not numeric: {exc}") from None
            if arr.ndim != 1 or arr.size != n:
                raise _err(f"MuscleParameters.{f.name}", f"must have one value per muscle ({n}), got shape {arr.shape}")
            if not np.all(np.isfinite(arr)):
                bad = [names[i] for i in np.flatnonzero(~np.isfinite(arr))]
                raise _err(f"MuscleParameters.{f.name}", f"not finite for {bad}")
            ok = (arr >= 0) & (arr < np.pi / 2) if f.name == "alpha0" else arr > 0
            if not np.all(ok):
                bad = [names[i] for i in np.flatnonzero(~ok)]
                rule = "in [0, pi/2)" if f.name == "alpha0" else "> 0"
                raise _err(f"MuscleParameters.{f.name}", f"must be {rule}; violated for {bad}")
            arr.setflags(write=False)
            object.__setattr__(self, f.name, arr)

    #: parameters an edit may scale
    EDITABLE = ("fmax", "lopt", "ltslack", "alpha0", "vmax")

    def edited(self, edits) -> "MuscleParameters":
        """A copy with parameters scaled: ``edits`` maps a muscle name, or a stem naming both
        legs' muscles (``"gastroc"`` → ``gastroc_l``, ``gastroc_r``), to ``{parameter: factor}``
        over :data:`EDITABLE` (e.g. ``{"ltslack": 1.05}`` lengthens the tendon by 5 %, an
        in-silico treatment). Scaling ``lopt`` scales ``vmax`` too (vmax = 10·lopt,
        docs/formulation.md, "Model constants")
        unless ``vmax`` has its own factor. Raises ConfigError for an unknown muscle, parameter
        or a factor that is not a positive finite number."""
        vals = {f: np.array(getattr(self, f), dtype=float) for f in self.EDITABLE}
        for key, change in dict(edits or {}).items():
            idx = [i for i, n in enumerate(self.names) if n == key or n in (f"{key}_l", f"{key}_r")]
            if not idx:
                raise _err(f"muscle_edits.{key}", "no such muscle (a name or a stem of _l/_r names)")
            if not isinstance(change, dict) or not change:
                raise _err(f"muscle_edits.{key}", f"expected a table of parameter = factor, got {change!r}")
            for par, factor in change.items():
                if par not in self.EDITABLE:
                    raise _err(f"muscle_edits.{key}.{par}", f"not an editable parameter ({', '.join(self.EDITABLE)})")
                if isinstance(factor, bool) or not isinstance(factor, (int, float)) or not (
                        math.isfinite(factor) and factor > 0):
                    raise _err(f"muscle_edits.{key}.{par}", f"factor must be a positive number, got {factor!r}")
                vals[par][idx] *= float(factor)
                if par == "lopt" and "vmax" not in change:
                    vals["vmax"][idx] *= float(factor)
        return MuscleParameters(self.names, **vals)

    @classmethod
    def from_table(cls, names: Sequence[str], table) -> "MuscleParameters":
        """From the MTParameters layout (docs/formulation.md, "Model constants"): a 5 x n array
        (FMo, lMo, lTs, α0, vMmax)."""
        t = np.asarray(table, dtype=float)
        if t.ndim != 2 or t.shape[0] != 5:
            raise _err("MuscleParameters.table", f"expected shape (5, n), got {t.shape}")
        return cls(tuple(names), t[0], t[1], t[2], t[3], t[4])

    def __len__(self) -> int:
        return len(self.names)

    def select(self, names: Sequence[str]) -> "MuscleParameters":
        """The parameters of ``names`` (in that order)."""
        idx = [self.names.index(nm) for nm in names]
        return MuscleParameters(tuple(names), self.fmax[idx], self.lopt[idx], self.ltslack[idx],
                                self.alpha0[idx], self.vmax[idx])

    def mass(self, specific_tension_mpa) -> np.ndarray:
        """Muscle masses (kg) for specific tensions in MPa; see :func:`muscle_mass`."""
        return muscle_mass(self.fmax, self.lopt, specific_tension_mpa)


def muscle_mass(fmax, lopt, specific_tension_mpa, density: float = MUSCLE_DENSITY):
    """Muscle mass (kg) = FMo·lMo·density/(σ·1e6): FMo (N), lMo (m), σ (MPa), density (kg/m³)."""
    return fmax * lopt * density / (np.asarray(specific_tension_mpa, dtype=float) * 1e6)


def _col(p: np.ndarray, *like):
    """Parameter vector shaped to broadcast with ``like`` (casadi column or numpy (n,)/(n,S)).
    A casadi ``p`` (a symbolic parameter column, as in the muscle-parameter estimation) is
    returned as it is."""
    if isinstance(p, (ca.SX, ca.MX)):
        return p
    if xp(*like) is ca:
        return ca.DM(np.asarray(p, dtype=float).reshape(-1, 1))
    nd = max([np.ndim(x) for x in like if x is not None] + [1])
    return np.asarray(p, dtype=float).reshape((-1,) + (1,) * (nd - 1))


# ----------------------------------------------------------------------------- curves
def active_force_length(lM_tilde, width_scale: float = 1.0, curves: CurveConstants = SPEC_CURVES):
    """Active force-length multiplier f_L(l̃M) (dimensionless), sum of three Gaussian-like terms.

    ``b1*exp(-0.5*(x - b2)^2/(b3 + b4*x)^2)`` summed over the rows of ``curves.fl``, at
    ``x = (l̃M - 1)/width_scale + 1`` (OpenSim's ``active_force_width_scale``; 1 = the reference).
    """
    m = xp(lM_tilde)
    x = (lM_tilde - 1.0) / width_scale + 1.0
    return sum(b1 * m.exp(-0.5 * (x - b2) ** 2 / (b3 + b4 * x) ** 2) for b1, b2, b3, b4 in curves.fl)


def passive_force_length(lM_tilde, curves: CurveConstants = SPEC_CURVES):
    """Passive fiber force-length multiplier F̃pe(l̃M) (dimensionless); 0 at l̃M = 0.2.

    Reference: ``(exp(kpe*(l̃M - 1)/e0) - 1 - Fp1)/Fp2`` with ``Fp1 = exp(kpe*(0.2-1)/e0) - 1`` and
    ``Fp2 = exp(kpe) - 1``. OpenSim divides by ``exp(kpe) - exp(kpe*(0.2-1)/e0)`` instead.
    """
    m = xp(lM_tilde)
    return (m.exp(curves.kpe * (lM_tilde - 1.0) / curves.e0) - curves.pe_offset) / curves.pe_denominator


def force_velocity(vM_tilde, curves: CurveConstants = SPEC_CURVES):
    """Force-velocity multiplier f_V(ṽM) = e1*ln(y + sqrt(y^2 + 1)) + e4, y = e2*ṽM + e3 (dimensionless)."""
    m = xp(vM_tilde)
    e1, e2, e3, e4 = curves.fv
    y = e2 * vM_tilde + e3
    return e1 * m.log(y + m.sqrt(y ** 2 + 1.0)) + e4


def tendon_force_length(lT_tilde, kT: float = 35.0, shift: float = 0.0, curves: CurveConstants = SPEC_CURVES):
    """Normalized tendon force F̃T = c1*exp(kT*(l̃T - c2)) - c3 + shift (dimensionless)."""
    m = xp(lT_tilde)
    return curves.c1 * m.exp(kT * (lT_tilde - curves.c2)) - curves.c3 + shift


def tendon_length_from_force(FT_tilde, kT: float = 35.0, shift: float = 0.0, curves: CurveConstants = SPEC_CURVES):
    """Inverse of :func:`tendon_force_length`: l̃T = ln((F̃T + c3 - shift)/c1)/kT + c2."""
    m = xp(FT_tilde)
    return m.log((FT_tilde + curves.c3 - shift) / curves.c1) / kT + curves.c2


def tendon_shift(kT: float, curves: CurveConstants = SPEC_CURVES, kT_reference: float = 35.0) -> float:
    """PredSim's ``getShift``: the shift making F̃T(l̃T = 1) equal for kT and kT_reference (=35)."""
    return curves.c1 * (math.exp(kT_reference * (1.0 - curves.c2)) - math.exp(kT * (1.0 - curves.c2)))


# ----------------------------------------------------------------------------- equilibrium
@dataclass
class HillState:
    """Outputs of :func:`hill_equilibrium` (each an n-vector of the input's kind).

    ``residual`` (dimensionless, (F̃ce + F̃pe)·cos α − F̃T; ``None`` for a rigid tendon),
    ``lM`` (m), ``lM_tilde``, ``vM`` (m/s), ``vM_tilde``, ``cos_alpha``, ``lT_tilde``, ``vT`` (m/s),
    ``f_L``, ``f_V``, ``Fce_tilde`` (a·f_L·f_V + d·ṽM), ``Fpe_tilde``, ``FT_tilde``, ``FT`` (N,
    tendon force), ``Fce`` (N, contractile force incl. damping), ``Fpass`` (N, FMo·F̃pe),
    ``Fiso`` (N, a·f_L·FMo).
    """

    residual: object
    lM: object
    lM_tilde: object
    vM: object
    vM_tilde: object
    cos_alpha: object
    lT_tilde: object
    vT: object
    f_L: object
    f_V: object
    Fce_tilde: object
    Fpe_tilde: object
    FT_tilde: object
    FT: object
    Fce: object
    Fpass: object
    Fiso: object


def hill_equilibrium(params: MuscleParameters, a, lMT, vMT, FT_tilde=None, dFT_tilde=None,
                     options: MuscleOptions = MuscleOptions()) -> HillState:
    """Implicit Hill equilibrium of De Groote 2016 with the tendon force as state
    (docs/formulation.md, "Model").

    ``params`` may hold casadi columns for ``fmax``, ``lopt``, ``ltslack`` and ``vmax`` (any
    object with those attributes and ``alpha0``): the parameters are then unknowns of the program
    (docs/muscle-parameter-estimation.md).

    Inputs (n-vectors): activation ``a`` (–), musculotendon length ``lMT`` (m) and velocity
    ``vMT`` (m/s), normalized tendon force ``FT_tilde`` (–) and its time derivative
    ``dFT_tilde`` (1/s). With ``options.tendon == "rigid"`` the last two are ignored (may be
    None), l̃T = 1, and F̃T is an output. Returns a :class:`HillState`.
    """
    c = options.curves
    kT = options.tendon_stiffness
    ins = (a, lMT, vMT, FT_tilde, dFT_tilde)
    fmax, lopt, lts = _col(params.fmax, *ins), _col(params.lopt, *ins), _col(params.ltslack, *ins)
    width = _col(params.lopt * np.sin(params.alpha0), *ins)
    vmax = _col(params.vmax, *ins)
    m = xp(*ins)
    rigid = options.tendon == "rigid"
    if rigid:
        lT_tilde = 1.0 + 0.0 * lMT
        vT = 0.0 * vMT
    else:
        if FT_tilde is None or dFT_tilde is None:
            raise _err("hill_equilibrium.FT_tilde", "a compliant tendon needs FT_tilde and dFT_tilde")
        lT_tilde = tendon_length_from_force(FT_tilde, kT, options.shift, c)
        vT = lts * dFT_tilde / (c.c1 * kT * m.exp(kT * (lT_tilde - c.c2)))
    along = lMT - lts * lT_tilde
    lM = m.sqrt(width ** 2 + along ** 2)
    lM_tilde = lM / lopt
    cos_alpha = along / lM
    vM = (vMT - vT) * cos_alpha
    vM_tilde = vM / vmax
    f_L = active_force_length(lM_tilde, options.active_force_width_scale, c)
    f_V = force_velocity(vM_tilde, c)
    Fpe_tilde = 0.0 * lM_tilde if options.ignore_passive_fiber_force else passive_force_length(lM_tilde, c)
    Fce_tilde = a * f_L * f_V + options.fiber_damping * vM_tilde
    along_force = (Fce_tilde + Fpe_tilde) * cos_alpha
    if rigid:
        FT_tilde, residual = along_force, None
    else:
        residual = along_force - FT_tilde
    return HillState(residual=residual, lM=lM, lM_tilde=lM_tilde, vM=vM, vM_tilde=vM_tilde,
                     cos_alpha=cos_alpha, lT_tilde=lT_tilde, vT=vT, f_L=f_L, f_V=f_V, Fce_tilde=Fce_tilde,
                     Fpe_tilde=Fpe_tilde, FT_tilde=FT_tilde, FT=fmax * FT_tilde, Fce=fmax * Fce_tilde,
                     Fpass=fmax * Fpe_tilde, Fiso=fmax * a * f_L)


def static_equilibrium(params: MuscleParameters, a, lMT, vMT=0.0, dFT_tilde=0.0,
                       options: MuscleOptions = MuscleOptions(), bounds=(0.0, 5.0),
                       tol: float = 1e-12, max_iter: int = 200) -> HillState:
    """Numpy root of the Hill residual in F̃T by vectorized bisection (like OpenSim's
    ``computeInitialFiberEquilibrium``, which bisects on [0, 5] with ``dFT_tilde = 0``).

    ``a`` (–), ``lMT`` (m), ``vMT`` (m/s), ``dFT_tilde`` (1/s): arrays broadcastable to (n,) or
    (n, S). Returns the :class:`HillState` at the root; a muscle without a sign change in
    ``bounds`` ends at the upper bound (check ``.residual``). Compliant tendon only.
    """
    if options.tendon != "compliant":
        raise _err("static_equilibrium.options.tendon", "needs a compliant tendon")
    shape = np.broadcast(np.atleast_1d(np.asarray(lMT, float)), np.asarray(a, float),
                         np.asarray(vMT, float), np.asarray(dFT_tilde, float)).shape
    a, lMT, vMT, dF = (np.broadcast_to(np.asarray(x, float), shape) for x in (a, lMT, vMT, dFT_tilde))

    def res(F):
        return hill_equilibrium(params, a, lMT, vMT, F, dF, options).residual

    lo, hi = np.full(shape, float(bounds[0])), np.full(shape, float(bounds[1]))
    rlo = res(lo)
    for _ in range(max_iter):
        mid = 0.5 * (lo + hi)
        rmid = res(mid)
        left = np.sign(rmid) == np.sign(rlo)
        lo, rlo = np.where(left, mid, lo), np.where(left, rmid, rlo)
        hi = np.where(left, hi, mid)
        if np.max(hi - lo) < tol:
            break
    return hill_equilibrium(params, a, lMT, vMT, 0.5 * (lo + hi), dF, options)
