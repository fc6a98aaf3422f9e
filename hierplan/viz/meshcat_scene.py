"""Meshcat scenes of a scenario: obstacles, object, fingers, force arrows and the goal outline.

The planar pose ``X_WO = [x, y, theta]`` is drawn in the world x-z plane, as in the plant
(:mod:`hierplan.execution.plant`): planar ``(p_x, p_y)`` is Meshcat ``(p_x, 0, p_y)`` and
``theta`` is a rotation about ``-y``. The view is Meshcat's 2D mode (orthographic camera looking
along ``+y``) framed on the obstacles and the start and goal poses.

Every setter takes an optional ``time``: with Meshcat recording (``StartRecording``) the change is
stored in the animation at that time instead of shown at once, which is how
:mod:`hierplan.viz.recording` writes self-contained HTML files.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from pydrake.geometry import Cylinder, Meshcat, MeshcatCone, Rgba, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import EventStatus, LeafSystem

from hierplan.geometry import ConvexPolygon
from hierplan.scenario import Scenario

OBJECT_RGBA = Rgba(0.85, 0.45, 0.15, 1.0)
OBSTACLE_RGBA = Rgba(0.5, 0.5, 0.55, 1.0)
FINGER_RGBA = Rgba(0.15, 0.35, 0.85, 1.0)
FORCE_RGBA = Rgba(0.85, 0.1, 0.1, 1.0)
GOAL_RGBA = Rgba(0.1, 0.6, 0.2, 1.0)
START_RGBA = Rgba(0.4, 0.4, 0.4, 1.0)


def X_planar(X_WO: Sequence[float], y_offset: float = 0.0) -> RigidTransform:
    """The 3D pose of a planar pose: rotation ``-theta`` about ``y``, translation ``(x, 0, y)``.

    >>> X = X_planar([1.0, 2.0, math.pi / 2])
    >>> np.round(X.multiply([1.0, 0.0, 0.0]), 12).tolist()
    [1.0, 0.0, 3.0]
    """
    return RigidTransform(
        RotationMatrix.MakeYRotation(-float(X_WO[2])), [float(X_WO[0]), y_offset, float(X_WO[1])]
    )


def prism_mesh(vertices: np.ndarray, depth: float) -> tuple[np.ndarray, np.ndarray]:
    """Triangle mesh ``(3 x 2n vertices, 3 x m faces)`` of a ccw polygon extruded along ``y``.

    Faces are wound counter-clockwise seen from outside.
    """
    v = np.asarray(vertices, float)
    n = len(v)
    pts = np.array(
        [[px, -0.5 * depth, py] for px, py in v] + [[px, 0.5 * depth, py] for px, py in v]
    ).T
    faces = []
    for i in range(1, n - 1):
        faces.append((0, i, i + 1))
        faces.append((n, n + i + 1, n + i))
    for i in range(n):
        j = (i + 1) % n
        faces.append((i, n + i, n + j))
        faces.append((i, n + j, j))
    return pts, np.array(faces, dtype=np.int32).T


def polygon_loop(
    vertices: np.ndarray, X_WO: Sequence[float] | None = None, y: float = -0.06
) -> np.ndarray:
    """``3 x (n + 1)`` closed line through the polygon's vertices (posed if ``X_WO`` given)."""
    poly = ConvexPolygon(np.asarray(vertices, float))
    V = poly.at(np.asarray(X_WO, float)) if X_WO is not None else poly.vertices
    V = np.vstack([V, V[:1]])
    return np.stack([V[:, 0], np.full(len(V), y), V[:, 1]])


def scene_bounds(scenario: Scenario, margin: float = 0.05) -> tuple[float, float, float, float]:
    """``(xmin, xmax, ymin, ymax)`` framing obstacles and the object at start and goal."""
    pts = [o.polygon.vertices for o in scenario.obstacles]
    pts += [
        scenario.object.polygon.at(scenario.X_WO_start),
        scenario.object.polygon.at(scenario.X_WO_goal),
    ]
    P = np.vstack(pts)
    lo = P.min(axis=0) - margin
    hi = P.max(axis=0) + margin
    return float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])


CAMERA_FOV_DEG = 20.0
CAMERA_ASPECT = 4.0 / 3.0


def camera_placement(
    scenario: Scenario, fov_deg: float = CAMERA_FOV_DEG, aspect: float = CAMERA_ASPECT
) -> tuple[float, float, float]:
    """``(cx, cy, distance)``: the camera sits at ``(cx, -distance, cy)`` looking along ``+y``.

    ``distance`` is the smallest that fits :func:`scene_bounds` in a view of vertical field of
    view ``fov_deg`` and width/height ``aspect``.
    """
    xmin, xmax, ymin, ymax = scene_bounds(scenario)
    tan_v = math.tan(math.radians(0.5 * fov_deg))
    distance = max(0.5 * (xmax - xmin) / (tan_v * aspect), 0.5 * (ymax - ymin) / tan_v)
    return 0.5 * (xmin + xmax), 0.5 * (ymin + ymax), distance


