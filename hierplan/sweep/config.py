"""The sweep config file (``docs/sweeps.md``): :func:`read_config` reads and checks it,
:meth:`SweepConfig.points` expands it into :class:`~hierplan.sweep.points.Point` s.

Every problem is reported at once, as ``file: field: message`` lines
(:class:`SweepConfigError`, a :class:`~hierplan.scenario.ScenarioError`, so the command line
exits 2 without a traceback); a scenario file that does not load is reported the same way.
"""

from __future__ import annotations

import difflib
import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from hierplan.bounded_yaml import BoundedLoader, InputLimitError, read_bounded_text
from hierplan.scenario import Problem, ScenarioError
from hierplan.sweep.points import ACTIONS, PARAMETERS, Point

FORMAT = "hierplan.sweep/1"
MAX_CONFIG_BYTES = 1_000_000
MAX_POINTS = 100_000
"""The most points one config may expand to."""

_TOP_KEYS = ("format", "name", "scenarios", "seeds", "grid", "do", "simulate")
_SIMULATE_KEYS = ("perturbations", "perturbation_seed", "ranges")
_RANGE_KEYS = ("friction", "mass", "position", "angle_deg")
_FAMILY_KEYS = ("count", "seed", "kinds")


class SweepConfigError(ScenarioError):
    """A sweep config is malformed; ``problems`` lists every fault found."""


class _Loader(BoundedLoader):
    max_nodes = 20_000
    max_depth = 16


@dataclass(frozen=True)
class ScenarioEntry:
    """A scenario of the sweep: its name, where it comes from, its kind and its text."""

    name: str
    source: str
    kind: str
    text: str


@dataclass(frozen=True)
class SweepConfig:
    """A read and checked sweep config.

    Attributes:
        name: the sweep's name (the report's title).
        file: the config file.
        scenarios: the scenarios, in config order (a folder's files sorted).
        seeds: planner seeds; ``(None,)``: each scenario's own.
        grid: ``(parameter, values)`` in the order of :data:`PARAMETERS`.
        check: re-check each plan.
        simulate: execute each plan.
        perturbations: perturbed worlds per point (0: the nominal world only).
        perturbation_seed: seed of the first perturbed world.
        ranges: perturbation ranges.
        text: the config file's text.
    """

    name: str
    file: str
    scenarios: tuple[ScenarioEntry, ...]
    seeds: tuple[int | None, ...] = (None,)
    grid: tuple[tuple[str, tuple[Any, ...]], ...] = ()
    check: bool = True
    simulate: bool = False
    perturbations: int = 0
    perturbation_seed: int = 0
    ranges: Any = None
    text: str = field(default="", repr=False)

    def points(self) -> list[Point]:
        """Every point: scenarios, then seeds, then the grid (its last parameter fastest),
        then the perturbed worlds."""
        from hierplan.execution.perturb import PerturbationRanges

        names = [n for n, _ in self.grid]
        ranges = self.ranges or PerturbationRanges()
        worlds: list[int | None] = (
            [self.perturbation_seed + k for k in range(self.perturbations)]
            if self.simulate and self.perturbations
            else [None]
        )
        out: list[Point] = []
        seen: set[str] = set()
        for sc in self.scenarios:
            for seed in self.seeds:
                for values in itertools.product(*(v for _, v in self.grid)):
                    params = tuple(sorted(zip(names, values, strict=True)))
                    for world in worlds:
                        p = Point(
                            scenario=sc.name,
                            source=sc.source,
                            kind=sc.kind,
                            text=sc.text,
                            seed=seed,
                            params=params,
                            check=self.check,
                            simulate=self.simulate,
                            perturbation=world,
                            ranges=ranges if world is not None else None,
                        )
                        if p.id not in seen:
                            seen.add(p.id)
                            out.append(p)
        return out

    @property
    def swept(self) -> list[str]:
        """The row columns that take more than one value in this sweep."""
        out = []
        if len(self.scenarios) > 1:
            out.append("scenario")
        if len({s.kind for s in self.scenarios}) > 1:
            out.append("kind")
        if len(self.seeds) > 1:
            out.append("seed")
        out += [n for n, v in self.grid if len(v) > 1]
        if self.simulate and self.perturbations > 1:
            out.append("perturbation")
        return out


def read_config(path: str | Path) -> SweepConfig:
    """Reads and checks a sweep config file (scenario paths are relative to its folder).

    Raises:
        SweepConfigError: listing every problem (``file: field: message``).
        ScenarioError: for a scenario that does not load.
    """
    path = Path(path)
    file = str(path)
    try:
        text = read_bounded_text(path, MAX_CONFIG_BYTES)
    except FileNotFoundError:
        raise SweepConfigError([Problem(file, "", "no such file")]) from None
    except InputLimitError as exc:
        raise SweepConfigError([Problem(file, "", exc.message)]) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SweepConfigError([Problem(file, "", f"cannot read the file: {exc}")]) from None
    return parse_config_text(text, file, path.parent)


