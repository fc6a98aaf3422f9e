"""Automatic seeds: the most-constrained valid states, found from the models (paper IV-A).

The paper grows the OCG from *seeds*, most-constrained valid states given by the user, and
notes that without them "an additional pre-processing step to identify them from the models is
required". :func:`automatic_seeds` is that step: every PC alone, then pairs of PCs on two near
obstacles that pass cheap necessary conditions (:func:`pair_prefilter`: distance, rigidity,
sides), then larger sets whose subsets are all valid; the seeds are the valid states found that
no other contains (:func:`maximal_states`).
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from hierplan.contacts import ContactState, PrincipalContact, state_contains
from hierplan.geometry import ConvexPolygon, Feature
from hierplan.planners.object_contact.candidates import cross
from hierplan.planners.object_contact.pieces import state_order_key
from hierplan.planners.object_contact.result import SeedSearch
from hierplan.planners.object_contact.validity import StateValidity
from hierplan.scenario import Scenario

MAX_SEED_PCS = 3
"""Largest number of PCs combined by the automatic seed search."""


def _feature_points(poly: ConvexPolygon, f: Feature) -> np.ndarray:
    return poly.vertices[list(poly.feature_vertices(f))]


def _point_feature_distance(p: np.ndarray, S: np.ndarray) -> float:
    if len(S) == 1:
        return float(np.hypot(*(p - S[0])))
    a, b = S
    ab = b - a
    t = min(1.0, max(0.0, float((p - a) @ ab) / float(ab @ ab)))
    return float(np.hypot(*(p - (a + t * ab))))


def feature_distance_range(P: np.ndarray, Q: np.ndarray) -> tuple[float, float]:
    """Smallest and largest distance between a point of feature ``P`` and a point of ``Q``.

    A feature is given by its vertices: one row for a vertex, two for an edge.

    >>> feature_distance_range(np.array([[0.0, 0.0], [1.0, 0.0]]), np.array([[0.5, 1.0]]))
    (1.0, 1.118033988749895)
    """
    dmax = max(float(np.hypot(*(p - q))) for p in P for q in Q)
    dmin = min(
        [_point_feature_distance(p, Q) for p in P] + [_point_feature_distance(q, P) for q in Q]
    )
    if len(P) == 2 and len(Q) == 2:
        a, b = P
        c, d = Q
        s1 = float(cross(b - a, c - a)) * float(cross(b - a, d - a))
        s2 = float(cross(d - c, a - c)) * float(cross(d - c, b - c))
        if s1 < 0 and s2 < 0:
            dmin = 0.0
    return dmin, dmax


def _object_side_reaches(
    scenario: Scenario, z: PrincipalContact, points: np.ndarray, tol: float
) -> bool:
    """Whether a point of the segment ``points`` can lie on the object's side of ``z``.

    A vertex-edge or edge-edge PC puts the whole object in the half-plane beyond the obstacle
    edge; an edge-vertex or vertex-vertex PC beyond some line through the obstacle vertex whose
    normal lies between the normals of the vertex's two edges (a linear test over a segment and
    a cone of normals is decided at their ends).
    """
    obs = scenario.obstacle(z.obstacle).polygon
    j = z.fixed.index
    q = obs.vertices[j]
    normals = [obs.normals[j]] if z.fixed.is_edge else [obs.normals[e] for e in obs.vertex_edges(j)]
    return any(float(np.max((points - q) @ n)) >= -tol for n in normals)


def pair_prefilter(
    scenario: Scenario, z1: PrincipalContact, z2: PrincipalContact, diameter: float
) -> bool:
    """Cheap necessary conditions for PCs on two obstacles to hold at once.

    1. The obstacles differ and their features lie within the object's ``diameter``.
    2. Rigidity: the two contact points are as far apart on the object as in the world, so the
       ranges of distances between the object features and between the obstacle features
       (:func:`feature_distance_range`) overlap.
    3. Sides: the object lies beyond each PC's contact line, so the other PC's obstacle feature
       must reach that side (:func:`_object_side_reaches`).

    Every comparison allows the contact tolerance.
    """
    if z1.obstacle == z2.obstacle:
        return False
    tol = scenario.planner.contact_tolerance
    poly = scenario.object.polygon
    F1 = _feature_points(scenario.obstacle(z1.obstacle).polygon, z1.fixed)
    F2 = _feature_points(scenario.obstacle(z2.obstacle).polygon, z2.fixed)
    dmin, dmax = feature_distance_range(F1, F2)
    if dmin > diameter + 2 * tol:
        return False
    emin, emax = feature_distance_range(
        _feature_points(poly, z1.object), _feature_points(poly, z2.object)
    )
    if emin > dmax + 2 * tol or dmin > emax + 2 * tol:
        return False
    return _object_side_reaches(scenario, z1, F2, tol) and _object_side_reaches(
        scenario, z2, F1, tol
    )


class PairPrefilter:
    """:func:`pair_prefilter` with its geometry memoised per feature pair: the same answers.

    Its conditions depend on the two obstacle features (distance range, sides) and the two
    object features (distance range) separately, so a clutter of ``n`` obstacles computes each
    of those once instead of once per pair of PCs (their product).

    Args:
        scenario: the scenario.
        diameter: the object's diameter (:func:`polygon_diameter`).
    """

    def __init__(self, scenario: Scenario, diameter: float) -> None:
        self.sc = scenario
        self.diameter = diameter
        self.tol = scenario.planner.contact_tolerance
        self._fixed: dict[tuple, tuple[float, float, bool]] = {}
        self._object: dict[tuple[Feature, Feature], tuple[float, float]] = {}

    def __call__(self, z1: PrincipalContact, z2: PrincipalContact) -> bool:
        if z1.obstacle == z2.obstacle:
            return False
        key = (z1.obstacle, z1.fixed, z2.obstacle, z2.fixed)
        fixed = self._fixed.get(key)
        if fixed is None:
            polys = self.sc.obstacle_polygons
            F1 = _feature_points(polys[z1.obstacle], z1.fixed)
            F2 = _feature_points(polys[z2.obstacle], z2.fixed)
            dmin, dmax = feature_distance_range(F1, F2)
            sides = dmin <= self.diameter + 2 * self.tol and (
                _object_side_reaches(self.sc, z1, F2, self.tol)
                and _object_side_reaches(self.sc, z2, F1, self.tol)
            )
            fixed = self._fixed[key] = (dmin, dmax, sides)
        dmin, dmax, sides = fixed
        if not sides:  # too far apart, or an object side out of reach
            return False
        obj = self._object.get((z1.object, z2.object))
        if obj is None:
            poly = self.sc.object.polygon
            obj = feature_distance_range(
                _feature_points(poly, z1.object), _feature_points(poly, z2.object)
            )
            self._object[(z1.object, z2.object)] = obj
        emin, emax = obj
        return not (emin > dmax + 2 * self.tol or dmin > emax + 2 * self.tol)


def polygon_diameter(poly: ConvexPolygon) -> float:
    """The largest distance between two vertices."""
    V = poly.vertices
    return float(np.max(np.hypot(*(V[:, None, :] - V[None, :, :]).transpose(2, 0, 1))))


def _polygon_distance(P: ConvexPolygon, Q: ConvexPolygon) -> float:
    """Distance between the boundaries of two convex polygons."""
    return min(
        feature_distance_range(
            P.vertices[list(P.edge_endpoints(i))], Q.vertices[list(Q.edge_endpoints(j))]
        )[0]
        for i in range(P.n)
        for j in range(Q.n)
    )


def near_obstacle_pairs(scenario: Scenario, diameter: float) -> list[tuple[str, str]]:
    """The pairs of obstacles closer than ``diameter``: those the object can touch together.

    In the order of ``itertools.combinations`` over the scenario's obstacles. Obstacles whose
    bounding boxes are farther apart are skipped without a test (the distance of two polygons
    is at least that of their boxes), so a long row of blocks costs a distance test per
    neighbour, not per pair.
    """
    bounds = scenario.obstacle_bounds
    obstacles = scenario.obstacles
    out = []
    for i, a in enumerate(obstacles):
        box = bounds.boxes[i]
        close = bounds.box_distances(box[:2], box[2:]) <= diameter + 1e-9  # slack: rounding
        for j in np.nonzero(close)[0]:
            b = obstacles[j]
            if j > i and _polygon_distance(a.polygon, b.polygon) <= diameter:
                out.append((a.name, b.name))
    return out


def all_principal_contacts(scenario: Scenario) -> list[PrincipalContact]:
    """Every PC between the object and an obstacle, in a fixed order."""
    poly = scenario.object.polygon
    return [
        PrincipalContact(o.name, a, b)
        for o in scenario.obstacles
        for a in poly.features()
        for b in o.polygon.features()
    ]


def maximal_states(states: Sequence[ContactState], scenario: Scenario) -> list[ContactState]:
    """The states of ``states`` that no other state of ``states`` contains (order kept).

    A state that contains ``s`` has a PC on every obstacle of ``s`` (a PC contains only PCs on
    its own obstacle), so only the states touching the least-touched obstacle of ``s`` are
    compared with it: in clutter each block appears in a few states, not in all of them.
    """
    poly = scenario.object.polygon
    polys = scenario.obstacle_polygons
    touching: dict[str, list[ContactState]] = {}
    for t in states:
        for name in sorted({pc.obstacle for pc in t}):
            touching.setdefault(name, []).append(t)
    out = []
    for s in states:
        names = sorted({pc.obstacle for pc in s})
        others = min((touching[n] for n in names), key=len) if names else states
        if not any(t != s and state_contains(t, s, poly, polys) for t in others):
            out.append(s)
    return out


def automatic_seeds(validity: StateValidity, max_pcs: int = MAX_SEED_PCS) -> SeedSearch:
    """Finds the most-constrained valid states from the models (beyond the paper).

    1. Every PC between the object and an obstacle is tested alone, by sampling: a feature pair
       that cannot touch without penetration never yields a collision-free sample.
    2. Valid PCs on two obstacles closer than the object's diameter
       (:func:`near_obstacle_pairs`) are paired when :func:`pair_prefilter` passes (distance,
       rigidity, sides; memoised per feature pair, :class:`PairPrefilter`); the pairs are
       tested constructively (:meth:`StateValidity.pieces`).
    3. With three or more obstacles, sets of ``k`` PCs (``k <= max_pcs``) on pairwise-near
       obstacles all of whose ``k - 1`` subsets are valid are tested with IPOPT.
    4. The seeds are the valid states found that no other valid state found contains.

    Returns:
        The seeds with the counts and cost of the search.
    """
    t0 = time.perf_counter()
    sc = validity.scenario
    programs0 = validity.programs_solved
    diameter = polygon_diameter(sc.object.polygon)
    candidates: dict[int, int] = {}
    tested: dict[int, int] = {}
    valid_by: dict[int, list[ContactState]] = {}

    singles = [frozenset([pc]) for pc in all_principal_contacts(sc)]
    candidates[1] = tested[1] = len(singles)
    valid_by[1] = [s for s in singles if validity.is_valid(s)]
    pcs = [next(iter(s)) for s in valid_by[1]]

    names = [o.name for o in sc.obstacles]
    near = near_obstacle_pairs(sc, diameter)
    neighbours: dict[str, set[str]] = {n: set() for n in names}
    for a, b in near:
        neighbours[a].add(b)
        neighbours[b].add(a)
    prefilter = PairPrefilter(sc, diameter)
    by_obstacle: dict[str, list[PrincipalContact]] = {n: [] for n in names}
    for pc in pcs:
        by_obstacle[pc.obstacle].append(pc)
    counts = [len(by_obstacle[n]) for n in names]
    candidates[2] = (sum(counts) ** 2 - sum(c * c for c in counts)) // 2  # all obstacle pairs
    pairs: list[ContactState] = []
    for a, b in near:
        pairs += [
            frozenset([z1, z2])
            for z1 in by_obstacle[a]
            for z2 in by_obstacle[b]
            if prefilter(z1, z2)
        ]
    tested[2] = len(pairs)
    valid_by[2] = [s for s in pairs if validity.is_valid(s)]

    for k in range(3, max_pcs + 1):
        prev = set(valid_by.get(k - 1, ()))
        if not prev:
            break
        cands: set[ContactState] = set()
        for s in valid_by[k - 1]:
            used = sorted({pc.obstacle for pc in s})
            # obstacles near every obstacle of s (none of them is near itself)
            common = set.intersection(*(neighbours[o] for o in used))
            for o in sorted(common):
                for pc in by_obstacle[o]:
                    t = s | {pc}
                    if all(t - {z} in prev for z in t):
                        cands.add(t)
        ordered = sorted(cands, key=state_order_key)
        candidates[k] = tested[k] = len(ordered)
        valid_by[k] = [s for s in ordered if validity.is_valid(s)]

    found = sorted({s for v in valid_by.values() for s in v}, key=state_order_key)
    return SeedSearch(
        seeds=maximal_states(found, sc),
        candidates=candidates,
        tested=tested,
        valid={n: len(v) for n, v in valid_by.items()},
        programs_solved=validity.programs_solved - programs0,
        time_s=time.perf_counter() - t0,
    )
