"""The ``predgait`` command line.

Subcommands:

* ``predgait check-model MODEL.osim|DESCRIPTION.toml|SCENARIO.toml [--against-opensim] [--samples N] [--json REPORT.json]``
  prints what predgait reads from the model (coordinates independent/dependent/locked, bodies,
  muscles, contacts, unsupported elements). ``--against-opensim`` also compares predgait's
  inverse dynamics with OpenSim's over random states (``id_max_abs_error``, N·m or N);
  ``--samples N`` fits muscle-tendon length / moment-arm polynomials to N OpenSim path samples
  within the gait envelope (docs/geometry.md; ``--range COORD=LO:HI`` overrides a coordinate,
  ``--model-ranges`` samples the model's full ranges) and reports the worst muscle's held-out
  RMSE (``lmt_rmse_max_m``, ``moment_arm_rmse_max_m``, m) and each muscle over tolerance with the reason.
  Both need OpenSim (reached through the bridge subprocess).
* ``predgait simulate CONFIG.toml --out DIR [--set key=value ...]`` runs a scenario
  (:mod:`predgait.scenario`), printing IPOPT progress on stderr.
* ``predgait study STUDY.toml --out DIR [--scheduler ADDRESS] [--workers N] [--retry-failed]``
  runs a study's scenario variants (:mod:`predgait.study.spec`) in parallel on Dask, skipping
  finished runs (:mod:`predgait.study.runner`); exit 3 unless every run converged.
* ``predgait estimate spasticity [CONFIG.toml] --out DIR`` estimates the spasticity feedback gains
  from passive-stretch trials (:mod:`predgait.study.estimate`).
* ``predgait estimate muscle-parameters [CONFIG.toml] --out DIR`` estimates optimal fiber and tendon
  slack lengths from gait cycles (:mod:`predgait.study.muscle_parameters`).
* ``predgait report DIR`` rebuilds a study folder's ``report.md``, ``report.html`` and
  ``conditions.json`` from its ``study.json`` and the runs' result folders, or a run's results
  folder's ``report.html`` and ``summary_schema.json`` from its files.
* ``predgait view DIR [DIR ...] --out FILE.html`` writes a self-contained 3D viewer that plays
  the results side by side (:mod:`predgait.analysis.viewer`).
* ``predgait fetch-data [GROUP ...]`` downloads the data files into the cache (:mod:`predgait.fetch`).
* ``predgait compare DIR [DIR ...] [--figures OUT]`` prints a markdown table of the results folders'
  summaries and, with ``--figures``, draws them side by side.

Exit codes: 0 success; 2 a user-facing error (:class:`~predgait.errors.PredgaitError`: bad
config, missing data, unreadable model, OpenSim unavailable), printed on stderr without a
traceback; 3 the solver did not converge (the partial result is still written); 130 interrupted
(a solve stopped by Ctrl-C or SIGTERM also writes its partial result).

The solving commands restart themselves once with faster malloc settings
(:mod:`predgait.solve.process`; ``PREDGAIT_MALLOC_TUNING=0`` turns that off).
"""
from __future__ import annotations

import argparse
import math
import json
import os
import sys
import time
from pathlib import Path

from .errors import PredgaitError, SolverError

__all__ = ["main", "check_model"]

EXIT_OK, EXIT_ERROR, EXIT_SOLVER, EXIT_INTERRUPT = 0, 2, 3, 130
SOLVE_COMMANDS = ("simulate", "study")  # run with the tuned malloc settings of predgait.solve.process
ID_STATES = 60  # random states of the inverse-dynamics comparison (>= 50)


