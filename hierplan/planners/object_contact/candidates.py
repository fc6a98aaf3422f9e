"""Candidate poses of one or two principal contacts, and their penetration screen (paper IV-A).

Geometric validity (:mod:`hierplan.planners.object_contact.validity`) needs poses that satisfy
a state's PCs exactly. At a fixed orientation ``theta`` the positions of the object that satisfy
one PC form a segment (vertex-edge, edge-vertex, edge-edge) or a point (vertex-vertex), its
*locus* (:func:`pc_locus`), so the poses satisfying two PCs are intersections of two segments
(:func:`pair_candidate_poses`). ``theta`` runs over a grid when the pair leaves it free, and
takes its exact values when the pair fixes it (:func:`pair_orientations`). A single PC gets
random poses on its locus with the contact point inside the free intervals of its edge
(:func:`single_candidate_poses`, the paper's sampling of single-PC states).

Candidates are screened for penetration together with a vectorised separating-axis test
(:func:`separation_distances`, :func:`separations`) before anything is confirmed.
"""

from __future__ import annotations

import math

import numpy as np

from hierplan.contacts import PrincipalContact
from hierplan.geometry import ConvexPolygon, wrap_angle
from hierplan.planners.object_contact.intervals import FreeIntervals
from hierplan.programs.geometric_validity import edge_edge_orientation
from hierplan.scenario import Scenario

THETA_GRID = 720
"""Orientations (0.5 degree apart) tried for a pair of PCs that leaves ``theta`` free."""


