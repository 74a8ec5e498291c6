"""report.html of a run and of a study, and summary_schema.json, built from the committed records
(benchmarks/results/paper, copied into tmp_path: the records are never written)."""
import base64
import html
import json
import re
import shutil
from pathlib import Path

import pytest

from predgait.analysis.measures import MEASURES
from predgait.cli import main

RECORDS = Path(__file__).resolve().parents[1] / "benchmarks" / "results" / "paper"
RUN = RECORDS / "runs" / "case_01"
PNG = re.compile(r'<img alt="[^"]*" src="data:image/png;base64,([A-Za-z0-9+/=]+)"')
RUN_FIGURES = ("joint_angles", "pelvis_trunk", "joint_moments", "joint_powers", "grf", "activations",
               "muscle_lengths", "cost_terms")

pytestmark = pytest.mark.skipif(not (RUN / "trajectories.nc").is_file(), reason="committed records not there")


@pytest.fixture(scope="module")
def run_page(tmp_path_factory):
    """``predgait report DIR`` on a copy of case 1's results folder."""
    folder = tmp_path_factory.mktemp("run") / "case_01"
    shutil.copytree(RUN, folder)
    before = (folder / "summary.json").read_bytes()
    assert main(["report", str(folder)]) == 0
    return folder, (folder / "report.html").read_text(encoding="utf-8"), before


def _section(page: str, ident: str) -> str:
    m = re.search(rf'<section id="{ident}"[^>]*>(.*?)</section>', page, re.S)
    assert m, f"no section {ident}"
    return m.group(1)


def test_run_report_is_one_self_contained_file(run_page):
    folder, page, before = run_page
    assert (folder / "summary.json").read_bytes() == before   # the record is read, never rewritten
    assert not re.findall(r'(?:src|href)="(?:https?:)?//', page), "the page must fetch nothing"
    names = re.findall(r'<figure id="figure-([a-z_]+)">', page)
    assert names == list(RUN_FIGURES)
    images = PNG.findall(page)
    assert len(images) == len(RUN_FIGURES)
    assert all(base64.b64decode(b)[:8] == b"\x89PNG\r\n\x1a\n" for b in images)
    assert 0.3e6 < len(page) < 5e6


def test_run_report_status_and_warnings_come_first(run_page):
    _, page, _ = run_page
    status, warnings, measures = (page.index(f'id="{k}"') for k in ("status", "warnings", "measures-section"))
    assert status < warnings < measures
    assert "Solve_Succeeded" in page[status:warnings] and "904 iterations" in page[status:warnings]
    w = _section(page, "warnings")
    assert "Plausibility warnings" in w and "None found" in w   # case 1's summary predates the checks: computed


def test_run_report_measures_table(run_page):
    _, page, _ = run_page
    table = _section(page, "measures-section")
    for m in MEASURES:
        ids = [f"measure-{m.key}-right", f"measure-{m.key}-left"] if m.sided else [f"measure-{m.key}"]
        for i in ids:
            assert f'<tr id="{i}">' in table, i
        assert m.definition in html.unescape(table), m.key   # each definition stated, with its unit
        assert f">{m.unit}<" in html.unescape(table)
    row = re.search(r'<tr id="measure-gait_cycle_s">(.*?)</tr>', table, re.S).group(1)
    assert "1.140" in row and "1.029 ± 0.029" in row and "7 cycles" in row   # predicted vs the 7 measured cycles
    cot = re.search(r'<tr id="measure-cot_j_per_kg_m">(.*?)</tr>', table, re.S).group(1)
    assert "3.47" in cot and "n/a" in cot and "gas-exchange" in cot          # not measurable, and why


def test_run_report_muscles_costs_solver(run_page):
    _, page, _ = run_page
    emg = _section(page, "muscles")
    assert len(re.findall(r'<tr id="emg-', emg)) == 8 and "Pearson r" in emg and "30 %" in emg
    costs = _section(page, "costs")
    assert "joint acceleration" in costs and "53.5" in costs and "problem.weights.acceleration" in costs
    solver = _section(page, "solver")
    assert "904" in solver and "4698.4" in solver and "limited-memory" in solver and "159818" in solver
    assert "3D viewer" in _section(page, "viewer") and "<iframe" not in page   # no viewer.html in this folder


def test_schema_explains_every_summary_key(run_page):
    from predgait.analysis.summary_schema import undocumented_keys

    folder, _, _ = run_page
    schema = json.loads((folder / "summary_schema.json").read_text())
    summary = json.loads((folder / "summary.json").read_text())
    assert undocumented_keys(summary) == []
    props = schema["properties"]
    for m in MEASURES:
        assert props[m.key]["units"] and props[m.key]["description"], m.key
    assert props["cot_j_per_kg_m"]["units"] == "J/(kg·m)" and props["gait_cycle_s"]["units"] == "s"
    assert set(props["cost_terms"]["properties"]) == set(summary["cost_terms"])
    for key in ("heel_strike_percent", "toe_off_percent", "solver", "events_percent_of_right_cycle"):
        assert props[key]["description"], key


