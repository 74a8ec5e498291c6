"""Copy a study folder's records into the repository, small enough to commit.

    python benchmarks/study_records.py results/paper benchmarks/results/paper [--checkpoints]

Copies the index (``study.json``, ``study.md``), the report (``report.md``, ``conditions.json``,
``figures/``) and, for every run that has them, ``run.json``, ``summary.json`` and
``scenario.toml``. The runs selected for a condition (``conditions.json``) also keep their
solution: ``trajectories.nc``, the OpenSim ``kinematics.mot``, ``grf.mot`` and
``external_loads.xml``, and their figures. Solver states (about 2.4 MB per solve) stay behind,
except with ``--checkpoints``: then each unfinished run's staging folder (``runs/<run>.partial/``:
``attempt.json`` and ``solver_states/``) is copied too, and the copy of a run that has finished
since is removed, so that a study resumes from the committed records on a new machine (copy
``DEST/runs`` to ``OUT/runs`` and rerun the study command). ``predgait report DEST`` rebuilds
the report from what is copied.
"""
from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

INDEX = ("study.json", "study.md", "report.md", "report.html", "conditions.json")
RECORD = ("run.json", "summary.json", "summary_schema.json", "scenario.toml")
SOLUTION = ("trajectories.nc", "kinematics.mot", "grf.mot", "external_loads.xml")


def _copy(src: Path, dst: Path) -> None:
    if src.is_dir():
        shutil.copytree(src, dst, dirs_exist_ok=True)
    elif src.is_file():
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, dst)


def _converged(s: Path, staged: str) -> bool:
    """Whether the run whose staging folder is named ``staged`` (``<run>.partial``) has converged in ``s``."""
    return (s / "runs" / staged.removesuffix(".partial") / "run.json").is_file()


def copy_checkpoints(s: Path, d: Path) -> None:
    """Each unfinished run's ``.partial`` staging folder (its attempt and solver states); a
    staged copy whose run has since converged is removed."""
    for run in sorted(p for p in (s / "runs").glob("*.partial") if p.is_dir() and not _converged(s, p.name)):
        for name in ("attempt.json", "solver_states"):
            _copy(run / name, d / "runs" / run.name / name)
    for staged in sorted(p for p in (d / "runs").glob("*.partial") if p.is_dir() and _converged(s, p.name)):
        shutil.rmtree(staged)


def main(src: str, dst: str, checkpoints: bool = False) -> int:
    s, d = Path(src), Path(dst)
    if not (s / "study.json").is_file():
        print(f"{s}: not a study folder (no study.json)", file=sys.stderr)
        return 2
    for name in INDEX:
        _copy(s / name, d / name)
    _copy(s / "figures", d / "figures")
    selected = set()
    if (s / "conditions.json").is_file():
        selected = {c["run"] for c in json.loads((s / "conditions.json").read_text()) if c.get("run")}
    for run in sorted(p for p in (s / "runs").iterdir() if p.is_dir()):
        names = RECORD + (SOLUTION + ("figures", "report.html") if run.name in selected else ())
        for name in names:
            _copy(run / name, d / "runs" / run.name / name)
    if checkpoints:
        copy_checkpoints(s, d)
    size = sum(f.stat().st_size for f in d.rglob("*") if f.is_file())
    print(f"{d}: {size / 2**20:.1f} MiB; solutions of {len(selected)} selected run(s)")
    return 0


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if a != "--checkpoints"]
    sys.exit(main(*args, checkpoints="--checkpoints" in sys.argv[1:]) if len(args) == 2 else (print(__doc__), 2)[1])
