"""The object-contact planner: build the object-contact graph (OCG) and search it (paper IV-A).

Nodes of the OCG are geometrically valid contact states of the object, each with a *witness*
pose that realises exactly its principal contacts (PCs) without penetration. Two states are
joined when one contains the other (Xiao and Ji's relation,
:func:`hierplan.contacts.state_contains`, Fig. 7): a state is joined to each valid
less-constrained neighbour it contains.

The graph is grown as in the paper: from each *seed* (a most-constrained valid state) every state
it contains is generated (:func:`hierplan.contacts.less_constrained_neighbours`), tested for
validity, discarded if invalid and expanded in turn if valid. All seeds share one memo of
validity (no state is tested twice), so their subgraphs merge into one graph. The start and goal
states (detected at the start and goal poses, which are their witnesses) are added and expanded
too. If start and goal are not connected, more seeds are looked for: after the user's seeds, the
automatic ones (:func:`automatic_seeds`). The path is searched on the piece graph (states split
by the free intervals of their obstacle edges) and :meth:`ObjectContactResult.paths` yields
further simple paths, best first, for the backtracking planner.

The files, from the bottom up (each imports only files above it in this list):

* ``intervals``: the free intervals of the obstacle edges (:class:`FreeIntervals`);
* ``candidates``: the locus of a PC, candidate poses of one or two PCs, the separating-axis
  penetration screen;
* ``pieces``: pieces of states (:class:`Piece`), the piece each pose lies in, piece containment;
* ``validity``: geometric validity of states and its memo (:class:`StateValidity`);
* ``ranking``: state penalties, lazy best-first (Yen) paths, transition witnesses of edges;
* ``result``: :class:`OCGStatus`, :class:`SeedSearch`, :class:`ObjectContactResult`;
* ``seeds``: the automatic seed search (:func:`automatic_seeds`);
* ``graph``: growing the graphs from seeds, and :func:`plan_object_contacts`.
"""

from hierplan.planners.object_contact.candidates import pair_candidate_poses, penetration_depths
from hierplan.planners.object_contact.graph import SEARCHES, plan_object_contacts
from hierplan.planners.object_contact.intervals import FreeIntervals, free_intervals
from hierplan.planners.object_contact.pieces import Piece, piece_contains, pieces_at
from hierplan.planners.object_contact.ranking import best_first_paths
from hierplan.planners.object_contact.result import (
    STAGE,
    ObjectContactResult,
    OCGStatus,
    SeedSearch,
)
from hierplan.planners.object_contact.seeds import automatic_seeds
from hierplan.planners.object_contact.validity import StateValidity

__all__ = [
    "SEARCHES",
    "STAGE",
    "FreeIntervals",
    "OCGStatus",
    "ObjectContactResult",
    "Piece",
    "SeedSearch",
    "StateValidity",
    "automatic_seeds",
    "best_first_paths",
    "free_intervals",
    "pair_candidate_poses",
    "penetration_depths",
    "piece_contains",
    "pieces_at",
    "plan_object_contacts",
]
