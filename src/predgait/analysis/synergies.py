"""Muscle synergies of a gait: extraction (non-negative matrix factorization) and similarity
to a reference set (e.g. the child's experimental ``Synergies.mat``).

Conventions (those of ``Synergies.mat``): weights ``W`` are muscles × n with each column scaled
to a maximum of 1, activations ``H`` are n × samples, so that activations ≈ W·H.

* :func:`extract_synergies` factorizes a muscles × samples activation matrix into n synergies
  (Lee & Seung multiplicative updates, several seeded restarts, the best VAF kept).
* :func:`vaf` is the variance accounted for, 1 − ‖A − WH‖²/‖A‖² (uncentered R²).
* :func:`synergy_similarity` pairs two sets one to one (maximal total Pearson r of the weights,
  Hungarian assignment) and reports, per pair, Pearson r and R² of the weights and Pearson r of
  the activation profiles (resampled to a common length over the cycle).
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

__all__ = ["extract_synergies", "vaf", "synergy_similarity", "pearson_r", "r_squared", "gait_synergy_similarity",
           "side_synergies"]

_EPS = 1e-12


def vaf(A: np.ndarray, W: np.ndarray, H: np.ndarray) -> float:
    """Variance accounted for by W·H of the non-negative matrix ``A`` (–, 1 = exact)."""
    A = np.asarray(A, dtype=float)
    return float(1.0 - np.sum((A - W @ H) ** 2) / max(np.sum(A ** 2), _EPS))


def _normalized(W: np.ndarray, H: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    peak = np.maximum(W.max(axis=0), _EPS)
    return W / peak, H * peak[:, None]


def extract_synergies(A: np.ndarray, n: int, restarts: int = 5, iterations: int = 5000, tol: float = 1e-7,
                      seed: int = 0) -> tuple[np.ndarray, np.ndarray, float]:
    """(W, H, VAF): ``n`` synergies of the muscles × samples matrix ``A`` (activations, –).

    Values below zero (numerical noise of a solver) are clipped to zero first; ``A`` must be
    finite with at least ``n`` muscles and samples. W's columns are scaled to max 1 and sorted by
    the time of their activation's peak, so the result does not depend on the restart's order.
    """
    A = np.asarray(A, dtype=float)
    if A.ndim != 2 or not np.all(np.isfinite(A)):
        raise ValueError("activations must be a finite muscles × samples matrix")
    if not 1 <= n <= min(A.shape):
        raise ValueError(f"need 1 <= n <= {min(A.shape)} synergies, got {n}")
    A = np.clip(A, 0.0, None)
    rng = np.random.default_rng(seed)
    best = None
    for _ in range(max(1, restarts)):
        W = rng.uniform(0.1, 1.0, (A.shape[0], n))
        H = rng.uniform(0.1, 1.0, (n, A.shape[1])) * (A.mean() + _EPS)
        err_prev = np.inf
        for it in range(iterations):
            H *= (W.T @ A) / (W.T @ W @ H + _EPS)
            W *= (A @ H.T) / (W @ H @ H.T + _EPS)
            if it % 50 == 49:   # relative decrease of the residual over the last 50 updates
                err = np.sum((A - W @ H) ** 2)
                if np.isfinite(err_prev) and abs(err_prev - err) <= tol * max(err_prev, _EPS) * 50:
                    break
                err_prev = err
        v = vaf(A, W, H)
        if best is None or v > best[2]:
            best = (W, H, v)
    W, H = _normalized(best[0], best[1])
    order = np.argsort(np.argmax(H, axis=1), kind="stable")
    return W[:, order], H[order], best[2]


def pearson_r(x: np.ndarray, y: np.ndarray) -> float:
    """Pearson correlation coefficient of two equally long vectors (nan if one is constant)."""
    x, y = np.asarray(x, dtype=float).ravel(), np.asarray(y, dtype=float).ravel()
    xc, yc = x - x.mean(), y - y.mean()
    den = np.sqrt(np.sum(xc ** 2) * np.sum(yc ** 2))
    return float(np.sum(xc * yc) / den) if den > _EPS else float("nan")


def r_squared(reference: np.ndarray, estimate: np.ndarray) -> float:
    """Coefficient of determination of ``estimate`` against ``reference``: 1 − SS_res/SS_tot."""
    ref, est = np.asarray(reference, dtype=float).ravel(), np.asarray(estimate, dtype=float).ravel()
    ss_tot = np.sum((ref - ref.mean()) ** 2)
    return float(1.0 - np.sum((ref - est) ** 2) / ss_tot) if ss_tot > _EPS else float("nan")


def _resample(h: np.ndarray, m: int) -> np.ndarray:
    x0 = np.linspace(0.0, 1.0, h.shape[-1])
    return np.interp(np.linspace(0.0, 1.0, m), x0, h)


def synergy_similarity(W: np.ndarray, H: np.ndarray, W_ref: np.ndarray, H_ref: np.ndarray | None = None,
                       samples: int = 101) -> dict:
    """Similarity of synergies (W muscles × n, H n × samples) to a reference set with the same
    muscles and number of synergies. Returns ``pairs`` (reference index per synergy of W),
    per-pair lists ``weights_r``, ``weights_r2`` and ``activations_r`` (None without
    ``H_ref``), and their means. ``H_ref`` may cover several cycles only if resampled by the
    caller; both activation sets are resampled to ``samples`` points."""
    W, W_ref = np.asarray(W, dtype=float), np.asarray(W_ref, dtype=float)
    if W.shape != W_ref.shape:
        raise ValueError(f"weights {W.shape} and reference weights {W_ref.shape} differ in shape")
    n = W.shape[1]
    r = np.array([[pearson_r(W[:, i], W_ref[:, j]) for j in range(n)] for i in range(n)])
    rows, cols = linear_sum_assignment(-np.nan_to_num(r, nan=-1.0))
    pairs = [int(c) for _, c in sorted(zip(rows, cols))]
    w_r = [float(r[i, pairs[i]]) for i in range(n)]
    w_r2 = [r_squared(W_ref[:, pairs[i]], W[:, i]) for i in range(n)]
    out = {"pairs": pairs, "weights_r": w_r, "weights_r2": w_r2, "mean_weights_r": float(np.nanmean(w_r)),
           "mean_weights_r2": float(np.nanmean(w_r2)), "activations_r": None, "mean_activations_r": None}
    if H_ref is not None:
        H, H_ref = np.atleast_2d(H), np.atleast_2d(H_ref)
        a_r = [pearson_r(_resample(H[i], samples), _resample(H_ref[pairs[i]], samples)) for i in range(n)]
        out.update(activations_r=a_r, mean_activations_r=float(np.nanmean(a_r)))
    return out


def gait_synergy_similarity(traj, reference, n: int, sides=("r", "l")) -> dict:
    """Per side: ``n`` synergies extracted from the predicted muscle activations of ``traj``
    (quantity ``a_ff``, the feedforward or synergy-reconstructed activations, else ``a``; muscles ``<stem>_<side>`` in ``reference.muscles`` order, over the cycle
    starting at that side's heel strike) compared with the reference synergies with ``n``
    (``reference``: :class:`~predgait.data.neuro.Synergies`, its H averaged over its cycles of
    101 samples when it holds several). Returns side → similarity dict plus ``vaf``."""
    out = {}
    for side in sides:
        W, H, v, Wr, Hr, aligned = side_synergies(traj, reference, n, side)
        out[side] = {**synergy_similarity(W, H, Wr, Hr), "vaf": v, "n": n, "aligned_to_heel_strike": aligned}
    return out


def side_synergies(traj, reference, n: int, side: str):
    """One leg's ``n`` synergies of ``traj`` and the reference's, as :func:`gait_synergy_similarity`
    compares them: (W, H, VAF, W_ref, H_ref, aligned to heel strike)."""
    cols = [traj.muscles.index(f"{m}_{side}") for m in reference.muscles]
    A = traj["a_ff" if "a_ff" in traj else "a"][:, cols]
    cyc = traj.cycle(side)
    A = A[cyc.order] if cyc.found else A
    W, H, v = extract_synergies(A.T, n)
    Wr, Hr = reference.weights(side, n), reference.activations(side, n)
    if Hr.shape[1] % 101 == 0 and Hr.shape[1] > 101:
        Hr = Hr.reshape(n, -1, 101).mean(axis=1)
    return W, H, v, Wr, Hr, bool(cyc.found)
