"""Initial guesses of a scenario, whatever its model: :class:`GuessSpec` and the parsing of a
scenario's list of guesses (docs/formulation.md, "Initial guesses").

A guess is the name of a guess the model's scenario builds from data (the child's ``"td"``/``"cp"``,
an OpenSim-model scenario's ``"data"``, ``"quasi_random"`` or a label of its ``[guess.trajectories]``)
or a table naming an earlier result:

* ``{previous = "folder", warm = "full" | "kinematics"}``: an earlier result folder's solution;
* ``{run = "study run", warm = ...}``: the solution of another run of the same study;
* ``{resume = "folder", guess = "label"}``: continue that folder's saved solve.

Paths are relative to the scenario file's folder.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, replace
from pathlib import Path

from .errors import ConfigError
from .scenario_checks import check_keys, choice, relative_path

__all__ = ["GuessSpec", "TRAJECTORIES_FILE", "WARM_KINDS", "NAME_RE", "folder_guess", "guess_list"]

#: File a previous result holds its trajectories in (written by ``analysis.report.write_results``).
TRAJECTORIES_FILE = "trajectories.nc"
#: what an earlier solution gives a new solve (``warm`` of a previous/run guess; docs/formulation.md,
#: "Initial guesses"): "kinematics" = the seed's warm start (its right-heel-strike kinematics
#: file, re-filtered and re-differentiated; every other variable at its default guess, tf 1 s);
#: "full" = every state, control and static parameter the result holds, and its tf (no multipliers)
WARM_KINDS = ("kinematics", "full")
#: a run or scenario name: letters, digits, '_', '.', '-'
NAME_RE = re.compile(r"^[A-Za-z0-9_.-]+$")


@dataclass(frozen=True)
class GuessSpec:
    """One initial guess: ``kind`` the name of a guess the scenario builds from its data (the
    child's ``"td"``/``"cp"``; ``"data"``, ``"quasi_random"`` or a trajectory label of an
    OpenSim-model scenario), ``"previous"`` (the solution of an earlier result folder ``path``),
    ``"run"`` (the result of the study run ``run``) or ``"resume"`` (continue the solve of guess
    ``guess`` of the result folder ``path`` from its saved iterate and multipliers; ``guess`` None =
    the folder's selected guess).

    ``state``: set by :func:`predgait.study.simulate.continue_saved` (never read from TOML), the
    solver state of an interrupted solve of this very guess, continued instead of starting over
    when it belongs to the same problem."""

    kind: str
    path: Path | None = None
    guess: str | None = None
    state: Path | None = None   # a saved solver state of this guess to continue, if it is of the same problem
    warm: str = "full"          # "previous"/"run": which variables the earlier solution gives (WARM_KINDS)
    run: str | None = None      # "run": the name of the study run whose solution is the guess

    @property
    def label(self) -> str:
        warm = f":{self.warm}" if self.warm != "full" else ""
        if self.kind == "run":
            return f"run:{self.run}{warm}"
        if self.path is None:
            return self.kind
        return f"{self.kind}:{self.path.name}" + (f":{self.guess}" if self.guess else "") + warm

    def to_toml_value(self):
        if self.kind == "run":
            return {"run": self.run, "warm": self.warm}
        if self.path is None:
            return self.kind
        warm = {"warm": self.warm} if self.warm != "full" else {}
        return {self.kind: str(self.path), **({"guess": self.guess} if self.guess else {}), **warm}

    def resolved(self, folder: Path) -> "GuessSpec":
        """A ``run`` guess as the ``previous`` guess of that run's result ``folder``."""
        return replace(self, kind="previous", path=Path(folder), run=None) if self.kind == "run" else self



def folder_guess(g: dict, where: str, base: Path, file) -> GuessSpec:
    """``{previous = "folder", warm = ...}``, ``{run = "study run", warm = ...}`` or
    ``{resume = "folder", guess = "label"}`` (see :class:`GuessSpec` and :data:`WARM_KINDS`)."""
    check_keys(g, ("previous", "resume", "run", "guess", "warm"), where, file)
    kinds = [k for k in ("previous", "resume", "run") if k in g]
    if len(kinds) != 1:
        raise ConfigError(where, "a table guess needs exactly one of 'previous = \"result folder\"', "
                                 "'run = \"study run\"' or 'resume = \"result folder\"'", file)
    kind = kinds[0]
    warm = g.get("warm", "full")
    if kind == "resume" and "warm" in g:
        raise ConfigError(f"{where}.warm", "a resume guess continues the solve itself; 'warm' is for previous/run", file)
    warm = choice(warm, WARM_KINDS, f"{where}.warm", file)
    if "guess" in g and kind != "resume":
        raise ConfigError(f"{where}.guess", "only a resume guess names the guess to continue", file)
    if kind == "run":
        name = g["run"]
        if not isinstance(name, str) or not NAME_RE.match(name):
            raise ConfigError(f"{where}.run", f"expected the name of a run of the same study, got {name!r}", file)
        return GuessSpec("run", warm=warm, run=name)
    p = relative_path(g[kind], f"{where}.{kind}", base, file)
    if kind == "previous":
        if not (p / TRAJECTORIES_FILE).is_file():
            raise ConfigError(f"{where}.previous", f"{p} holds no {TRAJECTORIES_FILE} (not a result folder)", file)
        return GuessSpec("previous", p, warm=warm)
    label = g.get("guess")
    if label is not None and (not isinstance(label, str) or not label):
        raise ConfigError(f"{where}.guess", f"expected the label of a guess of that run (e.g. 'cp'), got {label!r}",
                          file)
    if not p.is_dir() and not p.with_name(p.name + ".partial").is_dir():
        raise ConfigError(f"{where}.resume", f"{p} is not a result folder (nor is {p.name}.partial)", file)
    return GuessSpec("resume", p, label)


def guess_list(value, kinds: tuple[str, ...], where: str, base: Path, file) -> tuple[GuessSpec, ...]:
    """The guesses of a scenario's list ``value`` (module docstring) found at ``where``: each a name of
    ``kinds`` or a table of :func:`folder_guess`; ConfigError naming ``where[i]`` and ``file`` otherwise."""
    if not isinstance(value, list) or not value:
        raise ConfigError(where, f"expected a non-empty array of guesses, got {value!r}", file)
    out = []
    for i, g in enumerate(value):
        at = f"{where}[{i}]"
        if isinstance(g, dict):
            spec = folder_guess(g, at, base, file)
        elif isinstance(g, str):
            spec = GuessSpec(choice(g, kinds, at, file))
        else:
            raise ConfigError(at, f"expected {', '.join(repr(k) for k in kinds)}, {{previous = \"folder\"}}, "
                                  f"{{run = \"name\"}} or {{resume = \"folder\"}}, got {g!r}", file)
        if spec.label in [o.label for o in out]:
            raise ConfigError(at, f"guess {spec.label!r} is listed twice", file)
        out.append(spec)
    return tuple(out)
