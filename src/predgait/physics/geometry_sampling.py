"""Fit path polynomials for any OpenSim model from path samples taken through the bridge
(basis: docs/formulation.md, "Muscle–tendon geometry").

Pipeline of :func:`fit_polynomials`:

1. Candidate coordinates: rotational, unlocked, not the dependent of a coupler (from the
   bridge's ``model_info``). Translations (pelvis) cannot change a path between bodies;
   locked coordinates (e.g. the child's toe_angle) stay at their default values.
2. Crossing detection on a pilot of ``pilot`` random poses over all candidates: muscle m
   crosses coordinate k when ``max_s |MA_mk(s)| > crossing_tol`` (1e-4 m). This per-sample
   criterion replaces the reference's ``|sum_s MA| > 1e-4`` (docs/formulation.md, "Muscle–tendon
   geometry"), which a moment arm changing sign can cancel and which grows with the sample
   count for numerical noise. It is re-checked on the training poses.
3. Training and held-out poses: uniform within the sampled ranges of the crossed coordinates
   (:func:`sampling_ranges`: ``ranges`` where given, else the model's range clipped to
   ``envelope`` -- :data:`~predgait.physics.geometry_envelope.GAIT_ENVELOPE` for
   ``predgait check-model`` -- or the model's range when ``envelope`` is None; the pilot of
   step 2 uses the same ranges); every other coordinate at its default; coupled
   coordinates (the child's patella, the knee translations, which are joint functions) are
   filled by OpenSim (bridge ``path_geometry`` with ``constraints='functions'``). Moment arms
   are OpenSim's projected-speed moment arms, ``-dl/dq`` including the coupled motion.
4. Per muscle, :func:`predgait.physics.geometry_fit.fit_muscle` over its crossed
   coordinates (order selected on a validation part of the training poses, errors reported on
   the held-out poses, ConditionalPathPoint diagnosis).

Basis change: ``z = (q - center)/scale`` with center/scale the mid-/half-range of each
sampled coordinate (rad), stored in the returned :class:`MusclePolynomials`.
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from .. import bridge
from ..errors import ModelError
from .geometry_envelope import GAIT_ENVELOPE, EnvelopeKind, FitRange, fit_ranges
from .geometry_fit import FALLBACK_TOL, LMT_TOL, MA_TOL, ConditionalPoint, FitReport, fit_muscle
from .polynomials import MAX_DOFS, MusclePolynomials

DEFAULT_EXCLUDE = ("pat_lig",)  #: muscle-name prefixes left out by default (patellar ligament)


def _sample(model: Path, coords: Sequence[str], lo: np.ndarray, hi: np.ndarray, n: int, seed,
            muscles: Sequence[str], ma_coords: Sequence[str]) -> dict:
    rng = np.random.default_rng(seed)
    q = rng.uniform(lo, hi, (n, len(coords)))
    out = bridge.call("path_geometry", model=model, coordinates=list(coords), q=q, muscles=list(muscles),
                      moment_arm_coordinates=list(ma_coords))
    ma = np.asarray(out["moment_arm"], float)
    if not np.all(np.isfinite(ma)):
        raise ModelError(model, "OpenSim returned non-finite moment arms", element="Coordinate")
    return {"q": q, "length": np.asarray(out["length"], float), "moment_arm": ma}


def candidate_coordinates(info: dict) -> list[str]:
    """Rotational, unlocked, independent coordinates of a ``model_info`` answer."""
    return [c for i, c in enumerate(info["coordinates"])
            if info["motion_type"][i] == "rotational" and not info["locked"][i] and not info["dependent"][i]]


def sampling_ranges(model: Path, info: dict, ranges: Mapping[str, tuple[float, float]] | None = None,
                    envelope: Sequence[EnvelopeKind] | None = None) -> dict[str, FitRange]:
    """Sampled range of every candidate coordinate (:func:`candidate_coordinates`).

    Args:
        model: the .osim file (for error messages); info: its bridge ``model_info``.
        ranges: coordinate name -> (min, max) rad, used as given.
        envelope: envelope rows clipping the other coordinates' model ranges (None: model ranges).
    Raises:
        ModelError naming the model file and coordinate for a range of an unknown coordinate or
        one without min < max.
    """
    model_ranges = {c: tuple(float(x) for x in r) for c, r in zip(info["coordinates"], info["range"])}
    try:
        out = fit_ranges(model_ranges, ranges, envelope)
    except ValueError as exc:
        raise ModelError(model, str(exc), element="Coordinate") from None
    return {c: out[c] for c in candidate_coordinates(info)}


def conditional_points(model: Path, muscles: Sequence[str]) -> dict[str, list[ConditionalPoint]]:
    """ConditionalPathPoints per muscle (bridge ``muscle_paths``)."""
    paths = bridge.call("muscle_paths", model=model, muscles=list(muscles))["paths"]
    return {m: [ConditionalPoint(p["name"], p["coordinate"], tuple(p["range"]))
                for p in paths[m]["points"] if p["kind"] == "conditional"] for m in muscles}


def wrap_counts(model: Path, muscles: Sequence[str]) -> dict[str, int]:
    """Number of wrap objects (PathWrap entries) per muscle (bridge ``muscle_paths``)."""
    paths = bridge.call("muscle_paths", model=model, muscles=list(muscles))["paths"]
    return {m: int(paths[m]["n_wrap"]) for m in muscles}


def fit_polynomials(model_path, samples: int = 2000, seed: int = 0, held_out: int | None = None, *,
                    muscles: Sequence[str] | None = None, exclude: Sequence[str] = DEFAULT_EXCLUDE,
                    ranges: Mapping[str, tuple[float, float]] | None = None,
                    envelope: Sequence[EnvelopeKind] | None = None, pilot: int = 200,
                    crossing_tol: float = 1e-4, min_order: int = 3, max_order: int = 9,
                    lmt_tol: float = LMT_TOL, ma_tol: float = MA_TOL,
                    timings: dict | None = None) -> tuple[MusclePolynomials, list[FitReport]]:
    """Fit path polynomials of a model's muscles (see module docstring).

    Args:
        model_path: .osim file.
        samples: training poses; held_out: held-out poses (default ``samples // 4``).
        seed: random seed (training, held-out and pilot poses use independent streams).
        muscles: muscle names (default: all whose name does not start with an ``exclude`` prefix).
        ranges: coordinate name -> (min, max) in rad overriding the model's ranges (e.g. a
            scenario's coordinate bounds).
        envelope: clip the other coordinates' model ranges to this envelope, e.g.
            :data:`~predgait.physics.geometry_envelope.GAIT_ENVELOPE`; None (default) samples
            the model's ranges.
        pilot: poses for crossing detection; crossing_tol: moment-arm threshold (m).
        min_order, max_order, lmt_tol, ma_tol: see :func:`predgait.physics.geometry_fit.fit_muscle`.
        timings: if a dict is given, it receives ``sampling_s`` and ``fitting_s`` (wall s).
    Returns:
        ``(polynomials, reports)``: one :class:`MusclePolynomials` over all crossed coordinates
        (model order) with the fitted muscles in order, and one :class:`FitReport` each.
    Raises:
        ModelError if a muscle crosses more than 4 coordinates or none, or for a bad ``ranges``.
    """
    model = Path(model_path).expanduser().resolve()
    held_out = max(samples // 4, 1) if held_out is None else held_out
    t0 = time.perf_counter()
    info = bridge.call("model_info", model=model)
    if muscles is None:
        muscles = [m for m in info["muscles"] if not any(m.startswith(p) for p in exclude)]
    muscles = list(muscles)
    rng_all = sampling_ranges(model, info, ranges, envelope)
    cand = list(rng_all)
    lo_c = np.array([rng_all[c].lo for c in cand])
    hi_c = np.array([rng_all[c].hi for c in cand])
    pil = _sample(model, cand, lo_c, hi_c, pilot, [seed, 2], muscles, cand)
    crosses = np.max(np.abs(pil["moment_arm"]), axis=0) > crossing_tol  # (M, K_cand)
    used = [c for k, c in enumerate(cand) if crosses[:, k].any()]
    lo = np.array([rng_all[c].lo for c in used])
    hi = np.array([rng_all[c].hi for c in used])
    tr = _sample(model, used, lo, hi, samples, [seed, 0], muscles, used)
    ho = _sample(model, used, lo, hi, held_out, [seed, 1], muscles, used)
    cond = conditional_points(model, muscles)
    wraps = wrap_counts(model, muscles)
    t1 = time.perf_counter()
    center, scale = (lo + hi) / 2, (hi - lo) / 2
    polys, reports = [], []
    for m, name in enumerate(muscles):
        crossed_pilot = {cand[k] for k in np.flatnonzero(crosses[m])}
        mask = np.array([c in crossed_pilot for c in used]) & \
            (np.max(np.abs(tr["moment_arm"][:, m, :]), axis=0) > crossing_tol)
        idx = np.flatnonzero(mask)
        names = [used[k] for k in idx]
        if not 1 <= len(idx) <= MAX_DOFS:
            raise ModelError(model, f"crosses {len(idx)} coordinates {names}; the polynomial basis (docs/formulation.md, 'Muscle–tendon geometry') needs 1..{MAX_DOFS}",
                             element="Muscle", name=name)
        poly, rep = fit_muscle(
            name, names, center[idx], scale[idx],
            (tr["q"][:, idx], tr["length"][:, m], tr["moment_arm"][:, m, idx]),
            (ho["q"][:, idx], ho["length"][:, m], ho["moment_arm"][:, m, idx]),
            ranges=np.stack([lo[idx], hi[idx]], axis=1), conditional=cond[name], n_wrap=wraps[name],
            min_order=min_order, max_order=max_order, lmt_tol=lmt_tol, ma_tol=ma_tol)
        polys.append(poly)
        reports.append(rep)
    if timings is not None:
        timings["sampling_s"] = t1 - t0
        timings["fitting_s"] = time.perf_counter() - t1
    return MusclePolynomials(tuple(used), polys, center, scale), reports


def check_model_geometry(model_path, samples: int = 2000, held_out: int | None = None, seed: int = 0,
                         envelope: Sequence[EnvelopeKind] | None = GAIT_ENVELOPE, **kwargs) -> dict:
    """JSON-able summary of :func:`fit_polynomials` (used by ``predgait check-model``).

    Unlike :func:`fit_polynomials`, the coordinates are sampled over the gait envelope by
    default (``envelope=None``: the model's ranges); ``ranges`` in ``kwargs`` still override.

    Keys: ``model``, ``samples``, ``held_out``, ``seed``, thresholds ``lmt_tol_m``, ``ma_tol_m``,
    ``fallback_tol_m``; ``envelope`` (``'gait'``, ``'custom'`` or None); ``ranges``: per sampled
    coordinate its :meth:`FitRange.to_dict` row (deg, with its source); ``n_muscles``;
    ``lmt_rmse_max_m`` and ``moment_arm_rmse_max_m`` (worst held-out RMSE over muscles, m);
    ``worst_lmt_muscle``, ``worst_moment_arm_muscle``; ``all_met`` (every muscle meets the
    thresholds); ``all_within_fallback`` (every muscle's held-out errors <= 3 mm); ``not_met``
    (names) and ``n_not_met``; ``not_met_reasons`` (name -> reason); ``orders`` (order -> number
    of muscles); ``coordinates``; ``sampling_s``, ``fitting_s``, ``wall_s`` (s); ``muscles``:
    per-muscle :meth:`FitReport.to_dict` rows.
    """
    t0 = time.perf_counter()
    timings: dict = {}
    polys, reports = fit_polynomials(model_path, samples=samples, seed=seed, held_out=held_out,
                                     envelope=envelope, timings=timings, **kwargs)
    model = Path(model_path).expanduser().resolve()
    sampled = sampling_ranges(model, bridge.call("model_info", model=model), kwargs.get("ranges"), envelope)
    lt = kwargs.get("lmt_tol", LMT_TOL)
    mt = kwargs.get("ma_tol", MA_TOL)
    wl = max(reports, key=lambda r: r.lmt_rmse_held_out)
    wm = max(reports, key=lambda r: r.ma_rmse_held_out)
    orders: dict[str, int] = {}
    for r in sorted(reports, key=lambda r: r.order):
        orders[str(r.order)] = orders.get(str(r.order), 0) + 1
    return {
        "model": str(model), "samples": samples,
        "held_out": max(samples // 4, 1) if held_out is None else held_out, "seed": seed,
        "lmt_tol_m": lt, "ma_tol_m": mt, "fallback_tol_m": FALLBACK_TOL,
        "envelope": None if envelope is None else ("gait" if tuple(envelope) == GAIT_ENVELOPE else "custom"),
        "ranges": [sampled[c].to_dict() for c in polys.coordinates],
        "n_muscles": len(reports),
        "lmt_rmse_max_m": wl.lmt_rmse_held_out, "moment_arm_rmse_max_m": wm.ma_rmse_held_out,
        "worst_lmt_muscle": wl.muscle, "worst_moment_arm_muscle": wm.muscle,
        "all_met": all(r.met for r in reports),
        "all_within_fallback": all(max(r.lmt_rmse_held_out, r.ma_rmse_held_out) <= FALLBACK_TOL
                                   for r in reports),
        "not_met": [r.muscle for r in reports if not r.met],
        "n_not_met": sum(not r.met for r in reports),
        "not_met_reasons": {r.muscle: r.reason for r in reports if not r.met},
        "orders": orders,
        "coordinates": list(polys.coordinates),
        "sampling_s": timings["sampling_s"], "fitting_s": timings["fitting_s"],
        "wall_s": time.perf_counter() - t0,
        "muscles": [r.to_dict() for r in reports],
    }
