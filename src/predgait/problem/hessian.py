"""The exact Hessian of the Lagrangian of a collocation NLP, assembled from per-node Hessians.

Like :mod:`predgait.problem.jacobian`, CasADi's own second derivatives through mapped node
functions cost one sweep per colour; the sparse symbolic Hessian of a single node is cheap,
so it is mapped over the nodes and placed with constant selection matrices::

    ∇²L = Σ_k S_kᵀ H_k S_k  (path constraints and cost terms at mesh point k)
        + h·Σ_j S_jᵀ H_j S_j (collocation equations at collocation point j)
        + cross terms of the global factors (tf through h; tf and the distance D in h/D)
        + CasADi's Hessian of the few boundary constraints.

The cost is ``f = Σ_k [c₁·S(z_k) + c₂·T(z_k)]`` with ``c₁ = h/D`` (per-distance terms, S) and
``c₂ = h`` (other terms, T); z_k = (x_k, u_k, p) at mesh point k.
"""
from __future__ import annotations

import casadi as ca
import numpy as np


def _selection(n_rows_per_node: int, columns_of_node, n_nodes: int, n_w: int) -> ca.DM:
    """Constant 0/1 matrix (n_nodes·n_rows_per_node × n_w) stacking each node's variables."""
    rows, cols = [], []
    for k in range(n_nodes):
        c = columns_of_node(k)
        rows.extend(range(k * n_rows_per_node, (k + 1) * n_rows_per_node))
        cols.extend(c)
    return ca.DM(ca.Sparsity.triplet(n_nodes * n_rows_per_node, n_w, rows, cols), 1.0)


def _blockdiag(M: ca.MX, n: int, width: int) -> ca.MX:
    return ca.diagcat(*[M[:, k * width:(k + 1) * width] for k in range(n)])


