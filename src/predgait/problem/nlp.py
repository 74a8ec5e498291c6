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

import casadi as ca
import numpy as np

from .hessian import structured_hessian
from .jacobian import structured_jacobian
from .ocp import CONTROL, PARAMETER, STATE, BoundaryContext, OptimalControlProblem, Var, concat
from .transcribed import Layout, TranscribedNLP
from .transcription import radau

__all__ = ["transcribe", "Layout", "TranscribedNLP"]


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
               node_options: dict | None = None, compiled: bool = False) -> TranscribedNLP:
    """Transcribe ``problem`` on ``N`` mesh intervals with Radau points of ``degree``.

    ``parallelization`` is CasADi's map mode for the per-node functions: ``'serial'``,
    ``'thread'`` (``n_threads`` workers) or ``'openmp'``. ``compiled``: evaluate the node functions
    as C code compiled once and cached by content (:mod:`predgait.problem.codegen`).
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
        if compiled:
            from .codegen import compiled as compile_fn

            fn = compile_fn(fn)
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


#: memory per NLP variable of a solve (bytes): the child's N = 150 problem (159 818 variables) peaked
#: at 1.16-1.35 GiB (benchmarks/README.md), about 8.5 KiB per variable; rounded up
BYTES_PER_VARIABLE = 10 * 1024


def estimated_variables(ocp, N: int, degree: int = 3) -> int:
    """The NLP's number of variables for ``N`` intervals of Radau degree ``degree``, from the
    problem's variable blocks, without building it: states at N + 1 mesh and N·degree
    collocation points, controls per interval, static parameters once."""
    n = 0
    for v in ocp.variables():
        size = len(v.labels)
        n += size * (N + 1 + N * degree) if v.kind == "state" else size * N if v.kind == "control" else size
    return n + 1   # the final time


def check_memory(ocp, N: int, degree: int = 3, available_bytes: int | None = None) -> None:
    """ConfigError naming ``problem.mesh_intervals`` when the solve would need more memory than
    the machine has available (:data:`BYTES_PER_VARIABLE` per variable)."""
    from ..errors import ConfigError

    avail = available_bytes if available_bytes is not None else _available_memory()
    need = estimated_variables(ocp, N, degree) * BYTES_PER_VARIABLE
    if avail is not None and need > avail:
        raise ConfigError("problem.mesh_intervals", f"N = {N} needs about {need / 2**30:.1f} GiB, more than the "
                                                    f"{avail / 2**30:.1f} GiB of memory available")


def _available_memory() -> int | None:
    """MemAvailable of /proc/meminfo (bytes), or None where it cannot be read."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None