def check_model(model_path, against_opensim: bool = False, samples: int | None = None, seed: int = 0,
                n_states: int = ID_STATES, log=None, ranges: dict | None = None, envelope: bool = True) -> dict:
    """Report on ``model_path``: the :func:`~predgait.osim.summary.summarize` dict plus
    ``id_max_abs_error`` (N·m or N; None unless ``against_opensim``) and ``lmt_rmse_max_m``,
    ``moment_arm_rmse_max_m`` (m; None unless ``samples``). The polynomials are fitted over the
    gait envelope (docs/geometry.md; ``envelope=False``: the model's ranges), ``ranges``
    (coordinate -> (min, max) rad) overriding it. ``log`` receives the printed summary,
    then each check's result line."""
    from .osim.reader import read_osim
    from .osim.summary import format_summary, summarize

    model_path, extra, shift = _model_to_check(Path(model_path))
    model = read_osim(model_path, extra_sets=extra)
    rep = summarize(model)
    if log:
        log(format_summary(rep))
    rep.update({"id_max_abs_error": None, "lmt_rmse_max_m": None, "moment_arm_rmse_max_m": None})
    if against_opensim or samples:
        from . import bridge
        from .errors import BridgeError

        if not bridge.available():
            raise BridgeError("OpenSim is not importable by the bridge python: install opensim (pip install "
                              "'predgait[opensim]') or set the bridge interpreter; needed for --against-opensim "
                              "and --samples")
    combined = None
    if (extra or shift) and (against_opensim or samples):   # OpenSim combines the sets; both sides read that file
        from . import bridge

        combined = bridge.combined_model(model_path, extra, sphere_shift=shift)
    if against_opensim:
        from .physics.verification import force_set_errors, inverse_dynamics_error

        t = time.perf_counter()
        rep.update(inverse_dynamics_error(model_path, n_states=n_states, seed=seed))   # the skeleton alone
        rep["id_time_s"] = time.perf_counter() - t
        if log:
            log(f"inverse dynamics vs OpenSim over {n_states} random states: max |dtau| = "
                f"{rep['id_max_abs_error']:.3g} (N·m or N) at coordinate {rep['id_worst_coordinate']}, "
                f"largest |tau| {rep['id_tau_max_abs']:.4g}")
        if combined is not None:
            rep.update(force_set_errors(combined, seed=seed))
            if log:
                log(_force_set_line(rep))
    if samples:
        from .physics.geometry_envelope import GAIT_ENVELOPE
        from .physics.geometry_sampling import check_model_geometry

        geo = check_model_geometry(combined or model_path, samples=samples, seed=seed, envelope=GAIT_ENVELOPE if envelope else None,
                                   **({"ranges": ranges} if ranges else {}))
        rep["geometry"] = geo
        rep["lmt_rmse_max_m"] = geo["lmt_rmse_max_m"]
        rep["moment_arm_rmse_max_m"] = geo["moment_arm_rmse_max_m"]
        if log:
            for line in _geometry_lines(geo):
                log(line)
    return rep


def _force_set_line(rep: dict) -> str:
    """One line of :func:`~predgait.physics.verification.force_set_errors`' results."""
    def v(key, unit):
        x = rep.get(key)
        return "none" if x is None else f"{x:.3g} {unit}"

    return (f"with its extra sets, over {rep['forces_n_states']} gait states with the feet in contact: inverse "
            f"dynamics max |dtau| {v('forces_id_max_abs_error', '(N·m or N)')}; FunctionBasedPath lengths "
            f"{v('path_length_max_abs_error_m', 'm')}, moment arms {v('path_moment_arm_max_abs_error_m', 'm')}; "
            f"contact force records {v('contact_force_max_abs_error', '(N or N·m)')} (largest "
            f"{v('contact_force_max_abs', '')}); expression forces {v('expression_force_max_abs_error', '(N·m or N)')}")


def _model_to_check(path: Path) -> tuple[Path, list[Path], tuple | None]:
    """The ``.osim`` file, extra set files and sphere shift (m) of ``path``: an ``.osim`` itself, a model description
    (docs/model-description.md) or a scenario, whose model is taken as the scenario assembles it
    (its model file and sets; the skeleton operators are predgait's own edits, checked apart)."""
    if path.suffix.lower() != ".toml":
        return path, [], None
    from .problem.model_description import description_from_dict
    from .problem.systems import model_file, set_files
    from .tomlfile import read_toml

    raw = read_toml(path, "model description or scenario")
    if "model" in raw and isinstance(raw["model"], dict):   # a scenario
        from .scenario import load_scenario

        from .scenario_setup import model_description

        sc = load_scenario(path)
        desc, root = model_description(sc.raw["model"], sc.data_root), sc.data_root
    elif "osim" in raw:
        desc, root = description_from_dict(raw, path), None
    else:
        from .errors import ConfigError

        raise ConfigError("(file)", "neither a model description (no 'osim') nor a scenario (no [model] table)", path)
    return model_file(desc, root), set_files(desc, root), desc.contact.sphere_shift


