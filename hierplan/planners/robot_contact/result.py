"""The robot-contact stage's result: status, steps with their forces, counts (paper IV-C).

The plan ``pi_oprc`` is a sequence of steps, each a robot contact state with the minimum-norm
forces that hold the object there (eqs. 1-2) or, for a transfer, move it (eq. 3); the steps'
``to_dict`` forms are the ``steps`` entries of a plan file.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import Enum
from typing import TYPE_CHECKING, Literal

import networkx as nx
import numpy as np

from hierplan.contacts import ContactState, state_to_list
from hierplan.motion import Motion
from hierplan.planners.robot_contact.discretization import Fingers, Node, RobotContactPoint

if TYPE_CHECKING:
    from hierplan.planners.robot_contact.graph import RobotContactGraph
    from hierplan.planners.robot_contact.sets import FingerSetGraph
    from hierplan.scenario import Margins

StepKind = Literal["start", "transit", "transfer"]


class RobotContactStatus(Enum):
    """Outcome of the robot-contact stage."""

    FOUND = "found"
    NO_PATH = "no_path"
    TIMEOUT = "timeout"


@dataclass(frozen=True)
class FingerStep:
    """One finger's contact in a step (world frame; forces act on the object).

    Attributes:
        point: index of the robot contact point.
        edge: the object edge.
        s: metres along the edge from its first vertex.
        p_W: world point.
        f_W: world force on the object.
    """

    point: int
    edge: int
    s: float
    p_W: np.ndarray
    f_W: np.ndarray

    def to_dict(self) -> dict:
        return {
            "edge": f"e{self.edge}",
            "s": float(self.s),
            "point": [float(v) for v in self.p_W],
            "force": [float(v) for v in self.f_W],
            "index": int(self.point),
        }


@dataclass(frozen=True)
class EnvironmentStep:
    """One environment point contact's force in a step (world frame, on the object)."""

    obstacle: str
    p_W: np.ndarray
    f_W: np.ndarray
    mode: Literal["sticking", "sliding"]

    def to_dict(self) -> dict:
        return {
            "obstacle": self.obstacle,
            "point": [float(v) for v in self.p_W],
            "force": [float(v) for v in self.f_W],
            "mode": self.mode,
        }


@dataclass(frozen=True)
class RobotContactStep:
    """One step of a robot-contact plan.

    A ``start`` or ``transit`` step holds the object at ``pose`` with its forces. A ``transfer``
    moves it from the previous step's pose to ``pose``; its points and forces are those at the
    start of the motion (the previous pose), where, with gravity, their net wrench about the
    centre of mass is ``k * direction`` (``k`` is ``None`` for a prehensile move, whose finger
    forces hold the object alone).

    Attributes:
        kind: ``start``, ``transit`` or ``transfer``.
        pose_index: index of ``pose`` in the pose path.
        pose: ``[x, y, theta]``.
        state: the contact state at ``pose``.
        fingers: per finger, its contact or ``None``.
        environment: environment forces (none for a prehensile move).
        motion: the motion of a transfer, else ``None``.
        motion_type: ``translation``, ``rotation`` or ``prehensile`` (transfers).
        k: eq. (3)'s scale of a non-prehensile transfer.
        margins: the margins the step's forces keep against the nominal friction and
            ``max_force`` (``friction``, ``force``, ``k`` as a fraction of ``m g``; ``None``
            where nothing counts), the plan file's ``margins``.
    """

    kind: StepKind
    pose_index: int
    pose: np.ndarray
    state: ContactState
    fingers: tuple[FingerStep | None, ...]
    environment: tuple[EnvironmentStep, ...]
    motion: Motion | None = None
    motion_type: str | None = None
    k: float | None = None
    margins: dict[str, float | None] | None = None

    @property
    def finger_points(self) -> Fingers:
        return tuple(None if f is None else f.point for f in self.fingers)

    def to_dict(self, contact_states: Sequence[ContactState] | None = None) -> dict:
        """The plan-file form of the step (issue 6's ``steps`` entries).

        Args:
            contact_states: the plan's list of contact states; ``contact_state`` is this step's
                index in it. Without it, ``contact_state`` is the state itself (a PC list).
        """
        motion = None
        if self.kind == "transfer" and self.motion is not None:
            prehensile = self.motion_type == "prehensile"
            m = (
                Motion("prehensile", self.motion.X_start, self.motion.X_end)
                if prehensile
                else self.motion
            )
            motion = {
                "type": self.motion_type,
                "direction": [float(v) for v in m.direction],
                "pivot": None
                if self.motion_type != "rotation"
                else [float(v) for v in self.motion.pivot_W],
                "k": None if prehensile or self.k is None else float(self.k),
            }
        return {
            "kind": self.kind,
            "pose": [float(v) for v in self.pose],
            "contact_state": (
                list(contact_states).index(self.state)
                if contact_states is not None
                else state_to_list(self.state)
            ),
            "fingers": [None if f is None else f.to_dict() for f in self.fingers],
            "environment": [e.to_dict() for e in self.environment],
            "motion": motion,
            "margins": self.margins,
            "pose_index": int(self.pose_index),
        }


