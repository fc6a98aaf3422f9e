"""Self-contained HTML recordings of plans and simulations (Meshcat ``StaticHtml``).

``plan.html`` plays the planned steps back: transfers move the object along their motion at the
controller's speeds with the fingers on their contacts and the planned forces as arrows; transits
move the fingers along the routes the controller would take. ``execution.html`` replays a
simulation: the simulated object and finger positions and the measured finger contact forces.

Each file is one page with Meshcat's scripts inlined (a few MB); open it in any browser, no
server needed. The animation starts playing on load; Meshcat's controls (top right) pause,
scrub and change the speed.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
from pydrake.geometry import Meshcat, MeshcatParams

from hierplan.execution.controller import (
    ControllerParams,
    arrive_route,
    default_finger_parks,
    finger_point,
    leave_route,
    resolve_plan,
    swept_polygons,
)
from hierplan.execution.plan_reader import Plan
from hierplan.execution.routes import TimedPath
from hierplan.geometry import rotate_vectors, transform_points
from hierplan.scenario import Scenario
from hierplan.viz.meshcat_scene import ScenarioScene

DEFAULT_FPS = 30.0


def new_meshcat() -> Meshcat:
    """A headless Meshcat instance on a free port (for writing recordings), started quietly."""
    log = logging.getLogger("drake")
    level = log.level
    log.setLevel(logging.WARNING)
    try:
        return Meshcat(MeshcatParams(port=None, show_stats_plot=False))
    finally:
        log.setLevel(level)


def _write(meshcat: Meshcat, path: str | Path) -> Path:
    from hierplan.io import write_atomic

    meshcat.StopRecording()
    meshcat.PublishRecording()
    return write_atomic(path, meshcat.StaticHtml())


def _path_at(paths: list[TimedPath], t: float) -> np.ndarray:
    path = next((p for p in paths if t < p.t_end), paths[-1])
    return path.at(t)[0]


def plan_keyframes(
    scenario: Scenario,
    plan: Plan,
    params: ControllerParams | None = None,
    finger_radius: float = 0.005,
    fps: float = DEFAULT_FPS,
) -> list[tuple[float, np.ndarray, list, list, list]]:
    """Frames ``(t, X_WO, finger centres, contact points, forces)`` of a planned playback.

    Transfers last their controller duration; each transit phase lasts as long as its slowest
    finger route. Entries are ``None`` for fingers off the object (forces) or hidden fingers.
    """
    params = params or ControllerParams()
    steps = resolve_plan(scenario, plan, params)
    n = scenario.robot.fingers
    rho = finger_radius
    dt = 1.0 / fps
    sweeps = swept_polygons(scenario, steps, rho + 0.5 * params.clearance)
    parks = list(default_finger_parks(scenario, params, sweeps[0]))
    contacts = [None] * n
    X = np.asarray(steps[0].X_WO, float)
    frames: list[tuple[float, np.ndarray, list, list, list]] = []
    t = 0.0

    def emit(t: float, X: np.ndarray, centres: list, active: list) -> None:
        pts, forces = [], []
        for c in active:
            if c is None:
                pts.append(None)
                forces.append(None)
            else:
                pts.append(transform_points(X, c.p_O))
                forces.append(rotate_vectors(X[2], c.f_O))
        frames.append((t, X.copy(), centres, pts, forces))

    emit(t, X, list(parks), contacts)
    for st in steps[1:]:
        if st.kind == "transfer":
            m = st.motion
            k = max(1, int(np.ceil(st.duration * fps)))
            for j in range(1, k + 1):
                Xs = m.pose_at(j / k)
                centres = [
                    parks[i] if c is None else finger_point(Xs, c, rho)
                    for i, c in enumerate(st.fingers)
                ]
                emit(t + j * st.duration / k, Xs, centres, list(st.fingers))
            t += st.duration
            X = np.asarray(st.X_WO, float)
            contacts = list(st.fingers)
            continue
        # transit: arrivals first, then departures and changes (as the controller does)
        for phase in (0, 1):
            routes: list[list[TimedPath]] = [[] for _ in range(n)]
            for i, (old, new) in enumerate(zip(contacts, st.fingers, strict=True)):
                here = parks[i] if old is None else finger_point(X, old, rho)
                if phase == 0 and old is None and new is not None:
                    routes[i] = arrive_route(scenario, params, rho, 0.0, t, here, X, new)
                elif phase == 1 and old is not None and (new is None or not old.same_point(new)):
                    up, park = leave_route(params, rho, 0.0, t, X, old, sweeps[st.index])
                    if new is None:
                        routes[i] = up
                        parks[i] = park
                    else:
                        lifted = up[0].waypoints[-1]
                        routes[i] = [
                            up[0],
                            *arrive_route(scenario, params, rho, 0.0, up[0].t_end, lifted, X, new),
                        ]
            t_end = max([r[-1].t_end for r in routes if r], default=t)
            if phase == 0:
                shown = list(contacts)
            else:
                shown = [None if routes[i] else st.fingers[i] for i in range(n)]
            for j in range(1, int(np.ceil((t_end - t) * fps)) + 1):
                tj = min(t + j * dt, t_end)
                centres = [
                    _path_at(routes[i], tj)
                    if routes[i]
                    else (parks[i] if shown[i] is None else finger_point(X, shown[i], rho))
                    for i in range(n)
                ]
                emit(tj, X, centres, shown)
            t = t_end
        contacts = list(st.fingers)
        emit(
            t + dt,
            X,
            [parks[i] if c is None else finger_point(X, c, rho) for i, c in enumerate(contacts)],
            contacts,
        )
        t += dt
    return frames


def record_plan(
    scenario: Scenario,
    plan: Plan,
    path: str | Path,
    params: ControllerParams | None = None,
    finger_radius: float = 0.005,
    fps: float = DEFAULT_FPS,
    meshcat: Meshcat | None = None,
) -> Path:
    """Writes ``plan.html``: the plan played back (see :func:`plan_keyframes`).

    Returns:
        The file written.
    """
    meshcat = meshcat or new_meshcat()
    scene = ScenarioScene(meshcat, scenario, finger_radius)
    meshcat.StartRecording(fps, False)
    for t, X, centres, pts, forces in plan_keyframes(scenario, plan, params, finger_radius, fps):
        scene.set_object_pose(X, t)
        scene.set_fingers(centres, t)
        scene.set_forces(pts, forces, t)
    return _write(meshcat, path)


def record_execution(
    scenario: Scenario,
    result,  # noqa: ANN001 - hierplan.execution.simulate.ExecutionResult (avoids an import cycle)
    path: str | Path,
    finger_radius: float = 0.005,
    fps: float = DEFAULT_FPS,
    meshcat: Meshcat | None = None,
) -> Path:
    """Writes ``execution.html`` from a simulation's sampled trajectory and contact forces.

    Returns:
        The file written.
    """
    meshcat = meshcat or new_meshcat()
    scene = ScenarioScene(meshcat, scenario, finger_radius)
    tr = result.trajectory
    meshcat.StartRecording(fps, False)
    if len(tr.t) == 0:
        return _write(meshcat, path)
    times = np.arange(0.0, float(tr.t[-1]) + 1e-9, 1.0 / fps)
    idx = np.clip(np.searchsorted(tr.t, times), 0, len(tr.t) - 1)
    fidx = np.clip(np.searchsorted(tr.t_force, times), 0, max(len(tr.t_force) - 1, 0))
    for t, k, kf in zip(times, idx, fidx, strict=True):
        scene.set_object_pose(tr.X_WO[k], float(t))
        centres = [tr.p_WF[k, i] for i in range(tr.p_WF.shape[1])]
        scene.set_fingers(centres, float(t))
        if len(tr.t_force):
            forces = [tr.f_F[kf, i] for i in range(tr.f_F.shape[1])]
            pts = []
            for c, f in zip(centres, forces, strict=True):
                mag = float(np.hypot(*f))
                pts.append(c + finger_radius * f / mag if mag > 0 else None)
            scene.set_forces(pts, forces, float(t), min_force=0.05)
    return _write(meshcat, path)