class ScenarioScene:
    """A scenario drawn in a Meshcat instance, with handles to move the object and fingers.

    Args:
        meshcat: the Meshcat instance.
        scenario: what to draw.
        finger_radius: radius of the finger spheres (m).
        newtons_per_metre: force arrows are ``|f| / newtons_per_metre`` long.
        prefix: Meshcat path under which everything is drawn.
        object_depth: drawn extrusion of the object and the obstacles (m); outlines, fingers and
            arrows are drawn just in front of it.
    """

    def __init__(
        self,
        meshcat: Meshcat,
        scenario: Scenario,
        finger_radius: float = 0.005,
        newtons_per_metre: float = 50.0,
        prefix: str = "/hierplan",
        object_depth: float = 0.1,
    ) -> None:
        self.meshcat = meshcat
        self.scenario = scenario
        self.prefix = prefix.rstrip("/")
        self.finger_radius = finger_radius
        self.newtons_per_metre = newtons_per_metre
        self.num_fingers = scenario.robot.fingers
        m = meshcat
        for o in scenario.obstacles:
            pts, faces = prism_mesh(o.polygon.vertices, object_depth)
            m.SetTriangleMesh(f"{self.prefix}/obstacles/{o.name}", pts, faces, OBSTACLE_RGBA)
        pts, faces = prism_mesh(scenario.object.polygon.vertices, object_depth)
        m.SetTriangleMesh(self.object_path, pts, faces, OBJECT_RGBA)
        y_front = -0.5 * object_depth - 0.006
        m.SetLine(
            f"{self.prefix}/goal",
            polygon_loop(scenario.object.polygon.vertices, scenario.X_WO_goal, y_front),
            3.0,
            GOAL_RGBA,
        )
        m.SetLine(
            f"{self.prefix}/start",
            polygon_loop(scenario.object.polygon.vertices, scenario.X_WO_start, y_front),
            1.0,
            START_RGBA,
        )
        # Fingers and arrows sit in front of the object so the orthographic view shows them.
        self._y_front = y_front
        for i in range(self.num_fingers):
            m.SetObject(self.finger_path(i), Sphere(max(finger_radius, 0.004)), FINGER_RGBA)
            m.SetObject(f"{self.arrow_path(i)}/shaft/cylinder", Cylinder(0.0025, 1.0), FORCE_RGBA)
            m.SetTransform(f"{self.arrow_path(i)}/shaft/cylinder", RigidTransform([0.0, 0.0, 0.5]))
            m.SetObject(f"{self.arrow_path(i)}/head/cone", MeshcatCone(1.0, 0.4, 0.4), FORCE_RGBA)
            m.SetTransform(
                f"{self.arrow_path(i)}/head/cone",
                RigidTransform(RotationMatrix.MakeXRotation(math.pi), [0.0, 0.0, 1.0]),
            )
            m.SetProperty(self.arrow_path(i), "visible", False)
        self.set_object_pose(scenario.X_WO_start)
        self.frame_camera()

    def frame_camera(self, fov_deg: float = CAMERA_FOV_DEG, aspect: float = CAMERA_ASPECT) -> None:
        """A narrow perspective camera on ``-y`` looking along ``+y`` at the scene's centre.

        The distance fits :func:`scene_bounds` in a view of vertical field of view ``fov_deg``
        and width/height ``aspect`` (Meshcat's orthographic 2D mode is not kept in static HTML;
        camera properties are).
        """
        m = self.meshcat
        cx, cy, distance = camera_placement(self.scenario, fov_deg, aspect)
        m.SetProperty("/Cameras/default/rotated/<object>", "fov", fov_deg)
        m.SetProperty("/Grid", "visible", False)
        m.SetProperty("/Axes", "visible", False)
        m.SetProperty("/Background", "visible", False)
        m.SetCameraPose([cx, -distance, cy], [cx, 0.0, cy])

    # ------------------------------------------------------------------ paths
    @property
    def object_path(self) -> str:
        return f"{self.prefix}/object"

    def finger_path(self, i: int) -> str:
        return f"{self.prefix}/fingers/{i}"

    def arrow_path(self, i: int) -> str:
        return f"{self.prefix}/forces/{i}"

    # ---------------------------------------------------------------- setters
    def set_object_pose(self, X_WO: Sequence[float], time: float | None = None) -> None:
        """Places the object at ``X_WO``."""
        self.meshcat.SetTransform(self.object_path, X_planar(X_WO), time)

    def set_fingers(
        self, p_WF: Sequence[Sequence[float] | None], time: float | None = None
    ) -> None:
        """Places finger ``i`` at ``p_WF[i]`` (planar), hiding it when ``None``."""
        for i, p in enumerate(p_WF):
            if p is None:
                self.meshcat.SetProperty(self.finger_path(i), "visible", False, time)
                continue
            self.meshcat.SetProperty(self.finger_path(i), "visible", True, time)
            self.meshcat.SetTransform(
                self.finger_path(i), RigidTransform([float(p[0]), self._y_front, float(p[1])]), time
            )

    def set_forces(
        self,
        p_WC: Sequence[Sequence[float] | None],
        f_W: Sequence[Sequence[float] | None],
        time: float | None = None,
        min_force: float = 1e-3,
    ) -> None:
        """Draws an arrow of force ``f_W[i]`` ending at contact ``p_WC[i]`` (it pushes there).

        An arrow is hidden when its point or force is ``None`` or the force is below
        ``min_force`` newtons.
        """
        for i in range(self.num_fingers):
            p = p_WC[i] if i < len(p_WC) else None
            f = f_W[i] if i < len(f_W) else None
            path = self.arrow_path(i)
            mag = 0.0 if f is None else float(np.hypot(f[0], f[1]))
            if p is None or f is None or mag < min_force:
                self.meshcat.SetProperty(path, "visible", False, time)
                continue
            length = mag / self.newtons_per_metre
            u = np.array([f[0], f[1]]) / mag
            tail = np.array(p, float) - length * u
            # z axis of the arrow frame along u (in the x-z plane): rotate about y.
            R = RotationMatrix.MakeYRotation(math.atan2(u[0], u[1]))
            self.meshcat.SetProperty(path, "visible", True, time)
            self.meshcat.SetTransform(
                path, RigidTransform(R, [tail[0], self._y_front, tail[1]]), time
            )
            head = min(0.015, 0.4 * length)
            self.meshcat.SetProperty(
                f"{path}/shaft", "scale", [1.0, 1.0, max(length - head, 1e-6)], time
            )
            self.meshcat.SetTransform(
                f"{path}/head", RigidTransform([0.0, 0.0, length - head]), time
            )
            self.meshcat.SetProperty(f"{path}/head", "scale", [head, head, head], time)


