"""The benchmarks' calibration: the reference force program and query are the documented ones
(sizes, a known feasible point, a known depth), the measurement gives positive finite medians
over the repetitions asked, and the reports carry the calibration in their headers and the
measured figures in its units in the speed-target table (a made-up calibration: no timing is
asserted)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from pydrake.solvers import ClarabelSolver
from sweep_helpers import PUSH

import hierplan
from hierplan.bench.calibration import (
    DRIFT_TOLERANCE,
    UNIT_HEADER,
    Calibration,
    Timing,
    drift_line,
    measure,
    reference_contacts,
    reference_feasible_point,
    reference_pose,
    reference_program,
    reference_world,
    target_rows,
    time_calls,
)
from hierplan.bench.config import BenchConfig
from hierplan.bench.paper_tables import header_lines, speed_target_table
from hierplan.bench.report import Report
from hierplan.bench.tables import speed_targets
from hierplan.programs.force_feasibility import EQUILIBRIUM_TOL

FAKE = Calibration(
    clarabel=Timing(50e-6, 40e-6, 60e-6, 200, 20),
    clarabel_call=Timing(80e-6, 70e-6, 90e-6, 200, 20),
    pymunk=Timing(10e-6, 9e-6, 12e-6, 200, 20),
    load=1.5,
)


# ------------------------------------------------------------------ the reference program


def test_the_reference_program_has_the_documented_size():
    h = reference_program()
    assert [c.name for c in h.contacts] == ["finger0", "finger1", "table:0", "table:1"]
    assert h.prog.num_vars() == 9 and h.k is not None
    rows = {role: [b.evaluator().num_constraints() for b in bs] for role, bs in h.bindings.items()}
    assert rows == {
        "equilibrium": [3],
        "friction": [4],
        "unilateral": [4],
        "sliding": [2],
        "finger_bound": [1, 1],
        "k_min": [1],
    }
    assert h.max_force == 20.0 and h.mass == 1.0 and h.gravity == 9.81
    np.testing.assert_array_equal(h.direction, [1.0, 0.0, 0.0])
    np.testing.assert_array_equal(h.p_WCm, [0.0, 0.10])
    assert h.k_min == pytest.approx(1e-3 * 9.81)
    fingers, table = h.contacts[:2], h.contacts[2:]
    assert all(c.kind == "finger" and c.mode == "sticking" and c.mu == 0.8 for c in fingers)
    assert all(c.mode == "sliding" and c.mu == 0.5 and c.slide_sign == -1.0 for c in table)
    np.testing.assert_array_equal(
        [c.p_W for c in h.contacts],
        [[-0.08, 0.05], [-0.08, 0.15]]
        + [
            [-0.08, 0.0],
            [0.08, 0.0],
        ],
    )


def test_the_documented_point_is_feasible_and_a_changed_one_is_not():
    h = reference_program()
    x = reference_feasible_point()
    eq, fric, bound = h.residuals(x)
    assert eq <= 1e-12 and fric == 0.0 and bound == 0.0
    np.testing.assert_allclose(x[[4, 6]], [1.839375, 7.970625])
    assert x[8] == pytest.approx(1.095)
    wrong = x.copy()
    wrong[5] = 0.0  # the back corner slides without friction
    assert h.residuals(wrong)[1] > 0.1
    lifted = x.copy()
    lifted[[0, 2]] += 1.0  # fingers push harder: k no longer balances the wrench
    assert h.residuals(lifted)[0] > EQUILIBRIUM_TOL


def test_clarabel_solves_the_reference_no_worse_than_the_known_point():
    h = reference_program()
    sol = h.decode(ClarabelSolver().Solve(h.prog))
    assert sol.feasible and sol.k >= h.k_min * (1 - 1e-6)
    x = reference_feasible_point()
    assert sol.cost <= float(x[:8] @ x[:8])  # the minimum-norm forces


def test_the_reference_query_has_the_documented_depth():
    world = reference_world()
    X = reference_pose()
    assert world.penetration_depth(X) == pytest.approx(1e-3, abs=1e-12)
    assert world.penetration_depth(X + [0.0, 2e-3, 0.0]) == 0.0
    assert reference_contacts()[2].p_W.tolist() == [-0.08, 0.0]


# ------------------------------------------------------------------ measuring


def test_time_calls_times_each_repetition_after_the_warm_up():
    calls = []
    ticks = iter(range(1000))
    t = time_calls(lambda: calls.append(1), repeats=7, warmup=3, clock=lambda: 0.5 * next(ticks))
    assert len(calls) == 10
    assert (t.repeats, t.warmup, t.median_s, t.iqr_s) == (7, 3, 0.5, 0.0)
    one = time_calls(lambda: None, repeats=1, warmup=0)
    assert one.repeats == 1 and one.q1_s == one.median_s == one.q3_s
    for bad in ({"repeats": 0}, {"warmup": -1}, {"repeats": 2.5}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            time_calls(lambda: None, **bad)


def test_the_quartiles_are_those_of_the_samples():
    t = Timing.of([5.0, 1.0, 3.0, 2.0, 4.0], warmup=0)
    assert (t.q1_s, t.median_s, t.q3_s, t.iqr_s) == (2.0, 3.0, 4.0, 2.0)


def test_measure_gives_positive_finite_medians_over_the_repetitions_asked():
    cal = measure(repeats=5, warmup=1)
    for t in (cal.clarabel, cal.clarabel_call, cal.pymunk):
        assert (t.repeats, t.warmup) == (5, 1)
        assert math.isfinite(t.median_s) and t.median_s > 0.0
        assert 0.0 < t.q1_s <= t.median_s <= t.q3_s
    assert cal.in_clarabel(cal.clarabel.median_s) == 1.0
    assert cal.in_pymunk(None) is None


# ------------------------------------------------------------------ in the reports


def _scaled(cal: Calibration, clarabel: float, pymunk: float) -> Calibration:
    def times(t: Timing, f: float) -> Timing:
        return Timing(t.median_s * f, t.q1_s * f, t.q3_s * f, t.repeats, t.warmup)

    return Calibration(
        times(cal.clarabel, clarabel), times(cal.clarabel_call, clarabel), times(cal.pymunk, pymunk)
    )


@pytest.mark.parametrize(
    ("clarabel", "pymunk", "changed"),
    [(1.0, 1.0, False), (1.19, 0.81, False), (1.85, 1.0, True), (1.0, 0.7, True), (0.5, 2.0, True)],
)
def test_the_end_calibration_says_when_the_machine_changed_speed(clarabel, pymunk, changed):
    assert DRIFT_TOLERANCE == 0.2
    line = drift_line(FAKE, _scaled(FAKE, clarabel, pymunk))
    assert f"({clarabel:.2f}x the start's)" in line and f"({pymunk:.2f}x)" in line
    assert ("speed changed during this run" in line) is changed


def test_the_header_records_the_calibration():
    line = FAKE.header_line()
    assert line.startswith("- Calibration (measured at the start of this run, load average 1.50")
    assert "Clarabel reference solve (Clarabel's own solve time) 50.0 µs, IQR 40.0-60.0" in line
    assert "whole `Solve` call on it 80.0 µs, IQR 70.0-90.0" in line
    assert "pymunk reference query 10.0 µs, IQR 9.0-12.0" in line
    assert "medians of 200 timed calls each after 20 untimed ones" in line
    header = header_lines(BenchConfig(models=Path("models"), command="hierplan bench"), FAKE)
    assert header[0] == "# Benchmarks: the paper's Tables I-III" and line in header


def test_the_speed_target_table_states_each_figure_in_both_units():
    rep = Report(log=lambda _: None)
    rows = [
        ["a whole plan", 1.3, 1.0, 129.0],
        ["per program", 160e-6, 600e-6, "-"],
        ["unfinished", 120.0, None, "3 cells > 3 h"],
    ]
    speed_target_table(rep, rows, FAKE)
    (text,) = rep.sections
    lines = text.splitlines()
    head = next(line for line in lines if line.startswith("| measure"))
    assert head == ("| measure | target | measured | " + " | ".join(UNIT_HEADER) + " | paper (s) |")
    assert "| a whole plan | 1.30 s | 1.00 s | 20,000 | 100,000 | 129 |" in lines
    assert "| per program | 160 µs | 600 µs | 12.0 | 60.0 | - |" in lines
    assert "| unfinished | 120 s | * | * | * | 3 cells > 3 h |" in lines
    assert "compare these columns" in text
    assert target_rows(rows[:1], None) == [["a whole plan", "1.30 s", "1.00 s", None, None, 129.0]]


def test_the_speed_targets_include_the_time_per_program():
    push = hierplan.load_scenario(PUSH)
    contact_path = hierplan.plan(push).contact_path
    measured = {
        "tumble_b": {
            12: {"per_program": 900.0, "clarabel_per_program": 90.0},
            40: {"per_program": 600.0, "clarabel_per_program": 80.0},
        }
    }
    rows = speed_targets({}, measured, push, contact_path, lambda _: None)
    (per,) = [r for r in rows if "per program" in r[0]]
    assert "discretization 40" in per[0]
    assert per[1:] == [pytest.approx(160e-6), pytest.approx(600e-6), "-"]
