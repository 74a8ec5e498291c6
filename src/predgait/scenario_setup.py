"""Scenario sections (parsed TOML, e.g. ``configs/gait2d_predictive.toml``) → the predictive or
tracking problem of an OpenSim model, its bounds and its guesses.

Entry point for the CLI's ``[model] kind = "osim"`` (aliases ``"gait2d"``, ``"planar"``)::

    setup = setup_from_scenario(scenario)      # dict with 'model', 'problem', 'guess', 'solver'
    nlp = transcribe(setup.problem.ocp, setup.spec.mesh_intervals)
    w0 = nlp.initial_guess(setup.guess.overrides(), tf=setup.guess.tf)
    result = solve_nlp(nlp, w0, setup.solver)

Degrees in the file (angles, angular speeds and accelerations) become rad here; file paths are
relative to the data root (:func:`predgait.paths.data_root`) unless absolute.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import paths
from .errors import ConfigError
from .solve.ipopt import SolverOptions
from .problem.gait import GaitProblem, spasticity_of
from .problem.guesses import Guess, carry_load, data_guess, kinematics_reference, standing_guess, trajectory_guess
from .problem.bounds import TIME_TOLERANCE_S, joint_bounds
from .problem.model_description import ModelDescription, description_from_dict, load_description
from .problem.predictive import PredictiveSpec, predictive_problem
from .problem.systems import build_system
from .problem.tracking import TrackingReference, TrackingSpec, tracking_problem
from .problem.system import GaitSystem

CONTACT_KEYS = ("stiffness", "dissipation", "static_friction", "dynamic_friction", "viscous_friction",
                "transition_velocity", "hertz_smoothing", "hunt_crossley_smoothing", "constant_contact_force",
                "friction_law", "friction_smoothing")


@dataclass
class ScenarioSetup:
    """Everything a run needs: the problem, its spec, the chosen guess, the other guess kinds
    (``guesses``: kind → Guess, built lazily by :meth:`make_guess`) and solver options."""

    problem: GaitProblem
    system: GaitSystem
    spec: PredictiveSpec | TrackingSpec
    description: ModelDescription
    guess: Guess | None   # None when every guess of the scenario names an earlier result
    solver: SolverOptions
    scenario: dict
    data_file: Path | None

    def make_guess(self, kind: str) -> Guess:
        """'data' (data-informed), 'quasi_random' (standing, translating) or the label of one of
        ``[guess.trajectories]`` (a measured trajectory's kinematics)."""
        if kind == "data":
            if self.data_file is None:
                raise ConfigError("guess.file", "a data-informed guess needs a coordinates file")
            g = self.scenario.get("guess", {})
            tracking = isinstance(self.spec, TrackingSpec)
            start = g.get("start_time", self.spec.initial_time if tracking else None)
            guess = data_guess(self.system, self.spec, self.data_file, hold=tuple(g.get("hold", ())), start=start,
                               level=0.0 if tracking else 0.05, per_frame_ground=tracking)
            if tracking and self.spec.reference.grf:   # the feet carry the measured vertical load
                guess = carry_load(self.system, guess, self.spec.reference.grf)
            return guess
        trajectories = self.scenario.get("guess", {}).get("trajectories", {})
        if kind in trajectories:
            if getattr(self.spec, "symmetric", False):
                raise ConfigError(f"guess.trajectories.{kind}", "a measured cycle starts a full cycle: set "
                                                                "problem.mode = 'full_cycle'")
            t = trajectories[kind]
            src = {k: t[k] for k in ("file", "cutoff_hz", "in_degrees") if k in t}
            return trajectory_guess(self.system, self.spec, src, t.get("samples"), tuple(t.get("zero", ())),
                                    f"guess.trajectories.{kind}")
        if kind in ("quasi_random", "standing"):
            if isinstance(self.spec, TrackingSpec):
                raise ConfigError("guess.kinds", "a tracking problem starts from data: use 'data'")
            return standing_guess(self.system, self.spec)
        raise ConfigError("guess.kind", f"must be 'data', 'quasi_random' or a label of guess.trajectories, "
                                        f"got {kind!r}")


def _path(p: str, root) -> Path:
    return paths.data_file(p, root)


def model_description(sec: dict, root=None) -> ModelDescription:
    """``[model]`` → its :class:`ModelDescription`: the file that ``description`` names, with the
    scenario's ``muscles`` and ``joint_damping`` in place of its own and its ``points`` and
    ``separations`` added to its own; else the inline table (file,
    forward_coordinate, muscles, geometry, contact, actuators) of a rigid-tendon model with fitted
    geometry and declared contact."""
    if "description" in sec:
        desc = load_description(sec["description"])
        muscles = {k: v for k, v in sec.get("muscles", {}).items() if v is not None}
        if muscles or sec.get("joint_damping") is not None:
            desc = desc.with_updates(muscles=muscles, **({} if sec.get("joint_damping") is None else
                                                         {"joint_damping": sec["joint_damping"]}))
        if not (sec.get("points") or sec.get("separations")):
            return desc
        twice = sorted(set(sec.get("points", {})) & set(desc.contact.points))
        if twice:
            raise ConfigError(f"model.points.{twice[0]}", f"the description {desc.file} declares this point already")
        seps = [*(s.model_dump() for s in desc.separations), *sec.get("separations", [])]
        points = {**{k: p.model_dump() for k, p in desc.contact.points.items()}, **sec.get("points", {})}
        return desc.with_updates(contact={"points": points}, separations=seps)   # checks the separated points
    if "file" not in sec:
        raise ConfigError("model.file", "missing")
    model = _path(sec["file"], root)
    con = dict(sec.get("contact", {}))
    unknown = set(con) - set(CONTACT_KEYS) - {"spheres"}
    if unknown:
        raise ConfigError("model.contact", f"unknown keys {sorted(unknown)}")
    if not con.get("spheres"):
        raise ConfigError("model.contact.spheres", "declare at least one contact sphere")
    raw = {"name": model.stem, "osim": str(model), "opensim4_rounding": True,
           "muscles": {"parameters": "osim", "curves": "opensim", "tendon": "rigid", **sec.get("muscles", {})},
           "geometry": {"source": "fit", **sec.get("geometry", {})}, "contact": con,
           "actuators": sec.get("actuators", {}), "forward_coordinate": sec.get("forward_coordinate", "pelvis_tx")}
    return description_from_dict(raw, prefix="model")


def _kinematics_tracking(sec: dict, system: GaitSystem, N: int):
    if not sec or not float(sec["weight"]) > 0.0:   # weight 0: the reference declared, no term
        return None, 0.0
    src = {k: sec[k] for k in ("file", "cutoff_hz", "in_degrees") if k in sec}
    ref = kinematics_reference(system, src, N, sec["coordinates"], sec.get("samples"), tuple(sec.get("zero", ())),
                               "problem.kinematics_tracking")
    return ref, float(sec["weight"])


def problem_spec(sec: dict, system: GaitSystem, mesh_intervals: int | None = None, root=None) -> PredictiveSpec:
    """``[problem]`` → :class:`PredictiveSpec`."""
    mode = sec.get("mode", "symmetric_half_cycle")
    if mode not in ("symmetric_half_cycle", "full_cycle"):
        raise ConfigError("problem.mode", f"must be 'symmetric_half_cycle' or 'full_cycle', got {mode!r}")
    N = int(mesh_intervals or sec.get("mesh_intervals", 50))
    if mode == "symmetric_half_cycle" and sec.get("kinematics_tracking"):
        raise ConfigError("problem.kinematics_tracking", "a measured cycle is tracked over a full cycle: set "
                                                         "problem.mode = 'full_cycle'")
    tracking, tracking_weight = _kinematics_tracking(sec.get("kinematics_tracking"), system, N)
    spas = sec.get("spasticity")
    return PredictiveSpec(
        joint_bounds(sec.get("bounds", {}), system, root), mesh_intervals=N,
        speed=float(sec.get("speed", 1.2)), final_time=tuple(float(x) for x in sec.get("final_time", (0.4, 0.8, 0.6))),
        symmetric=mode == "symmetric_half_cycle", excitation_weight=float(sec.get("excitation_weight", 10.0)),
        excitation_exponent=float(sec.get("excitation_exponent", 3.0)),
        acceleration_weight=float(sec.get("acceleration_weight", 0.0)),
        metabolic_weight=float(sec.get("metabolic_weight", 0.0)), activation_weight=float(sec.get("activation_weight", 0.0)),
        metabolic_exponent=float(sec.get("metabolic_exponent", 2.0)),
        activation_exponent=float(sec.get("activation_exponent", 10.0)),
        actuator_weight=None if "actuator_weight" not in sec else float(sec["actuator_weight"]),
        actuator_exponent=None if "actuator_exponent" not in sec else float(sec["actuator_exponent"]),
        actuator_mean=bool(sec.get("actuator_mean", False)),
        passive_torque_weight=float(sec.get("passive_torque_weight", 0.0)),
        rates_weight=float(sec.get("rates_weight", 0.0)), synergies=int(sec.get("synergies", 0)),
        spasticity=None if not spas else spasticity_of(system, spas["gains"]), kinematics_tracking=tracking,
        tracking_weight=tracking_weight, speed_end_offset=int(sec.get("speed_end_offset", 0)),
        collocation_degree=int(sec.get("collocation_degree", 3)),
        exclude=tuple(sec.get("exclude", (system.forward_coordinate,))),
        antisymmetric=tuple(sec.get("antisymmetric", ())))


def tracking_reference(system: GaitSystem, sec: dict, t0: float, T: float, N: int) -> TrackingReference:
    """The ``[tracking]`` references on the mesh t0 + k·T/N (k = 0 … N): coordinate values from
    the coordinates file (OpenSim's absolute state names or plain coordinate names; NaN rows for
    coordinates it lacks), speeds as the derivative of a smoothing spline through the values
    (generalized cross-validation), and each ExternalForce's force (linear interpolation) on the
    side of its ``applied_to_body`` (``_r``/``_l`` suffix)."""
    from scipy.interpolate import make_smoothing_spline

    from .data.grf import read_external_forces
    from .data.motion import read_motion
    from .errors import DataError

    model = system.extras["model"]
    t = t0 + np.linspace(0.0, T, N + 1)
    mot = read_motion(sec["coordinates"]).with_coordinate_labels()
    if t[0] < mot.time[0] - TIME_TOLERANCE_S or t[-1] > mot.time[-1] + TIME_TOLERANCE_S:
        raise DataError(sec["coordinates"], f"covers {mot.time[0]:.3f}-{mot.time[-1]:.3f} s, not the tracked "
                                            f"window {t[0]:.3f}-{t[-1]:.3f} s", field="time")
    rot = [c for c in system.coordinates if model.coordinates[c].motion_type == "rotational" and c in mot.labels]
    mot = mot.to_radians(rot)   # a DataError naming the file when its header does not say its units
    if mot.time.size < 5:
        raise DataError(sec["coordinates"], f"holds {mot.time.size} samples; a smoothing spline through the values "
                                            f"needs at least 5", field="time")
    ts = np.clip(t, mot.time[0], mot.time[-1])   # the window's ends within the file's, to the tolerance
    n = len(system.coordinates)
    q, qd = np.full((n, N + 1), np.nan), np.full((n, N + 1), np.nan)
    for i, c in enumerate(system.coordinates):
        if c in mot.labels:
            spline = make_smoothing_spline(mot.time, mot.column(c))
            q[i], qd[i] = spline(ts), spline.derivative()(ts)
    grf = {}
    if sec.get("external_loads"):
        sides = {s.side for s in system.extras.get("spheres", ())}
        for name, (body, time, force) in read_external_forces(sec["external_loads"]).items():
            side = body[-1] if body[-2:] in ("_r", "_l") else None
            if side not in sides:
                raise DataError(sec["external_loads"], f"force {name!r} is applied to {body!r}, which has no side "
                                                       f"with contact spheres ({sorted(sides)})", field=name)
            if t[0] < time[0] - TIME_TOLERANCE_S or t[-1] > time[-1] + TIME_TOLERANCE_S:
                raise DataError(sec["external_loads"], f"force {name!r} covers {time[0]:.3f}-{time[-1]:.3f} s, not "
                                                       f"the tracked window", field=name)
            f = np.vstack([np.interp(t, time, force[:, j]) for j in range(3)])
            grf[side] = grf[side] + f if side in grf else f   # e.g. a foot on two force plates
    return TrackingReference(t - t0, q, qd, grf)


def tracking_spec(scenario: dict, system: GaitSystem, mesh_intervals: int | None = None, root=None) -> TrackingSpec:
    """``[problem]`` (mode ``"tracking"``: the window from ``initial_time`` to ``final_time``, s)
    and ``[tracking]`` → :class:`TrackingSpec`."""
    sec, tr = scenario.get("problem", {}), scenario["tracking"]
    N = int(mesh_intervals or sec.get("mesh_intervals", 50))
    t0 = float(sec["initial_time"])
    T = float(sec["final_time"]) - t0
    if T <= 0:
        raise ConfigError("problem.final_time", f"the window ends at or before problem.initial_time {t0} s")
    ref = tracking_reference(system, tr, t0, T, N)
    return TrackingSpec(joint_bounds(sec.get("bounds", {}), system, root), ref, t0, T, N,
                        state_weight=tr["state_weight"], state_weights=dict(tr["state_weights"]),
                        control_weight=tr["control_weight"], grf_weight=tr["grf_weight"],
                        initial_value_tolerance=tr["initial_value_tolerance"],
                        initial_speed_tolerance=tr["initial_speed_tolerance"], periodic=tr["periodic"],
                        gravity=float(np.linalg.norm(system.extras["model"].gravity)),
                        exclude=tuple(sec.get("exclude", (system.forward_coordinate,))))


def solver_options(sec: dict) -> SolverOptions:
    """``[solver]`` → :class:`SolverOptions` (unknown keys are IPOPT options)."""
    known = {f for f in SolverOptions.__dataclass_fields__ if f != "extra"}
    kw = {k: v for k, v in sec.items() if k in known}
    extra = {k: v for k, v in sec.items() if k not in known}
    return SolverOptions(**kw, extra=extra)


def problem_from_scenario(scenario: dict, data_root=None, mesh_intervals: int | None = None):
    """(model description, system, spec, problem) of a scenario's ``[model]`` and ``[problem]``
    (with ``[tracking]``): what :func:`setup_from_scenario` builds before the guess."""
    ms = model_description(scenario.get("model", {}), data_root)
    system = build_system(ms, data_root)
    if scenario.get("problem", {}).get("mode") == "tracking":
        spec = tracking_spec(scenario, system, mesh_intervals, data_root)
        return ms, system, spec, tracking_problem(system, spec)
    spec = problem_spec(scenario.get("problem", {}), system, mesh_intervals, data_root)
    return ms, system, spec, predictive_problem(system, spec)


def setup_from_scenario(scenario: dict, data_root=None, mesh_intervals: int | None = None,
                         guess: str | None = None) -> ScenarioSetup:
    """Build problem, guess and solver options from a scenario's ``[model]``, ``[problem]``,
    ``[guess]`` and ``[solver]`` sections (module docstring). ``mesh_intervals`` and ``guess``
    ('data' | 'quasi_random') override the file; without them the guess is the first of
    ``guess.kinds`` the scenario builds itself (None when each names an earlier result)."""
    ms, system, spec, problem = problem_from_scenario(scenario, data_root, mesh_intervals)
    gsec = scenario.get("guess", {})
    data_file = _path(gsec["file"], data_root) if gsec.get("file") else None
    setup = ScenarioSetup(problem, system, spec, ms, None, solver_options(scenario.get("solver", {})),
                        scenario, data_file)
    kind = guess or next((k for k in gsec.get("kinds") or ["data"] if isinstance(k, str)), None)
    setup.guess = setup.make_guess(kind) if kind else None   # None: every guess is of an earlier result
    return setup
