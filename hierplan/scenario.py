"""Scenario files: typed, frozen dataclasses, YAML loading and validation.

A scenario describes one planning problem (paper section IV, "Formally, we are given ..."): a
convex object, fixed convex obstacles, a robot of point fingers with friction and a force limit,
and statically stable start and goal poses. ``docs/scenarios.md`` documents every key.

The types are :mod:`hierplan.scenario_types` (re-exported here). This module is the format
alone: it reads and checks every field, and knows no physics. Whether
the start and goal poses are collision-free and statically stable without fingers is judged by
:mod:`hierplan.problem` (which :func:`hierplan.load_scenario` calls).

Reading never raises anything but :class:`ScenarioError` for bad input; the error lists every
problem found, each naming the file and the field.
"""

from __future__ import annotations

import math
import re
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from hierplan.bounded_yaml import BoundedLoader, InputLimitError, read_bounded_text
from hierplan.contacts import ContactState, PrincipalContact
from hierplan.geometry import (
    ConvexPolygon,
    Feature,
    polygon_validity_reason,
)
from hierplan.scenario_types import (
    MARGIN_RANGES,
    Margins,
    ObjectSpec,
    Obstacle,
    PlannerParams,
    PoseProjection,
    Problem,
    RobotSpec,
    Scenario,
    ScenarioError,
)

__all__ = [
    "MARGIN_RANGES",
    "MAX_FILE_BYTES",
    "MAX_OBSTACLES",
    "MAX_POLYGON_VERTICES",
    "MAX_YAML_DEPTH",
    "MAX_YAML_NODES",
    "Margins",
    "ObjectSpec",
    "Obstacle",
    "PlannerParams",
    "PoseProjection",
    "Problem",
    "RobotSpec",
    "Scenario",
    "ScenarioError",
    "parse_scenario",
    "read_scenario",
    "read_scenario_text",
]

NAME_PATTERN = re.compile(r"^[a-z0-9_-]+$")
OBSTACLE_NAME_PATTERN = re.compile(r"^[A-Za-z0-9_-]+$")

# Limits (docs/scenarios.md): a hostile or mistaken file is refused before anything walks it.
MAX_FILE_BYTES = 1_000_000  # the largest file, in bytes
MAX_YAML_NODES = 20_000  # YAML nodes (scalars, lists, mappings) with the aliases expanded
MAX_YAML_DEPTH = 32  # the deepest nesting of lists and mappings
MAX_POLYGON_VERTICES = 100  # vertices of one polygon (the object or an obstacle)
MAX_OBSTACLES = 100  # obstacles of one scenario


_REQUIRED_TOP_KEYS = ("name", "object", "obstacles", "robot", "start", "goal")
_TOP_KEYS = {
    k: k in _REQUIRED_TOP_KEYS
    for k in ("name", "description", "gravity", *_REQUIRED_TOP_KEYS[1:], "seeds", "planner")
}
_OBJECT_KEYS = {"vertices": True, "mass": True}
_OBSTACLE_KEYS = {"name": True, "vertices": True, "friction": True}
_ROBOT_KEYS = {"fingers": True, "friction": True, "max_force": True}
_PC_KEYS = {"obstacle": True, "object": True, "fixed": True}
# key: (type, lower bound, lower inclusive, upper bound)
_PLANNER_RANGES: dict[str, tuple[type, float, bool, float]] = {
    "poses_per_state": (int, 1, True, 1000),
    "surface_discretization": (int, 3, True, 1000),
    "random_seed": (int, 0, True, 2**32 - 1),
    "time_limit_s": (float, 0.0, False, 1e6),
    "contact_tolerance": (float, 0.0, False, 0.05),
}


