"""Pieces for excitation-driven models with rigid tendons and ideal coordinate actuators.

These complement :mod:`predgait.problem.pieces` (which has activation-rate controls and
compliant tendons) with the formulation of OpenSim Moco's DeGrooteFregly2016Muscle examples:

* :class:`ExcitationActivations`: excitation control e ∈ [0, 1], activation state a ∈ [0, 1],
  De Groote 2016 activation dynamics (τa = 15 ms, τd = 60 ms, tanh smoothing 0.1, as
  OpenSim's DeGrooteFregly2016Muscle); cost w·Σ eᵖ;
* :class:`RigidTendonMuscles`: muscle forces and joint moments from the activation and the
  musculotendon geometry (no tendon state, no Hill equilibrium constraint);
* :class:`CoordinateActuators`: ideal actuators τ = T_opt·e with e ∈ [−1, 1] and no dynamics
  (OpenSim's CoordinateActuator); cost w·Σ |e|ᵖ;
* :class:`PassiveTorqueCost`: the reference's passive-torque term, w·mean(τ²);
* :class:`JointEquilibrium`: the skeleton's generalized forces equal muscle moments plus
  actuator and passive torques on every coordinate that is not a residual (unactuated) one.

Shared quantities: ``a_ff`` (activation), ``muscle`` (:class:`~predgait.problem.system.MuscleOutputs`),
``actuator_torque`` (n_coordinates,) in N·m.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from ..errors import ConfigError
from ..physics.activation import TAU_ACTIVATION, TAU_DEACTIVATION, activation_dynamics_degroote2016
from .ocp import CONTROL, STATE, Constraint, CostTerm, Piece, Var
from .pieces import mean_sq
from .system import GaitSystem


def power_sum(x, exponent: float) -> ca.SX:
    """Σ |x|ᵖ (the summand of Moco's MocoControlGoal); for p = 2 simply Σ x²."""
    if exponent == 2:
        return ca.sumsqr(x)
    return ca.sum1(ca.fabs(x) ** exponent)


def activation_constants(system: GaitSystem) -> dict:
    """The activation and deactivation time constants (s) the system's description declares, as
    keyword arguments of :class:`ExcitationActivations` (none: its defaults)."""
    tau = getattr(system, "extras", {}).get("activation_time_constants")
    return {} if tau is None else {"tau_a": float(tau[0]), "tau_d": float(tau[1])}


class ExcitationActivations(Piece):
    """States a (muscles, [0, 1]), controls e (muscles, [0, 1]); ȧ = f_DG2016(e, a) (1/s).

    Provides ``a_ff``. Cost ``weight · Σ e^exponent`` (per distance when ``per_distance``).
    ``guess_activation`` is the constant guess of a and e.
    """

    name = "activations"

    def __init__(self, system: GaitSystem, weight: float, exponent: float = 3.0, per_distance: bool = True,
                 tau_a: float = TAU_ACTIVATION, tau_d: float = TAU_DEACTIVATION, smoothing: float = 0.1,
                 guess_activation: float = 0.05):
        self.system, self.weight, self.exponent, self.per_distance = system, weight, exponent, per_distance
        self.tau_a, self.tau_d, self.smoothing = tau_a, tau_d, smoothing
        self.guess = guess_activation

    def variables(self):
        m = self.system.muscles
        return [Var("a", STATE, m, 0.0, 1.0, 1.0, self.guess, periodic=m),
                Var("e", CONTROL, m, 0.0, 1.0, 1.0, self.guess)]

    def provide(self, ctx):
        ctx.provide("a_ff", lambda c: c["a"])

    def dynamics(self, ctx):
        return {"a": activation_dynamics_degroote2016(ctx["e"], ctx["a"], self.tau_a, self.tau_d, self.smoothing)}

    def cost(self, ctx):
        return [CostTerm("muscle_excitation", power_sum(ctx["e"], self.exponent), self.weight, self.per_distance)]

    def outputs(self, ctx):
        return {"excitation": ctx["e"], "activation": ctx["a"]}


class MuscleEffort(Piece):
    """The reference's muscle cost terms on excitation-driven muscles (docs/formulation.md):
    ``metabolic_weight · Σ |Ė|ᵖ / (n·mass)`` (Ė in W, mass in kg) and ``activation_weight ·
    Σ aᵠ / n``, both per distance; a term with weight 0 is left out."""

    name = "muscle_effort"

    def __init__(self, system: GaitSystem, metabolic_weight: float, activation_weight: float,
                 metabolic_exponent: float = 2.0, activation_exponent: float = 10.0):
        self.system = system
        self.w_met, self.w_act = metabolic_weight, activation_weight
        self.p_met, self.p_act = metabolic_exponent, activation_exponent

    def cost(self, ctx):
        a = ctx["a_ff"]
        n = a.numel()
        out = []
        if self.w_met:
            rate = ctx["muscle"].metabolic_rate
            if rate.numel() != n:
                desc = getattr(self.system, "extras", {}).get("description")
                raise ConfigError("problem.metabolic_weight", "a metabolic cost needs metabolic rates: declare "
                                  "[muscles.metabolics] in the model description", getattr(desc, "file", None))
            out.append(CostTerm("metabolic_energy", power_sum(rate, self.p_met) / n / self.system.mass, self.w_met))
        if self.w_act:
            out.append(CostTerm("muscle_activity", ca.sum1(a ** self.p_act) / n, self.w_act))
        return out

    def outputs(self, ctx):
        rate = ctx["muscle"].metabolic_rate
        return {"metabolic_rate": rate} if rate.numel() else {}


class PassiveTorqueCost(Piece):
    """The reference's passive-torque term on a rigid-tendon model (docs/formulation.md, "Cost"):
    ``weight · mean(τ²)`` (N·m²) per distance over ``system.passive_cost_torques(q, q̇)``: the
    predictcpgait table's torques as they are, or the elastic part of the model's own passive
    torques on the muscle-driven coordinates and the cost-only ones."""

    name = "passive_torque_cost"

    def __init__(self, system: GaitSystem, weight: float):
        if system.passive_cost_torques is None:
            raise ConfigError("problem.passive_torque_weight", "the model has no passive torques on its muscle-driven "
                                                               "coordinates and declares no passive.cost_only ones")
        self.system, self.weight = system, weight

    def cost(self, ctx):
        return [CostTerm("passive_torque", mean_sq(self.system.passive_cost_torques(ctx["q"], ctx["qd"])), self.weight)]


class RigidTendonMuscles(Piece):
    """Provides ``muscle`` = ``system.muscle_model(a, q, qd)`` (rigid tendon: no states, no
    constraints); reports tendon forces (N) and fiber lengths as outputs."""

    name = "muscles"

    def __init__(self, system: GaitSystem):
        self.system = system

    def provide(self, ctx):
        ctx.provide("muscle", lambda c: self.system.muscle_model(c["a_ff"], c["q"], c["qd"]))

    def outputs(self, ctx):
        mo = ctx["muscle"]
        out = {"tendon_force": mo.tendon_force, "muscle_moment": mo.moments}
        out.update(mo.extra)
        return out


class CoordinateActuators(Piece):
    """Ideal torque actuators on ``system.torque_actuators`` (coordinate → optimal force, N·m):
    control e ∈ [−1, 1], τ = T_opt·e; cost ``weight · Σ |e|^exponent`` (with ``mean``: divided by
    the number of actuators)."""

    name = "coordinate_actuators"

    def __init__(self, system: GaitSystem, weight: float, exponent: float = 3.0, per_distance: bool = True,
                 mean: bool = False):
        self.system, self.weight, self.exponent, self.per_distance = system, weight, exponent, per_distance
        self.mean = mean
        self.coords = tuple(system.torque_actuators)
        self.topt = np.array([system.torque_actuators[c] for c in self.coords], dtype=float)

    def variables(self):
        return [Var("e_act", CONTROL, self.coords, -1.0, 1.0, 1.0, 0.0)] if self.coords else []

    def provide(self, ctx):
        def torque(c):
            tau = [ca.SX(0)] * len(self.system.coordinates)
            for j, name in enumerate(self.coords):
                tau[self.system.coordinates.index(name)] = self.topt[j] * c["e_act"][j]
            return ca.vertcat(*tau)
        ctx.provide("actuator_torque", torque)

    def cost(self, ctx):
        if not self.coords:
            return []
        value = power_sum(ctx["e_act"], self.exponent) / (len(self.coords) if self.mean else 1)
        return [CostTerm("actuator_excitation", value, self.weight, self.per_distance)]

    def outputs(self, ctx):
        return {"actuator_torque": ctx["actuator_torque"]} if self.coords else {}


class JointEquilibrium(Piece):
    """(τ_skeleton − Σ MA·F_T − τ_actuators)/scale = 0 on the actuated coordinates (those not in
    ``system.residual_coordinates``; the :class:`~predgait.problem.pieces.Skeleton` piece keeps
    the residual ones at zero). ``scale`` (N·m) only conditions the rows."""

    name = "joints"

    def __init__(self, system: GaitSystem, scale: float = 100.0):
        self.system, self.scale = system, scale
        self.coords = tuple(c for c in system.coordinates if c not in system.residual_coordinates)

    def path(self, ctx):
        idx = self.system.index(self.coords)
        tau = ctx["skeleton"].tau
        drive = ctx["muscle"].moments if ctx.has("muscle") else ca.SX.zeros(len(self.system.coordinates))
        if ctx.has("actuator_torque"):
            drive = drive + ctx["actuator_torque"]
        if self.system.passive_coordinates:   # the model's passive joint torques (e.g. toe stiffness)
            tau_p = self.system.passive_torques(ctx["q"], ctx["qd"])
            for k, c in enumerate(self.system.passive_coordinates):
                drive[self.system.coordinates.index(c)] += tau_p[k]
        return [Constraint("joint_equilibrium", (tau[idx] - drive[idx]) / self.scale)]
