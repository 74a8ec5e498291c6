"""Self-contained HTML reports of a run (``report.html`` in its results folder) and of a study.

One file each, no network: the figures are embedded as base64 PNGs, the style is inline, the
pages are rendered from the Jinja2 templates in ``predgait/analysis/templates``. A run's page
holds, in this order: status and plausibility warnings; the 3D viewer (``viewer.html`` of the
folder, in an iframe, when the folder has one); predicted against measured gait measures with
their definitions and units (:data:`~predgait.analysis.measures.MEASURES`); joint angles of
legs, pelvis and trunk (deg), joint moments (N·m/kg), joint powers (W/kg), GRFs (body weights),
activations against EMG with on/off bars and Pearson r, muscle-tendon lengths (m)
(:func:`~predgait.analysis.figures.report_figures`); cost-term contributions (–) and the solver
summary. A study's page sets its selected solutions side by side in the same views.

The measured gait comes in as a :class:`~predgait.analysis.measures.MeasuredGait` (the study
layer finds it from a folder's ``scenario.toml``); without one the prediction is shown alone.
A folder without ``trajectories.nc`` gets the numbers of its summary and its own
``figures/*.png``.
"""
from __future__ import annotations

import base64
import json
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

__all__ = ["REPORT_FILE", "VIEWER_FILE", "RunView", "load_run_view", "render_run_report", "write_run_report",
           "render_study_report", "write_study_report_html", "COST_WEIGHTS"]

REPORT_FILE = "report.html"
VIEWER_FILE = "viewer.html"
#: cost term → the ``[problem]`` field of the scenario that weighs it
COST_WEIGHTS = {"metabolic_energy": "metabolic_weight", "muscle_activity": "activation_weight",
                "joint_acceleration": "acceleration_weight", "passive_torque": "passive_torque_weight",
                "actuator_excitation": "actuator_weight", "activation_rate": "rates_weight",
                "tendon_force_rate": "rates_weight", "kinematics_tracking": "kinematics_tracking.weight",
                "muscle_excitation": "excitation_weight"}
#: the same in the ``[problem.weights]`` table of summaries written before scenarios had one schema
_OLD_WEIGHTS = {"metabolic_energy": "metabolic", "muscle_activity": "activation", "joint_acceleration": "acceleration",
                "passive_torque": "passive_torque", "actuator_excitation": "trunk_excitation",
                "activation_rate": "rates", "tendon_force_rate": "rates", "kinematics_tracking": "tracking"}
#: decimals per measure unit
_DIGITS = {"m": 3, "s": 3, "m/s": 2, "steps/min": 1, "% of cycle": 1, "deg": 1, "BW": 2, "J/(kg·m)": 2}