class _Checker:
    """Collects problems while reading a parsed YAML document."""

    def __init__(self, file: str) -> None:
        self.file = file
        self.problems: list[Problem] = []

    def add(self, where: str, message: str) -> None:
        self.problems.append(Problem(self.file, where, message))

    def mapping(self, value: Any, where: str, keys: dict[str, bool]) -> dict | None:
        if not isinstance(value, dict):
            self.add(where, f"must be a mapping with keys {sorted(keys)}, got {_kind(value)}")
            return None
        ok = True
        for k in value:
            if k not in keys:
                near = _closest(str(k), keys)
                hint = f" (did you mean {near!r}?)" if near else ""
                self.add(_join(where, str(k)), f"unknown key{hint}; allowed: {sorted(keys)}")
                ok = False
        for k, required in keys.items():
            if required and k not in value:
                self.add(_join(where, k), "missing required key")
                ok = False
        return value if ok or True else None

    def number(
        self,
        value: Any,
        where: str,
        *,
        integer: bool = False,
        low: float | None = None,
        low_inclusive: bool = True,
        high: float | None = None,
    ) -> float | int | None:
        if isinstance(value, bool) or not isinstance(value, int | float):
            self.add(
                where, f"must be {'an integer' if integer else 'a number'}, got {_kind(value)}"
            )
            return None
        if integer and not (isinstance(value, int) or float(value).is_integer()):
            self.add(where, f"must be an integer, got {value!r}")
            return None
        try:
            finite = math.isfinite(value)
        except OverflowError:  # an integer beyond the float range
            self.add(where, "must be finite, got an integer too large for a float")
            return None
        if not finite:
            self.add(where, f"must be finite, got {value!r}")
            return None
        if low is not None and (value < low or (value == low and not low_inclusive)):
            rel = ">=" if low_inclusive else ">"
            self.add(where, f"must be {rel} {low:g}, got {value!r}")
            return None
        if high is not None and value > high:
            self.add(where, f"must be <= {high:g}, got {value!r}")
            return None
        return int(value) if integer else float(value)

    def number_in(self, m: dict, key: str, where: str, **kw: Any) -> float | int | None:
        """:meth:`number` of ``m[key]``; ``None`` when the key is missing (reported already)."""
        return self.number(m[key], where, **kw) if key in m else None

    def polygon(self, value: Any, where: str) -> ConvexPolygon | None:
        if not isinstance(value, list):
            self.add(where, f"must be a list of [x, y] pairs, got {_kind(value)}")
            return None
        if len(value) > MAX_POLYGON_VERTICES:
            self.add(where, f"has {len(value)} vertices, more than {MAX_POLYGON_VERTICES}")
            return None
        pts = []
        for i, p in enumerate(value):
            w = f"{where}[{i}]"
            if not isinstance(p, list) or len(p) != 2:
                self.add(w, f"must be an [x, y] pair, got {p!r}")
                return None
            xy = [self.number(c, f"{w}[{j}]") for j, c in enumerate(p)]
            if any(c is None for c in xy):
                return None
            pts.append(xy)
        reason = polygon_validity_reason(np.array(pts, dtype=float).reshape(-1, 2))
        if reason is not None:
            self.add(where, reason)
            return None
        return ConvexPolygon(np.array(pts, dtype=float))

    def pose(self, value: Any, where: str) -> tuple[float, float, float] | None:
        if not isinstance(value, list) or len(value) != 3:
            self.add(where, f"must be [x, y, theta] (metres, metres, radians), got {value!r}")
            return None
        xs = [self.number(c, f"{where}[{i}]") for i, c in enumerate(value)]
        if any(c is None for c in xs):
            return None
        return (float(xs[0]), float(xs[1]), float(xs[2]))


def _kind(value: Any) -> str:
    if value is None:
        return "nothing (null)"
    return {bool: "a boolean", str: "a string", list: "a list", dict: "a mapping"}.get(
        type(value), f"{type(value).__name__} {value!r}"
    )


def _join(where: str, key: str) -> str:
    return f"{where}.{key}" if where else key


def _closest(key: str, keys: dict[str, bool]) -> str | None:
    import difflib

    near = difflib.get_close_matches(key, list(keys), n=1, cutoff=0.6)
    return near[0] if near else None


def _feature(
    ck: _Checker, value: Any, where: str, polygon: ConvexPolygon | None, owner: str
) -> Feature | None:
    if not isinstance(value, str):
        ck.add(where, f"must be a feature name like v0 or e2, got {_kind(value)}")
        return None
    try:
        f = Feature.parse(value)
    except ValueError as exc:
        ck.add(where, str(exc))
        return None
    if polygon is not None and not polygon.has_feature(f):
        ck.add(
            where,
            f"{owner} has no feature {value} (it has v0..v{polygon.n - 1}, e0..e{polygon.n - 1})",
        )
        return None
    return f