def add_live_view(meshcat: Meshcat, scenario: Scenario, period: float = 1.0 / 30.0):  # noqa: ANN201
    """An ``add_systems`` hook for :func:`hierplan.execution.simulate.simulate` that shows the
    simulation live in ``meshcat``: object, fingers and their contact forces every ``period``."""

    def add(builder, handles, controller) -> None:  # noqa: ANN001 - Drake builder, plant handles
        viewer = builder.AddSystem(LiveScene(meshcat, scenario, handles, period))
        builder.Connect(handles.plant.get_state_output_port(), viewer.get_input_port(0))
        builder.Connect(
            handles.plant.get_generalized_contact_forces_output_port(handles.finger_instance),
            viewer.get_input_port(1),
        )

    return add


class LiveScene(LeafSystem):
    """Publishes the plant state to a :class:`ScenarioScene` periodically.

    Ports:
        input ``plant_state``: the plant's state.
        input ``finger_contact_forces``: generalized contact forces of the finger joints.
    """

    def __init__(self, meshcat: Meshcat, scenario: Scenario, handles, period: float) -> None:  # noqa: ANN001
        super().__init__()
        self.scene = ScenarioScene(meshcat, scenario, handles.params.finger_radius)
        self.meshcat = meshcat
        self._q = handles.object_joint.position_start()
        self._qf = [(jx.position_start(), jz.position_start()) for jx, jz in handles.finger_joints]
        v0 = handles.plant.num_velocities(handles.object_instance)
        self._vf = [
            (jx.velocity_start() - v0, jz.velocity_start() - v0) for jx, jz in handles.finger_joints
        ]
        self.rho = handles.params.finger_radius
        self.DeclareVectorInputPort("plant_state", handles.plant.num_multibody_states())
        self.DeclareVectorInputPort(
            "finger_contact_forces", handles.plant.num_velocities(handles.finger_instance)
        )
        self.DeclarePeriodicPublishEvent(period, 0.0, self._publish)

    def _publish(self, context) -> EventStatus:  # noqa: ANN001
        x = self.get_input_port(0).Eval(context)
        g = self.get_input_port(1).Eval(context)
        self.scene.set_object_pose(x[self._q : self._q + 3])
        P = [np.array([x[a], x[b]]) for a, b in self._qf]
        self.scene.set_fingers(P)
        F = [-np.array([g[a], g[b]]) for a, b in self._vf]
        pts = [
            p + self.rho * f / np.hypot(*f) if np.hypot(*f) > 0 else None
            for p, f in zip(P, F, strict=True)
        ]
        self.scene.set_forces(pts, F, min_force=0.05)
        self.meshcat.SetSimulationTime(context.get_time())
        return EventStatus.Succeeded()
