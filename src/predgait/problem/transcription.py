"""Radau collocation coefficients (direct collocation on a uniform mesh).

On each mesh interval the state is the Lagrange polynomial through the mesh point (τ = 0)
and ``degree`` collocation points (Radau roots on (0, 1], the last one at τ = 1).

For the node set τ = [0, τ1, …, τd]:

* ``C[j, r] = ℓ_j'(τ_r)``: derivative matrix, so that ``h·ẋ(τ_r) = Σ_j C[j, r]·x_j``;
* ``D[j] = ℓ_j(1)``: continuity coefficients (end-of-interval state ``Σ_j D[j]·x_j``);
* ``B[j] = ∫₀¹ ℓ_j(τ) dτ``: quadrature weights.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np


def radau_points(degree: int) -> np.ndarray:
    """Radau IIA points on (0, 1] of the given degree (the last is 1).

    They are the roots of ``P_d(2τ−1) − P_{d−1}(2τ−1)`` (Legendre polynomials), as CasADi's
    ``collocation_points(d, 'radau')``.
    """
    if degree < 1:
        raise ValueError("collocation degree must be >= 1")
    leg = np.polynomial.legendre
    c = np.zeros(degree + 1)
    c[degree] = 1.0
    c[degree - 1] = -1.0
    roots = np.sort(np.real(leg.legroots(c)))
    return (roots + 1.0) / 2.0


@dataclass(frozen=True)
class Collocation:
    """Coefficients of a collocation scheme; see the module docstring."""

    degree: int
    tau: np.ndarray  # (d+1,) nodes, tau[0] = 0
    C: np.ndarray  # (d+1, d+1), C[j, r] = ℓ_j'(τ_r)
    D: np.ndarray  # (d+1,)
    B: np.ndarray  # (d+1,)


@lru_cache(maxsize=8)
def radau(degree: int = 3) -> Collocation:
    """Radau collocation of ``degree`` points per interval (the reference uses 3)."""
    tau = np.concatenate([[0.0], radau_points(degree)])
    n = degree + 1
    C = np.zeros((n, n))
    D = np.zeros(n)
    B = np.zeros(n)
    for j in range(n):
        basis = np.poly1d([1.0])
        for m in range(n):
            if m != j:
                basis *= np.poly1d([1.0, -tau[m]]) / (tau[j] - tau[m])
        D[j] = basis(1.0)
        dbasis = np.polyder(basis)
        C[j, :] = dbasis(tau)
        ibasis = np.polyint(basis)
        B[j] = ibasis(1.0) - ibasis(0.0)
    return Collocation(degree, tau, C, D, B)
