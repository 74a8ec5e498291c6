"""benchmarks/child_regression.py: the regression criteria and where two solver paths part."""
from benchmark_scripts import load


def _facts(objective, knee_r, knee_l, trace, success=True):
    return {"objective": objective, "success": success, "trace": trace,
            "stance_knee_flexion_deg": {"right": knee_r, "left": knee_l}}


def test_criteria_and_the_iteration_where_paths_part():
    m = load("child_regression")
    trace = [[0, 1.0, 9.0], [10, 0.5, 1.0], [20, 0.2, 0.1]]
    parted = [[0, 1.0, 9.0], [10, 0.5 * (1 + 1e-9), 1.0], [20, 0.21, 0.1]]
    c = m.compare(_facts(0.1, 20.0, 7.0, trace), _facts(0.1004, 20.9, 7.5, parted))
    assert abs(c["objective_rel_diff"] - 0.004) < 1e-12 and c["objective_within"] and c["stance_knee_within"]
    assert c["paths_part_at_iteration"] == 20 and c["both_converged"]
    c = m.compare(_facts(0.1, 20.0, 7.0, trace), _facts(0.1006, 21.2, 7.0, trace, success=False))
    assert not c["objective_within"] and not c["stance_knee_within"] and not c["both_converged"]
    assert c["paths_part_at_iteration"] is None
