"""Least-squares fit of the §2.5 polynomials to muscle–tendon lengths and moment arms.

This module is pure numpy: it fits one muscle from sampled poses (``q``, rad), lengths (m)
and moment arms (m). Sampling the model through the OpenSim bridge is in
:mod:`predgait.physics.geometry_sampling`.

Fit (spec §2.5, with held-out selection of the order): for order p = 3, 4, ... ``max_order``
solve, with numpy's SVD least squares, the stacked system::

    [ Phi(z)               ]       [ lMT  ]
    [ -dPhi/dq_1 (z)       ]  c  = [ MA_1 ]
    [   ...                ]       [ ...  ]

where ``z = (q - center)/scale`` (the basis change of :mod:`predgait.physics.polynomials`;
``dPhi/dq_i = dPhi/dz_i / scale_i``), and stop at the first order whose *held-out* length
RMSE is <= ``lmt_tol`` and whose held-out moment-arm RMSE is <= ``ma_tol`` for every
crossed coordinate. If no order meets both, the order with the smallest
``max(lmt_rmse/lmt_tol, ma_rmse/ma_tol)`` on the held-out poses is kept and the report says why
(see :func:`diagnose_residuals`).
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
    ``reason``: why not (None when met); ``orders_tried``: held-out (lMT, worst MA) RMSE per
    order tried.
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


def _rmse(x) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if np.size(x) else 0.0


def diagnose_residuals(q: np.ndarray, coordinates: Sequence[str], lmt_res: np.ndarray,
                       ma_res: np.ndarray, ranges: np.ndarray,
                       conditional: Sequence[ConditionalPoint] = (), window: float = 0.1,
                       ma: np.ndarray | None = None) -> str:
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
                msg += (f": the moment arm about {coordinates[i]} changes sign there "
                        f"({v.max() * 1e3:.0f} to {v.min() * 1e3:.0f} mm), i.e. the straight-line path "
                        "crosses the joint axis (no wrapping surface), too abrupt for the polynomial")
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
               ma_tol: float = MA_TOL) -> tuple[MusclePolynomial, FitReport]:
    """Fit one muscle (see module docstring).

    Args:
        name: muscle name; coordinates: the n crossed coordinates (1..4).
        center, scale: (n,) basis change (rad) for these coordinates.
        train, held_out: ``(q (S, n) rad, lMT (S,) m, MA (S, n) m)``.
        ranges: (n, 2) sampled ranges (rad) for the diagnosis (default: min/max of train q).
        conditional: the muscle's ConditionalPathPoints (for the diagnosis).
        min_order, max_order: orders tried; lmt_tol, ma_tol: thresholds (m).
    Returns:
        The polynomial (coefficients in the z basis) and its :class:`FitReport`.
    """
    coords = tuple(coordinates)
    n = len(coords)
    center = np.asarray(center, float).reshape(n)
    scale = np.asarray(scale, float).reshape(n)
    qt, lt, mt = (np.asarray(a, float) for a in train)
    qh, lh, mh = (np.asarray(a, float) for a in held_out)
    zt, zh = (qt - center) / scale, (qh - center) / scale
    if ranges is None:
        ranges = np.stack([qt.min(axis=0), qt.max(axis=0)], axis=1)
    rhs = np.concatenate([lt, mt.T.reshape(-1)])
    tried: dict[int, tuple[float, float]] = {}
    fits = {}
    for p in range(min_order, max_order + 1):
        if comb(p + n, n) > (n + 1) * qt.shape[0]:
            break
        phi, dphi = design_matrices(zt, p, scale)
        a = np.vstack([phi] + [-d for d in dphi])
        c = np.linalg.lstsq(a, rhs, rcond=None)[0]
        lp, mp = _predict(c, zh, p, scale)
        l_ho = _rmse(lp - lh)
        ma_dof = [_rmse(mp[:, i] - mh[:, i]) for i in range(n)]
        tried[p] = (l_ho, max(ma_dof))
        fits[p] = c
        if l_ho <= lmt_tol and max(ma_dof) <= ma_tol:
            break
    if not fits:
        raise ValueError(f"muscle {name}: too few training poses ({qt.shape[0]}) for order {min_order}")
    met_orders = [p for p, (l, m) in tried.items() if l <= lmt_tol and m <= ma_tol]
    if met_orders:
        p = met_orders[0]
    else:
        p = min(tried, key=lambda k: max(tried[k][0] / lmt_tol, tried[k][1] / ma_tol))
    c = fits[p]
    lp_t, mp_t = _predict(c, zt, p, scale)
    lp_h, mp_h = _predict(c, zh, p, scale)
    ma_dof = {coords[i]: _rmse(mp_h[:, i] - mh[:, i]) for i in range(n)}
    reason = None
    if not met_orders:
        reason = diagnose_residuals(qh, coords, lp_h - lh, mp_h - mh, np.asarray(ranges), conditional,
                                    ma=mh)
        reason = (f"thresholds ({lmt_tol * 1e3:g} mm length, {ma_tol * 1e3:g} mm moment arm) not met "
                  f"up to order {max(tried)}; best order {p}: " + reason)
    report = FitReport(
        muscle=name, coordinates=coords, order=p, n_coefficients=int(c.size),
        lmt_rmse_train=_rmse(lp_t - lt), lmt_rmse_held_out=_rmse(lp_h - lh),
        ma_rmse_train=max(_rmse(mp_t[:, i] - mt[:, i]) for i in range(n)),
        ma_rmse_held_out=max(ma_dof.values()), ma_rmse_held_out_per_dof=ma_dof,
        met=bool(met_orders), reason=reason, orders_tried=tried)
    poly = MusclePolynomial(name, coords, p, c, report.lmt_rmse_held_out,
                            tuple(ma_dof[k] for k in coords))
    return poly, report
