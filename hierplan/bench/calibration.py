"""The machine's calibration: two reference timings measured in the same run as the benchmark
tables, so that figures from different machines can be compared in units of this machine.

A benchmark's seconds say as much about the machine as about the planner (machines of one kind
differ by 2x, and a shared machine's load changes by the hour). Each benchmark run therefore
times, at its start, two fixed pieces of the work the planner does, and states its figures in
them as well:

* **Clarabel reference solve** (:func:`reference_program`): one motion program of paper eq. (3),
  built by the project's builder (:func:`~hierplan.programs.force_feasibility.build_motion_program`)
  and solved by Drake's ``ClarabelSolver``. The unit is the median of Clarabel's own solve time
  (the solver's ``solve_time``, the measure of Table Ib's *Clarabel µs/program* column); the
  wall time of the whole ``Solve`` call (Drake's translation of the program included) is
  recorded beside it.
* **pymunk reference query** (:func:`reference_query`): one penetration-depth query of the
  project's collision module (:meth:`~hierplan.collision.CollisionWorld.penetration_depth`,
  pymunk's ``Space.shape_query`` and the depth's confirmation), the check the planner makes at
  every pose it samples.

Each is run ``warmup`` times untimed, then ``repeats`` times, each call timed on its own with
:func:`time.perf_counter`; the median and the quartiles are kept (:class:`Timing`), so a few
calls slowed by another process do not move the unit. A figure of ``t`` seconds is then
``t / clarabel.median_s`` Clarabel reference solves and ``t / pymunk.median_s`` pymunk reference
queries (:meth:`Calibration.in_clarabel`, :meth:`Calibration.in_pymunk`).

The reference problem (the tumble scenario's box, ``models/tumble.yaml``, pushed along its
table):

* a box 0.16 m wide and 0.20 m tall, mass 1 kg, gravity 9.81 m/s^2, its centre of mass at
  ``(0, 0.10)``, its bottom face on a table whose surface is ``y = 0``;
* two fingers on its left face at ``(-0.08, 0.05)`` and ``(-0.08, 0.15)``, normal ``(1, 0)``,
  friction 0.8, force bound 20 N (second-order cones);
* the table's contacts at its bottom corners ``(-0.08, 0)`` and ``(0.08, 0)``, normal ``(0, 1)``,
  friction 0.5, *sliding* along ``+x``;
* the desired motion ``d = (1, 0, 0)`` (slide right, no rotation), ``k >= k_min = 1e-3 m g``.

Its program has 9 decision variables (``f_n, f_t`` of the 4 contacts, then ``k``) and 3
equilibrium rows, 2 sliding rows, 4 friction rows (the fingers'), 4 unilateral bounds, 2 finger
cones and 1 bound on ``k``. It is feasible; :func:`reference_feasible_point` is a known
feasible (not minimum-norm) force set: each finger pushes 3 N, the table carries the weight
unevenly (1.839375 N at the back corner, 7.970625 N at the front) against a friction of 0.5 times
that, and ``k = 1.095 N``. The reference query puts the same box 1 mm into the same table (a
1.2 m by 0.05 m slab): its depth is 0.001 m.
"""

from __future__ import annotations

import math
import os
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from hierplan.collision import CollisionWorld
    from hierplan.geometry import Pose
    from hierplan.programs.force_feasibility import ForceContact, ForceProgram

REPEATS = 200
"""Timed calls of each reference (after the warm-up)."""

WARMUP = 20
"""Untimed calls of each reference before the timed ones."""

BOX_HALF_WIDTH = 0.08
BOX_HEIGHT = 0.20
MASS = 1.0
GRAVITY = 9.81
TABLE_FRICTION = 0.5
FINGER_FRICTION = 0.8
MAX_FORCE = 20.0
FINGER_HEIGHTS = (0.05, 0.15)
DIRECTION = (1.0, 0.0, 0.0)
QUERY_DEPTH = 0.001
"""How far (m) the reference query's box is sunk into the table."""


REFERENCES_NOTE = (
    "The reference solve is Drake's `ClarabelSolver` on one fixed motion program of eq. (3) "
    "built by the project's builder: the tumble box pushed along its table by two fingers on "
    "its left face, its bottom corners sliding (9 variables; 3 equilibrium, 2 sliding, "
    "4 friction and 4 unilateral rows, a bound on k, 2 finger cones). The reference query is "
    "the collision module's penetration depth of that box 1 mm into the table (pymunk's "
    "`shape_query`). Each call is timed on its own; the median resists calls slowed by other "
    "processes."
)
"""What the two references are, for the headers."""