def parse_config_text(text: str, file: str = "<string>", base: Path | None = None) -> SweepConfig:
    """Parses and checks config text; relative scenario paths are taken from ``base``
    (default: the working directory)."""
    try:
        data = yaml.load(text, Loader=_Loader)  # noqa: S506 - a SafeLoader subclass
    except InputLimitError as exc:
        raise SweepConfigError([Problem(file, exc.where, f"refused: {exc.message}")]) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise SweepConfigError([Problem(file, where, f"YAML syntax error: {problem}")]) from None
    return _Reader(file, base or Path.cwd()).config(data, text)


class _Reader:
    def __init__(self, file: str, base: Path) -> None:
        self.file = file
        self.base = base
        self.problems: list[Problem] = []

    def bad(self, where: str, message: str) -> None:
        self.problems.append(Problem(self.file, where, message))

    def keys(self, data: dict, allowed: tuple[str, ...], where: str) -> None:
        for key in data:
            if key not in allowed:
                near = difflib.get_close_matches(str(key), allowed, n=1)
                hint = f" (did you mean {near[0]!r}?)" if near else ""
                at = f"{where}.{key}" if where else str(key)
                self.bad(at, f"unknown key{hint}; the keys are {', '.join(allowed)}")

    def config(self, data: Any, text: str) -> SweepConfig:
        if not isinstance(data, dict):
            self.bad("", "the config must be a mapping with at least 'scenarios'")
            raise SweepConfigError(self.problems)
        self.keys(data, _TOP_KEYS, "")
        if "format" in data and data["format"] != FORMAT:
            self.bad("format", f"must be {FORMAT!r}, got {data['format']!r}")
        name = data.get("name", Path(self.file).stem)
        if not isinstance(name, str) or not name:
            self.bad("name", f"must be a non-empty string, got {name!r}")
        scenarios = self.scenarios(data.get("scenarios"))
        seeds = self.seeds(data.get("seeds"))
        grid = self.grid(data.get("grid", {}))
        check, simulate = self.actions(data.get("do", ["plan", "check"]))
        sim = self.simulate_block(data.get("simulate"), simulate)
        if self.problems:
            raise SweepConfigError(self.problems)
        cfg = SweepConfig(
            name=str(name),
            file=self.file,
            scenarios=tuple(scenarios),
            seeds=seeds,
            grid=grid,
            check=check,
            simulate=simulate,
            text=text,
            **sim,
        )
        count = len(scenarios) * len(seeds) * math.prod(len(v) for _, v in grid)
        count *= max(1, cfg.perturbations) if simulate else 1
        if count > MAX_POINTS:
            self.bad("", f"expands to {count} points, more than {MAX_POINTS}")
            raise SweepConfigError(self.problems)
        return cfg

    # ------------------------------------------------------------------ scenarios
    def scenarios(self, entries: Any) -> list[ScenarioEntry]:
        if entries is None:
            self.bad("scenarios", "missing: list scenario files, folders or a family")
            return []
        if not isinstance(entries, list) or not entries:
            self.bad("scenarios", "must be a non-empty list")
            return []
        out: list[ScenarioEntry] = []
        for i, entry in enumerate(entries):
            where = f"scenarios[{i}]"
            if isinstance(entry, str):
                out += self.files(entry, where)
            elif isinstance(entry, dict) and set(entry) == {"family"}:
                out += self.family(entry["family"], f"{where}.family")
            else:
                self.bad(where, "must be a file, a folder or {family: {count, seed, kinds}}")
        by_name: dict[str, ScenarioEntry] = {}
        unique = []
        for e in out:
            other = by_name.setdefault(e.name, e)
            if other is e:
                unique.append(e)
            elif other.text != e.text:
                self.bad(
                    "scenarios", f"two scenarios are called {e.name!r}: {other.source}, {e.source}"
                )
        return unique

    def files(self, entry: str, where: str) -> list[ScenarioEntry]:
        from hierplan.problem import load_scenario

        path = Path(entry)
        full = path if path.is_absolute() else self.base / path
        if full.is_dir():
            paths = sorted(full.glob("*.yaml"))
            if not paths:
                self.bad(where, f"{entry}: the folder holds no .yaml file")
        elif full.is_file():
            paths = [full]
        else:
            self.bad(where, f"{entry}: no such file or folder")
            return []
        out = []
        for p in paths:
            try:
                sc = load_scenario(p)
            except ScenarioError as exc:
                self.problems += exc.problems
                continue
            out.append(ScenarioEntry(sc.name, str(p), "", p.read_text(encoding="utf-8")))
        return out

    def family(self, spec: Any, where: str) -> list[ScenarioEntry]:
        from hierplan.family import generate_family, parse_kinds

        if not isinstance(spec, dict):
            self.bad(where, "must be a mapping {count, seed, kinds}")
            return []
        self.keys(spec, _FAMILY_KEYS, where)
        count, seed = spec.get("count"), spec.get("seed", 0)
        ok = True
        if not (isinstance(count, int) and not isinstance(count, bool) and 1 <= count <= 10_000):
            self.bad(f"{where}.count", f"must be an integer in 1..10000, got {count!r}")
            ok = False
        if not (isinstance(seed, int) and not isinstance(seed, bool) and 0 <= seed < 2**63):
            self.bad(f"{where}.seed", f"must be an integer in [0, 2^63), got {seed!r}")
            ok = False
        try:
            kinds = parse_kinds(spec.get("kinds"))
        except (ValueError, AttributeError, TypeError) as exc:
            self.bad(f"{where}.kinds", str(exc).removeprefix("--kinds: "))
            ok = False
        if not ok:
            return []
        return [
            ScenarioEntry(t.name, f"family seed {seed} task {t.index}", t.kind, t.text)
            for t in generate_family(count, seed, kinds)
        ]

    # ------------------------------------------------------------------ the rest
    def seeds(self, spec: Any) -> tuple[int | None, ...]:
        def good(v: Any) -> bool:
            return isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= 2**32 - 1

        if spec is None:
            return (None,)
        if isinstance(spec, dict):
            self.keys(spec, ("from", "to"), "seeds")
            a, b = spec.get("from"), spec.get("to")
            if not (good(a) and good(b) and a <= b):
                self.bad("seeds", f"{{from: A, to: B}} needs integers 0 <= A <= B, got {spec!r}")
                return (None,)
            return tuple(range(a, b + 1))
        values = spec if isinstance(spec, list) else [spec]
        bad = [v for v in values if not good(v)]
        if bad or not values:
            self.bad("seeds", f"must be integers in [0, 2^32) or {{from, to}}, got {spec!r}")
            return (None,)
        if len(set(values)) != len(values):
            self.bad("seeds", "a seed is given twice")
        return tuple(values)

    def grid(self, spec: Any) -> tuple[tuple[str, tuple[Any, ...]], ...]:
        if not isinstance(spec, dict):
            self.bad("grid", "must be a mapping of parameter: value or [values]")
            return ()
        for key in spec:
            if key not in PARAMETERS:
                near = difflib.get_close_matches(str(key), PARAMETERS, n=1)
                hint = f" (did you mean {near[0]!r}?)" if near else ""
                self.bad(
                    f"grid.{key}",
                    f"not a parameter of this version{hint}; the parameters are "
                    + ", ".join(PARAMETERS),
                )
        out = []
        for name, p in PARAMETERS.items():
            if name not in spec:
                continue
            values = spec[name] if isinstance(spec[name], list) else [spec[name]]
            if not values:
                self.bad(f"grid.{name}", "needs at least one value")
            for k, v in enumerate(values):
                why = p.check(v)
                if why:
                    self.bad(
                        f"grid.{name}[{k}]" if isinstance(spec[name], list) else f"grid.{name}", why
                    )
            if p.kind == "float":
                values = [float(v) if isinstance(v, int | float) else v for v in values]
            if len(set(map(repr, values))) != len(values):
                self.bad(f"grid.{name}", "a value is given twice")
            out.append((name, tuple(values)))
        return tuple(out)

    def actions(self, spec: Any) -> tuple[bool, bool]:
        values = spec if isinstance(spec, list) else [spec]
        for v in values:
            if v not in ACTIONS:
                self.bad("do", f"unknown action {v!r}; the actions are {', '.join(ACTIONS)}")
        return "check" in values, "simulate" in values

    def simulate_block(self, spec: Any, simulate: bool) -> dict[str, Any]:
        from hierplan.execution.perturb import PerturbationRanges

        if spec is None:
            return {}
        if not simulate:
            self.bad("simulate", "given, but 'simulate' is not in 'do'")
            return {}
        if not isinstance(spec, dict):
            self.bad("simulate", "must be a mapping {perturbations, perturbation_seed, ranges}")
            return {}
        self.keys(spec, _SIMULATE_KEYS, "simulate")
        out: dict[str, Any] = {}
        for key in ("perturbations", "perturbation_seed"):
            if key in spec:
                v = spec[key]
                if isinstance(v, int) and not isinstance(v, bool) and v >= 0:
                    out[key] = v
                else:
                    self.bad(f"simulate.{key}", f"must be an integer >= 0, got {v!r}")
        ranges = spec.get("ranges")
        if ranges is not None:
            if not isinstance(ranges, dict):
                self.bad("simulate.ranges", "must be a mapping")
                return out
            self.keys(ranges, _RANGE_KEYS, "simulate.ranges")
            kw = {}
            for key in _RANGE_KEYS:
                if key in ranges:
                    v = ranges[key]
                    if isinstance(v, bool) or not isinstance(v, int | float) or not v >= 0:
                        self.bad(f"simulate.ranges.{key}", f"must be a number >= 0, got {v!r}")
                        continue
                    kw["angle" if key == "angle_deg" else key] = (
                        math.radians(v) if key == "angle_deg" else float(v)
                    )
            try:
                out["ranges"] = PerturbationRanges(**kw)
            except ValueError as exc:
                self.bad("simulate.ranges", str(exc))
        return out
