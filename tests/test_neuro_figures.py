"""The synergy and spasticity figures are drawn from a result's own quantities: the child's
spastic variant at a coarse mesh (its data guess evaluated, no solve) and the committed
personalized record (synergies extracted from its activations)."""
from pathlib import Path

import numpy as np
import pytest

from predgait.analysis.neuro_figures import plot_neuro_figures, spasticity_figure, synergy_figure
from predgait.analysis.trajectory import GaitTrajectory, read_netcdf
from predgait.data.subject import SubjectFiles

RECORD = Path(__file__).resolve().parents[1] / "benchmarks" / "results" / "paper" / "runs" / "case_01"


@pytest.fixture(scope="module")
def files():
    return SubjectFiles.locate()


@pytest.fixture(scope="module")
def report():
    """The child's ReportSpec: its lab's bands, EMG channels and synergies."""
    from child import child_scenario
    from predgait.study.prepare import osim_report

    return osim_report(child_scenario())


@pytest.fixture(scope="module")
def spastic_traj():
    from child import child_guess, child_run

    run = child_run("spasticity", ['guess.kinds=["td"]'], N=10)
    w0 = run.nlp.initial_guess(child_guess(run, "td"))
    return GaitTrajectory.from_solution(run.gp, run.nlp, np.asarray(w0).ravel())


def test_spasticity_figure_shows_every_spastic_muscle(report, spastic_traj):
    spastic = spastic_traj.labels["spastic_muscle"]
    assert {"gas_med_r", "semiten_l"} <= set(spastic)
    fig = spasticity_figure(spastic_traj, report.experimental, report.emg)
    shown = [ax for ax in fig.axes if ax.get_visible()]
    assert len(shown) == len(spastic)
    titles = {ax.get_title() for ax in shown}
    assert titles == set(spastic)
    assert all(ax.get_xlabel() == "% gait cycle" for ax in shown)
    with_emg = [ax for ax in shown if any(c.get_label().startswith("EMG") for c in ax.collections)]
    assert {ax.get_title() for ax in with_emg} >= {"gas_med_r", "semiten_r", "bi_fem_lh_l"}


def test_synergy_figure_pairs_and_labels(files):
    from predgait.data.neuro import load_synergies

    traj = read_netcdf(RECORD / "trajectories.nc")
    fig = synergy_figure(traj, load_synergies(files.synergies), 3)
    titles = [ax.get_title() for ax in fig.axes]
    assert sum("weights r =" in t for t in titles) == 6          # 3 per leg
    paired = sorted(int(t.split("(experimental ")[1][0]) for t in titles if t.startswith("right leg"))
    assert paired == [1, 2, 3]                                    # one to one
    assert all(ax.get_ylabel() for ax in fig.axes)


def test_plot_neuro_figures_writes_what_applies(report, spastic_traj, tmp_path):
    paths = plot_neuro_figures(spastic_traj, report, 0, tmp_path)
    assert [p.name for p in paths] == ["spasticity.png"]
    assert paths[0].stat().st_size > 10_000


def test_run_page_shows_the_synergy_panels(report, tmp_path):
    import json
    import shutil

    from predgait.analysis.html_report import write_run_report

    run = tmp_path / "case_01"
    shutil.copytree(RECORD, run)
    summary = json.loads((run / "summary.json").read_text())
    summary["scenario"]["problem"]["synergies"] = 3      # as a 3-synergy run's summary says
    (run / "summary.json").write_text(json.dumps(summary))
    html = write_run_report(run, spec=report).read_text()
    assert "Muscle synergies (3 per leg) against the child" in html.replace("&#39;", "'")
    assert "Spastic feedback" not in html                 # no feedback states in this result


def test_many_panels_wrap_into_pairs_of_rows():
    """A model with more joints or muscles than fit a row (Moco's 3D model: 11 joints and 40 muscles per side) gets
    pairs of rows, right above left, of at most MAX_COLUMNS panels; the unused panels are hidden."""
    import matplotlib.pyplot as plt

    from predgait.analysis.figures import MAX_COLUMNS, _side_grid

    fig, at, cols = _side_grid(11, 3.0, 6.2)
    assert cols == MAX_COLUMNS == 8 and len(fig.axes) == 4 * 8
    assert at(0, 0) is fig.axes[0] and at(1, 0) is fig.axes[8] and at(0, 8) is fig.axes[16]
    assert at(1, 10) is fig.axes[26] and not fig.axes[31].get_visible() and not fig.axes[19].get_visible()
    assert fig.axes[18].get_visible() and tuple(fig.get_size_inches()) == (24.0, 12.4)
    plt.close(fig)
    fig, at, cols = _side_grid(5, 3.0, 6.2)   # one pair of rows, as wide as it has panels
    assert cols == 5 and len(fig.axes) == 10 and tuple(fig.get_size_inches()) == (15.0, 6.2)
    plt.close(fig)
