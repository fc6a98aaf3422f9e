"""Geometric validity of object-contact states (paper IV-A).

A contact state ``S`` is geometrically valid iff some collision-free pose of the object realises
exactly its principal contacts within the contact tolerance. Single-PC states are shown valid by
sampling poses that satisfy the PC (:func:`sample_pc_pose`); multi-PC states by the nonlinear
program of :func:`build_geometric_validity_program`, solved with IPOPT from a few starting points
``p0`` (the average of one satisfying pose per PC, as in the paper). Whatever a solver returns is
checked again with the collision core and contact detection (:func:`realizes`) before it counts.

The package's files, bottom up:

* :mod:`.realization`: :func:`realizes`, the independent check that a pose realises exactly a
  state, and the margin ``m`` (:data:`MARGIN_FACTOR`) kept by everything that searches for one.
* :mod:`.sampling`: poses that satisfy one PC (:func:`sample_pc_pose`), realise exactly one PC
  (:func:`sample_single_pc_state`) or touch nothing (:func:`sample_free_pose`).
* :mod:`.program`: :func:`build_geometric_validity_program`, the NLP with one separating line
  per obstacle, returned unsolved as the inspectable :class:`GeometricValidityProgram`; the
  orientations edge-edge PCs impose (:func:`edge_edge_orientation`, :func:`fixed_orientation`).
* :mod:`.ipopt`: :func:`solve_geometric_validity`, one IPOPT solve with the options and the
  iteration cap :data:`IPOPT_MAX_ITER`.
* :mod:`.checker`: :class:`ValidityChecker`, which tests states (:class:`ValidityResult`) and
  samples poses in them, and :func:`circular_mean_pose`, the paper's ``p0``.
"""

from hierplan.programs.geometric_validity.checker import (
    ValidityChecker,
    ValidityResult,
    circular_mean_pose,
)
from hierplan.programs.geometric_validity.ipopt import IPOPT_MAX_ITER, solve_geometric_validity
from hierplan.programs.geometric_validity.program import (
    GeometricValidityProgram,
    build_geometric_validity_program,
    edge_edge_orientation,
    fixed_orientation,
)
from hierplan.programs.geometric_validity.realization import MARGIN_FACTOR, realizes
from hierplan.programs.geometric_validity.sampling import (
    sample_free_pose,
    sample_pc_pose,
    sample_single_pc_state,
)

__all__ = [
    "IPOPT_MAX_ITER",
    "MARGIN_FACTOR",
    "GeometricValidityProgram",
    "ValidityChecker",
    "ValidityResult",
    "build_geometric_validity_program",
    "circular_mean_pose",
    "edge_edge_orientation",
    "fixed_orientation",
    "realizes",
    "sample_free_pose",
    "sample_pc_pose",
    "sample_single_pc_state",
    "solve_geometric_validity",
]
