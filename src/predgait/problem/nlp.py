"""Transcription of an :class:`~predgait.problem.ocp.OptimalControlProblem` into an NLP.

Direct collocation on N uniform intervals of length h = tf/N, Radau points of degree d
(default 3). Controls are piecewise constant. Dynamics hold at the collocation points; path
constraints and cost integrands are evaluated at the mesh point that starts each interval
(k = 0 … N−1), so the cost quadrature is Σ_k h·L_k (the reference's left-rectangle rule:
its Radau weights sum to one over mesh-point values).

NLP variables are scaled (physical / scale) except the final time:
``w = [tf, p̂, vec(X̂_mesh), vec(X̂_col), vec(Û)]`` with X̂_mesh (nx × N+1),
X̂_col (nx × dN, grouped by collocation index: all r = 1 points, then all r = 2, …)
and Û (nu × N).

Per-node physics is built once as CasADi SX functions and *mapped* over the nodes, so the
NLP graph stays small and evaluation can run on several threads.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .ocp import CONTROL, PARAMETER, STATE, BoundaryContext, OptimalControlProblem, Var, concat
from .hessian import structured_hessian
from .jacobian import structured_jacobian
from .transcription import Collocation, radau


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
        point k (the reference's rule).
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
        t0 = float(self.problem.final_time.guess if tf is None else tf)
        return np.concatenate([[t0], P, Xm.ravel(order="F"), Xc.ravel(order="F"), U.ravel(order="F")])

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


def _count_from(blocks: list, start_row: int) -> int:
    """How many of ``blocks`` (name, expr, lb, ub) start at or after row ``start_row``."""
    o, n = 0, 0
    for b in blocks:
        if o >= start_row:
            n += 1
        o += int(b[1].numel())
    return n


def _integrator_chains(states: list[Var], controls: list[Var]) -> dict[str, tuple[str, ...]]:
    """For each state with a ``derivative`` block: the chain of blocks x' , x'', …, ending in a control."""
    by_name = {v.name: v for v in states + controls}
    chains = {}
    for v in states:
        if v.derivative is None:
            continue
        chain, cur = [], v
        while cur.kind == STATE and cur.derivative is not None:
            nxt = by_name.get(cur.derivative)
            if nxt is None:
                raise ValueError(f"state {cur.name}: derivative block {cur.derivative!r} does not exist")
            if nxt.size != v.size:
                raise ValueError(f"state {cur.name}: derivative block {nxt.name} has {nxt.size} entries, not {v.size}")
            if nxt.name in chain or nxt.name == v.name or len(chain) > 8:
                raise ValueError(f"state {v.name}: derivative blocks form a cycle")
            chain.append(nxt.name)
            cur = nxt
        if cur.kind != CONTROL:
            raise ValueError(f"state {v.name}: its derivative chain must end in a control, ends in {cur.name}")
        chains[v.name] = tuple(chain)
    return chains


def _node_symbols(blocks: list[Var], prefix: str) -> tuple[ca.SX, dict[str, ca.SX], dict[str, slice]]:
    n = sum(b.size for b in blocks)
    sym = ca.SX.sym(prefix, n)
    values, slices = {}, {}
    o = 0
    for b in blocks:
        s = slice(o, o + b.size)
        values[b.name] = sym[o:o + b.size] * ca.DM(b.scale)
        slices[b.name] = s
        o += b.size
    return sym, values, slices


