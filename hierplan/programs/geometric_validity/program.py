"""The geometric-validity program of a multi-PC contact state (paper IV-A).

Multi-PC states are shown valid by the nonlinear program of
:func:`build_geometric_validity_program`: the pose nearest ``p0`` that satisfies every PC of the
state. It is built and returned as an inspectable :class:`GeometricValidityProgram` (nothing is
solved on construction); :mod:`~hierplan.programs.geometric_validity.ipopt` solves it.

Non-penetration uses one separating line per obstacle, ``n(phi) . p = c`` with the object on the
side ``n . p >= c`` and the obstacle on ``n . q <= c``; a PC pins that line to its features. Keeping
every other vertex a margin ``m`` off the line makes the solved pose realise exactly the PCs of
``S`` and no others.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np
from pydrake.solvers import (
    Binding,
    Constraint,
    MathematicalProgram,
    MathematicalProgramResult,
    QuadraticCost,
)
from pydrake.symbolic import cos, sin

from hierplan.contacts import ContactState, PrincipalContact, is_normalized, state_key
from hierplan.geometry import Pose, wrap_angle
from hierplan.programs.geometric_validity.realization import margin, vector_angle
from hierplan.scenario import Scenario


@dataclass
class GeometricValidityProgram:
    """Handle on the validity NLP of one contact state; nothing is solved on construction.

    Attributes:
        prog: the Drake program.
        X: decision variables ``[x, y, theta]`` of the object pose.
        separators: per obstacle, the variables ``[phi, c]`` of its separating line.
        bindings: constraints by role: ``contact`` (features on their separating line, and
            coincident vertices), ``range`` (contact points inside their edges, overlap),
            ``separation`` (the other vertices on their sides of each line, with margins).
        cost: the binding of ``(p - p0)^T W (p - p0)``.
        state: the contact state.
        obstacles: names of the obstacles in the program.
    """

    prog: MathematicalProgram
    X: np.ndarray
    separators: dict[str, np.ndarray]
    bindings: dict[str, list[Binding[Constraint]]]
    cost: Binding[QuadraticCost]
    weights: np.ndarray
    state: ContactState
    obstacles: list[str]
    separator_guess: dict[str, np.ndarray] = field(default_factory=dict)

    def set_p0(self, p0: Pose) -> None:
        """Re-targets the cost at ``p0`` (paper: restarts from different ``p0``)."""
        W = np.diag(self.weights)
        p0 = np.asarray(p0, dtype=float)
        self.cost.evaluator().UpdateCoefficients(2.0 * W, -2.0 * W @ p0, float(p0 @ W @ p0))

    def decode(self, result: MathematicalProgramResult) -> Pose:
        """The pose found by a solve (valid only if it passes :func:`realizes`)."""
        return np.asarray(result.GetSolution(self.X), dtype=float)

    def initial_guess(self, X0: Pose, scenario: Scenario) -> np.ndarray:
        """A full initial guess: the pose (clipped to its bounds) and free separating lines."""
        guess = np.zeros(self.prog.num_vars())
        X0 = np.asarray(X0, dtype=float).copy()
        box = self.bindings["bounds"][0].evaluator()
        X0 = np.clip(X0, box.lower_bound(), box.upper_bound())
        self.prog.SetDecisionVariableValueInVector(self.X, X0, guess)
        V = scenario.object.polygon.at(X0)
        for name, var in self.separators.items():
            obs = scenario.obstacle(name).polygon
            d = V.mean(axis=0) - obs.vertices.mean(axis=0)
            n = d / max(1e-12, float(np.hypot(*d)))
            if len(var) == 2:
                c = 0.5 * (float(np.min(V @ n)) + float(np.max(obs.vertices @ n)))
                value = np.array([vector_angle(n), c])
            else:
                value = np.array([vector_angle(n)])
            self.prog.SetDecisionVariableValueInVector(var, value, guess)
        return guess


def edge_edge_orientation(scenario: Scenario, pc: PrincipalContact) -> float:
    """The object angle at which edge-edge PC ``pc`` puts its edges face to face."""
    poly = scenario.object.polygon
    obs = scenario.obstacle(pc.obstacle).polygon
    return vector_angle(-obs.normals[pc.fixed.index]) - vector_angle(poly.normals[pc.object.index])


def fixed_orientation(scenario: Scenario, state: ContactState, near: float) -> float | None:
    """The angle the state's edge-edge PCs impose (nearest ``near``), ``None`` if free.

    Raises:
        ValueError: when two edge-edge PCs demand different angles.
    """
    angles = [
        edge_edge_orientation(scenario, pc) for pc in state_key(state) if pc.kind == "edge-edge"
    ]
    if not angles:
        return None
    th = near + float(wrap_angle(angles[0] - near))
    for other in angles[1:]:
        if abs(float(wrap_angle(other - th))) > 1e-9:
            raise ValueError("edge-edge contacts demand different orientations")
    return th


def build_geometric_validity_program(
    scenario: Scenario,
    state: ContactState,
    p0: Pose,
    obstacles: Iterable[str] | None = None,
) -> GeometricValidityProgram:
    """Builds the validity NLP of a contact state (solves nothing).

    Variables: the pose ``(x, y, theta)`` and, per obstacle ``k`` without a PC, a separating line
    ``(phi_k, c_k)`` with ``n_k = (cos phi_k, sin phi_k)``; a PC fixes obstacle ``k``'s line:
    the obstacle edge's line for vertex-edge and edge-edge PCs (constants), the object edge's
    line for edge-vertex (``n_k = -R(theta) n_i``), and a line through the obstacle vertex for
    vertex-vertex (variable ``phi_k``, ``c_k = n_k . q_j``). Edge-edge PCs fix ``theta`` by its
    bounds (they must agree, else the state is invalid). With ``p_i(x, y, theta)`` the world
    vertices of the object, ``q_l`` those of obstacle ``k`` and ``m`` the margin:

        minimise    (p - p0)^T W (p - p0),   W = diag(1, 1, r^2)  (r: object radius)
        subject to  n_k . p_i - c_k >= m     object vertices off the PC's object feature
                    n_k . q_l - c_k <= -m    obstacle vertices off the PC's fixed feature
                                             (<= 0 for an obstacle without a PC)
        and, by PC kind (u: unit edge direction, L: edge length, a: edge start):
          vertex-edge (v_i, e_j):    n_j . (p_i - a_j) = 0,   m <= u_j . (p_i - a_j) <= L_j - m
          edge-vertex (e_i, v_j):    n_k . (q_j - p_i) = 0,
                                     m <= u_i(theta) . (q_j - p_i) <= L_i - m
          edge-edge   (e_i, e_j):    n_j . (p_i - a_j) = 0,   u_j . (p_i - a_j) >= m,
                                     u_j . (p_{i+1} - a_j) <= L_j - m
          vertex-vertex (v_i, v_j):  p_i = q_j

    so that the constraint count is, with ``n`` object and ``n_k`` obstacle vertices, ``E`` the
    equalities (1 per vertex-edge, edge-vertex and edge-edge PC, 2 per vertex-vertex PC) and
    ``R`` the range rows (2 per PC but vertex-vertex):
    ``sum_k (n - |object vertices on k's line|) + sum_{k with a moving line} (n_k - |obstacle
    vertices on k's line|) + E + R`` generic constraints plus one bounding box for the pose and
    one per separator. For a vertex-edge or edge-edge PC the line is the obstacle's own edge,
    fixed, so its obstacle rows are constants: they are checked here and not added.

    Every variable is bounded: ``(x, y)`` to the obstacles' bounding box grown by twice the
    object's radius, ``theta`` to ``theta0 +- pi`` (or fixed), ``phi_k`` to ``+-3 pi`` and ``c_k``
    to the scene size.

    Args:
        scenario: the scenario.
        state: the contact state (at most one PC per obstacle).
        p0: the pose the cost pulls towards.
        obstacles: obstacles to separate from (default: all; pass the nearby ones to shrink it).

    Raises:
        ValueError: when ``state`` cannot be realised by any pose for a combinatorial reason (two
            PCs on one obstacle, one PC containing another, or edge-edge PCs that demand
            different orientations, or an obstacle vertex within the margin of a PC's fixed
            line).
    """
    poly = scenario.object.polygon
    if not is_normalized(state, poly, scenario.obstacle_polygons):
        raise ValueError("a contact state with two PCs on one obstacle cannot be realised")
    names = list(scenario.obstacle_polygons) if obstacles is None else list(obstacles)
    for pc in state:
        if pc.obstacle not in names:
            names.append(pc.obstacle)
    p0 = np.asarray(p0, dtype=float)
    th_fixed = fixed_orientation(scenario, state, float(p0[2]))
    m = margin(scenario)
    r = poly.radius
    prog = MathematicalProgram()
    X = prog.NewContinuousVariables(3, "X_WO")
    x, y, th = X
    c_th, s_th = cos(th), sin(th)
    P = [
        np.array([x + c_th * v[0] - s_th * v[1], y + s_th * v[0] + c_th * v[1]])
        for v in poly.vertices
    ]
    Vall = np.vstack([o.polygon.vertices for o in scenario.obstacles])
    lo = Vall.min(axis=0) - 2 * r
    hi = Vall.max(axis=0) + 2 * r
    big = float(np.max(np.abs(np.concatenate([lo, hi])))) * 4 + 1.0
    bindings: dict[str, list] = {"contact": [], "range": [], "separation": [], "bounds": []}
    th_lo, th_hi = (
        (th_fixed, th_fixed) if th_fixed is not None else (p0[2] - math.pi, p0[2] + math.pi)
    )
    bindings["bounds"].append(
        prog.AddBoundingBoxConstraint([lo[0], lo[1], th_lo], [hi[0], hi[1], th_hi], X)
    )
    by_obstacle = {pc.obstacle: pc for pc in state}
    separators: dict[str, np.ndarray] = {}

    def add(role: str, formula, description: str) -> None:  # noqa: ANN001 - symbolic formula
        b = prog.AddConstraint(formula)
        b.evaluator().set_description(description)
        bindings[role].append(b)

    for name in names:
        obs = scenario.obstacle(name).polygon
        pc = by_obstacle.get(name)
        obj_on: set[int] = set()
        obs_on: set[int] = set()
        if pc is None:
            sep = prog.NewContinuousVariables(2, f"sep_{name}")
            separators[name] = sep
            bindings["bounds"].append(
                prog.AddBoundingBoxConstraint([-3 * math.pi, -big], [3 * math.pi, big], sep)
            )
            n = np.array([cos(sep[0]), sin(sep[0])])
            c = sep[1]
        else:
            i, j = pc.object.index, pc.fixed.index
            if pc.fixed.is_edge:  # vertex-edge, edge-edge: the obstacle edge's line
                n = obs.normals[j]
                c = float(n @ obs.vertices[j])
                obs_on = set(obs.edge_endpoints(j))
                obj_on = set(poly.feature_vertices(pc.object))
                add(
                    "contact", _dot2(n, P[i]) - c == 0, f"contact[{pc}]: object v{i} on {name} e{j}"
                )
                if pc.kind == "edge-edge" and th_fixed is None:
                    i2 = (i + 1) % poly.n
                    add(
                        "contact",
                        _dot2(n, P[i2]) - c == 0,
                        f"contact[{pc}]: object v{i2} on {name} e{j}",
                    )
                a = obs.vertices[j]
                L = float(obs.edge_lengths[j])
                u = obs.edge_vectors[j] / L
                if pc.kind == "vertex-edge":
                    add(
                        "range",
                        _dot2(u, _sub2(P[i], a)) >= m,
                        f"range[{pc}]: v{i} past {name} v{j}",
                    )
                    add(
                        "range",
                        _dot2(u, _sub2(P[i], a)) <= L - m,
                        f"range[{pc}]: v{i} before the end of e{j}",
                    )
                else:
                    i2 = (i + 1) % poly.n
                    add(
                        "range",
                        _dot2(u, _sub2(P[i], a)) >= m,
                        f"range[{pc}]: overlap at object v{i}",
                    )
                    add(
                        "range",
                        _dot2(u, _sub2(P[i2], a)) <= L - m,
                        f"range[{pc}]: overlap at object v{i2}",
                    )
            elif pc.object.is_edge:  # edge-vertex: the object edge's line
                n_O = poly.normals[i]
                n = np.array([s_th * n_O[1] - c_th * n_O[0], -(s_th * n_O[0]) - c_th * n_O[1]])
                c = _dot2(n, P[i])
                obj_on = set(poly.edge_endpoints(i))
                obs_on = {j}
                q = obs.vertices[j]
                add("contact", _dot2(n, q) - c == 0, f"contact[{pc}]: {name} v{j} on object e{i}")
                Li = float(poly.edge_lengths[i])
                u_O = poly.edge_vectors[i] / Li
                u = np.array([c_th * u_O[0] - s_th * u_O[1], s_th * u_O[0] + c_th * u_O[1]])
                add(
                    "range",
                    _dot2(u, _sub2(q, P[i])) >= m,
                    f"range[{pc}]: {name} v{j} past object v{i}",
                )
                add(
                    "range",
                    _dot2(u, _sub2(q, P[i])) <= Li - m,
                    f"range[{pc}]: {name} v{j} before the end of e{i}",
                )
            else:  # vertex-vertex: a line through the obstacle vertex
                sep = prog.NewContinuousVariables(1, f"sep_{name}")
                separators[name] = sep
                bindings["bounds"].append(
                    prog.AddBoundingBoxConstraint(-3 * math.pi, 3 * math.pi, sep)
                )
                n = np.array([cos(sep[0]), sin(sep[0])])
                q = obs.vertices[j]
                c = _dot2(n, q)
                obj_on, obs_on = {i}, {j}
                for k in range(2):
                    add(
                        "contact",
                        P[i][k] == q[k],
                        f"contact[{pc}]: object v{i} at {name} v{j} ({'xy'[k]})",
                    )
        for i, p in enumerate(P):
            if i not in obj_on:
                add("separation", _dot2(n, p) - c >= m, f"separation[{name}]: object v{i}")
        for j, q in enumerate(obs.vertices):
            if j not in obs_on:
                formula = _dot2(n, q) - c <= (-m if pc else 0.0)
                if isinstance(formula, bool | np.bool_):  # the obstacle's own, constant line
                    if not formula:
                        raise ValueError(f"{name} v{j} lies within the margin of {pc}'s line")
                    continue
                add("separation", formula, f"separation[{name}]: {name} v{j}")
    weights = np.array([1.0, 1.0, r * r])
    cost = prog.AddQuadraticErrorCost(np.diag(weights), p0, X)
    return GeometricValidityProgram(
        prog=prog,
        X=X,
        separators=separators,
        bindings=bindings,
        cost=cost,
        weights=weights,
        state=state,
        obstacles=names,
    )


def _dot2(a, b):  # noqa: ANN001, ANN202 - floats or symbolic expressions
    """``a . b`` for 2-vectors by scalar arithmetic: numpy's ``@`` on arrays of symbolic
    expressions runs a float loop that reports stale floating-point flags as warnings."""
    return a[0] * b[0] + a[1] * b[1]


def _sub2(a, b) -> tuple:  # noqa: ANN001
    """``a - b`` for 2-vectors by scalar arithmetic (see :func:`_dot2`)."""
    return (a[0] - b[0], a[1] - b[1])
