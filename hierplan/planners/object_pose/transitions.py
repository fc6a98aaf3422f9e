"""Transitions between neighbouring contact states: breaking and making contacts (paper Fig. 8).

Between consecutive layers of the object-pose graph, in both directions (Fig. 8, steps 2-3):
*breaking* -- each pose of the more-constrained state is moved by a small pure rotation about,
or translation along, the contacts that the less-constrained state keeps (lifting off along the
contact normals when it is the free state), with the largest vertex travels of
:data:`BREAK_TRAVELS`; *making* -- each pose of the less-constrained state is rotated about or
slid along its kept contact until the new contact is made, the step solved in closed form from
the new contact's signed gap (a sinusoid of the angle along a rotation, linear along a slide).
The object-contact planner uses the same :class:`Transitions` to find witnesses of its edges.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from hierplan.contacts import (
    ContactState,
    PrincipalContact,
    pc_contains,
    state_contains,
    state_key,
)
from hierplan.geometry import Pose, rotate_pose_about, rotate_vectors, wrap_angle
from hierplan.planners.object_pose.checking import MotionChecker
from hierplan.planners.object_pose.pc_geometry import (
    pc_gaps,
    pc_obstacle,
    state_centre,
    state_slide,
)
from hierplan.planners.object_pose.primitives import Connection, Option, Primitive, motion_cost
from hierplan.programs.geometric_validity import edge_edge_orientation
from hierplan.scenario import Scenario

BREAK_TRAVELS = (3.0, 6.0, 12.0)
"""Largest vertex travels, in contact tolerances, tried for a contact-breaking perturbation."""


class Transitions:
    """Transition primitives between two neighbouring contact states (Fig. 8, steps 2-3), and
    the checks that select among them.

    *Breaking* moves a pose of the more-constrained state ``Sm`` by a small pure motion that
    keeps the contacts of the less-constrained state ``Sl`` (:meth:`break_options`); *making*
    moves a pose of ``Sl`` along its contacts until ``Sm``'s new contact closes
    (:meth:`make_options`). :meth:`select` runs the checks of :class:`MotionChecker` on groups
    of alternatives; :meth:`witness` finds one checked transition between two sets of poses.
    The object-pose graph uses them for its transition nodes, the object-contact planner to
    verify that an edge of its graph is realised by a motion.

    Args:
        scenario: the scenario.
        mc: the motion checker (its collision world and state oracle).
    """

    def __init__(self, scenario: Scenario, mc: MotionChecker) -> None:
        self.sc = scenario
        self.mc = mc
        self.radius = scenario.object.polygon.radius
        self.tol = scenario.planner.contact_tolerance
        V = np.vstack([o.polygon.vertices for o in scenario.obstacles])
        self.scene_size = float(np.hypot(*(V.max(axis=0) - V.min(axis=0))))

    def connection(self, option: Option, kind: str) -> Connection:
        """The :class:`Connection` of ``option``, costed by :func:`motion_cost`."""
        prims = [p for p, _, _ in option]
        states = [option[0][1]] + [b for _, _, b in option]
        cost = sum(motion_cost(p, self.radius) for p in prims)
        return Connection(prims, states, kind, cost)

    def select(self, groups: list[list[Option]]) -> list[int | None]:
        """Per group, the first option whose every primitive passes the checks.

        Round ``r`` state-checks the ``r``-th option of every group still open, in one batch;
        the swept collision checks run only for options whose states pass.
        """
        out: list[int | None] = [None] * len(groups)
        open_ = list(range(len(groups)))
        r = 0
        while open_:
            open_ = [g for g in open_ if r < len(groups[g])]
            flat = [item for g in open_ for item in groups[g][r]]
            ok = self.mc.states_ok(flat)
            pos = 0
            still = []
            for g in open_:
                n = len(groups[g][r])
                idx = range(pos, pos + n)
                pos += n
                if all(ok[i] for i in idx) and all(self.mc.sweep_free(flat[i][0]) for i in idx):
                    out[g] = r
                else:
                    still.append(g)
            open_ = still
            r += 1
        return out

    def break_options(self, X: Pose, Sm: ContactState, Sl: ContactState) -> list[Option]:
        """Small pure motions from ``X`` (in ``Sm``) that may land in ``Sl`` (Fig. 8, step 2):
        rotations about and slides along the contacts ``Sl`` keeps, or for the free state lifts
        along the contact normals (and their sum)."""
        V = self.sc.object.polygon.at(X)
        prims: list[Primitive] = []
        if Sl:
            c = state_centre(self.sc, Sl, X)
            d = state_slide(self.sc, Sl, float(X[2]))
            for travel in BREAK_TRAVELS:
                step = travel * self.tol
                if c is not None:
                    reach = float(np.max(np.hypot(*(V - c).T)))
                    for sgn in (1.0, -1.0):
                        prims.append(
                            Primitive("rotation", X, rotate_pose_about(X, c, sgn * step / reach), c)
                        )
                if d is not None:
                    for sgn in (1.0, -1.0):
                        Y = np.array([X[0] + sgn * step * d[0], X[1] + sgn * step * d[1], X[2]])
                        prims.append(Primitive("translation", X, Y))
            prims += self.slides_to_vertex(X, Sm, Sl)
        else:
            dirs = [self.away(pc, X) for pc in state_key(Sm)]
            if len(dirs) > 1:
                s = np.sum(dirs, axis=0)
                if float(np.hypot(*s)) > 1e-6:
                    dirs = [s / float(np.hypot(*s)), *dirs]
            for travel in BREAK_TRAVELS:
                step = travel * self.tol
                for u in dirs:
                    Y = np.array([X[0] + step * u[0], X[1] + step * u[1], X[2]])
                    prims.append(Primitive("translation", X, Y))
        return [[(p, Sm, Sl)] for p in prims]

    def slides_to_vertex(self, X: Pose, Sm: ContactState, Sl: ContactState) -> list[Primitive]:
        """Slides that keep ``Sm`` until a contact of ``Sm`` shrinks to ``Sl``'s vertex-vertex
        contact: an object vertex sliding to the end of an obstacle edge, an object edge
        sliding over an obstacle vertex to its end, or two edges sliding apart until only their
        end vertices touch."""
        d = state_slide(self.sc, Sm, float(X[2]))
        if d is None:
            return []
        poly = self.sc.object.polygon
        V = poly.at(X)
        out = []
        for z in state_key(Sl):
            if z in Sm or z.kind != "vertex-vertex":
                continue
            holder = [w for w in Sm if pc_contains(w, z, poly, self.sc.obstacle_polygons)]
            if len(holder) != 1:
                continue
            r = pc_obstacle(self.sc, z).vertices[z.fixed.index] - V[z.object.index]
            if float(np.hypot(*r)) > 1e-12 and abs(float(d[0] * r[1] - d[1] * r[0])) <= 1e-9:
                out.append(Primitive("translation", X, np.array([X[0] + r[0], X[1] + r[1], X[2]])))
        return out

    def away(self, pc: PrincipalContact, X: Pose) -> np.ndarray:
        """The direction that moves the object straight off ``pc``."""
        obs = pc_obstacle(self.sc, pc)
        if pc.kind in ("vertex-edge", "edge-edge"):
            return obs.normals[pc.fixed.index].copy()
        if pc.kind == "edge-vertex":
            return -rotate_vectors(float(X[2]), self.sc.object.polygon.normals[pc.object.index])
        e1, e2 = obs.vertex_edges(pc.fixed.index)
        s = obs.normals[e1] + obs.normals[e2]
        return s / float(np.hypot(*s))

    def make_options(self, X: Pose, Sl: ContactState, Sm: ContactState) -> list[Option]:
        """Pure motions from ``X`` (in ``Sl``) that keep ``Sl``'s contacts and stop where
        ``Sm``'s new contact is made (the step from the closed-form root of its gap), cheapest
        first."""
        targets = [pc for pc in state_key(Sm) if pc not in Sl]
        if len(targets) != 1 or targets[0].kind == "vertex-vertex":
            return []
        (z,) = targets
        prims: list[Primitive] = []
        if Sl:
            c = state_centre(self.sc, Sl, X)
            d = state_slide(self.sc, Sl, float(X[2]))
            for sgn in (1.0, -1.0):
                if c is not None:
                    s = self.rotation_root(z, X, c, sgn)
                    if s is not None:
                        prims.append(Primitive("rotation", X, rotate_pose_about(X, c, sgn * s), c))
                if d is not None:
                    s = self.translation_root(z, X, sgn * d)
                    if s is not None:
                        Y = np.array([X[0] + sgn * s * d[0], X[1] + sgn * s * d[1], X[2]])
                        prims.append(Primitive("translation", X, Y))
        else:
            u = -self.away(z, X)
            s = self.translation_root(z, X, u)
            if s is not None:
                prims.append(
                    Primitive("translation", X, np.array([X[0] + s * u[0], X[1] + s * u[1], X[2]]))
                )
        prims.sort(key=lambda p: motion_cost(p, self.radius))
        return [[(p, Sl, Sm)] for p in prims]

    def rotation_root(
        self, z: PrincipalContact, X: Pose, c: np.ndarray, sgn: float
    ) -> float | None:
        """Smallest ``s`` in ``(0, pi]`` at which rotating by ``sgn s`` about ``c`` closes ``z``.

        Along a rotation every vertex-edge or edge-vertex gap is ``A cos s + B sin s + C``
        (fitted exactly from three angles); an edge-edge PC closes at its orientation.
        """
        if z.kind == "edge-edge":
            s = float(wrap_angle(sgn * (edge_edge_orientation(self.sc, z) - X[2])))
            s = s if s > 0 else s + 2 * math.pi
            return s if s <= math.pi else None
        P = np.array([rotate_pose_about(X, c, sgn * a) for a in (0.0, math.pi / 2, math.pi)])
        g0, g1, g2 = pc_gaps(self.sc, z, P)
        if g0 <= 1e-12:
            return None
        C = 0.5 * (g0 + g2)
        A = 0.5 * (g0 - g2)
        B = g1 - C
        R = math.hypot(A, B)
        if R < 1e-15 or abs(C) > R:
            return None
        phi, base = math.atan2(B, A), math.acos(-C / R)
        roots = [(phi + base) % (2 * math.pi), (phi - base) % (2 * math.pi)]
        roots = [r for r in roots if 1e-12 < r <= math.pi]
        return min(roots) if roots else None

    def translation_root(self, z: PrincipalContact, X: Pose, u: np.ndarray) -> float | None:
        """Smallest ``s > 0`` at which translating by ``s u`` closes ``z`` (gaps are linear)."""
        if (
            z.kind == "edge-edge"
            and abs(float(wrap_angle(X[2] - edge_edge_orientation(self.sc, z)))) > 1e-9
        ):
            return None
        P = np.array([X, [X[0] + u[0], X[1] + u[1], X[2]]])
        g0, g1 = pc_gaps(self.sc, z, P)
        slope = g1 - g0
        if g0 <= 1e-12 or slope >= -1e-12:
            return None
        s = -g0 / slope
        return s if s <= 2.0 * self.scene_size else None

    def witness(
        self,
        Sa: ContactState,
        Sb: ContactState,
        poses_a: Sequence[Pose],
        poses_b: Sequence[Pose],
    ) -> Connection | None:
        """The cheapest checked transition from a pose of ``Sa`` to a pose of ``Sb``.

        ``Sa`` and ``Sb`` are neighbours (one contains the other). Breaking starts from the
        poses of the more-constrained state, making from those of the less-constrained one;
        the connection returned goes from ``Sa`` to ``Sb`` (``None`` if no option passes).
        """
        poly, polys = self.sc.object.polygon, self.sc.obstacle_polygons
        a_more = state_contains(Sa, Sb, poly, polys)
        Sm, Sl = (Sa, Sb) if a_more else (Sb, Sa)
        poses_m, poses_l = (poses_a, poses_b) if a_more else (poses_b, poses_a)
        breaks = [self.break_options(np.asarray(X, float), Sm, Sl) for X in poses_m]
        makes = [self.make_options(np.asarray(X, float), Sl, Sm) for X in poses_l]
        groups = breaks + makes
        best: Connection | None = None
        for k, (opts, c) in enumerate(zip(groups, self.select(groups), strict=True)):
            if c is None:
                continue
            conn = self.connection(opts[c], "break" if k < len(breaks) else "make")
            if best is None or conn.cost < best.cost:
                best = conn
        if best is None:
            return None
        # break and make connections go from the more- (less-) constrained state's pose
        starts_in_a = (best.kind == "break") == a_more
        return best if starts_in_a else best.reversed()