def transcribe(problem: OptimalControlProblem, N: int, degree: int = 3,
               parallelization: str = "thread", n_threads: int = 2,
               node_options: dict | None = None) -> TranscribedNLP:
    """Transcribe ``problem`` on ``N`` mesh intervals with Radau points of ``degree``.

    ``parallelization`` is CasADi's map mode for the per-node functions: ``'serial'``,
    ``'thread'`` (``n_threads`` workers) or ``'openmp'``.
    """
    if N < 2:
        raise ValueError("need at least 2 mesh intervals")
    col = radau(degree)
    d = degree
    states = problem.variables(STATE)
    controls = problem.variables(CONTROL)
    params = problem.variables(PARAMETER)
    chains = _integrator_chains(states, controls)
    col_states = [v for v in states if v.name not in chains]
    xs, xvals, _ = _node_symbols(col_states, "x")
    xms, xmvals, xsl = _node_symbols(states, "xm")
    us, uvals, usl = _node_symbols(controls, "u")
    ps, pvals, psl = _node_symbols(params, "p")
    data_names = sorted(problem.data)
    dsyms = {n: ca.SX.sym(f"data_{n}", np.asarray(problem.data[n]).shape[0]) for n in data_names}
    dsym = ca.vertcat(*[dsyms[n] for n in data_names]) if data_names else ca.SX.sym("data", 0)

    col_rows = tuple(i for v in col_states for i in range(xsl[v.name].start, xsl[v.name].stop))
    layout = Layout(blocks={v.name: v for v in states + controls + params},
                    node_slices={**xsl, **usl, **psl}, nx=xms.numel(), nu=us.numel(), np_=ps.numel(), N=N, d=d,
                    col_rows=col_rows, chains=chains)

    # --- per-node functions -------------------------------------------------------------
    mesh_ctx = problem.context({**xmvals, **uvals, **pvals}, "mesh", data=dsyms)
    col_ctx = problem.context({**xvals, **uvals, **pvals}, "collocation", mesh=mesh_ctx)
    derivs: dict[str, ca.SX] = {}
    for p in problem.pieces:
        for name, expr in p.dynamics(col_ctx).items():
            if name in derivs:
                raise ValueError(f"state {name!r} has dynamics from two pieces")
            derivs[name] = expr
    missing = [v.name for v in col_states if v.name not in derivs]
    if missing:
        raise ValueError(f"states without dynamics: {missing}")
    twice = [n for n in derivs if n in chains]
    if twice:
        raise ValueError(f"states {twice} declare a derivative block and also get dynamics from a piece")
    xdot = ca.vertcat(*[derivs[v.name] / ca.DM(v.scale) for v in col_states]) if col_states else ca.SX(0, 1)
    nopts = dict(node_options or {})
    f_dyn = ca.Function("dynamics", [xs, xms, us, ps], [xdot], nopts)

    path_mesh_ctx = problem.context({**xmvals, **uvals, **pvals}, "mesh", data=dsyms)
    cons, cost_terms, outputs = [], [], {}
    for p in problem.pieces:
        cons.extend(p.path(path_mesh_ctx))
        cost_terms.extend(p.cost(path_mesh_ctx))
        if hasattr(p, "outputs"):
            outputs.update(p.outputs(path_mesh_ctx))
    g_path = ca.vertcat(*[ca.vec(c.expr) for c in cons]) if cons else ca.SX(0, 1)
    L = ca.vertcat(*[c.value for c in cost_terms]) if cost_terms else ca.SX(0, 1)
    f_path = ca.Function("path", [xms, us, ps, dsym], [g_path, L], nopts)

    # --- NLP symbols ---------------------------------------------------------------------
    tf = ca.MX.sym("tf")
    P = ca.MX.sym("P", layout.np_)
    Xm = ca.MX.sym("X_mesh", layout.nx, N + 1)
    Xc = ca.MX.sym("X_col", layout.nxc, d * N)
    U = ca.MX.sym("U", layout.nu, N)
    w = ca.vertcat(tf, P, ca.vec(Xm), ca.vec(Xc), ca.vec(U))
    h = tf / N
    Xm0 = Xm[:, :N]
    Xm0c = Xm0[list(col_rows), :]
    Xcr = [Xc[:, r * N:(r + 1) * N] for r in range(d)]

    def mapped(fn: ca.Function, n: int) -> ca.Function:
        if parallelization == "serial":
            return fn.map(n)
        return fn.map(n, parallelization, n_threads)

    F = mapped(f_dyn, d * N)(Xc, ca.repmat(Xm0, 1, d), ca.repmat(U, 1, d), ca.repmat(P, 1, d * N))
    g_blocks: list[tuple[str, ca.MX, np.ndarray, np.ndarray]] = []
    coll = []
    for r in range(d):
        lhs = h * F[:, r * N:(r + 1) * N]
        rhs = col.C[0, r + 1] * Xm0c
        for j in range(d):
            rhs = rhs + col.C[j + 1, r + 1] * Xcr[j]
        coll.append(ca.vec(lhs - rhs))
    coll = ca.vertcat(*coll)
    g_blocks.append(("collocation", coll, np.zeros(coll.numel()), np.zeros(coll.numel())))

    data_mat = np.vstack([np.asarray(problem.data[n], dtype=float) for n in data_names]) if data_names \
        else np.zeros((0, N))
    if data_mat.shape[1] != N:
        raise ValueError(f"problem data must have N = {N} columns, got {data_mat.shape[1]}")
    G, Lk = mapped(f_path, N)(Xm0, U, ca.repmat(P, 1, N), ca.DM(data_mat))
    o = 0
    for c in cons:
        n = int(c.expr.numel())
        lo = np.broadcast_to(np.asarray(c.lower, dtype=float).reshape(-1), (n,)) if np.size(c.lower) in (1, n) else None
        up = np.broadcast_to(np.asarray(c.upper, dtype=float).reshape(-1), (n,)) if np.size(c.upper) in (1, n) else None
        if lo is None or up is None:
            raise ValueError(f"constraint {c.name}: bounds do not match its size {n}")
        blk = G[o:o + n, :]
        g_blocks.append((c.name, ca.vec(blk), np.tile(lo, N), np.tile(up, N)))
        o += n
    n_structured = sum(int(b[1].numel()) for b in g_blocks)  # collocation + path rows
    end = col.D[0] * Xm0c
    for j in range(d):
        end = end + col.D[j + 1] * Xcr[j]
    cont = ca.vec(Xm[list(col_rows), 1:] - end)
    g_blocks.append(("continuity", cont, np.zeros(cont.numel()), np.zeros(cont.numel())))

    # boundary constraints
    scales_x = np.concatenate([v.scale for v in states])
    Xm_phys = Xm * ca.repmat(ca.DM(scales_x), 1, N + 1)
    mesh_blocks = {v.name: Xm_phys[xsl[v.name], :] for v in states}
    par_blocks = {v.name: P[psl[v.name]] * ca.DM(v.scale) for v in params}
    bctx = BoundaryContext(mesh_blocks, par_blocks, tf, {v.name: v.labels for v in states})
    for v in states:  # periodicity of the marked entries (scaled)
        if v.periodic:
            idx = [xsl[v.name].start + v.labels.index(lab) for lab in v.periodic]
            per = Xm[idx, N] - Xm[idx, 0]
            g_blocks.append((f"periodicity.{v.name}", per, np.zeros(len(idx)), np.zeros(len(idx))))
    n_linear = sum(int(b[1].numel()) for b in g_blocks)  # + continuity and periodicity (linear in w)
    # states integrated exactly over each interval: x_{k+1} = x_k + Σ_m h^m/m!·x^(m)_k
    scales_u = concat(controls, "scale")
    U_phys = U * ca.repmat(ca.DM(scales_u), 1, N) if controls else U
    phys = {**{v.name: Xm_phys[xsl[v.name], :N] for v in states},
            **{v.name: U_phys[usl[v.name], :] for v in controls}}
    for name, chain in chains.items():
        v = layout.blocks[name]
        step, fact = 0, 1.0
        for m, blk in enumerate(chain, start=1):
            fact *= m
            step = step + phys[blk] * (h ** m / fact)
        res = (mesh_blocks[name][:, 1:] - mesh_blocks[name][:, :N] - step) / ca.repmat(ca.DM(v.scale), 1, N)
        g_blocks.append((f"integration.{name}", ca.vec(res), np.zeros(v.size * N), np.zeros(v.size * N)))
    for p in problem.pieces:
        for c in p.boundary(bctx):
            n = int(c.expr.numel())
            g_blocks.append((c.name, ca.vec(c.expr), np.broadcast_to(np.asarray(c.lower, float), (n,)).copy(),
                             np.broadcast_to(np.asarray(c.upper, float), (n,)).copy()))

    # cost
    dist = problem.distance(bctx) if problem.distance is not None else None
    contribs = []
    for i, c in enumerate(cost_terms):
        term = c.weight * h * ca.sum2(Lk[i, :])
        if c.per_distance:
            if dist is None:
                raise ValueError(f"cost term {c.name} is per distance but the problem has no distance")
            term = term / dist
        contribs.append(term)
    contrib_vec = ca.vertcat(*contribs) if contribs else ca.MX(0, 1)
    f = ca.sum1(contrib_vec) if contribs else ca.MX(0)

    g = ca.vertcat(*[b[1] for b in g_blocks])
    lbg = np.concatenate([b[2] for b in g_blocks])
    ubg = np.concatenate([b[3] for b in g_blocks])
    blocks_idx = []
    o = 0
    for b in g_blocks:
        n = int(b[1].numel())
        blocks_idx.append((b[0], slice(o, o + n)))
        o += n

    # variable bounds
    fmin, fmax = problem.final_time.lower, problem.final_time.upper
    lbw = [np.array([fmin]), concat(params, "lower") / concat(params, "scale") if params else np.zeros(0)]
    ubw = [np.array([fmax]), concat(params, "upper") / concat(params, "scale") if params else np.zeros(0)]
    xl = concat(states, "lower") / scales_x
    xu = concat(states, "upper") / scales_x
    ul = concat(controls, "lower") / concat(controls, "scale")
    uu = concat(controls, "upper") / concat(controls, "scale")
    cr = list(col_rows)
    lbw += [np.tile(xl, N + 1), np.tile(xl[cr], d * N), np.tile(ul, N)]
    ubw += [np.tile(xu, N + 1), np.tile(xu[cr], d * N), np.tile(uu, N)]

    jac = structured_jacobian(f_dyn, f_path, F, h, col, N, layout, Xm, Xc, U, P, ca.DM(data_mat),
                              mapped, [int(c.expr.numel()) for c in cons])
    # continuity and periodicity are linear: their Jacobian is a constant, computed once
    lin_rows, o = [], 0
    for b in g_blocks:  # differentiate the linear blocks' own expressions (no nonlinear nodes in them)
        if n_structured <= o < n_linear:
            lin_rows.append(b[1])
        o += int(b[1].numel())
    lin = ca.Function("jac_linear", [w], [ca.jacobian(ca.vertcat(*lin_rows), w)])(np.ones(w.numel()))
    nonlin_rows = [b[1] for b in g_blocks[len(g_blocks) - _count_from(g_blocks, n_linear):]]
    g_nonlin = ca.vertcat(*nonlin_rows) if nonlin_rows else ca.MX(0, 1)
    jac = ca.vertcat(jac, ca.MX(ca.DM(lin)), ca.jacobian(g_nonlin, w))
    g_fn = ca.Function("constraints", [w], [g], {"custom_jacobian": ca.Function("jac_constraints", [w, ca.MX.sym(
        "g_out", g.sparsity())], [jac]), "jac_penalty": 0})

    def build_hessian() -> ca.Function:
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", g.numel())
        H = structured_hessian(
            f_dyn=f_dyn, f_path=f_path, weights=[c.weight for c in cost_terms],
            per_distance=[c.per_distance for c in cost_terms], layout=layout, N=N, w=w, tf=tf, Xm=Xm, Xc=Xc,
            U=U, P=P, data=ca.DM(data_mat), mapped=mapped, path_sizes=[int(c.expr.numel()) for c in cons],
            distance=dist, boundary=g_nonlin, lam_f=lam_f, lam_g=lam_g, n_coll=int(coll.numel()),
            n_path_rows=n_structured - int(coll.numel()), n_boundary_start=n_linear)
        return ca.Function("nlp_hess_l", [w, ca.MX.sym("p", 0), lam_f, lam_g], [ca.triu(H)])

    out_fn, out_names = None, []
    if outputs:
        out_names = list(outputs)
        f_out = ca.Function("outputs", [xms, us, ps, dsym], [outputs[n] for n in out_names])
        res = mapped(f_out, N)(Xm0, U, ca.repmat(P, 1, N), ca.DM(data_mat))
        res = res if isinstance(res, (list, tuple)) else [res]
        out_fn = ca.Function("outputs_w", [w], list(res))

    return TranscribedNLP(problem=problem, layout=layout, colloc=col, w=w, f=f, g=g,
                          lbw=np.concatenate(lbw), ubw=np.concatenate(ubw), lbg=lbg, ubg=ubg,
                          constraint_blocks=blocks_idx, cost_names=[c.name for c in cost_terms],
                          cost_function=ca.Function("cost_terms", [w], [contrib_vec]),
                          outputs_function=out_fn, output_names=out_names,
                          node_functions={"dynamics": f_dyn, "path": f_path}, constraint_function=g_fn,
                          objective_function=ca.Function("objective", [w], [f]), hessian_builder=build_hessian)
