"""A small nonlinear program solved directly by IPOPT (the estimations of ``docs/``): its CasADi
``nlp`` dict (x, f, g), the bounds of x and g, and the initial guess."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Program"]


@dataclass
class Program:
    """``nlp``: {'x', 'f', 'g'} for ``casadi.nlpsol``; ``x0``, ``lbx``, ``ubx`` (n_x,) and ``lbg``,
    ``ubg`` (n_g,) in the program's own units."""

    nlp: dict
    x0: np.ndarray
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
