"""The spasticity-gain estimation as a nonlinear program (docs/spasticity-estimation.md).

Over the passive-stretch trials of one joint (:class:`~predgait.data.stretch.StretchTrial`),
find the force gains gF (–) and force-rate gains gdF (s) of the spastic muscles, shared by the
trials, and the feedback activations eF, edF (–) of each trial, such that

    deF/dt = (−eF + gF · F̃T · σ(F̃T − θ)) / τ,    dedF/dt = (−edF + gdF · dF̃T · σ(dF̃T)) / τ,
    σ(s) = ½ tanh(b · s) + ½,

minimizing Σ_trials ∫ Σ_muscles (b0 + eF + edF − EMG)² dt, with |b0 + eF + edF − EMG| ≤ max EMG
of the trial and muscle at every collocation point and b0 + eF + edF at each trial's start and
end within [0, 1.5 × max EMG over its first 10 / last 2 samples].

F̃T, dF̃T (from EMG-driven forward simulations) and EMG are inputs, interpolated by not-a-knot
cubic splines. Each trial is transcribed by Radau collocation (degree 3) on
``intervals_per_s`` · duration intervals. The dynamics are linear in the gains and the states
and the cost is quadratic: the program is a convex quadratic program, so its optimum is unique
where the cost is strictly convex.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.interpolate import CubicSpline
from scipy.integrate import solve_ivp
from .program import Program

__all__ = ["GainProblem", "gain_estimation_problem", "radau_matrices", "GAIN_BOUNDS", "GAIN_GUESS"]

#: bounds of the force gain (–) and of the force-rate gain (s)
GAIN_BOUNDS = {"force": (0.0, 1.0), "force_rate": (0.0, 15.0)}
#: their initial guesses
GAIN_GUESS = {"force": 0.01, "force_rate": 0.05}
TAU = 0.03          # s, the feedback's first-order time constant
STEEPNESS = 100.0   # –, b of the smooth threshold σ


def radau_matrices(degree: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(τ nodes incl. 0, C derivative matrix C[j, r] = ℓ_j′(τ_r), B quadrature weights) of Radau
    collocation on [0, 1]."""
    tau = np.append(0.0, ca.collocation_points(degree, "radau"))
    C = np.zeros((degree + 1, degree + 1))
    B = np.zeros(degree + 1)
    for j in range(degree + 1):
        p = np.poly1d([1.0])
        for r in range(degree + 1):
            if r != j:
                p *= np.poly1d([1.0, -tau[r]]) / (tau[j] - tau[r])
        C[j] = np.polyder(p)(tau)
        B[j] = np.polyint(p)(1.0)
    return tau, C, B


def _sigma(s, theta):
    return 0.5 * np.tanh(STEEPNESS * (s - theta)) + 0.5


@dataclass
class GainProblem(Program):
    """The program: ``nlp`` (x, f, g), bounds and initial guess; ``n`` spastic muscles, gains
    first in x ([gF (n), gdF (n)]); ``trial_slices`` the x-slice of each trial's states;
    ``grids`` each trial's (mesh times, collocation times) (s)."""

    n: int
    trial_slices: list
    grids: list

    def gains(self, x) -> tuple[np.ndarray, np.ndarray]:
        x = np.asarray(x).reshape(-1)
        return x[:self.n], x[self.n:2 * self.n]


def _guess_states(trial, spl, gains, t_eval):
    """(2n, len(t_eval)) feedback activations integrated (RK45) from zero with ``gains``."""
    n = len(trial.muscles)
    gF, gdF = gains

    def rhs(t, e):
        f, df = spl["f"](t), spl["df"](t)
        drive = np.concatenate([gF * f * _sigma(f, trial.threshold), gdF * df * _sigma(df, 0.0)])
        return (-e + drive) / TAU

    sol = solve_ivp(rhs, trial.window, np.zeros(2 * n), t_eval=t_eval, rtol=1e-8, atol=1e-10, max_step=1e-3)
    return np.clip(sol.y, 0.0, 1.0)


