"""hierplan: hierarchical planning for multi-contact non-prehensile manipulation.

The planner of "Hierarchical planning for multi-contact non-prehensile manipulation": an
object-contact graph, an object-pose graph and a robot-contact graph searched in turn, with
backtracking, on Drake programs (IPOPT for geometry, Clarabel for forces) and pymunk collision.
"""

__version__ = "0.1.0"