def _geometry_lines(geo: dict) -> list[str]:
    """The printed lines of a :func:`~predgait.physics.geometry_sampling.check_model_geometry` summary:
    the sampled ranges (deg), the result line and one line per muscle over tolerance with its reason."""
    src = {"given": "--range", "envelope": "gait envelope", "envelope_mirrored": "gait envelope, sign mirrored",
           "model": "model range", "no_overlap": "model range, no overlap with the envelope"}
    out = ["polynomial sample ranges (deg): " + "; ".join(
        f"{r['coordinate']} {r['lo_deg']:.0f}..{r['hi_deg']:.0f} ({src.get(r['source'], r['source'])})"
        for r in geo["ranges"])]
    orders = ", ".join(f"{n}x{o}" for o, n in geo["orders"].items())
    out.append(f"polynomial fit on {geo['samples']} OpenSim samples ({geo['held_out']} held out): worst lMT RMSE "
               f"{geo['lmt_rmse_max_m'] * 1e3:.3f} mm ({geo['worst_lmt_muscle']}), worst moment-arm RMSE "
               f"{geo['moment_arm_rmse_max_m'] * 1e3:.3f} mm ({geo['worst_moment_arm_muscle']}); orders {orders}; "
               f"{geo['n_not_met']} of {geo['n_muscles']} muscles over tolerance "
               f"({geo['lmt_tol_m'] * 1e3:g} mm lMT, {geo['ma_tol_m'] * 1e3:g} mm moment arm); {geo['wall_s']:.0f} s")
    for r in geo["muscles"]:
        if not r["met"]:
            out.append(f"  {r['muscle']}: lMT {r['lmt_rmse_held_out'] * 1e3:.2f} mm, moment arm "
                       f"{r['ma_rmse_held_out'] * 1e3:.2f} mm: {r['reason']}")
    return out


def _check_json_target(path: Path, option: str = "--json") -> None:
    """Raise DataError (naming ``option`` and ``path``) unless a JSON file can be written at ``path``:
    it must not be a folder, and its nearest existing ancestor must be a folder."""
    from .errors import DataError

    if path.is_dir():
        raise DataError(path, "is a directory, expected the path of a JSON file to write", field=option)
    above = next((p for p in path.parents if p.exists()), None)
    if above is not None and not above.is_dir():
        raise DataError(path, f"cannot be created: {above} is a file, not a folder", field=option)