@dataclass(frozen=True)
class Timing:
    """The spread of one reference's timed calls.

    Attributes:
        median_s: median time of one call (s).
        q1_s: lower quartile (s).
        q3_s: upper quartile (s).
        repeats: timed calls.
        warmup: untimed calls before them.
    """

    median_s: float
    q1_s: float
    q3_s: float
    repeats: int
    warmup: int

    @property
    def iqr_s(self) -> float:
        """Interquartile range (s)."""
        return self.q3_s - self.q1_s

    @classmethod
    def of(cls, samples: Sequence[float], warmup: int) -> Timing:
        """The median and quartiles of ``samples`` (seconds per call)."""
        if not samples:
            raise ValueError("a timing needs at least one sample")
        med = statistics.median(samples)
        if len(samples) < 2:
            return cls(med, med, med, 1, warmup)
        q1, _, q3 = statistics.quantiles(samples, n=4, method="inclusive")
        return cls(med, q1, q3, len(samples), warmup)

    def describe(self) -> str:
        """``52.1 µs, IQR 50.3-55.0``: the median, then the quartiles."""
        return f"{_us(self.median_s)} µs, IQR {_us(self.q1_s)}-{_us(self.q3_s)}"


@dataclass(frozen=True)
class Calibration:
    """The two reference timings of one benchmark run.

    Attributes:
        clarabel: Clarabel's own solve time of the reference program (the unit).
        clarabel_call: wall time of Drake's whole ``ClarabelSolver.Solve`` call on it.
        pymunk: wall time of the reference penetration-depth query (the unit).
        load: the 1-minute load average when measured (``NaN`` where unknown).
    """

    clarabel: Timing
    clarabel_call: Timing
    pymunk: Timing
    load: float = math.nan

    def in_clarabel(self, seconds: float | None) -> float | None:
        """``seconds`` in Clarabel reference solves (``None`` stays ``None``)."""
        return None if seconds is None else seconds / self.clarabel.median_s

    def in_pymunk(self, seconds: float | None) -> float | None:
        """``seconds`` in pymunk reference queries (``None`` stays ``None``)."""
        return None if seconds is None else seconds / self.pymunk.median_s

    def header_line(self) -> str:
        """The calibration as a bullet of a benchmark's header (Markdown)."""
        load = "" if math.isnan(self.load) else f", load average {self.load:.2f}"
        c, p = self.clarabel, self.pymunk
        counts = (
            f"{c.repeats} timed calls each after {c.warmup} untimed ones"
            if (c.repeats, c.warmup) == (p.repeats, p.warmup)
            else f"{c.repeats} and {p.repeats} timed calls after {c.warmup} and {p.warmup} "
            "untimed ones"
        )
        return (
            f"- Calibration (measured at the start of this run{load}; "
            f"`hierplan/bench/calibration.py`; medians of {counts}): "
            f"Clarabel reference solve (Clarabel's own solve time) {c.describe()}; Drake's "
            f"whole `Solve` call on it {self.clarabel_call.describe()}; pymunk reference query "
            f"{p.describe()}. {REFERENCES_NOTE}"
        )


def _us(seconds: float) -> str:
    us = 1e6 * seconds
    return f"{us:,.0f}" if us >= 100 else f"{us:.1f}" if us >= 1 else f"{us:.3f}"


# ---------------------------------------------------------------------- the references


def reference_contacts() -> list[ForceContact]:
    """The reference program's contacts, in variable order: ``finger0``, ``finger1`` (left
    face, sticking), ``table:0``, ``table:1`` (bottom corners, sliding along ``+x``)."""
    from hierplan.programs.force_feasibility import ForceContact, finger_contact

    w = BOX_HALF_WIDTH
    fingers = [
        finger_contact(f"finger{i}", np.array([-w, y]), np.array([1.0, 0.0]), FINGER_FRICTION)
        for i, y in enumerate(FINGER_HEIGHTS)
    ]
    table = [
        ForceContact(
            f"table:{i}",
            np.array([x, 0.0]),
            np.array([0.0, 1.0]),
            TABLE_FRICTION,
            "environment",
            "sliding",
            np.array([1.0, 0.0]),
        )
        for i, x in enumerate((-w, w))
    ]
    return fingers + table


def reference_program() -> ForceProgram:
    """The reference motion program of eq. (3) (see the module docstring), built by the
    project's builder; solves nothing."""
    from hierplan.programs.force_feasibility import build_motion_program

    return build_motion_program(
        reference_contacts(),
        MASS,
        GRAVITY,
        np.array([0.0, BOX_HEIGHT / 2.0]),
        MAX_FORCE,
        np.array(DIRECTION),
    )