def parse_scenario(data: Any, file: str = "<string>") -> Scenario:
    """Builds a :class:`Scenario` from a parsed YAML document: the format and every field.

    Whether the start and goal poses are collision-free and statically stable is a question
    for the programs: :func:`hierplan.problem.start_goal_problems`.

    Args:
        data: the document (mappings, lists, scalars).
        file: the file name used in messages.

    Raises:
        ScenarioError: listing every problem found.
    """
    ck = _Checker(file)
    top = ck.mapping(data, "", _TOP_KEYS)
    if top is None:
        raise ScenarioError(ck.problems)

    name = top.get("name")
    if "name" in top and (not isinstance(name, str) or not NAME_PATTERN.fullmatch(name)):
        ck.add("name", f"must match [a-z0-9_-]+, got {name!r}")
    description = top.get("description", "")
    if not isinstance(description, str):
        ck.add("description", f"must be a string, got {_kind(description)}")
    gravity = 9.81
    if "gravity" in top:
        gravity = ck.number(top["gravity"], "gravity", low=0.0, low_inclusive=False, high=1000.0)

    obj = None
    if "object" in top:
        o = ck.mapping(top["object"], "object", _OBJECT_KEYS)
        if o is not None:
            poly = ck.polygon(o["vertices"], "object.vertices") if "vertices" in o else None
            mass = ck.number_in(o, "mass", "object.mass", low=0.0, low_inclusive=False)
            if poly is not None and not _origin_inside(poly):
                ck.add("object.vertices", "the origin (centre of mass) must lie inside the object")
            if poly is not None and mass is not None:
                obj = ObjectSpec(poly, float(mass))

    obstacles: list[Obstacle] = []
    declared: set[str] = set()  # well-formed obstacle names, even if the obstacle is invalid
    if "obstacles" in top:
        lst = top["obstacles"]
        if not isinstance(lst, list) or not lst:
            ck.add("obstacles", f"must be a non-empty list of obstacles, got {_kind(lst)}")
        elif len(lst) > MAX_OBSTACLES:
            ck.add("obstacles", f"has {len(lst)} obstacles, more than {MAX_OBSTACLES}")
            declared.update(str(o.get("name")) for o in lst if isinstance(o, dict))  # for seeds
        else:
            for i, item in enumerate(lst):
                w = f"obstacles[{i}]"
                m = ck.mapping(item, w, _OBSTACLE_KEYS)
                if m is None:
                    continue
                oname = m.get("name")
                if "name" in m:
                    if not isinstance(oname, str) or not OBSTACLE_NAME_PATTERN.fullmatch(oname):
                        ck.add(f"{w}.name", f"must match [A-Za-z0-9_-]+, got {oname!r}")
                        oname = None
                    elif oname in declared:
                        ck.add(f"{w}.name", f"duplicate obstacle name {oname!r}")
                        oname = None
                    else:
                        declared.add(oname)
                poly = ck.polygon(m["vertices"], f"{w}.vertices") if "vertices" in m else None
                mu = ck.number(m["friction"], f"{w}.friction", low=0.0) if "friction" in m else None
                if oname is not None and poly is not None and mu is not None:
                    obstacles.append(Obstacle(oname, poly, float(mu)))

    robot = None
    if "robot" in top:
        r = ck.mapping(top["robot"], "robot", _ROBOT_KEYS)
        if r is not None:
            fingers = ck.number_in(r, "fingers", "robot.fingers", integer=True, low=1, high=4)
            mu = ck.number(r["friction"], "robot.friction", low=0.0) if "friction" in r else None
            fmax = ck.number_in(r, "max_force", "robot.max_force", low=0.0, low_inclusive=False)
            if None not in (fingers, mu, fmax):
                robot = RobotSpec(int(fingers), float(mu), float(fmax))

    start = ck.pose(top["start"], "start") if "start" in top else None
    goal = ck.pose(top["goal"], "goal") if "goal" in top else None

    planner = PlannerParams()
    if "planner" in top:
        keys = {k: False for k in (*_PLANNER_RANGES, "prehensile", "margin")}
        p = ck.mapping(top["planner"], "planner", keys)
        if p is not None:
            values: dict[str, Any] = {}
            for k, (typ, low, incl, high) in _PLANNER_RANGES.items():
                if k in p:
                    v = ck.number(
                        p[k],
                        f"planner.{k}",
                        integer=typ is int,
                        low=low,
                        low_inclusive=incl,
                        high=high,
                    )
                    if v is not None:
                        values[k] = v
            if "prehensile" in p:
                if isinstance(p["prehensile"], bool):
                    values["prehensile"] = p["prehensile"]
                else:
                    ck.add(
                        "planner.prehensile", f"must be true or false, got {_kind(p['prehensile'])}"
                    )
            if "margin" in p:
                margin = _margins(ck, p["margin"])
                if margin is not None:
                    values["margin"] = margin
            planner = replace(planner, **values)

    seeds: list[ContactState] = []
    if "seeds" in top:
        lst = top["seeds"]
        if not isinstance(lst, list):
            ck.add("seeds", f"must be a list of contact states, got {_kind(lst)}")
        else:
            by_name = {o.name: o for o in obstacles}
            for i, state in enumerate(lst):
                w = f"seeds[{i}]"
                if not isinstance(state, list) or not state:
                    ck.add(w, f"must be a non-empty list of principal contacts, got {_kind(state)}")
                    continue
                pcs = []
                for j, pc in enumerate(state):
                    wj = f"{w}[{j}]"
                    m = ck.mapping(pc, wj, _PC_KEYS)
                    if m is None or any(k not in m for k in _PC_KEYS):
                        continue
                    oname = m["obstacle"]
                    if not isinstance(oname, str):
                        ck.add(f"{wj}.obstacle", f"must be an obstacle name, got {_kind(oname)}")
                        continue
                    if oname not in declared:
                        ck.add(f"{wj}.obstacle", f"no obstacle named {oname!r}")
                        continue
                    if oname not in by_name:
                        continue  # the obstacle itself is invalid and reported as such
                    fo = _feature(
                        ck, m["object"], f"{wj}.object", obj.polygon if obj else None, "the object"
                    )
                    ff = _feature(
                        ck, m["fixed"], f"{wj}.fixed", by_name[oname].polygon, f"obstacle {oname!r}"
                    )
                    if fo is not None and ff is not None:
                        pcs.append(PrincipalContact(oname, fo, ff))
                if len(pcs) == len(state):
                    if len(set(pcs)) != len(pcs):
                        ck.add(w, "repeats a principal contact")
                    else:
                        seeds.append(frozenset(pcs))

    if ck.problems:
        raise ScenarioError(ck.problems)

    scenario = Scenario(
        name=name,
        description=description,
        gravity=float(gravity),
        object=obj,
        obstacles=tuple(obstacles),
        robot=robot,
        start=start,
        goal=goal,
        seeds=tuple(seeds),
        planner=planner,
        source=file,
    )
    return scenario


