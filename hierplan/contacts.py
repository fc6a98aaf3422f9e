"""Principal contacts, object-contact states, containment and detection (paper IV-A, Fig. 7).

Pure feature geometry: nothing here knows a scenario. The contacts of a scenario's object at a
pose (all its obstacles, its tolerance) are :mod:`hierplan.contact_detection`.

A principal contact (PC) ``(O_k, phi_i, phi_j)`` pairs a feature ``phi_i`` of the object with a
feature ``phi_j`` of obstacle ``O_k`` (Xiao and Ji). A contact state is a set of PCs; the empty
set is the free state.

Two convex polygons that touch without overlapping meet in one point or one segment, so a
geometrically valid state has at most one PC per obstacle. Containment follows the paper
exactly, with its two typos mended: in PC containment rule (c) the second feature is compared with
``phi_j`` (the paper prints ``phi_i``), and "S2 is a less-constrained neighbour of S1" when S1
contains S2 (the paper prints "of S2").
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass

import numpy as np

from hierplan.geometry import ConvexPolygon, Feature, Pose, cross2

ContactState = frozenset["PrincipalContact"]
"""A set of principal contacts; ``frozenset()`` is the free state."""

FREE: ContactState = frozenset()


@dataclass(frozen=True, order=True)
class PrincipalContact:
    """``(O_k, phi_i, phi_j)``: feature ``object`` of the object touches ``fixed`` of ``obstacle``.

    >>> pc = PrincipalContact("table", Feature("e", 0), Feature("e", 2))
    >>> str(pc), pc.kind
    ('(table, e0, e2)', 'edge-edge')
    """

    obstacle: str
    object: Feature
    fixed: Feature

    @property
    def kind(self) -> str:
        """``vertex-edge``, ``edge-vertex``, ``edge-edge`` or ``vertex-vertex``."""
        name = {"v": "vertex", "e": "edge"}
        return f"{name[self.object.kind]}-{name[self.fixed.kind]}"

    def __str__(self) -> str:
        return f"({self.obstacle}, {self.object}, {self.fixed})"

    def to_dict(self) -> dict[str, str]:
        """The scenario/plan-file form ``{"obstacle": ..., "object": ..., "fixed": ...}``."""
        return {"obstacle": self.obstacle, "object": str(self.object), "fixed": str(self.fixed)}

    @staticmethod
    def from_dict(d: Mapping[str, str]) -> PrincipalContact:
        return PrincipalContact(
            d["obstacle"], Feature.parse(d["object"]), Feature.parse(d["fixed"])
        )


def state_key(state: ContactState) -> tuple[PrincipalContact, ...]:
    """A canonical sorted tuple of a state's PCs (for stable ordering and hashing in files)."""
    return tuple(sorted(state))


def state_to_str(state: ContactState) -> str:
    """Readable text form: ``free`` or ``{(table, v1, e2), (block, e1, v3)}``.

    >>> state_to_str(frozenset())
    'free'
    """
    if not state:
        return "free"
    return "{" + ", ".join(str(pc) for pc in state_key(state)) + "}"


def state_to_list(state: ContactState) -> list[dict[str, str]]:
    return [pc.to_dict() for pc in state_key(state)]


def state_from_list(items: Iterable[Mapping[str, str]]) -> ContactState:
    return frozenset(PrincipalContact.from_dict(d) for d in items)


# ---------------------------------------------------------------------------------- containment


def _feature_in(small: Feature, big: Feature, poly: ConvexPolygon) -> bool:
    """``small in big``: a vertex that bounds an edge (strict)."""
    return poly.contains_feature(big, small)


def pc_contains(
    z1: PrincipalContact,
    z2: PrincipalContact,
    object_polygon: ConvexPolygon,
    obstacle_polygons: Mapping[str, ConvexPolygon],
) -> bool:
    """Whether PC ``z1 = (O_k, phi_i, phi_j)`` contains ``z2 = (O_k, phi_a, phi_b)``.

    True iff the obstacle is the same and (a) ``phi_a in phi_i`` and ``phi_b in phi_j``, or
    (b) ``phi_a = phi_i`` and ``phi_b in phi_j``, or (c) ``phi_a in phi_i`` and ``phi_b = phi_j``.
    A PC does not contain itself.
    """
    if z1.obstacle != z2.obstacle:
        return False
    obs = obstacle_polygons[z1.obstacle]
    a_in = _feature_in(z2.object, z1.object, object_polygon)
    b_in = _feature_in(z2.fixed, z1.fixed, obs)
    a_eq = z2.object == z1.object
    b_eq = z2.fixed == z1.fixed
    return (a_in and b_in) or (a_eq and b_in) or (a_in and b_eq)


