"""An independent numpy checker of a force set against paper eqs. (1)-(3) (it uses no Drake).

:func:`check_forces` recomputes the balance, the cones and the bounds from the contacts and the
world forces alone, without the program builders, to check their answers.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hierplan.programs.force_feasibility.contacts import ForceContact
from hierplan.programs.force_feasibility.solution import CONE_TOL, EQUILIBRIUM_TOL


def check_forces(
    contacts: Sequence[ForceContact],
    forces_W: np.ndarray,
    mass: float,
    gravity: float,
    p_WCm: np.ndarray,
    max_force: float | None,
    direction: np.ndarray | None = None,
    k: float | None = None,
    k_min: float = 0.0,
    eq_tol: float = EQUILIBRIUM_TOL,
    cone_tol: float = CONE_TOL,
) -> list[str]:
    """Every way world forces ``forces_W`` (n, 2) on ``contacts`` violate eqs. (1)-(3).

    Plain numpy, independent of the program builders. Checks the force and torque balance
    (eq. 1, or eq. 3 with ``k`` and ``direction``: then ``k > k_min`` too), ``f . n >= 0``, the
    friction cone ``|f . t| <= mu f . n`` of sticking contacts, ``f . s = -mu f . n`` of sliding
    contacts (``s`` the unit tangent along the slip) and ``|f| <= max_force`` (Euclidean) for
    fingers. Returns readable messages; empty when every check passes.
    """
    out: list[str] = []
    F = np.asarray(forces_W, dtype=float).reshape(-1, 2) if len(contacts) else np.zeros((0, 2))
    if F.shape != (len(contacts), 2):
        return [f"expected {len(contacts)} forces, got array of shape {np.shape(forces_W)}"]
    if not np.all(np.isfinite(F)):
        return ["forces are not all finite"]
    c = np.asarray(p_WCm, dtype=float)
    net = np.array([0.0, -mass * gravity])
    torque = 0.0
    for cp, f in zip(contacts, F, strict=True):
        net = net + f
        r = cp.p_W - c
        torque += float(r[0] * f[1] - r[1] * f[0])
    want = np.zeros(3)
    if direction is not None:
        if k is None:
            return ["a motion check needs k"]
        want = k * np.asarray(direction, dtype=float)
        if not k > k_min - cone_tol or not k > 0.0:
            out.append(f"k = {k:.6g} is not positive (k_min {k_min:g})")
    res = np.array([net[0], net[1], torque]) - want
    for label, v in zip(("force x", "force y", "torque"), res, strict=True):
        if abs(v) > eq_tol:
            out.append(f"equilibrium {label} residual {v:.3g} > {eq_tol:g}")
    for cp, f in zip(contacts, F, strict=True):
        fn = float(f @ cp.n_W)
        ft = float(f @ cp.t_W)
        if fn < -cone_tol:
            out.append(f"{cp.name}: normal force {fn:.6g} < 0 (pulls)")
        if cp.mode == "sticking" and abs(ft) > cp.mu * fn + cone_tol:
            out.append(f"{cp.name}: |f_t| = {abs(ft):.6g} > mu f_n = {cp.mu * fn:.6g}")
        if cp.mode == "sliding":
            s = cp.slide_dir_W / np.hypot(*cp.slide_dir_W)
            along = float(f @ s)
            if abs(along + cp.mu * fn) > cone_tol:
                out.append(
                    f"{cp.name}: sliding friction along the slip {along:.6g} != -mu f_n = "
                    f"{-cp.mu * fn:.6g}"
                )
        if cp.kind == "finger" and max_force is not None:
            mag = float(np.hypot(*f))
            if mag > max_force + cone_tol:
                out.append(f"{cp.name}: |f| = {mag:.6g} > max_force {max_force:g}")
    return out
