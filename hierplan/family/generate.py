"""The seeded family: task ``i`` of seed ``s`` is drawn with ``numpy.random.default_rng([s, i])``
from the builder of kind ``kinds[i % len(kinds)]`` (:data:`KINDS` in its fixed order unless a
subset is asked for), so any count of at least six covers every kind and a task never depends
on how many are generated.

A draw is accepted when every by-construction condition holds (:mod:`hierplan.family.kinds`),
its YAML text reads back as exactly the scene drawn, and its start and goal pass
:func:`hierplan.problem.start_goal_problems` (collision-free, statically stable without
fingers); otherwise the same generator draws again, up to :data:`MAX_DRAWS` times (a builder
that cannot meet its own conditions that often is a bug, reported as ``RuntimeError``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from hierplan.family.kinds import BUILDERS, Draft
from hierplan.family.physics import Condition
from hierplan.family.scene import scenario_yaml

if TYPE_CHECKING:
    from hierplan.scenario import Scenario

KINDS: tuple[str, ...] = tuple(BUILDERS)
"""``slide, tip, step_up, carry, shelf, roll``: the fixed order the family cycles through."""
MAX_DRAWS = 50
FORMAT = "hierplan.family/1"


@dataclass(frozen=True)
class Task:
    """One task of the family.

    Attributes:
        name: ``<kind>-<index:03d>``, e.g. ``carry-003``; also the scenario's name.
        kind: one of :data:`KINDS`.
        index: its place in the family.
        seed: the family's seed.
        text: the scenario file (YAML).
        params: the drawn parameters (JSON values).
        conditions: the by-construction conditions, all holding.
        distance: straight-line distance (m) from the start's position to the goal's.
        rotation: ``|theta_goal - theta_start|`` (rad).
        draws: how many draws it took (1 unless one was rejected).
    """

    name: str
    kind: str
    index: int
    seed: int
    text: str
    params: dict[str, Any]
    conditions: tuple[Condition, ...]
    distance: float
    rotation: float
    draws: int = 1

    @property
    def filename(self) -> str:
        return f"{self.name}.yaml"

    def scenario(self) -> Scenario:
        """The scenario the text holds (format checked; the start and goal were at drawing)."""
        from hierplan.scenario import read_scenario_text

        return read_scenario_text(self.text, self.filename)

    def index_entry(self) -> dict[str, Any]:
        """The task's entry in ``family.json``."""
        return {
            "name": self.name,
            "kind": self.kind,
            "index": self.index,
            "file": self.filename,
            "params": self.params,
            "distance": self.distance,
            "rotation": self.rotation,
            "conditions": {c.name: c.to_json() for c in self.conditions},
        }


def parse_kinds(text: str | Sequence[str] | None) -> tuple[str, ...]:
    """The kinds of a ``--kinds k1,k2`` argument (or a sequence), in the order given.

    Raises:
        ValueError: for an empty list, an unknown kind or a kind given twice.

    >>> parse_kinds("tip, roll"), parse_kinds(None) == KINDS
    (('tip', 'roll'), True)
    """
    if text is None:
        return KINDS
    names = [k.strip() for k in (text.split(",") if isinstance(text, str) else text)]
    if not names or any(not k for k in names):
        raise ValueError(f"--kinds: give kinds separated by commas from {', '.join(KINDS)}")
    for k in names:
        if k not in BUILDERS:
            raise ValueError(f"--kinds: unknown kind {k!r}; the kinds are {', '.join(KINDS)}")
    repeated = sorted({k for k in names if names.count(k) > 1})
    if repeated:
        raise ValueError(f"--kinds: {', '.join(repeated)} given twice")
    return tuple(names)


def task_name(kind: str, index: int) -> str:
    return f"{kind}-{index:03d}"