def _margins(ck: _Checker, value: Any) -> Margins | None:
    """``planner.margin``: a number (the friction and force margins; 0 is the paper's planner,
    no margins) or a mapping of :class:`Margins` fields (the others keep their defaults)."""
    where = "planner.margin"
    if not isinstance(value, dict):
        v = ck.number(value, where, low=0.0, high=0.95)
        if v is None:
            return None
        return Margins.none() if v == 0.0 else replace(Margins(), friction=v, force=v)
    m = ck.mapping(value, where, dict.fromkeys(MARGIN_RANGES, False))
    values: dict[str, Any] = {}
    n0 = len(ck.problems)
    for k, (typ, low, low_in, high, high_in) in MARGIN_RANGES.items():
        if m is not None and k in m:
            v = ck.number(
                m[k], f"{where}.{k}", integer=typ is int, low=low, low_inclusive=low_in, high=high
            )
            if v is not None and not high_in and v >= high:
                ck.add(f"{where}.{k}", f"must be < {high:g}, got {v!r}")
                v = None
            if v is not None:
                values[k] = v
    return replace(Margins(), **values) if len(ck.problems) == n0 else None


def _origin_inside(poly: ConvexPolygon) -> bool:
    v = poly.vertices
    e = poly.edge_vectors
    return bool(np.all(e[:, 0] * (-v[:, 1]) - e[:, 1] * (-v[:, 0]) > 0))


def read_scenario(path: str | Path) -> Scenario:
    """Reads a scenario file and validates its format and fields (not the physics of its start
    and goal: :func:`hierplan.problem.load_scenario` adds those).

    Raises:
        ScenarioError: for an unreadable file, one larger than :data:`MAX_FILE_BYTES`, YAML
            syntax errors (with the line), documents past the YAML limits and every
            field-level problem.
    """
    path = Path(path)
    file = str(path)
    try:
        text = read_bounded_text(path, MAX_FILE_BYTES)
    except FileNotFoundError:
        raise ScenarioError([Problem(file, "", "no such file")]) from None
    except InputLimitError as exc:
        raise ScenarioError([Problem(file, "", exc.message)]) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError([Problem(file, "", f"cannot read the file: {exc}")]) from None
    return read_scenario_text(text, file)


class _Loader(BoundedLoader):
    """The bounded safe loader with the limits :data:`MAX_YAML_NODES` and :data:`MAX_YAML_DEPTH`."""

    max_nodes = MAX_YAML_NODES
    max_depth = MAX_YAML_DEPTH


def read_scenario_text(text: str, file: str = "<string>") -> Scenario:
    """Parses a scenario from YAML text and validates its format and fields.

    Text longer than :data:`MAX_FILE_BYTES` (in UTF-8) is refused, as a file would be.
    """
    if len(text.encode("utf-8", "surrogatepass")) > MAX_FILE_BYTES:
        raise ScenarioError([Problem(file, "", f"the text is larger than {MAX_FILE_BYTES} bytes")])
    try:
        data = yaml.load(text, Loader=_Loader)  # noqa: S506 - a SafeLoader subclass
    except InputLimitError as exc:
        raise ScenarioError([Problem(file, exc.where, f"refused: {exc.message}")]) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise ScenarioError([Problem(file, where, f"YAML syntax error: {problem}")]) from None
    return parse_scenario(data, file)