def reference_feasible_point() -> np.ndarray:
    """A known feasible point ``(f_n, f_t per contact, k)`` of :func:`reference_program`.

    Each finger pushes ``F = 3`` N along ``+x``. The table's normal forces carry the weight,
    ``N0 + N1 = m g``, and balance the torque of its friction ``mu (N0 + N1)`` acting
    ``BOX_HEIGHT / 2`` below the centre: ``w (N1 - N0) = mu m g BOX_HEIGHT / 2`` (the fingers'
    torques cancel). Each corner's sliding friction is ``f_t = mu N`` along ``t = (-1, 0)``.
    Then ``k = 2 F - mu m g``.
    """
    F = 3.0
    mg = MASS * GRAVITY
    dN = TABLE_FRICTION * mg * (BOX_HEIGHT / 2.0) / BOX_HALF_WIDTH
    n0, n1 = (mg - dN) / 2.0, (mg + dN) / 2.0
    mu = TABLE_FRICTION
    return np.array([F, 0.0, F, 0.0, n0, mu * n0, n1, mu * n1, 2.0 * F - mu * mg])


def reference_world() -> CollisionWorld:
    """The reference query's world: the box and the table (surface ``y = 0``, 1.2 m long)."""
    from hierplan.collision import CollisionWorld
    from hierplan.geometry import ConvexPolygon

    w, h = BOX_HALF_WIDTH, BOX_HEIGHT / 2.0
    box = ConvexPolygon(np.array([[-w, -h], [w, -h], [w, h], [-w, h]]))
    table = ConvexPolygon(np.array([[-0.4, -0.05], [0.8, -0.05], [0.8, 0.0], [-0.4, 0.0]]))
    return CollisionWorld(box, [("table", table)])


def reference_pose() -> Pose:
    """The reference query's pose: the box upright, sunk :data:`QUERY_DEPTH` into the table."""
    return np.array([0.0, BOX_HEIGHT / 2.0 - QUERY_DEPTH, 0.0])


def reference_query() -> Callable[[], float]:
    """One call of the reference query: the penetration depth (m) at :func:`reference_pose`."""
    world, X = reference_world(), reference_pose()
    return lambda: world.penetration_depth(X)


# ---------------------------------------------------------------------- measuring


def _check_counts(repeats: int, warmup: int) -> None:
    if not (isinstance(repeats, int) and repeats >= 1):
        raise ValueError(f"repeats must be an integer >= 1, got {repeats!r}")
    if not (isinstance(warmup, int) and warmup >= 0):
        raise ValueError(f"warmup must be an integer >= 0, got {warmup!r}")


def time_calls(
    fn: Callable[[], Any],
    repeats: int = REPEATS,
    warmup: int = WARMUP,
    clock: Callable[[], float] = time.perf_counter,
) -> Timing:
    """``fn()`` ``warmup`` times untimed, then ``repeats`` times, each call timed by ``clock``.

    >>> ticks = iter(range(100))
    >>> t = time_calls(lambda: None, repeats=3, warmup=2, clock=lambda: 2.0 * next(ticks))
    >>> (t.median_s, t.iqr_s, t.repeats, t.warmup)
    (2.0, 0.0, 3, 2)
    """
    _check_counts(repeats, warmup)
    for _ in range(warmup):
        fn()
    samples = []
    for _ in range(repeats):
        t0 = clock()
        fn()
        samples.append(clock() - t0)
    return Timing.of(samples, warmup)


def time_clarabel(
    repeats: int = REPEATS, warmup: int = WARMUP, clock: Callable[[], float] = time.perf_counter
) -> tuple[Timing, Timing]:
    """Clarabel's own solve time and the whole ``Solve`` call's wall time on the reference
    program (one program, solved again and again by one Drake ``ClarabelSolver``).

    Raises:
        RuntimeError: if Clarabel does not solve the reference program (no unit then).
    """
    from pydrake.solvers import ClarabelSolver

    _check_counts(repeats, warmup)
    prog = reference_program().prog
    solver = ClarabelSolver()
    for _ in range(warmup):
        solver.Solve(prog, None, None)
    own, call = [], []
    for _ in range(repeats):
        t0 = clock()
        result = solver.Solve(prog, None, None)
        call.append(clock() - t0)
        if not result.is_success():
            status = result.get_solver_details().status
            raise RuntimeError(f"Clarabel did not solve the reference program: {status}")
        own.append(result.get_solver_details().solve_time)
    return Timing.of(own, warmup), Timing.of(call, warmup)