def gain_estimation_problem(trials, intervals_per_s: float = 300.0, degree: int = 3) -> GainProblem:
    """The program of the module doc for ``trials`` (one joint, the same muscles)."""
    n = len(trials[0].muscles)
    tau, C, B = radau_matrices(degree)
    g = ca.SX.sym("g", 2 * n)
    G = ca.vertcat(g[:n], g[n:])
    xs, x0, lbx, ubx = [g], [], [], []
    gl = [GAIN_BOUNDS["force"][0]] * n + [GAIN_BOUNDS["force_rate"][0]] * n
    gu = [GAIN_BOUNDS["force"][1]] * n + [GAIN_BOUNDS["force_rate"][1]] * n
    gains0 = (np.full(n, GAIN_GUESS["force"]), np.full(n, GAIN_GUESS["force_rate"]))
    x0 += list(gains0[0]) + list(gains0[1])
    lbx += gl
    ubx += gu
    cons, lbg, ubg, cost, slices, grids = [], [], [], 0, [], []
    offset = 2 * n
    for tr in trials:
        t0, t1 = tr.window
        N = max(int(round((t1 - t0) * intervals_per_s)), 1)
        h = (t1 - t0) / N
        tm = t0 + h * np.arange(N + 1)
        tc = (tm[:-1, None] + h * tau[None, 1:]).reshape(-1)         # interval k, point r → k·d + r − 1
        spl = {k: CubicSpline(tr.time, getattr(tr, a), axis=1, bc_type="not-a-knot")
               for k, a in (("f", "ftilde"), ("df", "dftilde"), ("emg", "emg"))}
        f, df, emg = spl["f"](tc), spl["df"](tc), spl["emg"](tc)                # (n, N·d)
        drive = np.vstack([f * _sigma(f, tr.threshold[:, None]), df * _sigma(df, 0.0)])   # (2n, N·d)
        Xm = ca.SX.sym("xm", 2 * n, N + 1)
        Xc = ca.SX.sym("xc", 2 * n, N * degree)
        for r in range(1, degree + 1):   # collocation equations at point r of every interval
            xr = Xc[:, r - 1::degree]
            deriv = C[0, r] * Xm[:, :N]
            for j in range(1, degree + 1):
                deriv += C[j, r] * Xc[:, j - 1::degree]
            rhs = (-xr + ca.repmat(G, 1, N) * ca.DM(drive[:, r - 1::degree])) / TAU
            cons.append(ca.vec(h * rhs - deriv))
        cons.append(ca.vec(Xm[:, 1:] - Xc[:, degree - 1::degree]))   # continuity
        lbg += [0.0] * (2 * n * N * (degree + 1))
        ubg += [0.0] * (2 * n * N * (degree + 1))
        total_c = tr.baseline[:, None] + Xc[:n, :] + Xc[n:, :]            # (n, N·d)
        err = total_c - ca.DM(emg)
        wq = np.tile(h * B[1:], N)                                         # quadrature weights (s)
        cost += ca.sum1(ca.sum2(err ** 2 * ca.repmat(ca.DM(wq).T, n, 1)))
        cons.append(ca.vec(err))                                           # path bound
        bound = np.repeat(tr.emg_max[:, None], N * degree, axis=1).reshape(-1, order="F")
        lbg += list(-bound)
        ubg += list(bound)
        ini, fin = tr.endpoint_bounds()
        start = tr.baseline + Xm[:n, 0] + Xm[n:, 0]
        end = tr.baseline + Xm[:n, N] + Xm[n:, N]
        cons += [start, end]
        lbg += [0.0] * (2 * n)
        ubg += list(ini) + list(fin)
        allt = np.clip(np.unique(np.round(np.concatenate([tm, tc]), 12)), t0, t1)
        guess = _guess_states(tr, {"f": spl["f"], "df": spl["df"]}, gains0, allt)
        gm = np.vstack([np.interp(tm, allt, row) for row in guess])
        gc = np.vstack([np.interp(tc, allt, row) for row in guess])
        xs += [ca.vec(Xm), ca.vec(Xc)]
        x0 += list(gm.reshape(-1, order="F")) + list(gc.reshape(-1, order="F"))
        size = 2 * n * (N + 1 + N * degree)
        lbx += [0.0] * size
        ubx += [1.0] * size
        slices.append(slice(offset, offset + size))
        grids.append((tm, tc))
        offset += size
    nlp = {"x": ca.vertcat(*xs), "f": cost, "g": ca.vertcat(*cons)}
    return GainProblem(nlp, np.array(x0), np.array(lbx), np.array(ubx), np.array(lbg), np.array(ubg), n, slices,
                       grids)
