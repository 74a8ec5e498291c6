"""Muscle geometry from a model's own ``FunctionBasedPath`` functions (docs/geometry.md).

OpenSim's FunctionBasedPath gives each muscle-tendon length as a function of a few coordinates
(Moco's 3D walking example: multivariate polynomials). :class:`FunctionPathGeometry` evaluates
them in CasADi with the interface of :class:`~predgait.physics.polynomials.MusclePolynomials`:
lengths lMT (m), lengthening speeds vMT = Σ ∂lMT/∂q·q̇ (m/s) and moment arms MA = −∂lMT/∂q
(m), which is what OpenSim computes for a path without moment-arm functions.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca

from ..errors import ModelError

__all__ = ["FunctionPathGeometry"]


@dataclass
class FunctionPathGeometry:
    """The FunctionBasedPaths of ``muscles`` (names) of ``model`` (a parsed .osim model)."""

    model: object
    muscles: tuple[str, ...]
    coordinates: tuple[str, ...] = field(init=False)
    _fn: ca.Function | None = field(default=None, init=False, repr=False)

    def __post_init__(self):
        self.muscles = tuple(self.muscles)
        coords: list[str] = []
        for name in self.muscles:
            m = self.model.muscle(name)
            if m.path_function is None:
                raise ModelError(self.model.file, "has no FunctionBasedPath (declare geometry.source = 'fit')",
                                 element="Muscle", name=name)
            coords += [c for c in m.path_function.coordinates if c not in coords]
        order = list(self.model.coordinates)
        self.coordinates = tuple(sorted(coords, key=order.index))

    @property
    def muscle_names(self) -> tuple[str, ...]:
        return self.muscles

    def casadi_function(self, name: str = "muscle_geometry") -> ca.Function:
        """``casadi.Function`` name(q[K], qd[K]) -> (lMT[M], vMT[M], MA[M×K]) over :attr:`coordinates`."""
        if self._fn is not None and self._fn.name() == name:
            return self._fn
        k = len(self.coordinates)
        q, qd = ca.SX.sym("q", k), ca.SX.sym("qd", k)
        lengths = []
        for m in self.muscles:
            path = self.model.muscle(m).path_function
            lengths.append(path.length(*[q[self.coordinates.index(c)] for c in path.coordinates]))
        lmt = ca.vertcat(*lengths)
        dl = ca.jacobian(lmt, q)
        self._fn = ca.Function(name, [q, qd], [lmt, ca.mtimes(dl, qd), -dl], {"cse": True})
        return self._fn