def measure(repeats: int = REPEATS, warmup: int = WARMUP) -> Calibration:
    """Times both references on this machine, now (about 0.1 s at the defaults)."""
    clarabel, call = time_clarabel(repeats, warmup)
    pymunk = time_calls(reference_query(), repeats, warmup)
    try:
        load = os.getloadavg()[0]
    except (AttributeError, OSError):
        load = math.nan
    return Calibration(clarabel, call, pymunk, load)


# ---------------------------------------------------------------------- in tables

UNIT_HEADER = ("measured (Clarabel ref. solves)", "measured (pymunk ref. queries)")
"""The speed-target table's unit columns."""

UNITS_NOTE = (
    "Targets are seconds on the project's 2-core machines. The unit columns give each measured "
    "figure in this run's calibration (header): seconds divided by the median Clarabel "
    "reference solve and by the median pymunk reference query. To compare runs on different "
    "machines, compare these columns: a figure that takes the same number of reference solves "
    "or queries on both did not get faster or slower, whatever the seconds say. The planner's "
    "work is part solver, part collision queries and part plain Python and numpy, so neither "
    "unit scales it exactly; where the two columns of two runs disagree, the machines differ "
    "in more than one way. The calibration is measured once, at the start: a load that changes "
    "during the run is not corrected."
)
"""The speed-target table's note: what the unit columns are and how to compare machines."""


DRIFT_TOLERANCE = 0.2
"""How far (relative) the calibration measured at a run's end may be from its start before the
run's report says the machine's speed changed."""


def drift_line(start: Calibration, end: Calibration) -> str:
    """The report's line on the calibration measured again at the end of a run.

    Machines here change speed by up to 2x for minutes at a time: a run whose reference solve
    or query took more than :data:`DRIFT_TOLERANCE` longer or shorter at the end than at the
    start is said to be one whose seconds compare neither with another run's nor row to row.

    >>> t = lambda us: Timing(us * 1e-6, us * 1e-6, us * 1e-6, 1, 0)
    >>> a = Calibration(t(65.0), t(80.0), t(14.0))
    >>> "changed" in drift_line(a, Calibration(t(70.0), t(85.0), t(15.0)))
    False
    >>> "changed" in drift_line(a, Calibration(t(120.0), t(150.0), t(30.0)))
    True
    """
    rc = end.clarabel.median_s / start.clarabel.median_s
    rp = end.pymunk.median_s / start.pymunk.median_s
    line = (
        f"Calibration measured again at the end of the run: Clarabel reference solve "
        f"{end.clarabel.describe()} ({rc:.2f}x the start's), pymunk reference query "
        f"{end.pymunk.describe()} ({rp:.2f}x)."
    )
    lo, hi = 1.0 - DRIFT_TOLERANCE, 1.0 + DRIFT_TOLERANCE
    if not (lo <= rc <= hi and lo <= rp <= hi):
        line += (
            f" **The machine's speed changed during this run by more than "
            f"{DRIFT_TOLERANCE:.0%}: its seconds compare neither with another run's nor "
            "reliably row to row; run it again.**"
        )
    return line


def duration(seconds: float | None) -> str | None:
    """``120 s``, ``33.7 s``, ``0.98 s``, ``12.3 ms`` or ``624 µs`` (``None`` stays ``None``,
    a ``*`` cell).

    >>> [duration(x) for x in (120.0, 33.73, 0.983, 0.0123, 6.24e-4, None)]
    ['120 s', '33.7 s', '0.98 s', '12.3 ms', '624 µs', None]
    """
    if seconds is None:
        return None
    if seconds >= 0.1:
        if seconds >= 99.5:
            return f"{seconds:,.0f} s"
        return f"{seconds:.1f} s" if seconds >= 9.995 else f"{seconds:.2f} s"
    if seconds >= 1e-3:
        return f"{1e3 * seconds:.3g} ms"
    return f"{1e6 * seconds:.3g} µs"


def target_rows(rows: Sequence[Sequence[Any]], cal: Calibration | None) -> list[list[Any]]:
    """Speed-target rows ``[measure, target s, measured s, paper]`` with durations formatted
    and the measured figure also in both reference units (``None`` cells without a
    calibration): ``[measure, target, measured, in Clarabel solves, in pymunk queries, paper]``.
    """
    out = []
    for measure_, target, measured, paper in rows:
        units = (
            (None, None) if cal is None else (cal.in_clarabel(measured), cal.in_pymunk(measured))
        )
        out.append([measure_, duration(target), duration(measured), *units, paper])
    return out
