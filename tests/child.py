"""The predictcpgait child for tests: ``configs/cp_child_<variant>.toml`` on the general path, with
the seed's impairments as overrides (the variants of ``tests/data/child_nlp_N6.json``)."""
from __future__ import annotations

from pathlib import Path

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
SUBJECT = "predictcpgait/OpenSimModel/subject1"
SPASTIC_GAINS = f"{SUBJECT}/Spasticity/SpasticGainEstimation/forceModel"

#: variant → (config, overrides)
VARIANTS = {
    "personalized": ("cp_child_personalized.toml", []),
    "generic": ("cp_child_generic.toml", []),
    "generic_syn3": ("cp_child_personalized.toml", ['model.muscles.parameters="generic"', "problem.synergies=3"]),
    "spasticity": ("cp_child_personalized.toml", [f'problem.spasticity.gains="{SPASTIC_GAINS}"']),
    "track_td": ("cp_child_personalized.toml", ["problem.kinematics_tracking.weight=100.0"]),
    "gastrocnemius_lengthening": ("cp_child_personalized.toml",
                                  ["model.muscles.edits={gas_med = {ltslack = 1.05}, gas_lat = {ltslack = 1.05}}"]),
}
PERSONALIZED = CONFIGS / "cp_child_personalized.toml"
GENERIC = CONFIGS / "cp_child_generic.toml"


def child_scenario(variant: str = "personalized", sets=(), N: int | None = 6):
    """The validated scenario of ``variant`` on ``N`` mesh intervals (None: the config's 150)."""
    from predgait.scenario import load_scenario

    config, own = VARIANTS[variant]
    return load_scenario(CONFIGS / config, [*own, *sets, *([] if N is None else [f"mesh_intervals={N}"])])


def child_problem(variant: str = "personalized", sets=(), N: int | None = 6):
    """The child's GaitProblem of ``variant`` (no transcription, no guess)."""
    from predgait.scenario_setup import problem_from_scenario

    sc = child_scenario(variant, sets, N)
    return problem_from_scenario(sc.raw, sc.data_root)[3]


def child_run(variant: str = "personalized", sets=(), N: int | None = 6):
    """The child's :class:`~predgait.study.prepare.PreparedRun` of ``variant``: problem, NLP,
    guesses (label, block overrides, tf) and report data."""
    from predgait.study.prepare import prepare

    return prepare(child_scenario(variant, sets, N))


def child_guess(run, label: str = "td") -> dict:
    """The block overrides of the guess ``label`` of a :func:`child_run`."""
    return next(g[1] for g in run.guesses if g[0] == label)


def child_setup(variant: str = "personalized", sets=(), N: int | None = 6):
    """The :class:`~predgait.scenario_setup.ScenarioSetup` of ``variant``: system, spec, guesses."""
    from predgait.scenario_setup import setup_from_scenario

    sc = child_scenario(variant, sets, N)
    return setup_from_scenario(sc.raw, sc.data_root)


def child_trajectory(setup, label: str = "cp"):
    """``[guess.trajectories.<label>]`` of the child's config preprocessed on ``setup``'s mesh
    (rad, m and their rates) and the coordinates it zeroes."""
    from predgait.problem.guesses import trajectory_on_mesh

    t = setup.scenario["guess"]["trajectories"][label]
    src = {k: t[k] for k in ("file", "cutoff_hz", "in_degrees") if k in t}
    zero = tuple(t.get("zero", ()))
    return trajectory_on_mesh(setup.system, src, setup.spec.mesh_intervals, t.get("samples"), zero), zero