@dataclass(frozen=True)
class RobotContactCounts:
    """Sizes and effort of one robot-contact run.

    Attributes:
        nodes: RCG nodes (accessible, stabilisable RCSs over all poses).
        transit_edges: undirected transit pairs (each is two directed graph edges).
        transfer_edges: directed transfer edges.
        path_nodes: nodes on the path found (0 if none).
        candidates: RCSs considered, ``poses * (N + 1)^n``.
        programs_solved: force programs solved by Clarabel.
        inferred: feasibility answers taken from a feasible subset without a solve.
        refuted: finger sets shown infeasible by a support-function bound without a solve.
        reused: answers taken from an earlier pose or motion with the same :func:`force_key`.
        unloaded: ranking forces of a finger set taken from a subset's without a solve, the
            finger added shown unloaded by the subset's duals (three fingers and more).
        numerical_failures: programs Clarabel could not answer (counted infeasible).
        clarabel_time_s: Clarabel's own solve time summed over those programs.
        solver_time_s: wall time spent in the force solver (building data, solving, decoding).
    """

    nodes: int = 0
    transit_edges: int = 0
    transfer_edges: int = 0
    path_nodes: int = 0
    candidates: int = 0
    programs_solved: int = 0
    inferred: int = 0
    refuted: int = 0
    reused: int = 0
    unloaded: int = 0
    numerical_failures: int = 0
    clarabel_time_s: float = 0.0
    solver_time_s: float = 0.0

    @property
    def edges(self) -> int:
        return self.transit_edges + self.transfer_edges

    def to_dict(self) -> dict:
        return {
            "nodes": self.nodes,
            "transit_edges": self.transit_edges,
            "transfer_edges": self.transfer_edges,
            "path_nodes": self.path_nodes,
            "candidates": self.candidates,
            "programs_solved": self.programs_solved,
            "inferred": self.inferred,
            "refuted": self.refuted,
            "reused": self.reused,
            "unloaded": self.unloaded,
            "numerical_failures": self.numerical_failures,
            "clarabel_time_s": self.clarabel_time_s,
            "solver_time_s": self.solver_time_s,
        }


@dataclass
class RobotContactResult:
    """Outcome of :func:`plan_robot_contacts`; truthy iff a path was found.

    Attributes:
        status: FOUND, NO_PATH or TIMEOUT.
        reason: why no path exists (empty when found).
        rcg: the RCG in its compact form
            (:class:`~hierplan.planners.robot_contact.graph.RobotContactGraph`; with three
            fingers or more the finger-set graph,
            :class:`~hierplan.planners.robot_contact.sets.FingerSetGraph`, grown as far as the
            search went).
        graph: the RCG as a ``networkx.DiGraph`` (nodes ``(pose index, fingers)``; edge
            attribute ``kind`` = ``transit`` or ``transfer``), built from :attr:`rcg` when first
            read. Transits appear in both directions.
        steps: the plan, first step ``start``.
        counts: graph sizes and solver effort.
        time_s: wall time of the stage.
        points: the robot contact points of the discretisation.
        stage: always ``robot_contact``.
        margins: the margins the programs kept (``None``: not recorded).
        levels_tried: how many margin levels the stage planned with (1 when the first held).
    """

    status: RobotContactStatus
    reason: str
    rcg: RobotContactGraph | FingerSetGraph
    steps: list[RobotContactStep]
    counts: RobotContactCounts
    time_s: float
    points: tuple[RobotContactPoint, ...] = ()
    stage: str = "robot_contact"
    margins: Margins | None = None
    levels_tried: int = 1
    _graph: nx.DiGraph | None = field(default=None, init=False, repr=False, compare=False)

    def __bool__(self) -> bool:
        return self.status is RobotContactStatus.FOUND

    @property
    def graph(self) -> nx.DiGraph:
        if self._graph is None:
            self._graph = self.rcg.to_networkx()
        return self._graph

    @property
    def path(self) -> list[Node]:
        return [(s.pose_index, s.finger_points) for s in self.steps]

    def contact_states(self) -> list[ContactState]:
        """The distinct contact states of the steps, in order of first appearance."""
        out: list[ContactState] = []
        for s in self.steps:
            if s.state not in out:
                out.append(s.state)
        return out

    def plan_fragment(self) -> dict:
        """``contact_states`` and ``steps`` in the plan-file form (issue 6)."""
        states = self.contact_states()
        return {
            "contact_states": [state_to_list(s) for s in states],
            "steps": [s.to_dict(states) for s in self.steps],
        }
