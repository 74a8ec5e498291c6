"""The constraint Jacobian of a collocation NLP, assembled from per-node Jacobians.

CasADi's generic Jacobian of a mapped node function needs one forward sweep over all nodes
per colour of the Jacobian's sparsity graph (hundreds for a musculoskeletal node), each
sweep costing a full node evaluation. The sparse symbolic Jacobian of a *single* node is a
few times the cost of the node itself, so evaluating it at every node (mapped) and placing
the blocks is one to two orders of magnitude cheaper. This module does that placement for
the collocation and path rows; the remaining rows (continuity, periodicity, boundary) are
linear or few and keep CasADi's own Jacobian.

Layout (see :mod:`predgait.problem.nlp`): ``w = [tf, p̂, vec(X̂_mesh), vec(X̂_col), vec(Û)]``;
collocation rows are grouped by collocation index r, then interval k, then state; path rows
by interval k, then constraint row.
"""
from __future__ import annotations

import casadi as ca


def _blocks(M: ca.MX, n: int, width: int) -> list[ca.MX]:
    """Split a horizontally stacked matrix into its n blocks of ``width`` columns."""
    return [M[:, k * width:(k + 1) * width] for k in range(n)]


def _diag(M: ca.MX, n: int, width: int) -> ca.MX:
    return ca.diagcat(*_blocks(M, n, width)) if width else ca.MX(M.size1() * n, 0)


def _stack(M: ca.MX, n: int, width: int) -> ca.MX:
    return ca.vertcat(*_blocks(M, n, width)) if width else ca.MX(M.size1() * n, 0)


def structured_jacobian(f_dyn: ca.Function, f_path: ca.Function, F: ca.MX, h: ca.MX, col, N: int, layout,
                        Xm: ca.MX, Xc: ca.MX, U: ca.MX, P: ca.MX, data: ca.DM, mapped,
                        path_sizes: list[int]) -> ca.MX:
    """d[collocation rows; path rows]/dw as an MX expression of the NLP symbols.

    ``f_dyn(x_col, x_mesh, u, p) -> ẋ̂`` and ``f_path(x_mesh, u, p, data) -> (g, L)`` are the
    SX node functions, ``F`` the mapped dynamics at all collocation points (nx × dN),
    ``mapped(fn, n)`` maps a node function the way the transcription does, ``path_sizes``
    the row counts of the path constraints in the order of the node function's output (the
    NLP stacks each constraint over all nodes before the next constraint).
    """
    n_path = sum(path_sizes)
    nx, nu, npar, d, nxc = layout.nx, layout.nu, layout.np_, layout.d, layout.nxc
    xs, xms, us, ps = (ca.SX.sym(n, f_dyn.size_in(i)) for i, n in enumerate(("x", "xm", "u", "p")))
    xdot = f_dyn(xs, xms, us, ps)
    jd = ca.Function("jac_dynamics_node", [xs, xms, us, ps],
                     [ca.jacobian(xdot, xs), ca.jacobian(xdot, xms), ca.jacobian(xdot, us), ca.jacobian(xdot, ps)])
    dsym = ca.SX.sym("data", f_path.size_in(3))
    gp = f_path(xms, us, ps, dsym)[0]
    jp = ca.Function("jac_path_node", [xms, us, ps, dsym],
                     [ca.jacobian(gp, xms), ca.jacobian(gp, us), ca.jacobian(gp, ps)])

    Xm0 = Xm[:, :N]
    dN = d * N
    n_coll = nxc * dN
    Pxm, Pu, Pp = mapped(jp, N)(Xm0, U, ca.repmat(P, 1, N), data)
    n_p = n_path * N
    path = ca.horzcat(ca.MX(n_p, 1), _stack(Pp, N, npar), ca.horzcat(_diag(Pxm, N, nx), ca.MX(n_p, nx)),
                      ca.MX(n_p, nxc * dN), _diag(Pu, N, nu))
    perm, o = [], 0
    for n in path_sizes:  # row of vec(G) (node-major) for each row of g (constraint-major)
        perm += [k * n_path + o + i for k in range(N) for i in range(n)]
        o += n
    path = path[perm, :]
    if nxc == 0:
        return path
    Jxc, Jxm, Ju, Jp = mapped(jd, dN)(Xc, ca.repmat(Xm0, 1, d), ca.repmat(U, 1, d), ca.repmat(P, 1, dN))
    eye = ca.DM.eye(nxc * N)
    select = ca.DM(ca.Sparsity.triplet(nxc, nx, list(range(nxc)), list(layout.col_rows)), 1.0)
    C = col.C
    # collocation: h·F_r − Σ_j C[j, r]·X_j, r = 1..d (X_0 = mesh state)
    c_tf = ca.vec(F) / N
    c_p = h * _stack(Jp, dN, npar)
    c_xm = ca.vertcat(*[h * _diag(Jxm[:, r * N * nx:(r + 1) * N * nx], N, nx) for r in range(d)])
    c_xm = c_xm - ca.kron(ca.DM(C[0, 1:].reshape(d, 1)), ca.kron(ca.DM.eye(N), select))
    c_xm = ca.horzcat(c_xm, ca.MX(n_coll, nx))  # last mesh point: no collocation row
    c_xc = h * _diag(Jxc, dN, nxc) - ca.kron(ca.DM(C[1:, 1:].T), eye)
    c_u = ca.vertcat(*[h * _diag(Ju[:, r * N * nu:(r + 1) * N * nu], N, nu) for r in range(d)])
    coll = ca.horzcat(c_tf, c_p, c_xm, c_xc, c_u)
    return ca.vertcat(coll, path)
