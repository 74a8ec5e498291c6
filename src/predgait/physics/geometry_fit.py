"""Least-squares fit of the geometry polynomials to muscle–tendon lengths and moment arms
(docs/formulation.md, "Muscle–tendon geometry").

This module is pure numpy: it fits one muscle from sampled poses (``q``, rad), lengths (m)
and moment arms (m). Sampling the model through the OpenSim bridge is in
:mod:`predgait.physics.geometry_sampling`.

Least squares, as the reference fits (docs/formulation.md, "Muscle–tendon geometry"): for an
order p, numpy's SVD least squares solves the stacked system::

    [ Phi(z)               ]       [ lMT  ]
    [ -dPhi/dq_1 (z)       ]  c  = [ MA_1 ]
    [   ...                ]       [ ...  ]

where ``z = (q - center)/scale`` (the basis change of :mod:`predgait.physics.polynomials`;
``dPhi/dq_i = dPhi/dz_i / scale_i``). Lengths and moment arms come from one coefficient vector,
so the fitted moment arms are exactly ``-dlMT/dq`` of the fitted length.

Order selection, per muscle, on three disjoint sets of poses:

1. the training poses are split into a *fit* part and a *validation* part (the last
   ``validation`` fraction, 20 % by default; the poses are random, so any split is);
2. for p = ``min_order`` ... ``max_order`` the polynomial is fitted on the fit part; the first
   p whose validation length RMSE is <= ``margin`` × ``lmt_tol`` and whose validation
   moment-arm RMSE is <= ``margin`` × ``ma_tol`` for every crossed coordinate is selected
   (``margin`` = 0.9 leaves room for the scatter of an RMSE estimated from a few hundred poses).
   If none is, the p with the smallest ``max(lmt_rmse/lmt_tol, ma_rmse/ma_tol)`` is;
3. the selected order is refitted on all training poses and tested on the *held-out* poses,
   which played no part in the choice: the reported errors and ``met`` are the held-out ones.

A muscle whose held-out errors exceed a threshold gets a ``reason`` (see
:func:`diagnose_residuals`).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
from math import comb
from typing import Sequence

import numpy as np

from .polynomials import MusclePolynomial, monomial_exponents

LMT_TOL = 1.0e-3      #: m, held-out length RMSE threshold
MA_TOL = 1.5e-3       #: m, held-out moment-arm RMSE threshold (each crossed coordinate)
FALLBACK_TOL = 3.0e-3  #: m, the bound a muscle that cannot meet the thresholds must still satisfy
VALIDATION = 0.2      #: fraction of the training poses that selects the order
MARGIN = 0.9          #: an order is selected when its validation RMSE <= MARGIN x threshold


@dataclass
class ConditionalPoint:
    """A ConditionalPathPoint of a muscle: active while ``coordinate`` is in ``range`` (rad)."""

    name: str
    coordinate: str
    range: tuple[float, float]


@dataclass
class FitReport:
    """Outcome of one muscle's fit. All errors in m.

    ``lmt_rmse_*``: length RMSE on the training / held-out poses; ``ma_rmse_*``: worst
    moment-arm RMSE over the crossed coordinates; ``ma_rmse_held_out_per_dof``: held-out
    moment-arm RMSE per crossed coordinate; ``met``: both thresholds met on held-out poses;
    ``reason``: why not (None when met); ``orders_tried``: validation (lMT, worst MA) RMSE per
    order tried (fitted on the fit part of the training poses); ``n_fit``, ``n_validation``,
    ``n_held_out``: pose counts of the three sets.
    """

    muscle: str
    coordinates: tuple[str, ...]
    order: int
    n_coefficients: int
    lmt_rmse_train: float
    lmt_rmse_held_out: float
    ma_rmse_train: float
    ma_rmse_held_out: float
    ma_rmse_held_out_per_dof: dict[str, float]
    met: bool
    reason: str | None = None
    orders_tried: dict[int, tuple[float, float]] = field(default_factory=dict)
    n_fit: int = 0
    n_validation: int = 0
    n_held_out: int = 0

    def to_dict(self) -> dict:
        """JSON-able dict (tuples become lists, order keys become str)."""
        d = asdict(self)
        d["coordinates"] = list(self.coordinates)
        d["orders_tried"] = {str(k): list(v) for k, v in self.orders_tried.items()}
        return d


def design_matrices(z: np.ndarray, order: int, scale: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """Basis ``Phi`` (S, T) and its q-derivatives ``dPhi/dq_i`` (list of n arrays (S, T)).

    Args:
        z: (S, n) normalized coordinates of the crossed coordinates.
        order: polynomial order.
        scale: (n,) scale (rad) of the basis change; ``dPhi/dq_i = dPhi/dz_i / scale_i``.
    """
    s, n = z.shape
    ex = monomial_exponents(n, order)
    pw = z[:, :, None] ** np.arange(order + 1)[None, None, :]  # (S, n, order+1)
    factors = [pw[:, i, ex[:, i]] for i in range(n)]           # each (S, T)
    phi = np.prod(np.stack(factors), axis=0)
    dphi = []
    for i in range(n):
        e = ex[:, i]
        dfi = np.where(e > 0, e * pw[:, i, np.maximum(e - 1, 0)], 0.0)
        others = [factors[j] for j in range(n) if j != i]
        prod = np.prod(np.stack(others), axis=0) if others else np.ones_like(phi)
        dphi.append(dfi * prod / scale[i])
    return phi, dphi


def _predict(c, z, order, scale):
    phi, dphi = design_matrices(z, order, scale)
    return phi @ c, np.stack([-d @ c for d in dphi], axis=1)


def _solve(z, lmt, ma, order, scale) -> np.ndarray:
    """Coefficients (z basis) of the stacked least-squares system at ``order`` (module docstring)."""
    phi, dphi = design_matrices(z, order, scale)
    a = np.vstack([phi] + [-d for d in dphi])
    rhs = np.concatenate([lmt, ma.T.reshape(-1)])
    return np.linalg.lstsq(a, rhs, rcond=None)[0]


def _errors(c, z, lmt, ma, order, scale) -> tuple[float, list[float]]:
    """(length RMSE, moment-arm RMSE per coordinate) in m of coefficients ``c`` on poses ``z``."""
    lp, mp = _predict(c, z, order, scale)
    return _rmse(lp - lmt), [_rmse(mp[:, i] - ma[:, i]) for i in range(ma.shape[1])]


def _score(lmt_rmse: float, ma_rmse: float, lmt_tol: float, ma_tol: float) -> float:
    """Worst RMSE relative to its threshold (<= 1: both met)."""
    return max(lmt_rmse / lmt_tol, ma_rmse / ma_tol)


def select_order(fit: tuple[np.ndarray, np.ndarray, np.ndarray], validation: tuple[np.ndarray, np.ndarray, np.ndarray],
                 scale: np.ndarray, min_order: int = 3, max_order: int = 9, lmt_tol: float = LMT_TOL,
                 ma_tol: float = MA_TOL, margin: float = MARGIN) -> tuple[int, bool, dict[int, tuple[float, float]]]:
    """The lowest order meeting ``margin`` x the thresholds on the validation poses.

    Args:
        fit, validation: ``(z (S, n), lMT (S,) m, MA (S, n) m)`` with ``z`` the normalized poses.
        scale: (n,) basis scale (rad).
        min_order, max_order: orders tried, upwards; an order with more coefficients than the
            fit part has equations ends the search.
        lmt_tol, ma_tol: thresholds (m); margin: factor on them.
    Returns:
        ``(order, met, tried)``: the selected order, whether it meets ``margin`` x the
        thresholds on the validation poses (if no order does: the one with the smallest
        :func:`_score`), and the validation (lMT, worst MA) RMSE (m) of every order tried.
    Raises:
        ValueError if even ``min_order`` has more coefficients than equations.
    """
    zf, lf, mf = fit
    n = zf.shape[1]
    tried: dict[int, tuple[float, float]] = {}
    for p in range(min_order, max_order + 1):
        if comb(p + n, n) > (n + 1) * zf.shape[0]:
            break
        c = _solve(zf, lf, mf, p, scale)
        l_v, ma_v = _errors(c, *validation, p, scale)
        tried[p] = (l_v, max(ma_v))
        if _score(*tried[p], lmt_tol, ma_tol) <= margin:
            return p, True, tried
    if not tried:
        raise ValueError(f"too few poses ({zf.shape[0]}) for order {min_order} over {n} coordinates")
    return min(tried, key=lambda k: _score(*tried[k], lmt_tol, ma_tol)), False, tried


def _rmse(x) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if np.size(x) else 0.0


def diagnose_residuals(q: np.ndarray, coordinates: Sequence[str], lmt_res: np.ndarray,
                       ma_res: np.ndarray, ranges: np.ndarray,
                       conditional: Sequence[ConditionalPoint] = (), window: float = 0.1,
                       ma: np.ndarray | None = None, n_wrap: int = 0) -> str:
    """Explain why a fit misses its thresholds.

    A ConditionalPathPoint switches on/off where its coordinate crosses an end of its
    ``range``; the path then has a kink and the moment arm jumps, which no polynomial can
    follow. The jump is blamed when the squared residuals (moment arm plus length) of poses
    within ``window`` × (sampled range of the coordinate) of a switching angle make up at
    least twice their share of the poses and over a third of the total.

    Args:
        q: (S, n) poses (rad); coordinates: their names; lmt_res (S,), ma_res (S, n): residuals (m);
        ranges: (n, 2) sampled ranges (rad); conditional: the muscle's conditional points;
        ma: (S, n) the observed moment arms (m), to tell a sign change (path through the axis).
        n_wrap: the muscle's number of wrap objects, to name wrapping as the likely cause of an
            abrupt change without a sign change (the path lands on or leaves a wrap surface).

    Otherwise the window (``window`` × range wide) of any coordinate holding the most squared
    residual is reported when it holds over a third of it and twice its share of poses.
    """
    err = np.sum(np.square(ma_res), axis=1) + np.square(lmt_res)
    total = float(err.sum()) or 1.0
    best = None
    for cp in conditional:
        if cp.coordinate not in coordinates:
            continue
        i = list(coordinates).index(cp.coordinate)
        lo, hi = ranges[i]
        w = window * (hi - lo)
        for t in cp.range:
            if not lo < t < hi:
                continue
            near = np.abs(q[:, i] - t) < w
            if not near.any():
                continue
            share, frac = float(err[near].sum()) / total, float(near.mean())
            if best is None or share > best[0]:
                best = (share, frac, cp, t, w)
    if best is not None and best[0] >= max(2 * best[1], 1 / 3):
        share, frac, cp, t, w = best
        return (f"ConditionalPathPoint {cp.name} (active for {cp.coordinate} in "
                f"[{cp.range[0]:.4f}, {cp.range[1]:.4f}] rad) makes the path kink and the moment "
                f"arm jump at {cp.coordinate} = {t:.4f} rad: {share:.0%} of the squared residual "
                f"lies within ±{w:.3f} rad of it ({frac:.0%} of the poses)")
    loc = _localized(q, coordinates, err, ranges, window)
    if loc is not None:
        share, frac, i, a, b = loc
        msg = (f"residuals concentrated at {coordinates[i]} in [{a:.3f}, {b:.3f}] rad ({share:.0%} of the "
               f"squared residual in {frac:.0%} of the poses)")
        if ma is not None:
            sel = (q[:, i] >= a) & (q[:, i] <= b)
            v = ma[sel, i]
            if v.size and v.max() > 5e-3 and v.min() < -5e-3:
                path = ("the path crosses the joint axis" if n_wrap else
                        "the straight-line path crosses the joint axis (no wrapping surface)")
                msg += (f": the moment arm about {coordinates[i]} changes sign there "
                        f"({v.max() * 1e3:.0f} to {v.min() * 1e3:.0f} mm), i.e. {path}, too abrupt for the polynomial")
            elif n_wrap:
                msg += (f": the moment arm varies abruptly there; the path has {n_wrap} wrap object(s), "
                        "so it likely lands on or leaves a wrapping surface there")
            else:
                msg += ": the moment arm varies abruptly there"
        return msg
    worst = int(np.argmax(np.sqrt(np.mean(np.square(ma_res), axis=0)))) if ma_res.size else 0
    return (f"residuals not localized (worst moment arm about {coordinates[worst]}); the polynomial "
            "basis up to the order cap cannot follow the path's curvature")


def _localized(q, coordinates, err, ranges, window):
    """(share, fraction, coordinate index, lo, hi) of the window with the most squared residual."""
    total = float(err.sum()) or 1.0
    best = None
    for i in range(len(coordinates)):
        lo, hi = ranges[i]
        w = window * (hi - lo)
        for a in np.linspace(lo, hi - w, 19):
            sel = (q[:, i] >= a) & (q[:, i] <= a + w)
            if not sel.any():
                continue
            share, frac = float(err[sel].sum()) / total, float(sel.mean())
            if best is None or share - 2 * frac > best[0] - 2 * best[1]:
                best = (share, frac, i, float(a), float(a + w))
    if best is not None and best[0] >= max(2 * best[1], 1 / 3):
        return best
    return None


def fit_muscle(name: str, coordinates: Sequence[str], center: np.ndarray, scale: np.ndarray,
               train: tuple[np.ndarray, np.ndarray, np.ndarray],
               held_out: tuple[np.ndarray, np.ndarray, np.ndarray],
               ranges: np.ndarray | None = None, conditional: Sequence[ConditionalPoint] = (),
               min_order: int = 3, max_order: int = 9, lmt_tol: float = LMT_TOL,
               ma_tol: float = MA_TOL, validation: float = VALIDATION,
               margin: float = MARGIN, n_wrap: int = 0) -> tuple[MusclePolynomial, FitReport]:
    """Fit one muscle (order selection in the module docstring).

    Args:
        name: muscle name; coordinates: the n crossed coordinates (1..4).
        center, scale: (n,) basis change (rad) for these coordinates.
        train, held_out: ``(q (S, n) rad, lMT (S,) m, MA (S, n) m)``.
        ranges: (n, 2) sampled ranges (rad) for the diagnosis (default: min/max of train q).
        conditional: the muscle's ConditionalPathPoints, n_wrap: its number of wrap objects
            (both for the diagnosis).
        min_order, max_order: orders tried; lmt_tol, ma_tol: thresholds (m).
        validation: fraction (0..1) of the training poses that selects the order; margin: the
            selection's factor on the thresholds.
    Returns:
        The polynomial (coefficients in the z basis, fitted on all training poses) and its
        :class:`FitReport` (errors on the held-out poses).
    Raises:
        ValueError naming the muscle for a ``validation`` outside (0, 1) or too few poses.
    """
    coords = tuple(coordinates)
    n = len(coords)
    if not 0.0 < validation < 1.0:
        raise ValueError(f"muscle {name}: validation fraction must be in (0, 1), got {validation}")
    center = np.asarray(center, float).reshape(n)
    scale = np.asarray(scale, float).reshape(n)
    qt, lt, mt = (np.asarray(a, float) for a in train)
    qh, lh, mh = (np.asarray(a, float) for a in held_out)
    zt, zh = (qt - center) / scale, (qh - center) / scale
    if ranges is None:
        ranges = np.stack([qt.min(axis=0), qt.max(axis=0)], axis=1)
    n_val = max(1, int(round(validation * qt.shape[0])))
    n_fit = qt.shape[0] - n_val
    fit, val = slice(0, n_fit), slice(n_fit, None)
    try:
        p, met_val, tried = select_order((zt[fit], lt[fit], mt[fit]), (zt[val], lt[val], mt[val]), scale, min_order,
                                         max_order, lmt_tol, ma_tol, margin)
    except ValueError as exc:
        raise ValueError(f"muscle {name}: {exc}") from None
    c = _solve(zt, lt, mt, p, scale)
    l_tr, ma_tr = _errors(c, zt, lt, mt, p, scale)
    l_ho, ma_ho = _errors(c, zh, lh, mh, p, scale)
    ma_dof = {coords[i]: ma_ho[i] for i in range(n)}
    met = l_ho <= lmt_tol and max(ma_ho) <= ma_tol
    reason = None
    if not met:
        lp_h, mp_h = _predict(c, zh, p, scale)
        why = diagnose_residuals(qh, coords, lp_h - lh, mp_h - mh, np.asarray(ranges), conditional, ma=mh,
                                 n_wrap=n_wrap)
        head = (f"thresholds ({lmt_tol * 1e3:g} mm length, {ma_tol * 1e3:g} mm moment arm) not met up to "
                f"order {max(tried)}; best order {p}: ")
        if met_val:
            head = (f"order {p} met the thresholds on the {n_val} validation poses but not on the "
                    f"{qh.shape[0]} held-out poses (more samples needed for its {c.size} coefficients?): ")
        reason = head + why
    report = FitReport(
        muscle=name, coordinates=coords, order=p, n_coefficients=int(c.size),
        lmt_rmse_train=l_tr, lmt_rmse_held_out=l_ho, ma_rmse_train=max(ma_tr), ma_rmse_held_out=max(ma_ho),
        ma_rmse_held_out_per_dof=ma_dof, met=bool(met), reason=reason, orders_tried=tried,
        n_fit=n_fit, n_validation=n_val, n_held_out=int(qh.shape[0]))
    poly = MusclePolynomial(name, coords, p, c, l_ho, tuple(ma_dof[c_] for c_ in coords))
    return poly, report
