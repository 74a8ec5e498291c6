"""An optimal control problem assembled from small pieces.

The *problem* (this module) is declarative: variables with bounds, scales and guesses;
dynamics; path constraints; cost terms; boundary constraints. It knows nothing of IPOPT.
:mod:`predgait.problem.nlp` transcribes it (Radau collocation) into an NLP, and
:mod:`predgait.solve` solves that NLP.

A :class:`Piece` contributes any of:

* ``variables()``: :class:`Var` blocks (states, controls, static parameters);
* ``provide(ctx)``: derived quantities, registered lazily on a :class:`NodeContext`
  (e.g. muscle forces from activations), so other pieces can ask for them by name;
* ``dynamics(ctx)``: time derivatives (physical units) of some of the states;
* ``path(ctx)``: :class:`Constraint` rows at each mesh point (k = 0 … N−1);
* ``cost(ctx)``: :class:`CostTerm` integrands at each mesh point;
* ``boundary(bctx)``: constraints on whole trajectories (periodicity, average speed).

Quantities in a context are **physical** (unscaled); the transcription does the scaling.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Iterable, Sequence

import casadi as ca
import numpy as np

from ..errors import ConfigError

STATE, CONTROL, PARAMETER = "state", "control", "parameter"


@dataclass
class Var:
    """A block of decision variables.

    ``lower``, ``upper`` and ``scale`` are in physical units, one entry per label; the NLP
    variable is the physical value divided by ``scale``. ``guess`` is either one value per
    label or an array (labels × N+1) at the mesh points. ``periodic`` marks the state entries
    (by label) that must be equal at the start and the end of the horizon.
    """

    name: str
    kind: str
    labels: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    scale: np.ndarray
    guess: np.ndarray
    periodic: tuple[str, ...] = ()
    derivative: str | None = None

    def __post_init__(self):
        n = len(self.labels)
        self.lower = _broadcast(self.lower, n, f"{self.name}.lower")
        self.upper = _broadcast(self.upper, n, f"{self.name}.upper")
        self.scale = _broadcast(self.scale, n, f"{self.name}.scale")
        g = np.asarray(self.guess, dtype=float)
        self.guess = _broadcast(g, n, f"{self.name}.guess") if g.ndim < 2 else g
        if self.kind not in (STATE, CONTROL, PARAMETER):
            raise ValueError(f"variable block {self.name}: unknown kind {self.kind!r}")
        if self.derivative is not None and self.kind != STATE:
            raise ValueError(f"variable block {self.name}: only states have a derivative block")
        if np.any(self.lower > self.upper):
            bad = [lab for lab, lo, up in zip(self.labels, self.lower, self.upper) if lo > up]
            raise ConfigError(f"bounds.{self.name}", f"lower bound above upper bound for {bad}")
        if np.any(self.scale <= 0) or not np.all(np.isfinite(self.scale)):
            raise ConfigError(f"scale.{self.name}", "scales must be positive and finite")
        unknown = set(self.periodic) - set(self.labels)
        if unknown:
            raise ValueError(f"variable block {self.name}: periodic labels {sorted(unknown)} not in block")

    @property
    def size(self) -> int:
        return len(self.labels)


def _broadcast(v, n: int, what: str) -> np.ndarray:
    a = np.asarray(v, dtype=float).reshape(-1)
    if a.size == 1:
        a = np.full(n, float(a[0]))
    if a.size != n:
        raise ValueError(f"{what}: expected {n} values, got {a.size}")
    return a


@dataclass
class Constraint:
    """``lower ≤ expr ≤ upper`` (vectors; equal bounds make an equality)."""

    name: str
    expr: ca.SX
    lower: np.ndarray | float = 0.0
    upper: np.ndarray | float = 0.0


@dataclass
class CostTerm:
    """An integrand ``weight · value`` at mesh points.

    With ``per_distance`` the term is divided by the distance travelled over the horizon.
    """

    name: str
    value: ca.SX
    weight: float
    per_distance: bool = True


class NodeContext:
    """Symbolic quantities at one node (a mesh or collocation point), in physical units.

    Variables are available by block name. Pieces register *providers* for derived quantities;
    a provider runs the first time its quantity is asked for, so a function that needs only
    a few quantities (the collocation dynamics) does not build the rest.
    """

    def __init__(self, values: dict[str, ca.SX], where: str, mesh: "NodeContext | None" = None,
                 data: dict[str, ca.SX] | None = None):
        self._values = dict(values)
        self._providers: dict[str, Callable[["NodeContext"], object]] = {}
        self.where = where  # 'mesh' or 'collocation'
        self.mesh = mesh  # at a collocation point: the context of its interval's mesh point
        self.data = data or {}

    def provide(self, name: str, fn: Callable[["NodeContext"], object]) -> None:
        if name in self._providers or name in self._values:
            raise ValueError(f"quantity {name!r} is provided twice")
        self._providers[name] = fn

    def has(self, name: str) -> bool:
        return name in self._values or name in self._providers

    def __getitem__(self, name: str):
        if name not in self._values:
            if name not in self._providers:
                raise KeyError(f"no quantity {name!r} in this problem (known: {sorted(self.known())})")
            self._values[name] = self._providers[name](self)
        return self._values[name]

    def known(self) -> list[str]:
        return list(self._values) + list(self._providers)


class BoundaryContext:
    """Whole trajectories (physical units) for boundary constraints.

    ``mesh(name)`` is the (labels × N+1) matrix of a state block at the mesh points,
    ``param(name)`` a static parameter block, ``tf`` the final time (s).
    """

    def __init__(self, mesh: dict[str, ca.MX], params: dict[str, ca.MX], tf: ca.MX,
                 labels: dict[str, tuple[str, ...]]):
        self._mesh = mesh
        self._params = params
        self.tf = tf
        self.labels = labels

    def mesh(self, name: str) -> ca.MX:
        return self._mesh[name]

    def row(self, name: str, label: str) -> ca.MX:
        return self._mesh[name][self.labels[name].index(label), :]

    def param(self, name: str) -> ca.MX:
        return self._params[name]


class Piece:
    """Base class of problem pieces; override what the piece contributes."""

    name = "piece"

    def variables(self) -> Sequence[Var]:
        return ()

    def provide(self, ctx: NodeContext) -> None:
        return None

    def dynamics(self, ctx: NodeContext) -> dict[str, ca.SX]:
        return {}

    def path(self, ctx: NodeContext) -> Sequence[Constraint]:
        return ()

    def cost(self, ctx: NodeContext) -> Sequence[CostTerm]:
        return ()

    def boundary(self, bctx: BoundaryContext) -> Sequence[Constraint]:
        return ()


@dataclass
class FinalTime:
    """Free final time bounds and guess (s)."""

    lower: float
    upper: float
    guess: float

    def __post_init__(self):
        if not (0 < self.lower <= self.guess <= self.upper):
            raise ConfigError("final_time", f"need 0 < lower <= guess <= upper, got "
                                            f"[{self.lower}, {self.upper}] guess {self.guess}")


@dataclass
class OptimalControlProblem:
    """Pieces, a final time, and the distance travelled (for per-distance cost terms).

    ``distance(bctx)`` returns the symbolic distance (m) that per-distance cost terms are
    divided by; ``data`` holds per-mesh-point reference data (name → array (n × N)) that
    pieces read from ``ctx.data`` (e.g. tracking references).
    """

    pieces: list[Piece]
    final_time: FinalTime
    distance: Callable[[BoundaryContext], ca.MX] | None = None
    data: dict[str, np.ndarray] = field(default_factory=dict)

    def variables(self, kind: str | None = None) -> list[Var]:
        out: list[Var] = []
        for p in self.pieces:
            out.extend(v for v in p.variables() if kind is None or v.kind == kind)
        names = [v.name for v in out]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise ValueError(f"variable blocks defined twice: {sorted(dup)}")
        return out

    def piece(self, name: str) -> Piece:
        for p in self.pieces:
            if p.name == name:
                return p
        raise KeyError(name)

    def context(self, values: dict[str, ca.SX], where: str, mesh: NodeContext | None = None,
                data: dict[str, ca.SX] | None = None) -> NodeContext:
        ctx = NodeContext(values, where, mesh, data)
        for p in self.pieces:
            p.provide(ctx)
        return ctx


def concat(blocks: Iterable[Var], attr: str) -> np.ndarray:
    arrays = [getattr(b, attr) for b in blocks]
    return np.concatenate(arrays) if arrays else np.zeros(0)