def generate_task(seed: int, index: int, kind: str) -> Task:
    """Task ``index`` of the family of ``seed``, of the given kind.

    Raises:
        ValueError: for a negative seed or index, or an unknown kind.
        RuntimeError: when :data:`MAX_DRAWS` draws all fail (a bug in a builder).
    """
    from hierplan.problem import start_goal_problems

    if kind not in BUILDERS:
        raise ValueError(f"unknown kind {kind!r}; the kinds are {', '.join(KINDS)}")
    _check_seed(seed)
    if isinstance(index, bool) or not isinstance(index, int) or index < 0:
        raise ValueError(f"the index must be an integer >= 0, got {index!r}")
    rng = np.random.default_rng([seed, index])
    name = task_name(kind, index)
    why = []
    for draws in range(1, MAX_DRAWS + 1):
        draft = BUILDERS[kind](rng)
        failed = [c.name for c in draft.conditions if not c.holds]
        if failed:
            why.append(f"conditions {', '.join(failed)}")
            continue
        text = render(draft, name, seed, index)
        scenario = _read_back(draft, text, name)
        problems = start_goal_problems(scenario)
        if problems:
            why.append("; ".join(p.message for p in problems))
            continue
        start, goal = np.array(draft.scene.start), np.array(draft.scene.goal)
        return Task(
            name=name,
            kind=kind,
            index=index,
            seed=seed,
            text=text,
            params=draft.params,
            conditions=draft.conditions,
            distance=float(math.hypot(*(goal[:2] - start[:2]))),
            rotation=float(abs(goal[2] - start[2])),
            draws=draws,
        )
    raise RuntimeError(f"{name}: no draw of {MAX_DRAWS} was accepted (last: {why[-1]})")


def generate_family(count: int, seed: int, kinds: Sequence[str] | None = None) -> list[Task]:
    """``count`` tasks of the family of ``seed``, cycling through ``kinds`` (default: all, in
    the order of :data:`KINDS`).

    Raises:
        ValueError: for a negative count or seed, or bad kinds (:func:`parse_kinds`).
    """
    order = parse_kinds(kinds)
    if isinstance(count, bool) or not isinstance(count, int) or count < 0:
        raise ValueError(f"the count must be an integer >= 0, got {count!r}")
    _check_seed(seed)
    return [generate_task(seed, i, order[i % len(order)]) for i in range(count)]


def _check_seed(seed: int) -> None:
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
        raise ValueError(f"the seed must be an integer in [0, 2^63), got {seed!r}")


def render(draft: Draft, name: str, seed: int, index: int) -> str:
    """The scenario file of a draft: a comment saying where it comes from and why it is
    feasible, then the scenario."""
    comments = [
        f"{name}: task {index} of the everyday-task family of seed {seed} (`hierplan family`).",
        "Feasible by construction (docs/family.md); needed <= available:",
        *(f"  {c.name}: {c.needed:.4g} <= {c.available:.4g}" for c in draft.conditions),
    ]
    return scenario_yaml(draft.scene.to_data(name, draft.description), comments)


def _read_back(draft: Draft, text: str, name: str) -> Scenario:
    """The scenario the text reads as; it must be the scene drawn, number for number."""
    from hierplan.scenario import parse_scenario, read_scenario_text

    file = f"{name}.yaml"
    scenario = read_scenario_text(text, file)
    expected = parse_scenario(draft.scene.to_data(name, draft.description), file)
    same = (
        scenario.start == expected.start
        and scenario.goal == expected.goal
        and scenario.object.mass == expected.object.mass
        and scenario.robot == expected.robot
        and scenario.planner == expected.planner
        and np.array_equal(scenario.object.polygon.vertices, expected.object.polygon.vertices)
        and [(o.name, o.friction) for o in scenario.obstacles]
        == [(o.name, o.friction) for o in expected.obstacles]
        and all(
            np.array_equal(a.polygon.vertices, b.polygon.vertices)
            for a, b in zip(scenario.obstacles, expected.obstacles, strict=True)
        )
    )
    if not same:
        raise RuntimeError(f"{file}: the YAML text does not read back as the scene drawn")
    return scenario