def contained_pcs(
    z: PrincipalContact,
    object_polygon: ConvexPolygon,
    obstacle_polygons: Mapping[str, ConvexPolygon],
) -> list[PrincipalContact]:
    """Every PC that ``z`` contains, in a stable order."""
    obs = obstacle_polygons[z.obstacle]
    obj_sub = (
        [Feature("v", i) for i in object_polygon.feature_vertices(z.object)]
        if z.object.is_edge
        else []
    )
    fix_sub = [Feature("v", j) for j in obs.feature_vertices(z.fixed)] if z.fixed.is_edge else []
    out = [PrincipalContact(z.obstacle, a, b) for a in obj_sub for b in fix_sub]
    out += [PrincipalContact(z.obstacle, z.object, b) for b in fix_sub]
    out += [PrincipalContact(z.obstacle, a, z.fixed) for a in obj_sub]
    return out


def state_contains(
    s1: ContactState,
    s2: ContactState,
    object_polygon: ConvexPolygon,
    obstacle_polygons: Mapping[str, ConvexPolygon],
) -> bool:
    """Whether contact state ``s1`` contains ``s2`` (paper IV-A, after Xiao and Ji).

    True iff (a) ``|s1| >= |s2|``, (b) every ``z2`` in ``s2`` is in ``s1`` or is contained by a
    unique ``z1`` in ``s1``, and (c) no two PCs of ``s2`` are contained by the same PC of ``s1``.
    """
    if len(s1) < len(s2):
        return False
    used: set[PrincipalContact] = set()
    for z2 in s2:
        if z2 in s1:
            continue
        holders = [z1 for z1 in s1 if pc_contains(z1, z2, object_polygon, obstacle_polygons)]
        if len(holders) != 1:
            return False
        if holders[0] in used:
            return False
        used.add(holders[0])
    return True


def less_constrained_neighbours(
    state: ContactState,
    object_polygon: ConvexPolygon,
    obstacle_polygons: Mapping[str, ConvexPolygon],
) -> Iterator[ContactState]:
    """Every state ``S2 != state`` that ``state`` contains, each once.

    Each PC of ``state`` is kept, dropped, or replaced by one PC it contains; the combinations
    that satisfy :func:`state_contains` are the less-constrained neighbours (the free state
    among them when ``state`` is not free).
    """
    pcs = state_key(state)
    options = [[pc, None, *contained_pcs(pc, object_polygon, obstacle_polygons)] for pc in pcs]
    seen: set[ContactState] = set()
    for combo in itertools.product(*options):
        s2 = frozenset(z for z in combo if z is not None)
        if len([z for z in combo if z is not None]) != len(s2):
            continue
        if s2 == state or s2 in seen:
            continue
        if state_contains(state, s2, object_polygon, obstacle_polygons):
            seen.add(s2)
            yield s2


def is_normalized(
    state: ContactState,
    object_polygon: ConvexPolygon,
    obstacle_polygons: Mapping[str, ConvexPolygon],
) -> bool:
    """No PC of ``state`` contains another and no obstacle carries two PCs.

    Only such states can be realised by a pose: two convex polygons touch in one feature pair.
    """
    obstacles = [pc.obstacle for pc in state]
    if len(set(obstacles)) != len(obstacles):
        return False
    return not any(
        pc_contains(a, b, object_polygon, obstacle_polygons) for a in state for b in state if a != b
    )


# ------------------------------------------------------------------------------------ detection


@dataclass(frozen=True)
class ContactPoint:
    """A point contact of the environment on the object, world frame.

    Attributes:
        obstacle: obstacle name.
        p_W: contact point.
        n_W: unit normal pointing from the obstacle into the object (the direction of the normal
            force the obstacle can push with).
        pc: the principal contact it comes from.
    """

    obstacle: str
    p_W: np.ndarray
    n_W: np.ndarray
    pc: PrincipalContact


