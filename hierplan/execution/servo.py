"""The fingers' force limit as a whole vector: :class:`FingerServo`.

A real finger's drive saturates at the force it can exert, whatever the direction. Each finger
of the plant is a point on two prismatic joints (world ``x`` and ``z``) with PD-controlled
actuators; their per-joint effort limits alone would let a finger push with up to
``sqrt(2) max_force`` along a diagonal. The servo sits between the controller and the plant's
desired-state port and, at the plant's rate, reshapes each finger's position target so that the
PD law, evaluated at the sampled state, asks for no more than ``u_max`` in magnitude::

    u_i = kp (q_d_i - q_i) + kd (v_d_i - v_i)                   (the plant's PD law, per finger)
    if |u_i| > u_max:  q_d_i <- q_i + (s u_i - kd (v_d_i - v_i)) / kp,   s = u_max / |u_i|

so the saturated drive points where the controller asked, with magnitude ``u_max``. The PD law
itself stays the plant's, implicit in time (stable at any plant step). A finger pushing against
the object at rest gets exactly ``s u_i``; while it moves, the plant's implicit evaluation may
differ from the sampled one by the change of state over one step, within the per-joint limits.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, Context, LeafSystem


class FingerServo(LeafSystem):
    """Reshapes the fingers' desired state so that each finger's PD force is at most
    ``u_max`` in magnitude (see module doc).

    Ports:
        input ``desired_state``: ``[q_d; v_d]`` of the finger actuators, in actuator order
            (the layout of the PD-controlled instance's desired-state port).
        input ``plant_state``: the plant's full state ``[q; v]``.
        output ``desired_state``: the reshaped ``[q_d; v_d]``, for the plant's port.

    Args:
        q_index: for each actuator, the index of its joint's position in the plant state.
        v_index: for each actuator, the index of its joint's velocity in the plant state.
        fingers: for each finger, its ``(x, z)`` actuator indices.
        kp: proportional gain of the plant's PD law (N/m).
        kd: its derivative gain (N s/m).
        u_max: largest force magnitude of one finger (N).
        num_states: size of the plant state.
    """

    def __init__(
        self,
        q_index: list[int],
        v_index: list[int],
        fingers: list[tuple[int, int]],
        kp: float,
        kd: float,
        u_max: float,
        num_states: int,
    ) -> None:
        super().__init__()
        if not (u_max > 0 and kp > 0):
            raise ValueError(f"u_max and kp must be positive, got {u_max!r}, {kp!r}")
        self.q_index = np.asarray(q_index, dtype=int)
        self.v_index = np.asarray(v_index, dtype=int)
        self.pairs = np.asarray(fingers, dtype=int).reshape(-1, 2)
        self.kp, self.kd, self.u_max = float(kp), float(kd), float(u_max)
        n = len(self.q_index)
        self._n = n
        self._desired = self.DeclareVectorInputPort("desired_state", 2 * n)
        self._state = self.DeclareVectorInputPort("plant_state", num_states)
        self.DeclareVectorOutputPort("desired_state", 2 * n, self._calc)

    def efforts(self, x: np.ndarray, xd: np.ndarray) -> np.ndarray:
        """The PD efforts the plant's law gives for plant state ``x`` and desired ``xd``."""
        n = self._n
        return self.kp * (xd[:n] - x[self.q_index]) + self.kd * (xd[n:] - x[self.v_index])

    def reshape(self, x: np.ndarray, xd: np.ndarray) -> np.ndarray:
        """The desired state whose PD efforts at ``x`` are those of ``xd``, saturated per finger.

        >>> s = FingerServo([0, 1], [2, 3], [(0, 1)], kp=100.0, kd=0.0, u_max=5.0, num_states=4)
        >>> x = np.zeros(4)
        >>> [round(float(v), 6) for v in s.reshape(x, np.array([0.03, 0.04, 0.0, 0.0]))]
        [0.03, 0.04, 0.0, 0.0]
        >>> xd = s.reshape(x, np.array([0.3, 0.4, 0.0, 0.0]))
        >>> [round(float(u), 6) for u in s.efforts(x, xd)]
        [3.0, 4.0]
        """
        n = self._n
        xd = np.array(xd, dtype=float)
        u = self.efforts(x, xd)
        U = u[self.pairs]
        norm = np.hypot(U[:, 0], U[:, 1])
        over = norm > self.u_max
        if not np.any(over):
            return xd
        scale = np.where(over, self.u_max / np.maximum(norm, 1e-300), 1.0)
        u_sat = u.copy()
        u_sat[self.pairs] = U * scale[:, None]
        damp = self.kd * (xd[n:] - x[self.v_index])
        xd[:n] = x[self.q_index] + (u_sat - damp) / self.kp
        return xd

    def _calc(self, context: Context, out: BasicVector) -> None:
        out.SetFromVector(self.reshape(self._state.Eval(context), self._desired.Eval(context)))
