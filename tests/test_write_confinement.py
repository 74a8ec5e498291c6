"""What a run writes stays inside ``--out``, whatever its configuration names: IPOPT's log
(``solver.extra.output_file``), the solver states, a study's run folders. Input paths may point
anywhere. (The refusals, one case each, are in the bad-input corpus, class ``write``.)"""
from __future__ import annotations

import os
from pathlib import Path

import pytest

from predgait.cli import main
from predgait.errors import ConfigError
from predgait.scenario import load_scenario
from predgait.scenario_checks import result_file
from predgait.study.outputs import inside, run_targets
from predgait.study.spec import load_study

ROOT = Path(__file__).resolve().parents[1]
GAIT2D = ROOT / "configs" / "gait2d_predictive.toml"
QUICK = ["--set", "mesh_intervals=10", "--set", 'guess.kinds=["data"]', "--set", "solver.n_threads=1",
         "--set", "solver.guess_workers=1", "--quiet"]


@pytest.mark.parametrize("value", ["/tmp/ipopt.out", "../ipopt.out", "logs/../../ipopt.out", "~/ipopt.out", "..",
                                   "", ".", "./", 3])
def test_a_written_path_outside_the_result_folder_is_refused(value):
    with pytest.raises(ConfigError) as e:
        result_file(value, "solver.extra.output_file", "s.toml")
    assert str(e.value).startswith("s.toml: field 'solver.extra.output_file'")


@pytest.mark.parametrize("value, kept", [("solve.log", "solve.log"), ("logs/ipopt.out", "logs/ipopt.out"),
                                         ("./solve.log", "solve.log"), ("logs//a.txt", "logs/a.txt")])
def test_a_written_path_inside_the_result_folder_is_kept_relative(value, kept):
    assert result_file(value, "solver.extra.output_file", None) == kept


def test_inside_follows_links_and_allows_those_that_stay(tmp_path):
    root = tmp_path / "out"
    (root / "real").mkdir(parents=True)
    os.symlink(root / "real", root / "alias")           # a link that stays inside
    os.symlink(tmp_path, root / "up")                   # a link that leaves
    assert inside(root, "alias/x.txt", "f") == (root / "real" / "x.txt").resolve()
    with pytest.raises(ConfigError, match="outside the output folder"):
        inside(root, "up/x.txt", "f")
    with pytest.raises(ConfigError, match="outside"):
        inside(root, "/etc/passwd", "f")


def test_the_run_passes_ipopt_its_log_inside_the_staging_folder_and_keeps_the_scenario_relative(tmp_path):
    sc = load_scenario(GAIT2D, ["solver.extra.output_file=logs/ipopt.out"])
    stage = tmp_path / "walk.partial"
    solving = run_targets(sc, stage)
    assert solving.solver.extra["output_file"] == str(stage.resolve() / "logs" / "ipopt.out")
    assert (stage / "logs").is_dir()
    assert sc.solver.extra["output_file"] == "logs/ipopt.out" and 'output_file = "logs/ipopt.out"' in sc.to_toml()
    assert run_targets(load_scenario(GAIT2D), stage).solver.extra == {}


def test_ipopt_writes_its_log_into_the_result_folder_and_nowhere_else(tmp_path, monkeypatch, capsys):
    from predgait.study import simulate

    monkeypatch.setattr(simulate, "write_report_page", lambda *a, **k: None, raising=False)   # not the point here
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    out = tmp_path / "walk"
    rc = main(["simulate", str(GAIT2D), "--out", str(out), *QUICK, "--set", "solver.max_iter=3",
               "--set", "solver.extra.output_file=solve.log", "--set", "solver.extra.file_print_level=5"])
    assert rc == 3, capsys.readouterr().err   # 3 iterations do not converge: the run stays partial
    log = out.with_name("walk.partial") / "solve.log"
    assert log.is_file() and "iter" in log.read_text()
    assert not any(cwd.iterdir()) and sorted(p.name for p in tmp_path.iterdir()) == ["cwd", "walk.partial"]


def test_every_grid_run_name_is_a_folder_name_of_its_own(tmp_path):
    """Grid values that are paths or odd texts still give run names without '/' or a leading dot."""
    f = tmp_path / "study.toml"
    f.write_text(f'scenario = "{GAIT2D}"\n[grid]\n"description" = ["../../x", ".hidden", "a/b", "..", "a b/."]\n')
    names = [r.name for r in load_study(f).runs]
    assert len(set(names)) == 5 and all("/" not in n and not n.startswith(".") and n not in ("..", ".")
                                        for n in names), names


def test_a_study_whose_runs_folder_is_a_link_out_is_refused_before_any_run(tmp_path, capsys):
    f = tmp_path / "study.toml"
    f.write_text(f'scenario = "{GAIT2D}"\n[[run]]\nname = "a"\n')
    out, elsewhere = tmp_path / "out", tmp_path / "elsewhere"
    out.mkdir()
    elsewhere.mkdir()
    os.symlink(elsewhere, out / "runs")
    assert main(["study", str(f), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert str(f) in err and "run 'a'" in err and "outside the study folder" in err
    assert not any(elsewhere.iterdir()) and not (out / "study.json").exists()
