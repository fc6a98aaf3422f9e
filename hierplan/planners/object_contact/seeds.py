"""Automatic seeds: the most-constrained valid states, found from the models (paper IV-A).

The paper grows the OCG from *seeds*, most-constrained valid states given by the user, and
notes that without them "an additional pre-processing step to identify them from the models is
required". :func:`automatic_seeds` is that step: every PC alone, then pairs of PCs on two near
obstacles that pass cheap necessary conditions (:func:`pair_prefilter`: distance, rigidity,
sides), then larger sets whose subsets are all valid; the seeds are the valid states found that
no other contains (:func:`maximal_states`).
"""

from __future__ import annotations

import itertools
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
    """The states of ``states`` that no other state of ``states`` contains (order kept)."""
    poly = scenario.object.polygon
    polys = scenario.obstacle_polygons
    return [
        s for s in states if not any(t != s and state_contains(t, s, poly, polys) for t in states)
    ]


def automatic_seeds(validity: StateValidity, max_pcs: int = MAX_SEED_PCS) -> SeedSearch:
    """Finds the most-constrained valid states from the models (beyond the paper).

    1. Every PC between the object and an obstacle is tested alone, by sampling: a feature pair
       that cannot touch without penetration never yields a collision-free sample.
    2. Valid PCs on two obstacles closer than the object's diameter are paired when
       :func:`pair_prefilter` passes (distance, rigidity, sides); the pairs are tested
       constructively (:meth:`StateValidity.pieces`).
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
    near = {
        frozenset((a, b))
        for a, b in itertools.combinations(names, 2)
        if _polygon_distance(sc.obstacle(a).polygon, sc.obstacle(b).polygon) <= diameter
    }
    by_obstacle: dict[str, list[PrincipalContact]] = {n: [] for n in names}
    for pc in pcs:
        by_obstacle[pc.obstacle].append(pc)
    pairs: list[ContactState] = []
    candidates[2] = 0
    for a, b in itertools.combinations(names, 2):
        candidates[2] += len(by_obstacle[a]) * len(by_obstacle[b])
        if frozenset((a, b)) not in near:
            continue
        pairs += [
            frozenset([z1, z2])
            for z1 in by_obstacle[a]
            for z2 in by_obstacle[b]
            if pair_prefilter(sc, z1, z2, diameter)
        ]
    tested[2] = len(pairs)
    valid_by[2] = [s for s in pairs if validity.is_valid(s)]

    for k in range(3, max_pcs + 1):
        prev = set(valid_by.get(k - 1, ()))
        if not prev:
            break
        cands: set[ContactState] = set()
        for s in valid_by[k - 1]:
            used = {pc.obstacle for pc in s}
            for pc in pcs:
                if pc.obstacle in used or any(
                    frozenset((pc.obstacle, o)) not in near for o in used
                ):
                    continue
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
