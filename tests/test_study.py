"""study: grid expansion and validation, Dask execution, resuming, the CLI."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from predgait.cli import main
from predgait.errors import ConfigError
from predgait.study.runner import RUN_RECORD, run_study
from predgait.study.spec import load_study

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
BASE = CONFIGS / "gait2d_predictive.toml"


def _study(tmp_path: Path, body: str) -> Path:
    p = tmp_path / "study.toml"
    p.write_text(f'scenario = "{BASE}"\n' + body)
    return p


def test_grid_and_runs_expand_with_names_and_overrides(tmp_path):
    s = load_study(_study(tmp_path, 'name = "s"\nset = ["mesh_intervals=10"]\n'
                                    '[grid]\n"problem.speed" = [1.0, 1.2]\n"guess.kinds" = [["data"], ["quasi_random"]]\n'
                                    '[[run]]\nname = "slow"\nset = ["problem.speed=0.8"]\n'))
    assert [r.name for r in s.runs] == ["speed-1.0__kinds-data", "speed-1.0__kinds-quasi_random",
                                        "speed-1.2__kinds-data", "speed-1.2__kinds-quasi_random", "slow"]
    assert s.runs[0].overrides == ("mesh_intervals=10", "problem.speed=1.0", 'guess.kinds=["data"]')
    assert s.runs[0].load().raw["problem"]["speed"] == 1.0
    assert s.runs[0].fingerprint() != s.runs[2].fingerprint()
    assert s.runs[0].fingerprint() == load_study(tmp_path / "study.toml").runs[0].fingerprint()


def test_shipped_studies_load():
    assert len(load_study(CONFIGS / "cp_child_study.toml").runs) == 8
    assert [r.name for r in load_study(CONFIGS / "gait2d_study.toml").runs] == ["speed-1.0", "speed-1.2"]


@pytest.mark.parametrize("body, field", [
    ('[grid]\n"problem.speed" = ["fast"]\n', "problem.speed"),
    ('[grid]\n"problem.nothing" = [1]\n', "problem.nothing"),
    ('[grid]\n"problem.speed" = []\n', "grid.problem.speed"),
    ('[[run]]\nset = ["problem.speed=1"]\n', "run[0].name"),
    ('[[run]]\nname = "a"\n[[run]]\nname = "a"\n', "run"),
    ('colour = 1\n', "colour"),
])
def test_bad_study_fields_are_named(tmp_path, body, field):
    with pytest.raises(ConfigError) as e:
        load_study(_study(tmp_path, body))
    assert e.value.field == field and str(tmp_path / "study.toml") in str(e.value)


def test_cli_bad_study_exits_2(tmp_path, capsys):
    rc = main(["study", str(_study(tmp_path, '[grid]\n"problem.speed" = ["fast"]\n')), "--out", str(tmp_path / "o")])
    assert rc == 2 and "problem.speed" in capsys.readouterr().err


@pytest.fixture(scope="module")
def ran(tmp_path_factory):
    """Two quick planar runs (N = 10, the data guess) on a local cluster of two workers."""
    tmp = tmp_path_factory.mktemp("study")
    path = _study(tmp, 'name = "quick"\nset = ["mesh_intervals=10", \'guess.kinds=["data"]\', "solver.n_threads=1",'
                       ' "solver.max_iter=400"]\n[grid]\n"problem.speed" = [1.1, 1.2]\n')
    out = tmp / "out"
    logs: list[str] = []
    records = run_study(load_study(path), out, workers=2, log=logs.append)
    return path, out, records, logs


def test_runs_finish_with_results_and_index(ran):
    _, out, records, _ = ran
    assert [r["run"] for r in records] == ["speed-1.1", "speed-1.2"]
    for r, v in zip(records, (1.1, 1.2)):
        assert r["state"] in ("converged", "not_converged"), r
        folder = out / "runs" / r["run"]
        assert (folder / "summary.json").is_file() and (folder / "trajectories.nc").is_file()
        if r["state"] == "converged":
            assert r["summary"]["speed_m_per_s"] == pytest.approx(v, abs=1e-6)
    assert any(r["state"] == "converged" for r in records)
    index = json.loads((out / "study.json").read_text())
    assert [r["run"] for r in index["runs"]] == ["speed-1.1", "speed-1.2"]
    md = (out / "study.md").read_text()
    assert "| speed-1.1 |" in md and "| speed-1.2 |" in md and "COT (J/kg/m)" in md
    report = (out / "report.md").read_text()   # the study report, drawn once the runs are done
    assert "| speed-1.1 |" in report and "muscle excitation" in report
    for name in ("kinematics", "grf", "cost_terms", "metrics"):
        assert f"(figures/comparison_{name}.png)" in report
        assert (out / "figures" / f"comparison_{name}.png").stat().st_size > 10_000


def test_rerun_skips_finished_and_resumes_interrupted(ran):
    """A rerun skips both; after deleting one run's record (an interrupted run) only that one
    runs again, here on an existing scheduler."""
    from distributed import LocalCluster

    path, out, records, _ = ran
    stamps = {r["run"]: (out / "runs" / r["run"] / RUN_RECORD).stat().st_mtime_ns for r in records}
    logs: list[str] = []
    again = run_study(load_study(path), out, log=logs.append)
    assert [r["state"] for r in again] == [r["state"] for r in records]
    assert sum("skipped" in m for m in logs) == 2
    assert {r["run"]: (out / "runs" / r["run"] / RUN_RECORD).stat().st_mtime_ns for r in records} == stamps
    import shutil

    for folder in (out / "runs" / "speed-1.2", out / "runs" / "speed-1.2.partial"):   # as if killed mid-run
        shutil.rmtree(folder, ignore_errors=True)
    logs.clear()
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        resumed = run_study(load_study(path), out, scheduler=cluster.scheduler_address, log=logs.append)
    assert sum("skipped" in m for m in logs) == 1 and any("1 run(s) to do" in m for m in logs)
    assert (out / "runs" / "speed-1.2" / RUN_RECORD).is_file()
    assert (out / "runs" / "speed-1.1" / RUN_RECORD).stat().st_mtime_ns == stamps["speed-1.1"]
    assert resumed[1]["state"] == records[1]["state"]


def test_fingerprint_ignores_spelling_and_cosmetics(tmp_path):
    from predgait.study.spec import StudyRun, fingerprint

    a = StudyRun("a", BASE, ("problem.speed=1.1", "mesh_intervals=10"))
    b = StudyRun("b", BASE, ("mesh_intervals=10", "speed=1.1", "solver.print_level=5", "solver.n_threads=1"))
    c = StudyRun("c", BASE, ("mesh_intervals=10", "problem.speed=1.0"))
    assert fingerprint(a.load()) == fingerprint(b.load()) != fingerprint(c.load())
    with pytest.raises(ConfigError):
        load_study(_study(tmp_path, '[[run]]\nname = ".."\n'))


def test_an_opensim_model_scenario_has_the_same_fingerprint_wherever_it_lies(tmp_path):
    """A study of an OpenSim-model scenario resumes from its records in a clone elsewhere: the
    fingerprint reads its paths relative to the data root and the scenario's folder."""
    import os
    import shutil

    from predgait import paths
    from predgait.scenario import load_scenario
    from predgait.study.spec import fingerprint

    copy = tmp_path / "elsewhere" / "configs"
    (copy / "models").mkdir(parents=True)
    shutil.copy(CONFIGS / "moco_walk3d_predictive.toml", copy)
    shutil.copy(CONFIGS / "models" / "moco_walk3d.toml", copy / "models")
    data = tmp_path / "data"   # another folder holding the same data
    data.mkdir()
    for entry in paths.data_root().iterdir():
        os.symlink(entry, data / entry.name)
    here = load_scenario(CONFIGS / "moco_walk3d_predictive.toml")
    there = load_scenario(copy / "moco_walk3d_predictive.toml", [f'data_root="{data}"'])
    assert str(there.data_root) != str(here.data_root) and fingerprint(there) == fingerprint(here)
    assert fingerprint(load_scenario(copy / "moco_walk3d_predictive.toml", ["speed=1.3"])) != fingerprint(here)
