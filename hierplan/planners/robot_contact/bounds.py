"""Support-function bounds that refute finger sets without a solve (paper IV-C, eqs. 1-3).

A finger set is infeasible without a solve when a linear bound refutes it: for a direction
``lam`` with ``lam . w <= 0`` for every wrench the environment can apply, equilibrium (eq. 1, or
eq. 3 for a motion) needs the fingers' support values (their largest ``lam . w`` within cone
(eq. 2) and bound, in closed form) to sum to at least ``-lam . w_g`` (:class:`Bound`).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from hierplan.planners.robot_contact.discretization import FingerSet
from hierplan.programs.force_feasibility import ForceContact

CERTIFICATE_MARGIN = 1e-6
"""A finger set is refuted without a solve only when its bound misses by more than this (N)."""


def _base_directions(count: int = 512) -> np.ndarray:
    """The 26 directions of ``{-1, 0, 1}^3`` and ``count`` more spread over the unit sphere
    (a Fibonacci lattice), all unit length."""
    grid = np.array([d for d in itertools.product((-1.0, 0.0, 1.0), repeat=3) if any(d)])
    k = np.arange(count) + 0.5
    z = 1.0 - 2.0 * k / count
    phi = math.pi * (1.0 + math.sqrt(5.0)) * k
    rho = np.sqrt(1.0 - z * z)
    fib = np.column_stack([rho * np.cos(phi), rho * np.sin(phi), z])
    out = np.vstack([grid, fib])
    return out / np.linalg.norm(out, axis=1)[:, None]


_BASE_DIRECTIONS = _base_directions()
_BASE_UNIT = _BASE_DIRECTIONS / np.linalg.norm(_BASE_DIRECTIONS, axis=1)[:, None]
"""The base directions as :func:`polar_directions` normalises them (they are unit already; this
is that division, done once)."""


def wrench_generators(contacts: Sequence[ForceContact], p_WCm: np.ndarray, R: float) -> np.ndarray:
    """``(m, 3)`` rays generating the wrenches ``(f_x, f_y, tau / R)`` the contacts can apply.

    A sticking contact contributes the two edges of its friction cone, a sliding one its single
    admissible direction ``n - s mu t`` (``s`` the slip sign).
    """
    rows = []
    for c in contacts:
        n, t = c.n_W, c.t_W
        if c.mode == "sliding":
            dirs = [n - c.slide_sign * c.mu * t]
        elif c.mu > 0.0:
            dirs = [n + c.mu * t, n - c.mu * t]
        else:
            dirs = [n]
        r = c.p_W - p_WCm
        rows += [(f[0], f[1], (r[0] * f[1] - r[1] * f[0]) / R) for f in dirs]
    return np.array(rows, dtype=float).reshape(-1, 3)


def polar_directions(G: np.ndarray) -> np.ndarray:
    """Unit directions ``lam`` with ``lam . g <= 0`` for every row ``g`` of ``G`` (some of them).

    Candidates: fixed directions (:func:`_base_directions`), ``-g_i`` and ``+-(g_i x g_j)`` (the
    facets of a polyhedral cone in 3-D lie in planes through pairs of its rays), kept when they
    pass.
    Any such ``lam`` bounds the environment's contribution: ``lam . w_env <= 0``.
    """
    cands = []
    if len(G):
        cands.append(-G)
        i, j = _pairs(len(G))
        a, b = G[i], G[j]
        # np.cross, written out (the same products and differences, far cheaper for 3-D rows).
        X = np.empty((len(i), 3))
        X[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
        X[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
        X[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
        cands += [X, -X]
    if cands:
        L = np.vstack(cands)
        norms = np.linalg.norm(L, axis=1)
        L = np.vstack([_BASE_UNIT, L[norms > 1e-12] / norms[norms > 1e-12, None]])
    else:
        L = _BASE_UNIT
    if len(G):
        scale = float(np.max(np.linalg.norm(G, axis=1)))
        L = L[np.all(L @ G.T <= 1e-12 * scale, axis=1)]
    # The distinct rounded rows (np.unique's, in the order first met: the bounds use them as
    # a set).
    Lr = np.round(L, 12)
    rows = list(dict.fromkeys(map(tuple, Lr.tolist())))
    return np.array(rows, dtype=float).reshape(-1, 3)


_PAIRS: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def _pairs(m: int) -> tuple[np.ndarray, np.ndarray]:
    """``np.triu_indices(m, 1)``, remembered."""
    p = _PAIRS.get(m)
    if p is None:
        p = _PAIRS[m] = np.triu_indices(m, 1)
    return p


def finger_support(
    lam: np.ndarray,
    p_W: np.ndarray,
    n_in_W: np.ndarray,
    mu: float,
    max_force: float,
    p_WCm: np.ndarray,
    R: float,
) -> np.ndarray:
    """``h[k, i] = max lam_k . w`` over the wrenches ``w = (f, (r x f) / R)`` of a finger at
    ``p_W[i]``: ``f`` in its friction cone with ``|f| <= max_force``.

    With ``c = (lam_x - lam_tau r_y / R, lam_y + lam_tau r_x / R)``, ``lam . w = c . f``; over the
    circular sector the maximum is ``max_force |c|`` when ``c`` points into the cone, else the
    larger of ``c`` along the two cone edges (or 0).
    """
    r = p_W - p_WCm
    cx = lam[:, 0, None] - lam[:, 2, None] * r[None, :, 1] / R
    cy = lam[:, 1, None] + lam[:, 2, None] * r[None, :, 0] / R
    nx, ny = n_in_W[None, :, 0], n_in_W[None, :, 1]
    cn = cx * nx + cy * ny
    ct = cx * -ny + cy * nx
    inside = (cn >= 0.0) & (np.abs(ct) <= mu * cn)
    edge = np.maximum(np.maximum(cn + mu * ct, cn - mu * ct) / math.hypot(1.0, mu), 0.0)
    return max_force * np.where(inside, np.hypot(cx, cy), edge)


@dataclass(frozen=True, eq=False)
class Bound:
    """Necessary conditions ``sum_{i in T} h[k, i] >= rhs[k]`` for finger set ``T`` to be feasible.

    Equilibrium ``sum w_fingers + w_env + w_g = k d`` (``k = 0`` for stabilisation) with
    ``lam . w_env <= 0`` gives ``lam . sum w_fingers >= k lam . d - lam . w_g``; for a motion
    ``lam . d >= 0`` is required and ``k >= k_min``. A set that misses one bound by more than
    :data:`CERTIFICATE_MARGIN` is infeasible, so it is refuted without a solve.
    """

    h: np.ndarray
    rhs: np.ndarray
    _pair: list = field(default_factory=list, init=False, repr=False)  # [asks, table]

    def refutes(self, fs: FingerSet) -> bool:
        if not len(self.rhs):
            return False
        if not fs:
            return bool((self.rhs > 0.0).any())
        if len(fs) == 1:
            return bool((self.h[:, fs[0]] < self.rhs).any())
        if len(fs) == 2:
            return self._pair_refuted(fs[0], fs[1])
        total = self.h[:, list(fs)].sum(axis=1)
        return bool((total < self.rhs).any())

    def _pair_refuted(self, a: int, b: int) -> bool:
        """``any(h[:, a] + h[:, b] < rhs)``; after a few questions, every pair's answer at
        once (the same sums), then looked up."""
        p = self._pair
        if not p:
            m, n = self.h.shape
            p += [n if m * n * n <= _PAIR_TABLE_MAX else -1, None]
        if p[1] is None:
            p[0] -= 1
            if p[0] != 0:
                return bool((self.h[:, a] + self.h[:, b] < self.rhs).any())
            h, r = self.h, self.rhs[:, None, None]
            p[1] = ((h[:, :, None] + h[:, None, :]) < r).any(axis=0).tolist()
        return p[1][a][b]


_PAIR_TABLE_MAX = 4_000_000
"""Largest ``directions x points^2`` for which a bound tabulates every pair; it does so after
as many pair questions as it has points."""
