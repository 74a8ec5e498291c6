"""Pieces of the predictive gait problem (docs/formulation.md, "Variables" to "Cost",
and "Impairments").

Each piece owns its variables, dynamics, constraints and cost terms; impairments are added
as pieces (``SynergyActivations`` instead of ``MuscleActivations``, ``SpasticFeedback``,
``KinematicsTracking``) rather than as edits all over. Quantities shared between pieces go
through the node context: ``a_ff`` (feed-forward muscle activation), ``a_tot`` (total),
``skeleton`` (:class:`~predgait.problem.system.SkeletonOutputs`), ``muscle``
(:class:`~predgait.problem.system.MuscleOutputs`), ``passive`` (passive torques).
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .ocp import CONTROL, PARAMETER, STATE, Constraint, CostTerm, Piece, Var
from .system import GaitSystem

TAU_ACT = 0.015  # s, activation time constant
TAU_DEACT = 0.06  # s, deactivation time constant
TAU_TRUNK = 0.035  # s, trunk actuator time constant


def mean_sq(x) -> ca.SX:
    """Σ x² / n (the reference's mean-of-squares normalization)."""
    return ca.sumsqr(x) / x.numel()


def raasch_bounds(a, da) -> list[Constraint]:
    """Activation-rate limits that keep the implied excitation in [0, 1] (De Groote 2009)."""
    return [Constraint("activation_rate_lower", da + a / TAU_DEACT, 0.0, np.inf),
            Constraint("activation_rate_upper", da + a / TAU_ACT, -np.inf, 1.0 / TAU_ACT)]


@dataclass
class JointBounds:
    """Bounds and scales (physical units) of q, q̇, q̈ per coordinate, plus guesses (n × N+1)."""

    q: tuple[np.ndarray, np.ndarray]
    qd: tuple[np.ndarray, np.ndarray]
    qdd: tuple[np.ndarray, np.ndarray]

    @staticmethod
    def scale(b) -> np.ndarray:
        return np.maximum(np.abs(b[0]), np.abs(b[1]))


class Skeleton(Piece):
    """States q, q̇ and control q̈ (implicit skeleton dynamics); zero residual forces on the
    unactuated coordinates; the acceleration cost 50·mean((q̈/s)²)."""

    name = "skeleton"

    def __init__(self, system: GaitSystem, bounds: JointBounds, weight: float, periodic_exclude=()):
        self.system, self.bounds, self.weight = system, bounds, weight
        self.periodic_exclude = tuple(periodic_exclude)

    def variables(self):
        c = self.system.coordinates
        b = self.bounds
        per_q = tuple(n for n in c if n not in self.periodic_exclude)
        return [Var("q", STATE, c, *b.q, JointBounds.scale(b.q), 0.0, periodic=per_q),
                Var("qd", STATE, c, *b.qd, JointBounds.scale(b.qd), 0.0, periodic=c),
                Var("qdd", CONTROL, c, *b.qdd, JointBounds.scale(b.qdd), 0.0)]

    def provide(self, ctx):
        ctx.provide("skeleton", lambda c: self.system.skeleton(c["q"], c["qd"], c["qdd"]))

    def dynamics(self, ctx):
        return {"q": ctx["qd"], "qd": ctx["qdd"]}

    def path(self, ctx):
        idx = self.system.index(self.system.residual_coordinates)
        tau = ctx["skeleton"].tau
        return [Constraint("residual_forces", tau[idx] / 150.0)] if idx else []

    def cost(self, ctx):
        if self.weight == 0:   # e.g. a tracking problem: no such term, and no distance needed
            return []
        s = JointBounds.scale(self.bounds.qdd)
        return [CostTerm("joint_acceleration", mean_sq(ctx["qdd"] / ca.DM(s)), self.weight)]

    def outputs(self, ctx):
        sk = ctx["skeleton"]
        out = {"tau": sk.tau}
        for side, f in sk.grf.items():
            out[f"grf_{side}"] = f
            out[f"grm_{side}"] = sk.grm[side]
        for name, p in sk.points.items():
            out[f"point_{name}"] = p
        return out


class _RaaschStates(Piece):
    """Activation-like states ``self.state`` with their rate control ``self.rate`` (scaled by
    100): ȧ = rate, Raasch bounds on (a, ȧ), and the rate cost w·mean((ȧ/100)²)."""

    state = "a"
    rate = "da"
    rate_weight = 0.0

    def dynamics(self, ctx):
        return {self.state: ctx[self.rate]}

    def path(self, ctx):
        return raasch_bounds(ctx[self.state], ctx[self.rate])

    def cost(self, ctx):
        return [CostTerm("activation_rate", mean_sq(ctx[self.rate] / 100.0), self.rate_weight)]


class MuscleActivations(_RaaschStates):
    """Independent muscle activations: state a ∈ [0, 1], control ȧ (scaled by 100), Raasch
    bounds, and the rate cost w·mean((ȧ/100)²)."""

    name = "activations"

    def __init__(self, system: GaitSystem, rate_weight: float):
        self.system, self.rate_weight = system, rate_weight

    def variables(self):
        m = self.system.muscles
        return [Var("a", STATE, m, 0.0, 1.0, 1.0, 0.1, periodic=m),
                Var("da", CONTROL, m, -1.0 / TAU_DEACT, 1.0 / TAU_ACT, 100.0, 0.01)]

    def provide(self, ctx):
        ctx.provide("a_ff", lambda c: c["a"])


class SynergyActivations(_RaaschStates):
    """N synergies per leg (docs/formulation.md, "Impairments"): synergy activations with Raasch
    dynamics and free weights W_leg ∈ [0, 1] (muscles × N, column-major); a_ff = W_leg·a_syn per leg.

    As in the reference, columns of W are not normalized and muscle activation is not capped.
    """

    name = "synergies"
    state, rate = "a_syn", "da_syn"

    def __init__(self, system: GaitSystem, n_syn: int, rate_weight: float):
        if not system.legs:
            raise ValueError("synergies need the system's legs (side -> muscle indices)")
        self.system, self.n, self.rate_weight = system, n_syn, rate_weight
        self.sides = tuple(system.legs)

    def variables(self):
        labels = tuple(f"{s}_syn{i + 1}" for s in self.sides for i in range(self.n))
        out = [Var("a_syn", STATE, labels, 0.0, 1.0, 1.0, 0.1, periodic=labels),
               Var("da_syn", CONTROL, labels, -1.0 / TAU_DEACT, 1.0 / TAU_ACT, 100.0, 0.01)]
        for s in self.sides:
            mus = [self.system.muscles[i] for i in self.system.legs[s]]
            wl = tuple(f"{m}|syn{j + 1}" for j in range(self.n) for m in mus)
            out.append(Var(f"W_{s}", PARAMETER, wl, 0.0, 1.0, 1.0, 0.1))
        return out

    def activations(self, a_syn, weights: dict) -> ca.SX:
        a = [None] * len(self.system.muscles)
        for k, s in enumerate(self.sides):
            idx = self.system.legs[s]
            W = ca.reshape(weights[s], len(idx), self.n)
            a_leg = ca.mtimes(W, a_syn[k * self.n:(k + 1) * self.n])
            for j, i in enumerate(idx):
                a[i] = a_leg[j]
        if any(v is None for v in a):
            raise ValueError("synergies: some muscles belong to no leg")
        return ca.vertcat(*a)

    def provide(self, ctx):
        ctx.provide("a_ff", lambda c: self.activations(c["a_syn"], {s: c[f"W_{s}"] for s in self.sides}))


class Muscles(Piece):
    """Compliant-tendon muscles: state F̃T ∈ [0, 5] (scale 5), control dF̃T (scale 100);
    the Hill equilibrium at mesh points; fatigue (a_ff^10), tendon-rate and metabolic costs."""

    name = "muscles"

    def __init__(self, system: GaitSystem, weights):
        self.system, self.w = system, weights

    def variables(self):
        m = self.system.muscles
        return [Var("ft", STATE, m, 0.0, 5.0, 5.0, 0.1, periodic=m),
                Var("dft", CONTROL, m, -100.0, 100.0, 100.0, 0.01)]

    def provide(self, ctx):
        def muscle(c):
            a = c["a_tot"] if c.has("a_tot") else c["a_ff"]
            return self.system.muscle_model(a, c["ft"], c["dft"], c["q"], c["qd"])
        ctx.provide("muscle", muscle)

    def dynamics(self, ctx):
        return {"ft": ctx["dft"]}

    def path(self, ctx):
        return [Constraint("hill_equilibrium", ctx["muscle"].residual)]

    def cost(self, ctx):
        a = ctx["a_ff"]
        w = self.w
        return [CostTerm("metabolic_energy", ca.sum1(ctx["muscle"].metabolic_rate ** w.metabolic_exponent)
                         / a.numel() / self.system.mass, w.metabolic),
                CostTerm("muscle_activity", ca.sum1(a ** w.activation_exponent) / a.numel(), w.activation),
                CostTerm("tendon_force_rate", mean_sq(ctx["dft"] / 100.0), w.rates)]

    def outputs(self, ctx):
        mo = ctx["muscle"]
        out = {"a_ff": ctx["a_ff"], "tendon_force": mo.tendon_force, "metabolic_rate": mo.metabolic_rate,
               "hill_residual": mo.residual}
        out["a_tot"] = ctx["a_tot"] if ctx.has("a_tot") else ctx["a_ff"]
        out.update({k: v for k, v in mo.extra.items()})
        return out


class MuscleDrivenJoints(Piece):
    """τ_i = Σ MA·F^T + τ_pass,i − d·q̇_i on the muscle-driven coordinates
    (docs/formulation.md, "Transcription", constraint 2), and the passive-torque cost
    w·mean(τ_pass²) over the system's passive-cost torques (docs/formulation.md, "Cost").

    The damping has the same sign on every joint (the reference's hip_add_r sign slip is
    not reproduced; docs/reference-differences.md)."""

    name = "joints"

    def __init__(self, system: GaitSystem, weight: float):
        self.system, self.weight = system, weight

    def provide(self, ctx):
        ctx.provide("passive", lambda c: self.system.passive_torques(c["q"], c["qd"]))

    def path(self, ctx):
        s = self.system
        idx = s.index(s.muscle_coordinates)
        pidx = [s.passive_coordinates.index(n) for n in s.muscle_coordinates]
        tau = ctx["skeleton"].tau[idx]
        muscle = ctx["muscle"].moments[idx]
        passive = ctx["passive"][pidx]
        damping = s.joint_damping * ctx["qd"][idx]
        return [Constraint("muscle_driven_joints", tau - (muscle + passive - damping))]

    def cost(self, ctx):
        s = self.system
        if s.passive_cost_torques is None or s.passive_cost_torques is s.passive_torques:
            value = ctx["passive"]   # the reference's: the table's torques, as the dynamics has them
        else:
            value = s.passive_cost_torques(ctx["q"], ctx["qd"])
        return [CostTerm("passive_torque", mean_sq(value), self.weight)]

    def outputs(self, ctx):
        return {"passive_torque": ctx["passive"], "muscle_moment": ctx["muscle"].moments}


class TorqueActuators(Piece):
    """Ideal torque actuators (the trunk): ȧ = (e − a)/τ, τ_joint = T_opt·a; excitation cost."""

    name = "torque_actuators"

    def __init__(self, system: GaitSystem, weight: float):
        self.system, self.weight = system, weight
        self.coords = tuple(system.torque_actuators)

    def variables(self):
        if not self.coords:
            return []
        return [Var("a_act", STATE, self.coords, -1.0, 1.0, 1.0, 0.1),
                Var("e_act", CONTROL, self.coords, -1.0, 1.0, 1.0, 0.1)]

    def dynamics(self, ctx):
        return {"a_act": (ctx["e_act"] - ctx["a_act"]) / TAU_TRUNK} if self.coords else {}

    def path(self, ctx):
        if not self.coords:
            return []
        idx = self.system.index(self.coords)
        topt = ca.DM([self.system.torque_actuators[c] for c in self.coords])
        tau = ctx["skeleton"].tau[idx]
        acting = [k for k, c in enumerate(self.coords) if c in self.system.passive_acting]
        if acting:   # the model's own passive torques beside the actuator's
            tau = tau - _acting_passive(self.system, ctx, self.coords)
        return [Constraint("torque_actuators", tau / topt - ctx["a_act"])]

    def cost(self, ctx):
        return [CostTerm("actuator_excitation", mean_sq(ctx["e_act"]), self.weight)] if self.coords else []


def _acting_passive(system: GaitSystem, ctx, coords) -> ca.SX:
    """The model's own passive torques (N·m) on ``coords`` (zero where it has none)."""
    tau_p = system.passive_torques(ctx["q"], ctx["qd"])
    return ca.vertcat(*[tau_p[system.passive_coordinates.index(c)] if c in system.passive_acting else ca.SX(0)
                        for c in coords])


class PassiveJoints(Piece):
    """τ_i = τ_pass,i on the coordinates a compliant drive moves neither by muscles nor by
    actuators (e.g. the toes on their spring; zero where the model has no passive torque)."""

    name = "passive_joints"

    def __init__(self, system: GaitSystem):
        self.system = system
        driven = set(system.residual_coordinates) | set(system.muscle_coordinates) | set(system.torque_actuators)
        self.coords = tuple(c for c in system.coordinates if c not in driven)

    def path(self, ctx):
        tau = ctx["skeleton"].tau[self.system.index(self.coords)]
        return [Constraint("passive_joints", tau - _acting_passive(self.system, ctx, self.coords))]


class Separations(Piece):
    """Transverse-plane (x–z) separation of body points (no inter-penetration;
    docs/formulation.md, "Transcription", constraint 6)."""

    name = "separations"

    def __init__(self, system: GaitSystem):
        self.system = system

    def path(self, ctx):
        pts = ctx["skeleton"].points
        out = []
        for s in self.system.separations:
            d = pts[s.point_a] - pts[s.point_b]
            out.append(Constraint(f"separation_{s.point_a}_{s.point_b}", d[0] ** 2 + d[2] ** 2,
                                  s.min_distance ** 2, s.max_distance ** 2))
        return out


class AverageSpeed(Piece):
    """Imposed average speed: D/tf = v, with D the forward displacement from mesh point 0 to
    mesh point ``end`` (the reference uses N−1, i.e. 149/150 of the cycle)."""

    name = "speed"

    def __init__(self, system: GaitSystem, speed: float, end_offset: int = 1):
        self.system, self.speed, self.end_offset = system, speed, end_offset

    def distance(self, bctx):
        x = bctx.row("q", self.system.forward_coordinate)
        return x[x.numel() - 1 - self.end_offset] - x[0]

    def boundary(self, bctx):
        return [Constraint("average_speed", self.distance(bctx) / bctx.tf - self.speed)]


class SpasticFeedback(Piece):
    """Muscle-force and force-rate feedback on spastic muscles (docs/formulation.md, "Impairments").

    ȧ = (−a + g·s·σ(s))/τ with σ(s) = ½ tanh(b(s − θ)) + ½; s = F̃T at the interval's mesh
    point (force) or dF̃T (force rate). a_tot = a_ff + a_F + a_dF on the spastic muscles,
    constrained to [0, 1]. Feedback states are not periodic and not in the cost.
    """

    name = "spasticity"

    def __init__(self, system: GaitSystem, muscles, g_force, theta_force, g_rate, theta_rate=None,
                 tau: float = 0.03, b: float = 100.0):
        self.system = system
        self.muscles = tuple(muscles)
        self.idx = system.muscle_index(self.muscles)
        n = len(self.idx)
        self.gF, self.thF = np.asarray(g_force, float), np.asarray(theta_force, float)
        self.gdF = np.asarray(g_rate, float)
        self.thdF = np.zeros(n) if theta_rate is None else np.asarray(theta_rate, float)
        for arr, what in ((self.gF, "force gains"), (self.thF, "force thresholds"), (self.gdF, "rate gains")):
            if arr.shape != (n,):
                raise ValueError(f"spasticity: {what} must have one value per spastic muscle ({n})")
        self.tau, self.b = tau, b

    def variables(self):
        return [Var("a_fb_force", STATE, self.muscles, 0.0, 1.0, 1.0, 0.1),
                Var("a_fb_rate", STATE, self.muscles, 0.0, 1.0, 1.0, 0.1)]

    def _rate(self, a, s, g, theta):
        sig = 0.5 * ca.tanh(self.b * (s - ca.DM(theta))) + 0.5
        return (-a + ca.DM(g) * s * sig) / self.tau

    def provide(self, ctx):
        def a_tot(c):
            fb = [0] * len(self.system.muscles)
            for j, i in enumerate(self.idx):
                fb[i] = c["a_fb_force"][j] + c["a_fb_rate"][j]
            return c["a_ff"] + ca.vertcat(*fb)
        ctx.provide("a_tot", a_tot)

    def dynamics(self, ctx):
        mesh = ctx.mesh
        ft = mesh["ft"][self.idx]
        dft = ctx["dft"][self.idx]
        return {"a_fb_force": self._rate(ctx["a_fb_force"], ft, self.gF, self.thF),
                "a_fb_rate": self._rate(ctx["a_fb_rate"], dft, self.gdF, self.thdF)}

    def path(self, ctx):
        return [Constraint("spastic_total_activation", ctx["a_tot"][self.idx], 0.0, 1.0)]

    def outputs(self, ctx):
        return {"a_fb_force": ctx["a_fb_force"], "a_fb_rate": ctx["a_fb_rate"]}


class KinematicsTracking(Piece):
    """w·mean(((q − q_ref)/s_q)²) over the tracked coordinates; time-normalized reference
    (mesh point k ↔ sample k); not divided by distance
    (docs/formulation.md, "Cost")."""

    name = "tracking"

    def __init__(self, system: GaitSystem, coordinates, q_scale: np.ndarray, weight: float):
        self.system, self.coords, self.weight = system, tuple(coordinates), weight
        self.scale = np.asarray(q_scale, float)[system.index(self.coords)]

    def cost(self, ctx):
        q = ctx["q"][self.system.index(self.coords)]
        err = (q - ctx.data["q_reference"]) / ca.DM(self.scale)
        return [CostTerm("kinematics_tracking", mean_sq(err), self.weight, per_distance=False)]
