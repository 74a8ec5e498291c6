"""The result of a transcription: the NLP, its layout, and how to read solutions back.

:class:`Layout` says where each variable block sits in the NLP vector;
:class:`TranscribedNLP` holds the NLP expressions and bounds with guess building, unpacking
to physical trajectories, cost contributions, derived outputs and constraint violations.
Built by :func:`predgait.problem.nlp.transcribe`.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .ocp import CONTROL, PARAMETER, STATE, OptimalControlProblem, Var
from .transcription import Collocation


#: key of :meth:`TranscribedNLP.initial_guess` overrides holding collocation-point values
COLLOCATION = "@collocation"


def interp_rows(t_to: np.ndarray, t_from: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Each row of ``rows`` (labels × len(t_from), t_from increasing) linearly interpolated at
    ``t_to``: labels × len(t_to)."""
    return np.vstack([np.interp(t_to, t_from, r) for r in np.atleast_2d(rows)])


def resample_mesh(arr: np.ndarray, n_from: int, n_to: int, with_end: bool) -> np.ndarray:
    """Time-major ``arr`` (samples × labels) on mesh points k/n_from (k = 0 … n_from, or … n_from−1
    without the end point), linearly resampled in normalized time to labels × (n_to[+1])."""
    arr = np.asarray(arr, dtype=float)
    m = n_from + 1 if with_end else n_from
    if arr.shape[0] != m:
        raise ValueError(f"expected {m} samples, got {arr.shape[0]}")
    x0 = np.arange(m) / n_from
    x1 = np.arange(n_to + 1 if with_end else n_to) / n_to
    return interp_rows(x1, x0, arr.T)


@dataclass
class Layout:
    """Where each variable block sits, in the node vectors and in w."""

    blocks: dict[str, Var]
    node_slices: dict[str, slice]  # slice of the block inside x (state), u or p
    nx: int
    nu: int
    np_: int
    N: int
    d: int
    col_rows: tuple[int, ...] = ()  # rows of x (mesh state) that have collocation variables
    chains: dict = field(default_factory=dict)  # integrated state -> (derivative blocks..., control)

    @property
    def nxc(self) -> int:
        return len(self.col_rows)

    @property
    def n_w(self) -> int:
        return 1 + self.np_ + self.nx * (self.N + 1) + self.nxc * self.d * self.N + self.nu * self.N

    def w_slices(self) -> dict[str, slice]:
        o = 0
        out = {}
        for name, n in (("tf", 1), ("p", self.np_), ("X_mesh", self.nx * (self.N + 1)),
                        ("X_col", self.nxc * self.d * self.N), ("U", self.nu * self.N)):
            out[name] = slice(o, o + n)
            o += n
        return out