def rotate(theta: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``R(theta_k) v`` for each ``theta_k``: shape ``(K, 2)``."""
    c, s = np.cos(theta), np.sin(theta)
    return np.stack([c * v[0] - s * v[1], s * v[0] + c * v[1]], axis=-1)


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def pc_locus(
    scenario: Scenario, pc: PrincipalContact, theta: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The positions ``p`` of the object origin that satisfy ``pc`` at each orientation.

    At orientation ``theta`` (``R = R(theta)``, object vertices ``v``, obstacle vertices ``q``,
    obstacle edge ``e_j`` from ``a`` with unit direction ``u`` and length ``L_j``) the locus is
    the segment ``[A, B]``:

    * vertex-edge ``(v_i, e_j)``: ``A = a - R v_i``, ``B = a + L_j u - R v_i``;
    * edge-vertex ``(e_i, v_j)``: ``A = q_j - R v_i``, ``B = q_j - R v_{i+1}``;
    * edge-edge ``(e_i, e_j)`` (only at its own ``theta``): ``A = a - R v_i``,
      ``B = a + (L_i + L_j) u - R v_i`` (the edges overlap in between);
    * vertex-vertex ``(v_i, v_j)``: the point ``A = B = q_j - R v_i``.

    Args:
        scenario: the scenario.
        pc: the principal contact.
        theta: ``(K,)`` orientations.

    Returns:
        ``(A, B)``, each ``(K, 2)``.
    """
    poly = scenario.object.polygon
    obs = scenario.obstacle(pc.obstacle).polygon
    i, j = pc.object.index, pc.fixed.index
    theta = np.asarray(theta, dtype=float)
    if pc.kind == "vertex-edge":
        r = rotate(theta, poly.vertices[i])
        return obs.vertices[j] - r, obs.vertices[(j + 1) % obs.n] - r
    if pc.kind == "edge-vertex":
        q = obs.vertices[j]
        A = q - rotate(theta, poly.vertices[i])
        return A, q - rotate(theta, poly.vertices[(i + 1) % poly.n])
    if pc.kind == "edge-edge":
        a = obs.vertices[j]
        u = obs.edge_vectors[j] / obs.edge_lengths[j]
        r = rotate(theta, poly.vertices[i])
        return a - r, a + (obs.edge_lengths[j] + poly.edge_lengths[i]) * u - r
    A = obs.vertices[j] - rotate(theta, poly.vertices[i])
    return A, A.copy()


def _solve_trig(a: float, b: float, e: float) -> list[float]:
    """Roots of ``a cos(theta) + b sin(theta) + e = 0`` in ``[-pi, pi)``.

    >>> [round(t, 6) for t in _solve_trig(1.0, 0.0, 0.0)]
    [1.570796, -1.570796]
    >>> _solve_trig(1.0, 0.0, 2.0)
    []
    """
    r = math.hypot(a, b)
    if r < 1e-12 or abs(e) > r * (1 + 1e-12):
        return []
    g = math.acos(max(-1.0, min(1.0, -e / r)))
    base = math.atan2(b, a)
    roots = [float(wrap_angle(base + g)), float(wrap_angle(base - g))]
    return roots[:1] if abs(g) < 1e-12 else roots


def pair_orientations(
    scenario: Scenario, z1: PrincipalContact, z2: PrincipalContact, grid: int = THETA_GRID
) -> tuple[np.ndarray, bool]:
    """Orientations at which to look for poses satisfying both ``z1`` and ``z2``.

    An edge-edge PC fixes ``theta`` (two must agree). When one locus is a point (vertex-vertex)
    or both loci stay parallel for every ``theta``, the pair holds only where the point lies on
    the other locus's line, or the two lines coincide: with the loci of :func:`pc_locus` this is
    ``f(theta) = cross(B1 - A1, A2 - A1) = 0`` (or with the roles swapped), and ``f`` has the
    form ``a cos(theta) + b sin(theta) + e`` since every locus end is a constant plus ``R(theta)``
    times a constant and a constant direction meets a rotating one; ``a, b, e`` come from
    ``f(0), f(pi/2), f(pi)`` (and the form is checked at two more angles). Two vertex-vertex
    PCs need equal distances between their vertices. Otherwise the pair leaves a one-parameter
    family: ``grid`` orientations evenly spaced over a turn.

    Returns:
        ``(theta, exact)``: the orientations, and whether they are exact rather than a grid.
    """
    grid_th = np.linspace(-math.pi, math.pi, grid, endpoint=False)
    ee = [z for z in (z1, z2) if z.kind == "edge-edge"]
    if ee:
        ths = [edge_edge_orientation(scenario, z) for z in ee]
        if len(ths) == 2 and abs(float(wrap_angle(ths[0] - ths[1]))) > 1e-9:
            return np.zeros(0), True
        return np.array([float(wrap_angle(ths[0]))]), True
    if z1.kind == "vertex-vertex" and z2.kind == "vertex-vertex":
        poly = scenario.object.polygon
        w = poly.vertices[z2.object.index] - poly.vertices[z1.object.index]
        d = (
            scenario.obstacle(z2.obstacle).polygon.vertices[z2.fixed.index]
            - scenario.obstacle(z1.obstacle).polygon.vertices[z1.fixed.index]
        )
        tol = scenario.planner.contact_tolerance
        rw, rd = float(np.hypot(*w)), float(np.hypot(*d))
        if rw < 1e-12 or abs(rw - rd) > tol:
            return np.zeros(0), True
        return np.array([float(wrap_angle(math.atan2(d[1], d[0]) - math.atan2(w[1], w[0])))]), True
    probe = np.array([0.0, 0.5 * math.pi, math.pi, 1.0, 2.0])
    A1, B1 = pc_locus(scenario, z1, probe)
    A2, B2 = pc_locus(scenario, z2, probe)
    d1, d2 = B1 - A1, B2 - A2
    point1 = z1.kind == "vertex-vertex"
    point2 = z2.kind == "vertex-vertex"
    size = 1.0 + float(np.max(np.sum(d1 * d1 + d2 * d2, axis=1)))
    parallel = bool(np.all(np.abs(cross(d1, d2)) <= 1e-12 * size))
    if not (point1 or point2 or parallel):
        return grid_th, False
    f = cross(d2, A1 - A2) if point1 else cross(d1, A2 - A1)
    a, b, e = 0.5 * (f[0] - f[2]), f[1] - 0.5 * (f[0] + f[2]), 0.5 * (f[0] + f[2])
    check = a * np.cos(probe[3:]) + b * np.sin(probe[3:]) + e
    scale = 1.0 + abs(a) + abs(b) + abs(e)
    if np.max(np.abs(check - f[3:])) > 1e-9 * scale:  # not of the trigonometric form
        return grid_th, False
    if max(abs(a), abs(b)) <= 1e-12 * scale:  # f is constant: holds for every theta or none
        return (grid_th, False) if abs(e) <= 1e-12 * scale else (np.zeros(0), True)
    return np.array(_solve_trig(a, b, e)), True


def _common_points(
    A1: np.ndarray, B1: np.ndarray, A2: np.ndarray, B2: np.ndarray, eps: float, n_overlap: int
) -> tuple[np.ndarray, np.ndarray]:
    """Points common to segments ``[A1_k, B1_k]`` and ``[A2_k, B2_k]``.

    Crossing segments give their crossing; collinear overlapping ones ``n_overlap`` points spread
    over the overlap; a point (zero-length segment) counts if within ``eps`` of the other segment.

    Returns:
        ``(k, P)``: the index of the segment pair of each point, and the points ``(N, 2)``.
    """
    d1, d2 = B1 - A1, B2 - A2
    den = cross(d1, d2)
    w = A2 - A1
    lengths = np.sqrt(np.sum(d1 * d1, axis=1) * np.sum(d2 * d2, axis=1))
    ok = np.abs(den) > 1e-12 * np.maximum(lengths, 1e-300)
    safe = np.where(ok, den, 1.0)
    l1 = cross(w, d2) / safe
    l2 = cross(w, d1) / safe
    s = 1e-12
    good = ok & (l1 >= -s) & (l1 <= 1 + s) & (l2 >= -s) & (l2 <= 1 + s)
    ks = [np.nonzero(good)[0]]
    pts = [A1[good] + l1[good, None] * d1[good]]
    # A point locus (vertex-vertex) against the other locus, vectorised.
    sq1, sq2 = np.sum(d1 * d1, axis=1), np.sum(d2 * d2, axis=1)
    for P, A, d, sq, is_point in ((A1, A2, d2, sq2, sq1 < 1e-24), (A2, A1, d1, sq1, sq2 < 1e-24)):
        sel = ~ok & is_point
        if sel.any():
            t = np.clip(
                np.sum((P[sel] - A[sel]) * d[sel], axis=1) / np.maximum(sq[sel], 1e-300), 0, 1
            )
            near = np.hypot(*(A[sel] + t[:, None] * d[sel] - P[sel]).T) <= eps
            ks.append(np.nonzero(sel)[0][near])
            pts.append(P[sel][near])
        ok = ok | sel
    for k in np.nonzero(~ok)[0]:
        P = _parallel_common_points(A1[k], B1[k], A2[k], B2[k], eps, n_overlap)
        if len(P):
            ks.append(np.full(len(P), k))
            pts.append(P)
    return np.concatenate(ks), np.concatenate(pts)


def _parallel_common_points(
    A1: np.ndarray, B1: np.ndarray, A2: np.ndarray, B2: np.ndarray, eps: float, n_overlap: int
) -> np.ndarray:
    d1, d2 = B1 - A1, B2 - A2
    L1, L2 = float(d1 @ d1), float(d2 @ d2)
    none = np.zeros((0, 2))
    if L1 < 1e-24 and L2 < 1e-24:
        return A1[None] if float(np.hypot(*(A1 - A2))) <= eps else none
    if L1 < 1e-24 or L2 < 1e-24:
        P, A, d, L = (A1, A2, d2, L2) if L1 < 1e-24 else (A2, A1, d1, L1)
        t = min(1.0, max(0.0, float((P - A) @ d) / L))
        return P[None] if float(np.hypot(*(A + t * d - P))) <= eps else none
    if abs(float(cross(d1, A2 - A1))) / math.sqrt(L1) > eps:
        return none
    t0, t1 = float((A2 - A1) @ d1) / L1, float((B2 - A1) @ d1) / L1
    lo, hi = max(0.0, min(t0, t1)), min(1.0, max(t0, t1))
    if lo > hi:
        return none
    ts = np.linspace(lo, hi, n_overlap + 2)[1:-1] if hi - lo > 1e-12 else np.array([lo])
    return A1[None] + ts[:, None] * d1[None]


def pair_candidate_poses(
    scenario: Scenario,
    z1: PrincipalContact,
    z2: PrincipalContact,
    grid: int = THETA_GRID,
    n_overlap: int = 9,
) -> tuple[np.ndarray, bool]:
    """Poses at which both PCs hold exactly (not yet checked for anything else).

    One pose per orientation of :func:`pair_orientations` at which the two loci cross, or
    ``n_overlap`` poses spread over an overlap of collinear loci.

    Returns:
        ``(X, exact)``: the poses ``(k, 3)``, and whether the orientations are exact (the pair
        fixes them) rather than a grid over a one-parameter family.
    """
    th, exact = pair_orientations(scenario, z1, z2, grid)
    if len(th) == 0:
        return np.zeros((0, 3)), exact
    A1, B1 = pc_locus(scenario, z1, th)
    A2, B2 = pc_locus(scenario, z2, th)
    k, P = _common_points(A1, B1, A2, B2, 1e-9, n_overlap)
    return np.column_stack([P, wrap_angle(th[k])]), exact


def separation_distances(
    object_polygon: ConvexPolygon, X: np.ndarray, obstacle: ConvexPolygon
) -> np.ndarray:
    """Separating-axis separation of the object at each pose ``X[k]`` from ``obstacle``.

    The largest, over the edge normals of both polygons, of the gap between their projections:
    positive when apart (at most the distance), ``-depth`` when they overlap.

    >>> sq = ConvexPolygon(np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]]))
    >>> separation_distances(sq, np.array([[3.0, 0.0, 0.0], [1.5, 0.0, 0.0]]), sq).tolist()
    [1.0, -0.5]
    """
    X = np.atleast_2d(X)
    c, s = np.cos(X[:, 2])[:, None], np.sin(X[:, 2])[:, None]
    v = object_polygon.vertices
    nv = object_polygon.normals
    Vx = c * v[:, 0] - s * v[:, 1] + X[:, 0, None]  # (K, n) world vertices
    Vy = s * v[:, 0] + c * v[:, 1] + X[:, 1, None]
    Nx = c * nv[:, 0] - s * nv[:, 1]  # (K, n) world normals
    Ny = s * nv[:, 0] + c * nv[:, 1]
    Q = obstacle.vertices
    No = obstacle.normals
    # Along obstacle normal j: min over object vertices of n_j . (v - q_j).
    proj = Vx[:, :, None] * No[:, 0] + Vy[:, :, None] * No[:, 1]  # (K, n, m)
    sep_o = np.min(proj, axis=1) - np.sum(No * Q, axis=1)
    # Along object normal i: min over obstacle vertices of N_i . (q - v_i).
    projq = Nx[:, :, None] * Q[:, 0] + Ny[:, :, None] * Q[:, 1]  # (K, n, m)
    sep_v = np.min(projq, axis=2) - (Nx * Vx + Ny * Vy)
    return np.maximum(np.max(sep_o, axis=1), np.max(sep_v, axis=1))


def separations(scenario: Scenario, X: np.ndarray, clear: float = 0.0) -> np.ndarray:
    """``(K, obstacles)``: :func:`separation_distances` from each obstacle (scenario order).

    Where the bounding circles of the object and an obstacle are more than ``clear`` apart, a
    value above ``clear`` stands in for it: the gap between the circles or, for an obstacle
    whose circle is more than ``clear`` from the circle of the object at every pose of ``X``,
    the gap between its circle and the bounding box of the positions less the object's radius
    (no larger than any of those gaps). Callers compare with thresholds up to ``clear``
    only, so the stand-ins decide nothing; the second one saves visiting every obstacle of a
    cluttered scene for every batch.
    """
    X = np.atleast_2d(X)
    poly = scenario.object.polygon
    bounds = scenario.obstacle_bounds
    out = np.empty((len(X), len(scenario.obstacles)))
    if len(X) == 0:
        return out
    far = bounds.centre_distances(X[:, :2].min(axis=0), X[:, :2].max(axis=0)) - poly.radius
    far -= bounds.radii
    out[:] = far
    for j in np.nonzero(far <= clear)[0]:
        o = scenario.obstacles[j]
        c, r = bounds.centres[j], float(bounds.radii[j])
        gap = np.hypot(X[:, 0] - c[0], X[:, 1] - c[1]) - poly.radius - r
        near = gap <= clear
        out[:, j] = gap
        if near.any():
            out[near, j] = separation_distances(poly, X[near], o.polygon)
    return out


def penetration_depths(scenario: Scenario, X: np.ndarray) -> np.ndarray:
    """Deepest penetration (m, >= 0) of the object into any obstacle at each pose ``X[k]``."""
    return np.maximum(0.0, -np.min(separations(scenario, X), axis=1))


def single_candidate_poses(
    scenario: Scenario, free: FreeIntervals, pc: PrincipalContact, rng: np.random.Generator, k: int
) -> np.ndarray:
    """``k`` random poses ``(k, 3)`` that satisfy the single PC ``pc`` exactly.

    ``theta`` is uniform over a turn (fixed for edge-edge); the contact point is uniform over
    the free intervals of the obstacle edge (vertex-edge), over the overlap (edge-edge) or over
    the object edge (edge-vertex), a margin of twice the contact tolerance from every end; a
    vertex-vertex PC leaves only ``theta``. Positions come from :func:`pc_locus`.
    """
    m = 2.0 * scenario.planner.contact_tolerance
    if pc.kind == "edge-edge":
        th = np.full(k, edge_edge_orientation(scenario, pc))
    else:
        th = rng.uniform(-math.pi, math.pi, k)
    A, B = pc_locus(scenario, pc, th)
    if pc.kind == "vertex-vertex":
        lam = np.zeros(k)
    elif pc.kind == "vertex-edge":
        spans = [
            (lo + m, hi - m) for lo, hi in free.of(pc.obstacle, pc.fixed.index) if hi - lo > 2 * m
        ]
        if not spans:
            return np.zeros((0, 3))
        widths = np.array([hi - lo for lo, hi in spans])
        which = rng.choice(len(spans), size=k, p=widths / widths.sum())
        lo = np.array([spans[w][0] for w in which])
        t = lo + rng.uniform(0.0, 1.0, k) * widths[which]
        lam = t / float(scenario.obstacle(pc.obstacle).polygon.edge_lengths[pc.fixed.index])
    else:
        L = float(np.hypot(*(B[0] - A[0])))
        if L <= 2 * m:
            return np.zeros((0, 3))
        lam = rng.uniform(m / L, 1.0 - m / L, k)
    P = A + lam[:, None] * (B - A)
    return np.column_stack([P, wrap_angle(th)])