def _segment_distances(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``d[i, j]``: distance from point ``p[i]`` to segment ``a[j] -> b[j]``."""
    ab = b - a  # (m, 2)
    ap = p[:, None, :] - a[None, :, :]  # (n, m, 2)
    denom = np.sum(ab * ab, axis=1)
    t = np.clip(np.sum(ap * ab[None], axis=2) / denom[None], 0.0, 1.0)
    closest = a[None] + t[..., None] * ab[None]
    return np.hypot(*(p[:, None, :] - closest).transpose(2, 0, 1))


def detect_pcs(
    object_polygon: ConvexPolygon,
    obstacle_name: str,
    obstacle_polygon: ConvexPolygon,
    X_WO: Pose,
    tol: float,
) -> ContactState:
    """The principal contacts between the object at ``X_WO`` and one obstacle.

    Elementary touches within ``tol``: an object vertex on an obstacle edge, an obstacle vertex
    on an object edge, and coincident vertices. An object edge and an obstacle edge that face
    each other and carry two touches at least ``tol`` apart form an edge-edge PC. Coincident
    vertices form a vertex-vertex PC; other touches a vertex-edge or edge-vertex PC. PCs
    contained by another detected PC are dropped.
    """
    V = object_polygon.at(X_WO)
    Q = obstacle_polygon.vertices
    # Quick reject on bounding boxes.
    if (
        V[:, 0].min() > Q[:, 0].max() + tol
        or Q[:, 0].min() > V[:, 0].max() + tol
        or V[:, 1].min() > Q[:, 1].max() + tol
        or Q[:, 1].min() > V[:, 1].max() + tol
    ):
        return FREE
    n, m = len(V), len(Q)
    Vn = np.roll(V, -1, axis=0)
    Qn = np.roll(Q, -1, axis=0)
    d_ve = _segment_distances(V, Q, Qn)  # object vertex i to obstacle edge j
    d_ev = _segment_distances(Q, V, Vn).T  # obstacle vertex j to object edge i -> (n, m)
    d_vv = np.hypot(*(V[:, None, :] - Q[None, :, :]).transpose(2, 0, 1))
    found: set[PrincipalContact] = set()
    # touches with their world points, per (object edge, obstacle edge) pair.
    touches: dict[tuple[int, int], list[np.ndarray]] = {}
    for i, j in zip(*np.nonzero(d_vv <= tol), strict=True):
        found.add(PrincipalContact(obstacle_name, Feature("v", int(i)), Feature("v", int(j))))
    for i, j in zip(*np.nonzero(d_ve <= tol), strict=True):
        i, j = int(i), int(j)
        for ei in object_polygon.vertex_edges(i):
            touches.setdefault((ei, j), []).append(V[i])
        if d_vv[i, j] > tol and d_vv[i, (j + 1) % m] > tol:
            found.add(PrincipalContact(obstacle_name, Feature("v", i), Feature("e", j)))
    for i, j in zip(*np.nonzero(d_ev <= tol), strict=True):
        i, j = int(i), int(j)
        for ej in obstacle_polygon.vertex_edges(j):
            touches.setdefault((i, ej), []).append(Q[j])
        if d_vv[i, j] > tol and d_vv[(i + 1) % n, j] > tol:
            found.add(PrincipalContact(obstacle_name, Feature("e", i), Feature("v", j)))
    e_obj = Vn - V
    e_obs = Qn - Q
    for (i, j), pts in touches.items():
        if len(pts) < 2 or float(e_obj[i] @ e_obs[j]) >= 0.0:
            continue
        P = np.array(pts)
        spread = np.max(np.hypot(*(P[:, None, :] - P[None, :, :]).transpose(2, 0, 1)))
        if spread >= tol and abs(cross2(e_obj[i], e_obs[j])) <= 0.1 * np.hypot(
            *e_obj[i]
        ) * np.hypot(*e_obs[j]):
            found.add(PrincipalContact(obstacle_name, Feature("e", i), Feature("e", j)))
    polys = {obstacle_name: obstacle_polygon}
    return frozenset(
        z
        for z in found
        if not any(pc_contains(w, z, object_polygon, polys) for w in found if w != z)
    )
