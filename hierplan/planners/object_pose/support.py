"""Support costs of the object-pose graph: poses the environment alone cannot hold cost more.

An edge into a node of a contact state at which the environment alone cannot hold the object
against gravity (the stabilisation QP, eqs. 1-2, without fingers) costs more when other nodes
of its layer are held by the environment: the robot must hold the object at such a pose, and
a regrasp there (a transit) needs fingers that hold it alone, so paths that stop where the
object rests are preferred.
"""

from __future__ import annotations

import networkx as nx
import numpy as np

from hierplan.programs.force_feasibility import ForceFeasibilitySolver, environment_force_contacts
from hierplan.scenario import Scenario

UNSTABLE_POSE_COST_M = 0.1
"""Extra cost (m) of entering a pose of a contact state that the environment alone cannot hold
(the object would fall or slide without fingers): about the length of a short slide."""


def support_costs(
    scenario: Scenario,
    G: nx.DiGraph,
    cost: float = UNSTABLE_POSE_COST_M,
    solver: ForceFeasibilitySolver | None = None,
) -> int:
    """Marks the OPG's nodes by whether the environment alone holds the object there and adds
    ``cost`` to the ``weight`` of every edge into a node where it does not, in layers where it
    does at some node (where the state lets the object rest, resting poses are preferred; a
    state the object never rests in, such as balancing on a corner, is not penalised).

    A node of a contact state ``S`` at pose ``X`` is *supported* when the stabilisation QP
    (eqs. 1-2) with the environment contacts of ``S`` at ``X`` (all sticking) and no fingers is
    feasible: ``sum_i f_i + m g = 0``, ``sum_i p_i x f_i + p_m x m g = 0``, ``f_i`` in the friction
    cone of contact ``i``. Free-state nodes are not marked (every one of them needs a grasp).
    Each node gets the attributes ``supported`` (``True``, ``False``, or ``None`` in the free
    state) and ``support_cost`` (``cost`` when penalised, else 0; edges checked later add it
    too); every edge's weight is set to its connection's cost (an unchecked edge's lower bound)
    plus the support cost of the node it enters, so a second call changes nothing.

    Returns the number of unsupported nodes.
    """
    if solver is None:
        solver = ForceFeasibilitySolver()
    m, g = scenario.object.mass, scenario.gravity
    rests: set[int] = set()  # layers with a supported node
    for v, node in G.nodes(data="node"):
        if not node.state:
            G.nodes[v]["supported"] = None
            continue
        X = np.asarray(node.pose, dtype=float)
        contacts = environment_force_contacts(scenario, X, node.state)
        ok = solver.stabilize(contacts, m, g, X[:2], None).feasible
        G.nodes[v]["supported"] = ok
        if ok:
            rests.add(node.layer)
    unsupported = 0
    for v, node in G.nodes(data="node"):
        extra = 0.0
        if G.nodes[v]["supported"] is False:
            unsupported += 1
            if node.layer in rests:
                extra = cost
        G.nodes[v]["support_cost"] = extra
        for _, _, d in G.in_edges(v, data=True):
            base = d["connection"].cost if "connection" in d else d["lazy"][3]
            d["weight"] = base + extra
    return unsupported
