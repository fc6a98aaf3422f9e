"""Force closure of finger contacts: the grasp test of prehensile transfers (paper II, IV-C).

The paper's prehensile extension allows, in the free contact state, every transfer of a stable
set of robot contacts, "possibly subject to additional constraints such as force closure". A
prehensile transfer here needs a grasp that holds the object against gravity by itself: the
fingers-only stabilisation QP (eqs. 1-2) is feasible and the finger contacts are in force
closure (:func:`is_force_closure`).
"""

from __future__ import annotations

import numpy as np

FORCE_CLOSURE_TOL = 1e-9
"""The origin must lie at least this far (relative) inside the hull of the primitive wrenches."""


def primitive_wrenches(
    p_O: np.ndarray, n_in_O: np.ndarray, mu: float, length_scale: float
) -> np.ndarray:
    """``(3, 2k)`` edges of the friction cones of point contacts, as object-frame wrenches.

    Each contact contributes ``n +- mu t`` (``t`` the tangent) and its torque about the origin
    divided by ``length_scale`` (a scale that leaves force closure unchanged).
    """
    p = np.asarray(p_O, dtype=float).reshape(-1, 2)
    n = np.asarray(n_in_O, dtype=float).reshape(-1, 2)
    t = np.column_stack([-n[:, 1], n[:, 0]])
    cols = []
    for sign in (1.0, -1.0):
        f = n + sign * mu * t
        tau = (p[:, 0] * f[:, 1] - p[:, 1] * f[:, 0]) / length_scale
        cols.append(np.column_stack([f, tau]))
    return np.vstack(cols).T


def is_force_closure(
    p_O: np.ndarray, n_in_O: np.ndarray, mu: float, length_scale: float = 1.0
) -> bool:
    """Whether frictional point contacts at ``p_O`` with inward normals ``n_in_O`` force-close.

    Force closure holds iff the cone wrenches positively span the planar wrench space, i.e. the
    origin lies strictly inside their convex hull (tested with Qhull: every facet's offset is
    below ``-FORCE_CLOSURE_TOL``). A degenerate (flat) hull has no interior: not force closure.
    The first call of a process imports ``scipy.spatial`` (about 0.3 s where nothing has loaded
    scipy yet), inside the stage that asks: a plan that never tests a grasp does not pay it.

    >>> # Two fingers squeezing a unit square from left and right at mid-height, mu = 0.5:
    >>> is_force_closure([[-0.5, 0.0], [0.5, 0.0]], [[1.0, 0.0], [-1.0, 0.0]], 0.5)
    True
    >>> is_force_closure([[-0.5, 0.0], [0.5, 0.0]], [[1.0, 0.0], [-1.0, 0.0]], 0.0)
    False
    >>> is_force_closure([[-0.5, 0.0], [0.5, 0.4]], [[1.0, 0.0], [-1.0, 0.0]], 0.1)
    False
    """
    from scipy.spatial import ConvexHull, QhullError

    W = primitive_wrenches(p_O, n_in_O, mu, length_scale).T
    if len(W) < 4 or np.linalg.matrix_rank(W, tol=1e-9) < 3:
        return False
    try:
        hull = ConvexHull(W)
    except QhullError:
        return False
    scale = float(np.max(np.abs(W)))
    return bool(np.all(hull.equations[:, -1] < -FORCE_CLOSURE_TOL * scale))