def structured_hessian(*, f_dyn: ca.Function, f_path: ca.Function, weights, per_distance, layout, N: int,
                       w: ca.MX, tf: ca.MX, Xm: ca.MX, Xc: ca.MX, U: ca.MX, P: ca.MX, data: ca.DM, mapped,
                       path_sizes: list[int], distance: ca.MX | None, boundary: ca.MX,
                       lam_f: ca.MX, lam_g: ca.MX, n_coll: int, n_path_rows: int, n_boundary_start: int) -> ca.MX:
    """∇²_w (lam_f·f + lam_gᵀ g) as a symmetric MX matrix (n_w × n_w)."""
    nx, nu, npar, d, nxc = layout.nx, layout.nu, layout.np_, layout.d, layout.nxc
    n_w = int(w.numel())
    sl = layout.w_slices()
    o_p, o_xm, o_xc, o_u = sl["p"].start, sl["X_mesh"].start, sl["X_col"].start, sl["U"].start
    h = tf / N

    # --- mesh nodes: path constraints and cost terms ---------------------------------------
    xm, u, p = ca.SX.sym("xm", nx), ca.SX.sym("u", nu), ca.SX.sym("p", npar)
    dd = ca.SX.sym("d", f_path.size_in(3))
    n_path = sum(path_sizes)
    lam = ca.SX.sym("lam", n_path)
    a1, a2 = ca.SX.sym("a1"), ca.SX.sym("a2")
    g_node, L_node = f_path(xm, u, p, dd)
    wv = np.asarray(weights, dtype=float)
    pd = np.asarray(per_distance, dtype=bool)
    S = ca.dot(ca.DM(wv * pd), L_node) if L_node.numel() else ca.SX(0)
    T = ca.dot(ca.DM(wv * ~pd), L_node) if L_node.numel() else ca.SX(0)
    z = ca.vertcat(xm, u, p)
    phi = ca.dot(lam, g_node) + a1 * S + a2 * T
    Hz, _ = ca.hessian(phi, z)
    node = ca.Function("hess_path_node", [xm, u, p, dd, lam, a1, a2], [Hz, ca.gradient(S, z), ca.gradient(T, z)])

    nz = nx + nu + npar
    Sel_m = _selection(nz, lambda k: list(range(o_xm + k * nx, o_xm + (k + 1) * nx))
                       + list(range(o_u + k * nu, o_u + (k + 1) * nu)) + list(range(o_p, o_p + npar)), N, n_w)
    lam_path_g = lam_g[n_coll:n_coll + n_path_rows]
    perm, o = [], 0
    for n in path_sizes:
        perm += [k * n_path + o + i for k in range(N) for i in range(n)]
        o += n
    inv = np.empty(len(perm), dtype=int)
    inv[np.asarray(perm, dtype=int)] = np.arange(len(perm))
    lam_nodes = ca.reshape(lam_path_g[inv.tolist()], n_path, N)
    c1 = h / distance if distance is not None else ca.MX(0)
    c2 = h
    Hk, gS, gT = mapped(node, N)(Xm[:, :N], U, ca.repmat(P, 1, N), data, lam_nodes,
                                 ca.repmat(lam_f * c1, 1, N), ca.repmat(lam_f * c2, 1, N))
    H = ca.mtimes([Sel_m.T, _blockdiag(Hk, N, nz), Sel_m])

    # cost cross terms: ∇c ⊗ ∇(ΣS) + its transpose, and ∇²c·ΣS
    gradS = ca.mtimes(ca.reshape(gS, 1, nz * N), Sel_m)  # 1 × n_w
    gradT = ca.mtimes(ca.reshape(gT, 1, nz * N), Sel_m)
    for c, grad, total in ((c1, gradS, None), (c2, gradT, None)):
        if isinstance(c, ca.MX) and c.is_zero():
            continue
        dc = ca.jacobian(c, w)  # 1 × n_w, a few nonzeros
        cross = ca.mtimes(dc.T, grad)
        H = H + lam_f * (cross + cross.T)
    sums = mapped(ca.Function("cost_sums", [xm, u, p, dd], [S, T]), N)(Xm[:, :N], U, ca.repmat(P, 1, N), data)
    for c, s_tot in ((c1, ca.sum2(sums[0])), (c2, ca.sum2(sums[1]))):
        if isinstance(c, ca.MX) and c.is_zero():
            continue
        H = H + lam_f * s_tot * ca.hessian(c, w)[0]

    # --- collocation nodes: h·μᵀF(x_c, x_m, u, p) ------------------------------------------
    if nxc:
        xs = ca.SX.sym("x", nxc)
        mu = ca.SX.sym("mu", nxc)
        psi = ca.dot(mu, f_dyn(xs, xm, u, p))
        y = ca.vertcat(xs, xm, u, p)
        Hy, gy = ca.hessian(psi, y)
        cnode = ca.Function("hess_col_node", [xs, xm, u, p, mu], [Hy, gy])
        ny = nxc + nx + nu + npar
        dN = d * N

        def cols(j):
            k = j % N
            return (list(range(o_xc + j * nxc, o_xc + (j + 1) * nxc))
                    + list(range(o_xm + k * nx, o_xm + (k + 1) * nx))
                    + list(range(o_u + k * nu, o_u + (k + 1) * nu)) + list(range(o_p, o_p + npar)))
        Sel_c = _selection(ny, cols, dN, n_w)
        mus = ca.reshape(lam_g[:n_coll], nxc, dN)
        Hj, gj = mapped(cnode, dN)(Xc, ca.repmat(Xm[:, :N], 1, d), ca.repmat(U, 1, d), ca.repmat(P, 1, dN), mus)
        H = H + h * ca.mtimes([Sel_c.T, _blockdiag(Hj, dN, ny), Sel_c])
        # d/dtf of h·ψ_j = ψ_j/N: cross terms with tf (column 0)
        row = ca.mtimes(ca.reshape(gj, 1, ny * dN), Sel_c) / N
        e_tf = ca.DM(ca.Sparsity.triplet(1, n_w, [0], [0]), 1.0)
        cross = ca.mtimes(e_tf.T, row)
        H = H + cross + cross.T

    # --- boundary constraints (few rows): CasADi's own Hessian -------------------------------
    if boundary.numel():
        lam_b = lam_g[n_boundary_start:n_boundary_start + boundary.numel()]
        H = H + ca.hessian(ca.dot(lam_b, boundary), w)[0]
    return H