@dataclass
class TranscribedNLP:
    """The NLP ``min f(w) s.t. lbg ≤ g(w) ≤ ubg, lbw ≤ w ≤ ubw`` and how to read it back."""

    problem: OptimalControlProblem
    layout: Layout
    colloc: Collocation
    w: ca.MX
    f: ca.MX
    g: ca.MX
    lbw: np.ndarray
    ubw: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    constraint_blocks: list[tuple[str, slice]]
    cost_names: list[str]
    cost_function: ca.Function  # w -> per-term contributions (vector)
    outputs_function: ca.Function | None
    output_names: list[str] = field(default_factory=list)
    node_functions: dict = field(default_factory=dict)  # 'dynamics', 'path' (SX, per node)
    constraint_function: ca.Function | None = None  # g(w) with the structured Jacobian attached
    objective_function: ca.Function | None = None
    hessian_builder: object = None  # () -> Function nlp_hess_l(x, p, lam_f, lam_g) -> triu(∇²L)
    _hessian: ca.Function | None = None

    def hessian_function(self) -> ca.Function | None:
        """The structured exact Hessian of the Lagrangian (built on first use; see
        :mod:`predgait.problem.hessian`), in the form IPOPT's ``hess_lag`` option expects."""
        if self._hessian is None and self.hessian_builder is not None:
            self._hessian = self.hessian_builder()
        return self._hessian

    def solver_problem(self) -> dict:
        """``{'x', 'f', 'g'}`` for ``nlpsol``: the constraints carry the structured Jacobian
        (:func:`structured_jacobian`), so IPOPT's Jacobian costs a few node-Jacobian
        evaluations instead of one forward sweep per graph colour."""
        if self.constraint_function is None:
            return {"x": self.w, "f": self.f, "g": self.g}
        x = ca.MX.sym("w", self.w.sparsity())
        return {"x": x, "f": self.objective_function(x), "g": self.constraint_function(x)}

    # ------------------------------------------------------------------ guesses
    def initial_guess(self, overrides: dict[str, np.ndarray] | None = None, tf: float | None = None) -> np.ndarray:
        """Scaled w0 from the blocks' guesses; ``overrides`` maps block name → array.

        An override (or a block guess) is a vector (one value per label, constant in time) or
        an array (labels × N+1) of mesh-point values for states, (labels × N) or
        (labels × N+1) for controls. Collocation points of interval k take the value of mesh
        point k (the reference's rule), unless ``overrides[COLLOCATION]`` maps a state block to its
        values at the collocation points (labels × N·d, interval-major, as ``unpack``'s
        ``states_col``).
        """
        lay = self.layout
        overrides = overrides or {}
        N = lay.N
        Xm = np.zeros((lay.nx, N + 1))
        U = np.zeros((lay.nu, N))
        P = np.zeros(lay.np_)
        for name, var in lay.blocks.items():
            val = np.asarray(overrides.get(name, var.guess), dtype=float)
            sl = lay.node_slices[name]
            if var.kind == PARAMETER:
                P[sl] = val.reshape(-1) / var.scale
                continue
            if val.ndim == 1:
                val = np.repeat(val[:, None], N + 1, axis=1)
            if val.shape[0] != var.size:
                raise ValueError(f"guess for {name}: expected {var.size} rows, got {val.shape[0]}")
            if var.kind == STATE:
                if val.shape[1] != N + 1:
                    raise ValueError(f"guess for state {name}: expected {N + 1} columns, got {val.shape[1]}")
                Xm[sl, :] = val / var.scale[:, None]
            else:
                if val.shape[1] not in (N, N + 1):
                    raise ValueError(f"guess for control {name}: expected {N} columns, got {val.shape[1]}")
                U[sl, :] = val[:, :N] / var.scale[:, None]
        Xc = np.tile(Xm[list(lay.col_rows), :N], (1, lay.d))
        pos = {row: i for i, row in enumerate(lay.col_rows)}
        for name, val in (overrides.get(COLLOCATION) or {}).items():
            var, sl = lay.blocks[name], lay.node_slices[name]
            val = np.asarray(val, dtype=float)
            if var.kind != STATE or sl.start not in pos or val.shape != (var.size, N * lay.d):
                raise ValueError(f"collocation guess for {name}: expected a collocated state of "
                                 f"{var.size} × {N * lay.d} values")
            rm = val.reshape(var.size, N, lay.d).transpose(0, 2, 1).reshape(var.size, lay.d * N)
            Xc[[pos[r] for r in range(sl.start, sl.stop)], :] = rm / var.scale[:, None]
        t0 = float(self.problem.final_time.guess if tf is None else tf)
        return np.concatenate([[t0], P, Xm.ravel(order="F"), Xc.ravel(order="F"), U.ravel(order="F")])

    def collocation_times(self, n: int) -> np.ndarray:
        """Normalized times t/tf of the collocation points on a mesh of ``n`` intervals
        (interval-major, n·d values)."""
        return ((np.arange(n)[:, None] + self.colloc.tau[1:][None, :]) / n).reshape(-1)

    def resampled(self, w: np.ndarray, n_to: int) -> tuple[dict[str, np.ndarray], float]:
        """(block overrides, tf s) that carry the solution ``w`` onto a mesh of ``n_to`` intervals,
        for :meth:`initial_guess` of the same problem transcribed with ``n_to``: states and
        controls linearly resampled in normalized time t/tf, static parameters as they are."""
        sol = self.unpack(w)
        N = self.layout.N
        out = {n: resample_mesh(v.T, N, n_to, with_end=True) for n, v in sol["states"].items()}
        # collocated states: every sample (mesh and collocation points) interpolated at the new
        # mesh's collocation times, so the guess starts close to the collocation equations
        t_src = np.concatenate([np.arange(N + 1) / N, self.collocation_times(N)])
        order = np.argsort(t_src, kind="stable")
        t_to = self.collocation_times(n_to)
        col = {}
        for n, vc in sol["states_col"].items():
            if n in self.layout.chains:
                continue
            vals = np.hstack([sol["states"][n], vc])[:, order]
            col[n] = interp_rows(t_to, t_src[order], vals)
        out[COLLOCATION] = col
        out.update({n: resample_mesh(v.T, N, n_to, with_end=False) for n, v in sol["controls"].items()})
        out.update({n: np.asarray(v, dtype=float) for n, v in sol["parameters"].items()})
        return out, sol["tf"]

    # ------------------------------------------------------------------ read back
    def unpack(self, w: np.ndarray) -> dict:
        """Physical values: ``tf``, ``states`` (block → labels × N+1 at mesh points),
        ``states_col`` (block → labels × d·N, interval-major), ``controls`` (block → labels × N),
        ``parameters`` (block → vector), and the mesh times ``t_mesh`` (N+1,)."""
        lay = self.layout
        sl = lay.w_slices()
        w = np.asarray(w, dtype=float).reshape(-1)
        N, d = lay.N, lay.d
        tf = float(w[0])
        P = w[sl["p"]]
        Xm = w[sl["X_mesh"]].reshape((lay.nx, N + 1), order="F")
        Xcc = w[sl["X_col"]].reshape((lay.nxc, d * N), order="F")
        # r-major -> interval-major
        Xcc = Xcc.reshape(lay.nxc, d, N).transpose(0, 2, 1).reshape(lay.nxc, N * d)
        U = w[sl["U"]].reshape((lay.nu, N), order="F")
        Xc = np.zeros((lay.nx, N * d))
        Xc[list(lay.col_rows), :] = Xcc
        dt = np.tile(self.colloc.tau[1:], N) * (tf / N)  # time from the interval start (s)
        phys = {n: (Xm if v.kind == STATE else U) for n, v in lay.blocks.items() if v.kind != PARAMETER}
        out = {"tf": tf, "states": {}, "states_col": {}, "controls": {}, "parameters": {},
               "t_mesh": np.linspace(0.0, tf, N + 1)}
        for name, var in lay.blocks.items():
            s = lay.node_slices[name]
            if var.kind == STATE:
                out["states"][name] = Xm[s] * var.scale[:, None]
                if name in lay.chains:  # integrated exactly: x(t_k + dt) = Σ dt^m/m! · x^(m)_k
                    val = np.repeat(Xm[s, :N] * var.scale[:, None], d, axis=1)
                    fact = 1.0
                    for m, blk in enumerate(lay.chains[name], start=1):
                        fact *= m
                        b = lay.blocks[blk]
                        src = phys[blk][lay.node_slices[blk], :N] * b.scale[:, None]
                        val = val + np.repeat(src, d, axis=1) * dt[None, :] ** m / fact
                    out["states_col"][name] = val
                else:
                    out["states_col"][name] = Xc[s] * var.scale[:, None]
            elif var.kind == CONTROL:
                out["controls"][name] = U[s] * var.scale[:, None]
            else:
                out["parameters"][name] = P[s] * var.scale
        h = tf / N
        out["t_col"] = (np.arange(N)[:, None] * h + self.colloc.tau[1:][None, :] * h).reshape(-1)
        return out

    def cost_contributions(self, w: np.ndarray) -> dict[str, float]:
        """Each cost term's contribution to the objective at ``w``."""
        vals = np.asarray(self.cost_function(w)).reshape(-1)
        return {n: float(v) for n, v in zip(self.cost_names, vals)}

    def outputs(self, w: np.ndarray) -> dict[str, np.ndarray]:
        """Derived quantities (name → n × N) at the mesh points k = 0 … N−1."""
        if self.outputs_function is None:
            return {}
        res = self.outputs_function(w)
        res = res if isinstance(res, (list, tuple)) else [res]
        return {n: np.asarray(v) for n, v in zip(self.output_names, res)}

    def constraint_violation(self, w: np.ndarray, g: np.ndarray | None = None) -> dict[str, float]:
        """Max violation per constraint block (physical units of the residuals)."""
        if g is None:
            g = np.asarray(ca.Function("g", [self.w], [self.g])(w)).reshape(-1)
        viol = np.maximum(self.lbg - g, 0) + np.maximum(g - self.ubg, 0)
        return {name: float(viol[s].max()) if s.stop > s.start else 0.0 for name, s in self.constraint_blocks}

    @property
    def n_variables(self) -> int:
        return self.layout.n_w

    @property
    def n_constraints(self) -> int:
        return int(self.lbg.size)
