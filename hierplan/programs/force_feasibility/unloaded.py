"""Fingers that a minimum-norm answer would leave unloaded, told from its duals.

The force programs minimise ``f^T f`` (paper IV-C), so their answer is unique, and adding a
finger to a program keeps the same answer exactly when the added finger carries no force in
the larger program. Clarabel's answer of the smaller program certifies that without solving
the larger one. In Clarabel's form (``min 1/2 x^T P x + q^T x`` s.t. ``A x + s = b``,
``s`` in ``K``), the answer ``x`` and its duals ``z`` satisfy ``P x + q + A^T z = 0`` with
``z`` in the dual cone. The larger program's point ``(x, 0)`` (no force at the new finger)
is feasible, and it is optimal if the new finger's two columns can be balanced by duals of its
own rows:

* its equilibrium column for the force ``(f_n, f_t)`` is ``a_n, a_t``, the wrenches about the
  centre of mass of a unit normal and a unit tangential force at the finger;
* its own rows are ``-f_n <= 0`` and ``+-f_t - mu f_n <= 0`` (dual values ``>= 0``). Its force
  bound ``|f| <= max_force`` is slack at zero force, so that row's dual must be 0.

Stationarity in the new variables then asks for ``g = (a_n . z_eq, a_t . z_eq)`` to lie in
the cone spanned by ``(1, 0)`` and ``(mu, +-1)``, that is ``g_n >= mu |g_t|``. Here ``z_eq``
is the dual of the three equilibrium rows; no other row involves the new finger. The test asks
for that with a margin (:data:`UNLOADED_TOL`), so that within Clarabel's tolerances the larger
program's answer is the smaller one's with the finger at zero force.
"""

from __future__ import annotations

import math

import numpy as np

from hierplan.programs.force_feasibility.contacts import ForceContact

UNLOADED_TOL = 1e-6
"""Relative margin of :func:`adds_no_force`: ``g_n - mu |g_t|`` must exceed this times
``max(1, |z_eq|)`` times the finger's lever (``max(1, |p - c|)``)."""


def adds_no_force(eq_dual: np.ndarray, finger: ForceContact, p_WCm: np.ndarray) -> bool:
    """Whether adding the sticking finger ``finger`` to a force program leaves its
    minimum-norm answer optimal, the finger at zero force (module docstring).

    ``eq_dual`` holds Clarabel's duals of the program's three equilibrium rows (force x,
    force y, torque about ``p_WCm``) at its answer (:attr:`ForceSolution.eq_dual`).

    >>> from hierplan.programs.force_feasibility import finger_contact
    >>> c = np.zeros(2)
    >>> below = finger_contact("c0", np.array([0.0, -0.1]), np.array([0.0, 1.0]), 0.5)
    >>> above = finger_contact("c1", np.array([0.0, 0.1]), np.array([0.0, -1.0]), 0.5)
    >>> z = np.array([0.0, -3.0, 0.0])  # as under a weight: more upward force would lower f^T f
    >>> adds_no_force(z, below, c), adds_no_force(z, above, c)
    (False, True)
    """
    if finger.kind != "finger" or finger.mode != "sticking":
        return False
    zx, zy, zt = (float(v) for v in eq_dual)
    nx, ny = float(finger.n_W[0]), float(finger.n_W[1])
    rx, ry = float(finger.p_W[0] - p_WCm[0]), float(finger.p_W[1] - p_WCm[1])
    # wrenches about the centre of mass of a unit normal force n and a unit tangential t
    g_n = zx * nx + zy * ny + zt * (rx * ny - ry * nx)
    g_t = -zx * ny + zy * nx + zt * (rx * nx + ry * ny)
    scale = max(1.0, math.sqrt(zx * zx + zy * zy + zt * zt)) * max(1.0, math.hypot(rx, ry))
    return g_n - finger.mu * abs(g_t) > UNLOADED_TOL * scale
