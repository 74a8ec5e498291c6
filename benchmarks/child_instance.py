"""The child's configs through the general path against the child's own kind, at the study's mesh:
``configs/cp_child_<variant>.toml`` (an OpenSim-model scenario of the packaged description) and
``configs/predictcpgait_<variant>.toml``, for the personalized and generic variants.

    python benchmarks/child_instance.py --mesh 150 --json benchmarks/results/child_instance.json

Per variant the JSON records: the number of variables and constraints, whether the NLP fingerprints
(:func:`predgait.solve.state.nlp_fingerprint`) agree, the record migration's proof (``proof``:
the objective-and-constraint functions serialize to the same bytes, bounds, initial points and
solver options agree; then IPOPT takes the same iterates, and the N = 150 optimum of the committed
records carries over; benchmarks/migrate_study_records.py), the initial points' largest
difference and the objective and constraint values' largest relative difference at each guess.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
from migrate_study_records import compare_prepared  # noqa: E402 - the proof the record migration makes


def _rel(a, b) -> float:
    import numpy as np

    a, b = np.asarray(a, float).ravel(), np.asarray(b, float).ravel()
    return float(np.max(np.abs(a - b) / np.maximum(np.maximum(np.abs(a), np.abs(b)), 1e-12))) if a.size else 0.0


def compare(variant: str, mesh: int) -> dict:
    import casadi as ca
    import numpy as np

    from predgait.scenario import load_scenario
    from predgait.solve.state import nlp_fingerprint
    from predgait.study.prepare import prepare

    runs, out = {}, {"variant": variant, "mesh_intervals": mesh}
    for kind, name in (("general", f"cp_child_{variant}.toml"), ("own", f"predictcpgait_{variant}.toml")):
        t0 = time.perf_counter()
        sc = load_scenario(ROOT / "configs" / name, [f"mesh_intervals={mesh}"])
        runs[kind] = (sc, prepare(sc))
        out[f"{kind}_config"] = f"configs/{name}"
        out[f"{kind}_build_s"] = round(time.perf_counter() - t0, 1)
    (sg, g), (so, o) = runs["general"], runs["own"]
    out["variables"] = [int(r.nlp.w.numel()) for r in (g, o)]
    out["constraints"] = [int(r.nlp.g.numel()) for r in (g, o)]
    out["fingerprints_agree"] = nlp_fingerprint(g.nlp) == nlp_fingerprint(o.nlp)
    out["proof"] = compare_prepared(o, g, so, sg)   # functions, bounds, initial points, solver options
    fns = [ca.Function("fg", [r.nlp.w], [r.nlp.f, r.nlp.g]) for r in (g, o)]
    out["guesses"] = []
    for (label, bg, tg), (_, bo, to) in zip(g.guesses, o.guesses):
        wg, wo = g.nlp.initial_guess(bg, tf=tg), o.nlp.initial_guess(bo, tf=to)
        fg, go = fns[0](wg), fns[1](wo)
        out["guesses"].append({"guess": label, "initial_point_max_abs_diff": float(np.max(np.abs(
            np.asarray(wg, float) - np.asarray(wo, float)))), "objective": float(fg[0]),
            "objective_rel_diff": _rel(fg[0], go[0]), "constraints_max_rel_diff": _rel(fg[1], go[1])})
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mesh", type=int, default=150)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    rows = [compare(v, args.mesh) for v in ("personalized", "generic")]
    text = json.dumps({"command": " ".join(["python", "benchmarks/child_instance.py", *sys.argv[1:]]),
                       "variants": rows}, indent=1)
    if args.json:
        args.json.write_text(text + "\n", encoding="utf-8")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
