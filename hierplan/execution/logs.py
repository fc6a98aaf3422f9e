"""The signals a simulated run records: :func:`add_loggers` and :class:`SegmentLog`.

A run is one or more *segments*: a plan executed by its controller, or (with replanning) the
object settling while the fingers let go. Each segment's diagram carries the same loggers (the
plant state, the fingers' contact forces and their drive forces); :meth:`SegmentLog.read` turns
them into arrays and :meth:`SegmentLog.join` puts the segments of a run end to end.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import Context, DiagramBuilder
from pydrake.systems.primitives import VectorLogSink

from hierplan.execution.outcome import Trajectory
from hierplan.execution.plant import PlanarPlant


def add_loggers(
    builder: DiagramBuilder, h: PlanarPlant, log_period: float
) -> tuple[VectorLogSink, VectorLogSink, VectorLogSink]:
    """Loggers of the plant state (every ``log_period``), the fingers' contact forces and
    their drive forces (every plant step)."""
    state_log = builder.AddSystem(VectorLogSink(h.plant.num_multibody_states(), log_period))
    builder.Connect(h.plant.get_state_output_port(), state_log.get_input_port())
    nf = h.plant.num_velocities(h.finger_instance)
    force_log = builder.AddSystem(VectorLogSink(nf, h.params.time_step))
    builder.Connect(
        h.plant.get_generalized_contact_forces_output_port(h.finger_instance),
        force_log.get_input_port(),
    )
    drive_log = builder.AddSystem(VectorLogSink(nf, h.params.time_step))
    builder.Connect(
        h.plant.get_net_actuation_output_port(h.finger_instance), drive_log.get_input_port()
    )
    return state_log, force_log, drive_log


@dataclass
class SegmentLog(Trajectory):
    """The signals of one part of a run (one plan executed, or the object settling).

    Attributes:
        (those of :class:`~hierplan.execution.outcome.Trajectory`; ``step`` is -1 while
        settling)
        drive: ``(m, n)`` drive force magnitudes of the fingers at ``t_force``.
    """

    drive: np.ndarray

    @classmethod
    def read(
        cls,
        h: PlanarPlant,
        ctx: Context,
        state_log: VectorLogSink,
        force_log: VectorLogSink,
        drive_log: VectorLogSink,
        progress_log: VectorLogSink | None = None,
    ) -> SegmentLog:
        slog, flog, dlog = (g.FindLog(ctx) for g in (state_log, force_log, drive_log))
        t = slog.sample_times().copy()
        x = slog.data().T
        q0 = h.object_joint.position_start()
        X = x[:, q0 : q0 + 3].copy()
        P = np.stack(
            [x[:, [jx.position_start(), jz.position_start()]] for jx, jz in h.finger_joints],
            axis=1,
        )
        n = len(h.finger_joints)
        fdata = flog.data().T  # generalized contact forces on the finger joints
        F = np.zeros((len(fdata), n, 2))
        v_first = h.plant.num_velocities(h.object_instance)
        for i, (jx, jz) in enumerate(h.finger_joints):
            F[:, i, 0] = -fdata[:, jx.velocity_start() - v_first]
            F[:, i, 1] = -fdata[:, jz.velocity_start() - v_first]
        d = dlog.data().T
        drive = np.stack(
            [np.hypot(d[:, ix], d[:, iz]) for ix, iz in h.finger_state_indices()], axis=1
        ).reshape(len(d), n)
        if progress_log is None:
            step = -np.ones(len(t))
        else:
            plog = progress_log.FindLog(ctx)
            step = (
                plog.data()[0].copy()
                if plog.data().shape[1] == len(t)
                else np.interp(t, plog.sample_times(), plog.data()[0])
            )
        return cls(t, X, P, step, F, flog.sample_times().copy(), drive)

    @staticmethod
    def join(parts: list[SegmentLog]) -> SegmentLog:
        cat = np.concatenate
        return SegmentLog(*(cat([getattr(g, k) for g in parts]) for k in _LOG_FIELDS))


_LOG_FIELDS = ("t", "X_WO", "p_WF", "step", "f_F", "t_force", "drive")