def _write_json(path: Path, data: dict, option: str = "--json") -> None:
    """Write ``data`` to ``path`` atomically; an OS error becomes a DataError naming ``option``."""
    from .errors import DataError

    _check_json_target(path, option)
    tmp = path.with_name(path.name + ".tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_text(json.dumps(data, indent=2, default=str) + "\n", encoding="utf-8")
        os.replace(tmp, path)
    except OSError as exc:
        if tmp.is_file():
            tmp.unlink()
        raise DataError(path, f"cannot write the JSON report: {exc.strerror or exc}", field=option) from None


def _cmd_check_model(args) -> int:
    # numpy is not imported yet: one BLAS thread per least-squares fit (threads spinning on a
    # busy machine made the polynomial fits ~30x slower); PREDGAIT_BLAS_THREADS or
    # OPENBLAS_NUM_THREADS set by the user win
    os.environ.setdefault("OPENBLAS_NUM_THREADS", os.environ.get("PREDGAIT_BLAS_THREADS", "1"))
    if args.json:
        _check_json_target(Path(args.json))   # before the (possibly long) checks
    rep = check_model(args.model, args.against_opensim, args.samples, seed=args.seed,
                      log=lambda s: print(s, flush=True), ranges=dict(args.range or []) or None,
                      envelope=not args.model_ranges)
    if args.json:
        _write_json(Path(args.json), rep)
        print(f"report written to {args.json}")
    return EXIT_OK


def _cmd_simulate(args) -> int:
    from .scenario import load_scenario
    from .study.simulate import continue_saved, run_scenario

    sets = tuple(args.set or ())
    if args.profile:
        from .solve.profiles import profile_overrides

        sets = profile_overrides(args.profile, "--profile") + sets
    sc = load_scenario(args.config, sets)
    if args.resume:
        sc = continue_saved(sc, args.out, limits=True)
        if not any(g.state for g in sc.guesses):
            sys.stderr.write(f"--resume: no interrupted solve of this scenario's guesses in {args.out}; "
                             "solving from the guesses\n")
    summary = run_scenario(sc, args.out, progress=not args.quiet, overwrite=args.overwrite)
    sel = next((g for g in summary.get("guesses", []) if g.get("selected")), None) if isinstance(summary, dict) else None
    msg = f"converged; result written to {args.out}"
    if sel:
        msg = f"converged from guess '{sel['guess']}' (objective {sel['objective']:.6g}); result written to {args.out}"
    print(msg)
    for w in (summary.get("warnings") or []) if isinstance(summary, dict) else []:
        print(f"warning: {w}", file=sys.stderr)
    return EXIT_OK


def _cmd_study(args) -> int:
    from .study.runner import print_log, run_study
    from .study.spec import load_study

    study = load_study(args.study)
    only = tuple(n for part in args.only for n in part.split(",") if n) if args.only else None
    records = run_study(study, args.out, scheduler=args.scheduler, workers=args.workers,
                        retry_failed=args.retry_failed, log=None if args.quiet else print_log, only=only)
    if only:
        records = [r for r in records if r["run"] in only]
    states = [r.get("state") for r in records]
    print(f"{study.name}: {states.count('converged')} of {len(states)} run(s) converged; "
          f"table in {Path(args.out) / 'study.md'}")
    return EXIT_OK if all(s == "converged" for s in states) else EXIT_SOLVER


def _cmd_estimate(args) -> int:
    from .study.estimate import estimate_spasticity, load_estimation_config

    from .analysis.folders import check_writable

    if args.what == "muscle-parameters":
        from .study.muscle_parameters import estimate_muscle_parameters, load_parameter_config

        cfg = load_parameter_config(args.config)
        check_writable(Path(args.out))
        estimate_muscle_parameters(cfg, args.out, log=lambda m: print(m, file=sys.stderr, flush=True))
        print(f"parameters written to {Path(args.out) / 'MTParameters_estimated.mat'}")
        return EXIT_OK
    cfg = load_estimation_config(args.config)
    check_writable(Path(args.out))
    estimate_spasticity(cfg["trials"], args.out, cfg["joints"], cfg["intervals_per_s"],
                        log=lambda m: print(m, file=sys.stderr, flush=True))
    print(f"gains written to {Path(args.out) / 'gains.json'}")
    return EXIT_OK


def _cmd_report(args) -> int:
    from .study.report import rebuild_run_report
    from .study.runner import report_from_index

    if (Path(args.dir) / "study.json").is_file() or not (Path(args.dir) / "summary.json").is_file():
        t0 = time.time()
        md = report_from_index(args.dir)
        html = md.with_name("report.html")
        print(f"report written to {md}" + (f" and {html}" if html.is_file() and html.stat().st_mtime >= t0 - 1
                                           else ""))
    else:
        print(f"report written to {rebuild_run_report(args.dir)}")
    return EXIT_OK


def _cmd_view(args) -> int:
    from .study.viewer import view_results

    labels: dict = {}
    for p in args.results:
        labels[_unique_label(labels, Path(p))] = p
    print(f"viewer written to {view_results(args.results, args.out, list(labels), args.max_triangles)}")
    return EXIT_OK


def _cmd_fetch_data(args) -> int:
    from . import fetch

    for group, folder in fetch.fetch_data(args.groups or fetch.DEFAULT_GROUPS, args.base_url).items():
        print(f"{group}: {folder}")
    return EXIT_OK


def _cmd_compare(args) -> int:
    from .analysis.compare import compare_summaries
    from .errors import DataError

    for p in args.results:
        path = Path(p)
        if not (path / "summary.json" if path.is_dir() else path).is_file():
            raise DataError(path, "not a results folder or summary.json (no summary.json found)")
    print(compare_summaries(args.results), end="")
    if args.figures:
        from .study.report import comparison_figures

        labels = {}
        for p in args.results:
            path = Path(p) if Path(p).is_dir() else Path(p).parent
            if not (path / "trajectories.nc").is_file():
                raise DataError(path, "has no trajectories.nc to draw")
            labels[_unique_label(labels, path)] = path
        for f in comparison_figures(labels, args.figures):
            print(f"figure: {f}")
    return EXIT_OK


def _unique_label(taken: dict, path: Path) -> str:
    label, k = path.name, 2
    while label in taken:
        label, k = f"{path.name} ({k})", k + 1
    return label


def _coordinate_range(text: str) -> tuple[str, tuple[float, float]]:
    """``COORD=LO:HI`` in degrees (metres for translations are not sampled) -> (name, (lo, hi) rad)."""
    try:
        name, span = text.split("=", 1)
        lo, hi = (math.radians(float(v)) for v in span.split(":", 1))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected COORD=LO:HI in degrees, got {text!r}") from None
    if not lo < hi:
        raise argparse.ArgumentTypeError(f"{name}: need LO < HI, got {text!r}")
    return name.strip(), (lo, hi)


def _sample_count(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if n < 8:
        raise argparse.ArgumentTypeError(f"need at least 8 samples (a quarter is held out), got {n}")
    return n


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="predgait", description="Predictive gait simulation with personalized "
                                                              "OpenSim models (CasADi + IPOPT).")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    c = sub.add_parser("check-model", help="summarize an .osim model; optionally verify it against OpenSim",
                       description="Summarize what predgait reads from an .osim file.")
    c.add_argument("model", metavar="MODEL", help="an .osim file, a model description (.toml) or a scenario (.toml)")
    c.add_argument("--against-opensim", action="store_true",
                   help=f"compare inverse dynamics with OpenSim over {ID_STATES} random states")
    c.add_argument("--samples", type=_sample_count, metavar="N",
                   help="fit path polynomials to N OpenSim samples and report held-out RMSE (m)")
    c.add_argument("--seed", type=int, default=0, help="random seed of states and samples (default 0)")
    c.add_argument("--range", type=_coordinate_range, action="append", metavar="COORD=LO:HI",
                   help="sample COORD in [LO, HI] degrees instead of its gait-envelope range (repeatable), e.g. "
                        "hip_flexion_r=-30:100")
    c.add_argument("--model-ranges", action="store_true",
                   help="sample the model's full coordinate ranges instead of the gait envelope "
                        "(docs/geometry.md)")
    c.add_argument("--json", metavar="REPORT.json", help="also write the report as JSON")
    c.set_defaults(func=_cmd_check_model)
    s = sub.add_parser("simulate", help="run a TOML scenario", description="Solve a predictive-simulation scenario.")
    s.add_argument("config", metavar="CONFIG.toml")
    s.add_argument("--out", required=True, metavar="DIR", help="result folder")
    s.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a scenario field: dotted path or unique leaf name, TOML value (relative paths are relative to CONFIG's folder); KEY=none removes the field, as if CONFIG left it out; repeatable")
    s.add_argument("--profile", metavar="NAME", help="solver profile applied before --set: 'reference', 'reference_extended' or 'fast' "
                                                     "(docs/solver-profiles.md)")
    s.add_argument("--overwrite", action="store_true", help="replace a result in DIR (kept until the new run "
                                                              "has converged)")
    s.add_argument("--quiet", action="store_true", help="no progress lines")
    s.add_argument("--resume", action="store_true",
                   help="continue the solves an earlier, interrupted run left in DIR (DIR/solver_states/: "
                        "checkpoints, signal stops, converged guesses, solves stopped by their iteration or time limit) "
                        "from their iterates and multipliers; "
                        "the other guesses start over")
    s.set_defaults(func=_cmd_simulate)
    st = sub.add_parser("study", help="run a grid of scenarios in parallel on Dask (resumable)",
                        description="Run a study file's scenario variants on Dask; a rerun skips finished runs.")
    st.add_argument("study", metavar="STUDY.toml")
    st.add_argument("--out", required=True, metavar="DIR", help="study folder (runs/<run>/, study.json, study.md)")
    st.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler (default: a local cluster)")
    st.add_argument("--workers", type=int, metavar="N", help="local cluster worker processes (default: CPU count)")
    st.add_argument("--retry-failed", action="store_true", help="rerun runs that finished without converging")
    st.add_argument("--only", action="append", metavar="RUN[,RUN]", help="run only these runs (their dependencies "
                                                                          "must have run)")
    st.add_argument("--quiet", action="store_true", help="no progress lines")
    st.set_defaults(func=_cmd_study)
    es = sub.add_parser("estimate", help="estimate subject parameters from data",
                        description="Estimate a subject's parameters from its data.")
    es.add_argument("what", choices=("spasticity", "muscle-parameters"),
                    help="spasticity: feedback gains from passive stretches; muscle-parameters: optimal fiber and "
                         "tendon slack lengths from gait cycles, EMG and joint torques")
    es.add_argument("config", nargs="?", metavar="CONFIG.toml", help="estimation config (default: the child's data)")
    es.add_argument("--out", required=True, metavar="DIR",
                    help="output folder (spasticity: gains.json, comparison.json; muscle-parameters: "
                         "MTParameters_estimated.mat, fit_report.*)")
    es.set_defaults(func=_cmd_estimate)
    rp = sub.add_parser("report", help="rebuild the report of a study folder or of a run's results folder",
                        description="Study folder (holding study.json): rebuild DIR/report.md, DIR/report.html, "
                                    "DIR/conditions.json and the figures from its records and the runs' result "
                                    "folders. Results folder (holding summary.json): rebuild DIR/report.html and "
                                    "DIR/summary_schema.json from its files.")
    rp.add_argument("dir", metavar="DIR", help="study folder (holding study.json) or results folder (summary.json)")
    rp.set_defaults(func=_cmd_report)
    vw = sub.add_parser("view", help="write a 3D viewer (one offline HTML file) of results folders",
                        description="Animate the predicted gait of one or more results folders side by side "
                                    "(bone meshes, muscles coloured by activation, contact spheres, GRFs).")
    vw.add_argument("results", nargs="+", metavar="DIR", help="results folders (holding trajectories.nc)")
    vw.add_argument("--out", required=True, metavar="FILE.html", help="the page to write")
    vw.add_argument("--max-triangles", type=int, default=2500, metavar="N",
                    help="decimate each bone mesh to at most about N triangles (default 2500)")
    vw.set_defaults(func=_cmd_view)
    fd = sub.add_parser("fetch-data", help="download the data files into the cache (pinned commits, sha256-checked)",
                        description="Fetch the scenarios' data files from their GitHub repositories into "
                                    "$PREDGAIT_CACHE/data (default ~/.cache/predgait/data); files already there are kept.")
    fd.add_argument("groups", nargs="*", metavar="GROUP",
                    help="predictcpgait, predictcpgait-geometry, opensim-models (default: predictcpgait opensim-models)")
    fd.add_argument("--base-url", metavar="URL", help="instead of $PREDGAIT_DATA_URL / https://raw.githubusercontent.com/")
    fd.set_defaults(func=_cmd_fetch_data)
    cm = sub.add_parser("compare", help="tabulate the summaries of several results folders",
                        description="One markdown row per results folder: convergence, COT, stride, cycle, "
                                    "knee RMSE and stance knee flexion per leg.")
    cm.add_argument("results", nargs="+", metavar="DIR", help="results folders (or summary.json files)")
    cm.add_argument("--figures", metavar="OUT", help="also draw the results side by side (kinematics, GRF, "
                                                     "cost terms, metrics) as PNGs into OUT")
    cm.set_defaults(func=_cmd_compare)
    return p


def main(argv=None) -> int:
    """Entry point of ``predgait``; returns the exit code (see module doc)."""
    args = build_parser().parse_args(argv)
    if argv is None and args.command in SOLVE_COMMANDS:
        from .solve.process import reexec_tuned

        reexec_tuned("predgait.cli", sys.argv[1:])   # returns when already tuned (or not on glibc)
    try:
        return args.func(args)
    except SolverError as e:
        print(f"predgait {args.command}: {e}", file=sys.stderr)
        return EXIT_INTERRUPT if e.status == "User_Requested_Stop" else EXIT_SOLVER
    except PredgaitError as e:
        print(f"predgait {args.command}: error: {e}", file=sys.stderr)
        return EXIT_ERROR
    except BrokenPipeError:   # e.g. `predgait check-model m.osim | head`
        sys.stdout = open(os.devnull, "w")
        return EXIT_OK
    except KeyboardInterrupt:
        print(f"predgait {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPT


if __name__ == "__main__":
    sys.exit(main())