# ------------------------------------------------------------------------------- formatting
def _finite(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def fmt(x, digits: int = 3, missing: str = "–") -> str:
    """``x`` with ``digits`` decimals ("–" when not a finite number); general format for
    very small or large magnitudes."""
    if not _finite(x):
        return missing
    if x != 0 and ((digits >= 3 and round(x, digits) == 0) or abs(x) >= 1e6):
        return f"{x:.3g}"
    return f"{x:.{digits}f}"


def _stat_text(v, digits: int) -> tuple[str, str]:
    """(cell, note) of a measured value: a Stat → "mean ± sd", note "n = k cycles"; a reason → n/a."""
    from .measures import Stat

    if isinstance(v, Stat):
        text = fmt(v.mean, digits) + (f" ± {fmt(v.sd, digits)}" if v.sd is not None else "")
        return text, f"{v.n} cycle{'s' if v.n != 1 else ''}"
    return "n/a", str(v) if v else "not measured"


def _version() -> str:
    try:
        from importlib.metadata import version

        return version("predgait")
    except Exception:  # noqa: BLE001 - not installed as a distribution
        return "unknown"


def _env():
    import jinja2

    env = jinja2.Environment(loader=jinja2.PackageLoader("predgait.analysis", "templates"),
                             autoescape=jinja2.select_autoescape(("html",)), undefined=jinja2.StrictUndefined,
                             trim_blocks=True, lstrip_blocks=True)
    env.filters["fmt"] = fmt
    env.filters["sig"] = lambda x, n=4: f"{x:.{n}g}" if _finite(x) else "–"
    return env


def _png_uri(data: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(data).decode("ascii")


# ------------------------------------------------------------------------------- one run
@dataclass
class RunView:
    """A results folder as the report sees it: its ``summary``, its full-cycle trajectory
    (None without ``trajectories.nc``), the solved trajectory's duration ``solved_tf`` (s),
    the figure panels and names (``joints``, ``muscles``, ``emg``, ``translations``, ``knee``,
    ``knee_sign``) and the heel-strike ``thresholds`` (side → N)."""

    folder: Path
    summary: dict
    traj: object | None
    solved_tf: float | None
    joints: tuple
    muscles: tuple
    emg: dict
    translations: tuple | None
    knee: dict
    knee_sign: float
    thresholds: dict
    notes: list = field(default_factory=list)

    @property
    def name(self) -> str:
        sc = self.summary.get("scenario") if isinstance(self.summary.get("scenario"), dict) else {}
        return str(sc.get("name") or self.folder.name)


def _knee_sign(traj, coord: str) -> float:
    """+1 when the knee coordinate is positive in flexion: flexion is the direction of the
    larger excursion from zero over the cycle."""
    q = traj.column("q", coord)
    return -1.0 if abs(float(q.min())) > abs(float(q.max())) else 1.0


def load_run_view(folder, spec=None) -> RunView:
    """The :class:`RunView` of a results folder. ``spec``: the model's
    :class:`~predgait.analysis.spec.ReportSpec` (panels, knee, half cycle); without it the
    panels are every left/right coordinate and muscle pair of the trajectory. Raises
    DataError when ``summary.json`` is missing or unreadable."""
    from ..errors import DataError
    from .halfcycle import unfold_half_cycle
    from .spec import CP_JOINTS, side_stems
    from .trajectory import read_netcdf
    from ..data.names import is_translation

    folder = Path(folder)
    p = folder / "summary.json"
    try:
        summary = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DataError(p, "not a results folder (no summary.json)") from None
    except (OSError, ValueError) as e:
        raise DataError(p, f"cannot read the summary: {e}") from None
    if not isinstance(summary, dict):
        raise DataError(p, f"expected a JSON object, got {type(summary).__name__}")
    notes = []
    traj = solved_tf = None
    if (folder / "trajectories.nc").is_file():
        try:
            solved = read_netcdf(folder / "trajectories.nc")
            solved_tf = solved.tf
            traj = unfold_half_cycle(solved, tuple(getattr(spec, "antisymmetric", ()) or ())) \
                if summary.get("half_cycle_unfolded") else solved
        except DataError as e:
            notes.append(f"trajectories.nc not drawn: {e}")
    else:
        notes.append("the folder holds no trajectories.nc: the numbers are the summary's and the figures the "
                     "folder's own figures/*.png")
    hs = summary.get("heel_strike") if isinstance(summary.get("heel_strike"), dict) else {}
    thresholds = {s: (hs.get(side) or {}).get("threshold_n") for s, side in (("r", "right"), ("l", "left"))}
    thresholds = {s: float(v) for s, v in thresholds.items() if _finite(v)}
    if spec is not None:
        joints, muscles, emg = tuple(spec.joints), tuple(spec.muscles), dict(spec.emg)
        knee, ksign, trans = dict(spec.knee or {}), float(spec.knee_flexion_sign), spec.translations
    elif traj is not None:
        stems = side_stems(traj.coordinates)
        titles = dict(CP_JOINTS)
        joints = tuple((s, titles.get(s, s.replace("_", " "))) for s in stems if not is_translation(f"{s}_r"))
        muscles, emg, trans = side_stems(traj.muscles), {}, None
        kstem = next((s for s, _ in joints if "knee" in s), None)
        knee = {s: f"{kstem}_{s}" for s in ("r", "l")} if kstem else {}
        ksign = _knee_sign(traj, knee["r"]) if kstem else 1.0
    else:
        joints, muscles, emg, knee, ksign, trans = (), (), {}, {}, 1.0, None
    return RunView(folder, summary, traj, solved_tf, joints, muscles, emg, trans, knee, ksign, thresholds, notes)


def _measured_for(measured, view: RunView):
    from dataclasses import replace

    if measured is None:
        return None
    return replace(measured, knee=dict(view.knee) or measured.knee) if view.knee else measured


def predicted_values(view: RunView) -> dict:
    """Measure key → predicted value (number or {right, left}) of the run: the summary's, else
    computed from its trajectory (a summary written before the key existed)."""
    from .measures import cycle_measures

    s = view.summary
    computed: dict = {}
    if view.traj is not None and any(m not in s for m in ("stance_percent", "cadence_steps_per_min")):
        try:
            computed, _ = cycle_measures(view.traj, view.knee or None, view.knee_sign, view.thresholds)
        except Exception:  # noqa: BLE001 - shown as missing
            computed = {}
    out = {}
    from .measures import MEASURES

    for m in MEASURES:
        v = s.get(m.key, computed.get(m.key))
        if m.key == "step_width_m" and isinstance(v, dict):
            v = v.get("mean")
        if m.key == "cadence_steps_per_min" and v is None and _finite(s.get("gait_cycle_s")) and s["gait_cycle_s"] > 0:
            v = 120.0 / s["gait_cycle_s"]
        out[m.key] = v
    return out


def _why_missing(view: RunView, key: str, side: str | None) -> str:
    errs = view.summary.get("metric_errors") or {}
    e = errs.get(f"{key}.{side}" if side else key) or errs.get(key)
    if e:
        return str(e)
    if view.traj is None:
        return "not in this summary, and no trajectories.nc to compute it from"
    return "not computed"


def measure_rows(views: Sequence[RunView], measured=None) -> list[dict]:
    """One row per measure and side: ``id``, ``label``, ``side``, ``unit``, ``definition``,
    ``first`` (the first row of its measure), ``span`` (rows of the measure), ``predicted``
    (one {text, note} per view) and ``measured`` {text, note}."""
    from .measures import MEASURES, measured_measures

    meas = measured_measures(measured, knee_sign=views[0].knee_sign) if measured is not None else {}
    preds = [predicted_values(v) for v in views]
    rows = []
    for m in MEASURES:
        digits = _DIGITS.get(m.unit, 3)
        sides = ("right", "left") if m.sided else (None,)
        for i, side in enumerate(sides):
            cells = []
            for v, p in zip(views, preds):
                x = p.get(m.key)
                x = x.get(side) if side and isinstance(x, dict) else (None if side else x)
                cells.append({"text": fmt(x, digits) if _finite(x) else "n/a",
                              "note": "" if _finite(x) else _why_missing(v, m.key, side)})
            if measured is None:
                mc = {"text": "n/a", "note": "no measured gait for this model"}
            else:
                mv = meas.get(m.key)
                mv = mv.get(side) if side and isinstance(mv, dict) else mv
                text, note = _stat_text(mv, digits)
                mc = {"text": text, "note": note}
            rows.append({"id": f"measure-{m.key}" + (f"-{side}" if side else ""), "key": m.key, "label": m.label,
                         "side": side or "", "unit": m.unit, "definition": m.definition, "first": i == 0,
                         "span": len(sides), "predicted": cells, "measured": mc})
    return rows


def _warnings(view: RunView) -> tuple[list[str], str]:
    """(warnings, where from): the summary's, else computed now from the trajectory."""
    w = view.summary.get("warnings")
    if isinstance(w, list):
        return [str(x) for x in w], "summary"
    if view.traj is None:
        return [], "unchecked"
    from .plausibility import plausibility_warnings

    ft = ((view.summary.get("scenario") or {}).get("problem") or {}).get("final_time")
    bounds = tuple(ft[:2]) if isinstance(ft, list) and len(ft) >= 2 else None
    try:
        return plausibility_warnings(view.traj, view.summary, bounds, view.solved_tf), "computed"
    except Exception as e:  # noqa: BLE001 - shown, not hidden
        return [f"the plausibility checks failed: {type(e).__name__}: {e}"], "computed"


def _weight(problem: dict, term: str) -> tuple[float | None, str]:
    """(weight, its dotted field under ``problem.``) of a cost term in a summary's ``[problem]``
    record, or (None, "")."""
    if isinstance(problem.get("weights"), dict):
        key = _OLD_WEIGHTS.get(term)
        w = problem["weights"].get(key)
        return (w, f"weights.{key}") if _finite(w) else (None, "")
    node, key = problem, COST_WEIGHTS.get(term) or ""
    for part in key.split(".") if key else ():
        node = node.get(part) if isinstance(node, dict) else None
    return (node, key) if _finite(node) else (None, "")


def _cost_rows(summary: dict) -> tuple[list[dict], float | None]:
    from .summary_schema import COST_TERM_DEFINITIONS

    terms = summary.get("cost_terms") if isinstance(summary.get("cost_terms"), dict) else {}
    problem = ((summary.get("scenario") or {}).get("problem") or {})
    total = sum(v for v in terms.values() if _finite(v)) if terms else None
    rows = []
    for t, v in terms.items():
        w, wkey = _weight(problem, t)
        rows.append({"term": t.replace("_", " "), "weight": f"{w:g}" if w is not None else "–",
                     "weight_key": wkey, "value": v if _finite(v) else None,
                     "percent": 100.0 * v / total if _finite(v) and total else None,
                     "definition": COST_TERM_DEFINITIONS.get(t, "")})
    return rows, total


def _emg_rows(agreements: Sequence[Mapping], emg: Mapping[str, str]) -> list[dict]:
    """One row per muscle with EMG: per view and side the Pearson r and on/off agreement (%)."""
    rows = []
    for m, ch in emg.items():
        cells = []
        for ag in agreements:
            cell = {}
            for s in ("r", "l"):
                a = (ag.get(s) or {}).get(m) or {}
                cell[s] = {"r": a.get("r"), "agree": a.get("on_agreement_percent")}
            cells.append(cell)
        if any(c[s]["r"] is not None for c in cells for s in ("r", "l")):
            rows.append({"muscle": m, "channel": ch, "cells": cells})
    return rows


def _synergy_rows(summary: dict) -> list[dict]:
    sim = summary.get("synergy_similarity") if isinstance(summary.get("synergy_similarity"), dict) else {}
    rows = []
    for s, side in (("r", "right"), ("l", "left")):
        v = sim.get(s)
        if isinstance(v, dict):
            rows.append({"side": side, "n": v.get("n"), "vaf": v.get("vaf"), "weights_r": v.get("mean_weights_r"),
                         "weights_r2": v.get("mean_weights_r2"), "activations_r": v.get("mean_activations_r")})
    return rows


def _files(folder: Path) -> list[dict]:
    names = ("summary.json", "summary_schema.json", "scenario.toml", "trajectories.nc", "kinematics.mot", "grf.mot",
             "external_loads.xml", VIEWER_FILE)
    return [{"name": n, "href": n} for n in names if (folder / n).is_file()]


def _folder_figures(view: RunView) -> list[dict]:
    out = []
    for rel in sorted((view.folder / "figures").glob("*.png")) if (view.folder / "figures").is_dir() else []:
        out.append({"name": rel.stem, "title": rel.stem.replace("_", " "), "caption": f"figures/{rel.name} of the "
                    "folder (the run's own panels, in N and N·m)", "src": _png_uri(rel.read_bytes())})
    return out


def _draw(figs) -> list[dict]:
    from .figures import figure_png

    out = []
    for f in figs:
        out.append({"name": f.name, "title": f.title, "caption": f.caption, "src": _png_uri(figure_png(f.make()))})
    return out


def _solver(summary: dict) -> dict:
    from .report import solver_section

    s = summary.get("solver")
    return {**solver_section(summary), **(s if isinstance(s, dict) else {})}


def _final_name(folder: Path) -> str:
    """The result folder's name (a run writes its page in ``<name>.partial`` before moving it)."""
    from .folders import PARTIAL_SUFFIX

    n = folder.name
    return n[:-len(PARTIAL_SUFFIX)] if n.endswith(PARTIAL_SUFFIX) else n


def _neuro_figures(view: RunView, spec) -> list:
    """The synergy and spasticity panels (:mod:`predgait.analysis.neuro_figures`) that apply."""
    from .figures import ReportFigure
    from .neuro_figures import spasticity_figure, synergy_figure

    out = []
    traj, problem = view.traj, (view.summary.get("scenario") or {}).get("problem") or {}
    n = int(problem.get("synergies") or 0) if isinstance(problem, dict) else 0
    if traj is not None and n > 0 and getattr(spec, "synergies", None) is not None:
        out.append(ReportFigure("synergies", f"Muscle synergies ({n} per leg) against the child's",
                                "weights (–, max 1 per synergy) per muscle and activation profiles (–, max 1) over "
                                "% of the gait cycle, each predicted synergy beside the experimental one it is paired "
                                "with; r: Pearson correlation", lambda: synergy_figure(traj, spec.synergies, n)))
    if traj is not None and "a_fb_force" in traj and "a_fb_rate" in traj:
        out.append(ReportFigure("spasticity", "Spastic feedback against EMG",
                                "feed-forward, force-feedback and force-rate-feedback activations (–) of each spastic "
                                "muscle, stacked, over % of the gait cycle from that leg's heel strike; EMG mean ± 2 SD "
                                "scaled to the total's peak (timing, not magnitude)",
                                lambda: spasticity_figure(traj, getattr(spec, "experimental", None),
                                                          dict(getattr(spec, "emg", {}) or {}))))
    return out


def run_context(view: RunView, measured=None, spec=None) -> dict:
    """The template context of a run's report (see ``templates/run_report.html``)."""
    from .figures import Curve, report_figures
    from .measures import ON_FRACTION, emg_agreement

    s = view.summary
    measured = _measured_for(measured, view)
    warnings, wsource = _warnings(view)
    agreement = {}
    if view.traj is not None and measured is not None and view.emg:
        try:
            agreement = emg_agreement(view.traj, measured, view.emg, view.thresholds)
        except (KeyError, ValueError, IndexError) as e:
            view.notes.append(f"EMG agreement not computed: {e}")
    cost_rows, cost_total = _cost_rows(s)
    if view.traj is not None:
        curve = Curve("predicted", view.traj, "C3", view.thresholds)
        figs = _draw(report_figures([curve], measured, view.joints or None, view.muscles or None, view.emg,
                                    view.translations, agreement,
                                    [(view.name, s["cost_terms"])] if s.get("cost_terms") else ())
                     + _neuro_figures(view, spec))
    else:
        figs = _folder_figures(view)
    sc = s.get("scenario") if isinstance(s.get("scenario"), dict) else {}
    exp = (measured.experimental or {}) if measured is not None else {}
    return {
        "title": f"{view.name}: predicted gait", "name": view.name, "description": sc.get("description") or "",
        "folder": _final_name(view.folder) if s.get("success") else view.folder.name, "partial": not s.get("success"),
        "version": _version(),
        "summary": s, "solver": _solver(s), "guesses": [g for g in s.get("guesses") or [] if isinstance(g, dict)],
        "constraint_violation": s["constraint_violation"] if isinstance(s.get("constraint_violation"), dict) else {},
        "warnings": warnings, "warnings_source": wsource,
        "metric_errors": s.get("metric_errors") if isinstance(s.get("metric_errors"), dict) else {},
        "viewer": (view.folder / VIEWER_FILE).is_file(), "viewer_file": VIEWER_FILE,
        "measures": measure_rows([view], measured), "columns": ["predicted"],
        "measured_source": measured_source_text(exp),
        "figures": figs, "emg_rows": _emg_rows([agreement], view.emg), "on_fraction": ON_FRACTION,
        "cost_rows": cost_rows, "cost_total": cost_total, "synergies": _synergy_rows(s),
        "files": _files(view.folder), "notes": view.notes,
        "threshold_n": view.thresholds.get("l") or 30.0,
        "knee_rmse": s.get("knee_rmse_deg") if isinstance(s.get("knee_rmse_deg"), dict) else {},
    }


def measured_source_text(exp: Mapping) -> str:
    """Each measured data file once, with its cycles per leg: ``"ExperimentalData_r.mat (5 cycles)"``."""
    seen: dict[str, list[str]] = {}
    for s, e in exp.items():
        seen.setdefault(Path(e.source).name, []).append(f"{e.n_trials} {'right' if s == 'r' else 'left'}")
    return ", ".join(f"{name} ({', '.join(legs)} cycle(s))" for name, legs in seen.items())


def render_run_report(folder, measured=None, spec=None) -> str:
    """The HTML of ``folder``'s report (module doc); ``measured``: MeasuredGait or None
    (default: ``spec.experimental`` when given)."""
    view = load_run_view(folder, spec)
    if measured is None:
        from .measures import measured_gait

        measured = measured_gait(spec)
    return _env().get_template("run_report.html").render(**run_context(view, measured, spec))


def write_run_report(folder, measured=None, spec=None, out: str | os.PathLike | None = None) -> Path:
    """Write ``folder``'s report to ``out`` (default ``folder/report.html``), atomically; returns
    its path."""
    from ..data.motion import atomic_write_text

    html = render_run_report(folder, measured, spec)
    return atomic_write_text(Path(out) if out is not None else Path(folder) / REPORT_FILE, html)


# ------------------------------------------------------------------------------- a study
_BOLD = re.compile(r"\*\*(.+?)\*\*")
#: matplotlib's default colours C0 … C9 (the curves' colours), for the page's swatches
_CSS_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22",
               "#17becf")


def markdown_lines_html(lines: Sequence[str]) -> str:
    """The study findings' Markdown (### headings, "- " items with "  - " sub-items, **bold**)
    as HTML, escaped."""
    from markupsafe import Markup, escape

    def inline(t: str) -> str:
        return _BOLD.sub(lambda m: f"<strong>{m.group(1)}</strong>", str(escape(t)))

    out, open_list = [], False
    for ln in lines:
        if not ln.strip():
            continue
        if ln.startswith("### "):
            if open_list:
                out.append("</ul>")
                open_list = False
            out.append(f"<h3>{inline(ln[4:])}</h3>")
        elif ln.lstrip().startswith("- "):
            if not open_list:
                out.append("<ul>")
                open_list = True
            sub = ln.startswith("  ")
            out.append(f"<li{' class=sub' if sub else ''}>{inline(ln.lstrip()[2:])}</li>")
        else:
            if open_list:
                out.append("</ul>")
                open_list = False
            out.append(f"<p>{inline(ln)}</p>")
    if open_list:
        out.append("</ul>")
    return Markup("\n".join(out))


@dataclass
class StudyItem:
    """One selected solution of a study: ``label`` (condition or run), its run's folder name
    ``run``, its :class:`RunView` and a ``note`` (e.g. the candidates)."""

    label: str
    run: str
    view: RunView
    note: str = ""


def render_study_report(out_dir, name: str, description: str, progress: str, items: Sequence[StudyItem],
                        measured=None, conditions: Sequence[dict] = (), findings: Sequence[str] = ()) -> str:
    """The HTML of a study report (module doc): ``items`` side by side against ``measured``;
    ``conditions``: the selected conditions (``conditions.json`` objects); ``findings``: the
    Markdown lines of the comparisons' findings."""
    from .figures import Curve, report_figures
    from .measures import ON_FRACTION, emg_agreement

    out = Path(out_dir)
    palette = [f"C{i}" for i in range(10)]
    views = [it.view for it in items]
    drawn = [it for it in items if it.view.traj is not None]
    m0 = _measured_for(measured, views[0]) if views else measured
    curves = [Curve(it.label, it.view.traj, palette[k % 10], it.view.thresholds) for k, it in enumerate(items)
              if it.view.traj is not None]
    agreements = []
    for it in items:
        try:
            agreements.append(emg_agreement(it.view.traj, m0, it.view.emg, it.view.thresholds)
                              if it.view.traj is not None and m0 is not None and it.view.emg else {})
        except (KeyError, ValueError, IndexError):
            agreements.append({})
    figs = []
    if curves:
        v0 = drawn[0].view
        figs = _draw(report_figures(curves, m0, v0.joints or None, v0.muscles or None, v0.emg, v0.translations, None,
                                    [(it.label, it.view.summary.get("cost_terms") or {}) for it in drawn]))
    terms = list(dict.fromkeys(t for v in views for t in (v.summary.get("cost_terms") or {})))
    cost_rows = [{"term": t.replace("_", " "),
                  "values": [(v.summary.get("cost_terms") or {}).get(t) for v in views]} for t in terms]
    runs = []
    for it in items:
        w, src = _warnings(it.view)
        folder = out / "runs" / it.run
        runs.append({"label": it.label, "run": it.run, "note": it.note, "solver": _solver(it.view.summary),
                     "warnings": w, "warnings_source": src, "status": it.view.summary.get("status"),
                     "report": f"runs/{it.run}/{REPORT_FILE}" if (folder / REPORT_FILE).is_file() else None,
                     "viewer": f"runs/{it.run}/{VIEWER_FILE}" if (folder / VIEWER_FILE).is_file() else None,
                     "drawn": it.view.traj is not None, "notes": it.view.notes})
    exp = (m0.experimental or {}) if m0 is not None else {}
    ctx = {"title": f"{name}: study report", "name": name, "description": description, "progress": progress,
           "version": _version(), "runs": runs, "columns": [it.label for it in items],
           "measures": measure_rows(views, m0) if views else [],
           "measured_source": measured_source_text(exp),
           "figures": figs, "emg_rows": _emg_rows(agreements, (views[0].emg if views else {})),
           "on_fraction": ON_FRACTION, "cost_rows": cost_rows, "conditions": list(conditions),
           "findings": markdown_lines_html(findings) if findings else "", "colors": _CSS_COLORS}
    return _env().get_template("study_report.html").render(**ctx)


def write_study_report_html(out_dir, name: str, description: str, progress: str, items: Sequence[StudyItem],
                            measured=None, conditions: Sequence[dict] = (), findings: Sequence[str] = ()) -> Path:
    """Write ``out_dir/report.html`` (:func:`render_study_report`), atomically; returns its path."""
    from ..data.motion import atomic_write_text

    return atomic_write_text(Path(out_dir) / REPORT_FILE,
                             render_study_report(out_dir, name, description, progress, items, measured, conditions,
                                                 findings))