def test_a_folder_without_trajectories_shows_its_summary_viewer_and_warnings(tmp_path):
    """A summary-only folder (like an older benchmark record): the summary's numbers, n/a with the
    reason for what needs the trajectories, its own figures, the viewer when viewer.html is there and
    the summary's warnings."""
    folder = tmp_path / "old"
    folder.mkdir()
    summary = json.loads((RUN / "summary.json").read_text())
    summary["warnings"] = ["vertical GRF of the right foot peaks at 3.4 body weights (above 3)"]
    (folder / "summary.json").write_text(json.dumps(summary))
    shutil.copy(RUN / "scenario.toml", folder / "scenario.toml")
    shutil.copytree(RUN / "figures", folder / "figures")
    (folder / "viewer.html").write_text("<!DOCTYPE html><title>viewer</title>")
    assert main(["report", str(folder)]) == 0
    page = (folder / "report.html").read_text()
    assert '<iframe class="viewer" src="viewer.html"' in page and '<a href="viewer.html">' in page
    assert "3.4 body weights" in _section(page, "warnings")
    row = re.search(r'<tr id="measure-stance_percent-right">(.*?)</tr>', page, re.S).group(1)
    assert "n/a" in row and "no trajectories.nc" in row and "60.9 ± 0.5" in row
    assert len(PNG.findall(page)) == 4   # the folder's own figures/*.png
    assert (folder / "summary_schema.json").is_file()


def test_report_of_a_folder_that_is_neither_run_nor_study(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    assert "study.json" in capsys.readouterr().err


def test_measured_cycle_duration_matches_the_averaged_cycle():
    """ExperimentalData has no time axis: each cycle's duration is its pelvis displacement over its
    mean forward velocity; the right cycles' mean is the 1.025 s of KS_Gait_average_r.mot."""
    import numpy as np

    from predgait.analysis.measures import MeasuredGait, Stat, measured_measures
    from predgait.data.predictcpgait import load_cp_ik, load_experimental_data
    from predgait.data.subject import SubjectFiles

    files = SubjectFiles.locate()
    right = MeasuredGait({"r": load_experimental_data(files.experimental("r"))})
    d = measured_measures(right)["gait_cycle_s"]
    assert isinstance(d, Stat) and d.n == 4
    assert d.mean == pytest.approx(float(np.ptp(load_cp_ik(files.cp_ik).time)), abs=0.005)
    assert measured_measures(right)["cadence_steps_per_min"].mean == pytest.approx(120 / 1.025, rel=0.02)


def test_study_report_sets_the_conditions_side_by_side(tmp_path):
    """``predgait report`` on a copy of the study folder: report.md as before, and report.html with one
    column per selected condition (personalized: case 1, generic: case 3)."""
    out = tmp_path / "paper"
    shutil.copytree(RECORDS, out, ignore=shutil.ignore_patterns("report.html"))
    md_before = (RECORDS / "report.md").read_text()
    assert main(["report", str(out)]) == 0
    assert (out / "report.md").read_text() == md_before   # the Markdown report, from the same records
    page = (out / "report.html").read_text()
    assert re.findall(r"<th>(personalized|generic)</th>", _section(page, "measures-section")) == \
        ["personalized", "generic"]
    row = re.search(r'<tr id="measure-stride_length_m">(.*?)</tr>', page, re.S).group(1)
    assert "1.142" in row and "1.164" in row and "1.017 ± 0.072" in row
    assert "<strong>personalized</strong> (case 1) against <strong>generic</strong> (case 3)" in page
    assert re.findall(r'<figure id="figure-([a-z_]+)">', page) == list(RUN_FIGURES)
    assert len(PNG.findall(page)) == len(RUN_FIGURES)
    selected = [c for c in json.loads((RECORDS / "conditions.json").read_text()) if c.get("case") is not None]
    warned = {c["condition"]: c["case"] for c in selected
              if json.loads((RECORDS / "runs" / f"case_{c['case']:02d}" / "summary.json").read_text()).get("warnings")}
    section = _section(page, "warnings")   # each selected run's plausibility warnings, or none
    if warned:
        assert all(f"<strong>{cond}</strong> (case_{case:02d})" in section for cond, case in warned.items())
    else:
        assert "None found in the compared solutions" in section
    for run in ("case_01", "case_03"):   # the runs' folders get their schema
        assert (out / "runs" / run / "summary_schema.json").is_file()


def test_cost_weights_are_read_from_either_layout_of_the_scenario_record():
    """A summary of the one scenario schema ([problem] metabolic_weight, kinematics_tracking.weight)
    and one written before it ([problem.weights]) both show each term's weight and its field."""
    from predgait.analysis.html_report import _cost_rows

    terms = {"metabolic_energy": 0.1, "kinematics_tracking": 0.2, "tendon_force_rate": 0.0}
    new = {"cost_terms": terms, "scenario": {"problem": {"metabolic_weight": 0.25, "rates_weight": 0.001,
                                                         "kinematics_tracking": {"weight": 100.0}}}}
    old = {"cost_terms": terms, "scenario": {"problem": {"weights": {"metabolic": 0.25, "tracking": 100.0,
                                                                     "rates": 0.001}}}}
    got = {k: [(r["weight"], r["weight_key"]) for r in _cost_rows(s)[0]] for k, s in (("new", new), ("old", old))}
    assert got["new"] == [("0.25", "metabolic_weight"), ("100", "kinematics_tracking.weight"), ("0.001", "rates_weight")]
    assert got["old"] == [("0.25", "weights.metabolic"), ("100", "weights.tracking"), ("0.001", "weights.rates")]
    assert _cost_rows({"cost_terms": terms, "scenario": {"problem": {}}})[0][0]["weight"] == "–"
