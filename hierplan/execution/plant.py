"""A Drake ``MultibodyPlant`` of a scenario's planar system.

The plane of the planner is the world x-z plane of the plant. The object rides on a
``PlanarJoint`` whose parent frame is the world frame rotated by ``R_x(pi/2)`` and whose child
frame is the object's body frame rotated the same way, so that the joint coordinates
``(x, y, theta)`` are exactly the planner's pose ``X_WO = [x, y, theta]``: planar ``x`` is world
``x``, planar ``y`` is world ``z`` and ``theta`` is a rotation about world ``-y`` (counter-clockwise
seen from ``-y``, i.e. with x to the right and z up). An object-frame point ``(p_x, p_y)`` is the
body-frame point ``(p_x, 0, p_y)``. Gravity ``(0, 0, -g)`` lies in the plane.

Geometry: the object is the polygon extruded ``object_depth`` along ``y`` (a ``Box`` when the
polygon is a rectangle, else a ``Convex`` mesh); with point contact it also carries small spheres
inscribed in its corners at both end faces so that a face resting on a face is held at several
points (one box-box point pair alone lets the box tilt and sink). Obstacles are prisms
``obstacle_depth`` deep welded to the world. Each finger is a small sphere on a carriage:
world -> prismatic ``x`` -> carriage -> prismatic ``z`` -> finger, each joint with an actuator
whose effort limit is ``robot.max_force``, PD-controlled by the plant. By default
(``finger_drive="servo"``) :class:`~hierplan.execution.servo.FingerServo` reshapes the fingers'
position targets so that each finger's PD force *vector* stays within ``robot.max_force`` (an
honest finger: no more force along a diagonal than along an axis); ``finger_drive="pd"``
passes the targets through, limited per joint only. Either way the fingers take a desired state
``[q_d; v_d]`` (:meth:`PlanarPlant.desired_state_input_port`). Gravity is disabled on the
fingers' model instance, so the position loop holds them without sag. Fingers collide only with the
object (the planner's fingers are points with no other geometry).

Friction: Drake combines two geometries' coefficients as ``2 mu_a mu_b / (mu_a + mu_b)``; the
object is given ``mu_O = max`` of all scenario coefficients and every other geometry
``mu' = mu mu_O / (2 mu_O - mu)``, so that each pair gets exactly the scenario's coefficient.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.common import MemoryFile
from pydrake.geometry import (
    AddCompliantHydroelasticProperties,
    AddContactMaterial,
    AddRigidHydroelasticProperties,
    Box,
    CollisionFilterDeclaration,
    Convex,
    GeometryId,
    GeometrySet,
    InMemoryMesh,
    ProximityProperties,
    SceneGraph,
    Sphere,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    CoulombFriction,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import (
    ModelInstanceIndex,
    PdControllerGains,
    PlanarJoint,
    PrismaticJoint,
    RigidBody,
    RotationalInertia,
    SpatialInertia,
)
from pydrake.systems.framework import Context, Diagram, DiagramBuilder, InputPort

from hierplan.execution.servo import FingerServo
from hierplan.geometry import ConvexPolygon, cross2
from hierplan.scenario import Scenario

OBJECT_RGBA = np.array([0.85, 0.45, 0.15, 1.0])
OBSTACLE_RGBA = np.array([0.55, 0.55, 0.6, 1.0])
FINGER_RGBA = np.array([0.15, 0.35, 0.85, 1.0])


@dataclass(frozen=True)
class PlantParams:
    """Settings of the simulated plant; every field has a default.

    Attributes:
        time_step: discrete step of the plant (s).
        discrete_contact_approximation: ``sap``, ``lagged`` or ``similar`` (never ``tamsi``,
            with which PD-controlled actuators do nothing).
        contact_model: ``point`` (prism plus corner spheres, point contact) or ``hydroelastic``
            (compliant-hydroelastic object against rigid obstacles; fingers by point contact).
        object_depth: extrusion of the object along world ``y`` (m).
        obstacle_depth: extrusion of the obstacles (m); larger than the object's so the object
            never meets an obstacle's end face.
        corner_radius: radius of the spheres inscribed in the object's corners (m, point contact).
        point_stiffness: point-contact stiffness of the object, obstacles and fingers (N/m).
        hunt_crossley_dissipation: point-contact dissipation (s/m) used by ``lagged``.
        relaxation_time: SAP's linear dissipation time constant (s).
        hydroelastic_modulus: of the compliant object (Pa), ``hydroelastic`` only.
        finger_radius: radius of a finger sphere (m).
        finger_mass: mass of a finger sphere and of its carriage (kg each).
        finger_kp: proportional gain of each finger joint (N/m).
        finger_kd: derivative gain of each finger joint (N s/m).
        finger_drive: ``servo`` (each finger's PD force saturated as a vector, the default)
            or ``pd`` (the plant's PD-controlled actuators with per-joint effort limits only).
        drive_reserve: the servo saturates a finger's drive at ``(1 - drive_reserve)
            max_force``: the finger's own inertia adds to its contact force a little beyond its
            drive when the object pushes back (about 0.5 % of ``max_force`` measured on carries
            at the limit), and the reserve keeps the contact force within ``max_force``.
    """

    time_step: float = 0.002
    discrete_contact_approximation: str = "sap"
    contact_model: str = "point"
    object_depth: float = 0.1
    obstacle_depth: float = 0.3
    corner_radius: float = 0.002
    point_stiffness: float = 2.0e4
    hunt_crossley_dissipation: float = 10.0
    relaxation_time: float = 0.01
    hydroelastic_modulus: float = 5.0e6
    finger_radius: float = 0.005
    finger_mass: float = 0.05
    finger_kp: float = 800.0
    finger_kd: float = 25.0
    finger_drive: str = "servo"
    drive_reserve: float = 0.02

    def __post_init__(self) -> None:
        if not 0.0 <= self.drive_reserve < 1.0:
            raise ValueError(f"drive_reserve must lie in [0, 1), got {self.drive_reserve!r}")
        if self.finger_drive not in ("servo", "pd"):
            raise ValueError(f"finger_drive must be servo or pd, got {self.finger_drive!r}")
        if self.discrete_contact_approximation not in ("sap", "lagged", "similar"):
            raise ValueError(
                "discrete_contact_approximation must be sap, lagged or similar, got "
                f"{self.discrete_contact_approximation!r} (tamsi ignores PD actuators)"
            )
        if self.contact_model not in ("point", "hydroelastic"):
            raise ValueError(
                f"contact_model must be point or hydroelastic, got {self.contact_model!r}"
            )
        for name in ("time_step", "object_depth", "obstacle_depth", "finger_radius", "finger_mass"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)!r}")


@dataclass
class PlanarPlant:
    """Handles on a built plant.

    Attributes:
        diagram: the diagram holding ``plant`` and ``scene_graph`` (and whatever was added).
        plant: the ``MultibodyPlant``.
        scene_graph: its ``SceneGraph``.
        object_instance: model instance of the object.
        finger_instance: model instance of the fingers.
        object_body: the object's rigid body.
        object_joint: the planar joint; its positions are ``X_WO = [x, y, theta]``.
        finger_joints: ``(x joint, z joint)`` per finger.
        finger_bodies: the sphere body of each finger.
        object_geometries: collision geometry ids of the object.
        obstacle_geometries: collision geometry ids by obstacle name.
        finger_geometries: collision geometry id per finger.
        params: the settings used.
        object_friction: the friction coefficient given to the object's geometry.
        servo: the fingers' servo (``finger_drive="servo"``), else ``None``.
    """

    diagram: Diagram | None
    plant: MultibodyPlant
    scene_graph: SceneGraph
    object_instance: ModelInstanceIndex
    finger_instance: ModelInstanceIndex
    object_body: RigidBody
    object_joint: PlanarJoint
    finger_joints: list[tuple[PrismaticJoint, PrismaticJoint]]
    finger_bodies: list[RigidBody]
    object_geometries: list[GeometryId]
    obstacle_geometries: dict[str, GeometryId]
    finger_geometries: list[GeometryId]
    params: PlantParams
    object_friction: float = 1.0
    servo: FingerServo | None = None
    extras: dict = field(default_factory=dict)

    def desired_state_input_port(self) -> InputPort:
        """The port that takes the fingers' desired state ``[q_d; v_d]`` in actuator order:
        the servo's, or the plant's own desired-state port of the finger instance."""
        if self.servo is not None:
            return self.servo.GetInputPort("desired_state")
        return self.plant.get_desired_state_input_port(self.finger_instance)

    @property
    def num_fingers(self) -> int:
        return len(self.finger_bodies)

    # ---------------------------------------------------------------- state access
    def object_pose(self, plant_context: Context) -> np.ndarray:
        """``X_WO = [x, y, theta]`` read from the planar joint."""
        q = self.plant.GetPositions(plant_context, self.object_instance)
        return np.array(q, dtype=float)

    def set_object_pose(self, plant_context: Context, X_WO: np.ndarray) -> None:
        self.plant.SetPositions(plant_context, self.object_instance, np.asarray(X_WO, float))

    def finger_positions(self, plant_context: Context) -> np.ndarray:
        """``(n, 2)`` planar finger centres ``[x, y]`` (world ``x``, ``z``)."""
        return np.array(
            [
                [jx.get_translation(plant_context), jz.get_translation(plant_context)]
                for jx, jz in self.finger_joints
            ]
        ).reshape(-1, 2)

    def set_finger_positions(self, plant_context: Context, p_W: np.ndarray) -> None:
        for (jx, jz), p in zip(self.finger_joints, np.asarray(p_W, float), strict=True):
            jx.set_translation(plant_context, float(p[0]))
            jz.set_translation(plant_context, float(p[1]))

    def finger_state_indices(self) -> list[tuple[int, int]]:
        """For each finger, indices of its ``x`` and ``z`` entries in the fingers' desired state.

        The desired-state port of the finger instance is ``[q_d; v_d]`` in actuator order.
        """
        order = {}
        for k, index in enumerate(self.plant.GetJointActuatorIndices(self.finger_instance)):
            order[int(self.plant.get_joint_actuator(index).joint().index())] = k
        return [(order[int(jx.index())], order[int(jz.index())]) for jx, jz in self.finger_joints]


# -------------------------------------------------------------------------- geometry helpers


def polygon_second_moments(polygon: ConvexPolygon) -> tuple[float, float, float]:
    """``(int x^2, int y^2, int x y)`` over the polygon's area, in its own frame.

    >>> sq = ConvexPolygon(np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]]))
    >>> [round(v, 12) for v in polygon_second_moments(sq)]
    [1.333333333333, 1.333333333333, 0.0]
    """
    v = polygon.vertices
    w = np.roll(v, -1, axis=0)
    c = cross2(v, w)
    x0, y0, x1, y1 = v[:, 0], v[:, 1], w[:, 0], w[:, 1]
    sxx = float(np.sum(c * (x0 * x0 + x0 * x1 + x1 * x1))) / 12.0
    syy = float(np.sum(c * (y0 * y0 + y0 * y1 + y1 * y1))) / 12.0
    sxy = float(np.sum(c * (x0 * y1 + 2 * x0 * y0 + 2 * x1 * y1 + x1 * y0))) / 24.0
    return sxx, syy, sxy


def prism_spatial_inertia(
    polygon: ConvexPolygon, mass: float, inertia: float, depth: float
) -> SpatialInertia:
    """Spatial inertia about the object frame's origin of the polygon extruded along body ``y``.

    Body frame ``B``: ``x_B = x_O``, ``z_B = y_O``, extrusion ``y_B in [-depth/2, depth/2]``. With
    ``S_xx = int x^2 dA / A`` etc. (uniform density):
    ``I_xx = m (S_yy + depth^2 / 12)``, ``I_yy = inertia`` (the planar moment about the origin),
    ``I_zz = m (S_xx + depth^2 / 12)``, ``I_xz = -m S_xy``, ``I_xy = I_yz = 0``.
    """
    sxx, syy, sxy = polygon_second_moments(polygon)
    a = polygon.area
    d2 = depth * depth / 12.0
    I_BBo_B = RotationalInertia(
        mass * (syy / a + d2), float(inertia), mass * (sxx / a + d2), 0.0, -mass * sxy / a, 0.0
    )
    return SpatialInertia.MakeFromCentralInertia(mass, np.zeros(3), I_BBo_B)


def _rectangle(polygon: ConvexPolygon) -> tuple[np.ndarray, float, float, float] | None:
    """``(centre, angle, width, height)`` when the polygon is a rectangle, else ``None``."""
    if polygon.n != 4:
        return None
    e = polygon.edge_vectors
    L = polygon.edge_lengths
    for i in range(4):
        if abs(float(e[i] @ e[(i + 1) % 4])) > 1e-9 * L[i] * L[(i + 1) % 4]:
            return None
    centre = polygon.vertices.mean(axis=0)
    return centre, math.atan2(e[0, 1], e[0, 0]), float(L[0]), float(L[1])


def _prism_obj(polygon_vertices: np.ndarray, depth: float) -> str:
    """Wavefront OBJ text of a polygon (planar ``(x, y)`` -> body ``(x, 0, y)``) extruded in y."""
    n = len(polygon_vertices)
    lines = []
    for sy in (-0.5 * depth, 0.5 * depth):
        for px, py in polygon_vertices:
            lines.append(f"v {px:.12g} {sy:.12g} {py:.12g}")
    faces = []
    for i in range(1, n - 1):
        faces.append((1, i + 2, i + 1))
        faces.append((n + 1, n + i + 1, n + i + 2))
    for i in range(n):
        j = (i + 1) % n
        faces.append((i + 1, j + 1, n + j + 1))
        faces.append((i + 1, n + j + 1, n + i + 1))
    lines += [f"f {a} {b} {c}" for a, b, c in faces]
    return "\n".join(lines) + "\n"


def prism_shape(
    polygon_vertices: np.ndarray, depth: float, name: str
) -> tuple[Box | Convex, RigidTransform]:
    """A Drake shape of the extruded polygon and its pose in the frame of the polygon's plane."""
    poly = ConvexPolygon(np.asarray(polygon_vertices, float))
    rect = _rectangle(poly)
    if rect is not None:
        centre, angle, w, h = rect
        X = RigidTransform(RotationMatrix.MakeYRotation(-angle), [centre[0], 0.0, centre[1]])
        return Box(w, depth, h), X
    mesh = InMemoryMesh()
    mesh.mesh_file = MemoryFile(_prism_obj(poly.vertices, depth), ".obj", f"{name}.obj")
    return Convex(mesh), RigidTransform()


def combined_friction_partner(mu: float, mu_object: float) -> float:
    """The coefficient ``mu'`` that Drake combines with ``mu_object`` into exactly ``mu``.

    ``2 mu_O mu' / (mu_O + mu') = mu``  <=>  ``mu' = mu mu_O / (2 mu_O - mu)`` (needs
    ``mu_O > mu / 2``).

    >>> round(2 * 0.8 * combined_friction_partner(0.5, 0.8)
    ...       / (0.8 + combined_friction_partner(0.5, 0.8)), 12)
    0.5
    """
    if mu <= 0.0:
        return 0.0
    return mu * mu_object / (2.0 * mu_object - mu)


def inscribed_corner_centres(polygon: ConvexPolygon, radius: float) -> np.ndarray:
    """Centres of circles of ``radius`` touching both edges at each vertex (object frame).

    The centre lies on the inward bisector at distance ``radius / sin(alpha / 2)`` from the
    vertex, ``alpha`` the interior angle, so a sphere there never reaches outside the polygon.
    """
    v = polygon.vertices
    out = []
    for i in range(polygon.n):
        a = v[i - 1] - v[i]
        b = v[(i + 1) % polygon.n] - v[i]
        a /= np.linalg.norm(a)
        b /= np.linalg.norm(b)
        bis = a + b
        bis /= np.linalg.norm(bis)
        half = 0.5 * math.acos(float(np.clip(a @ b, -1.0, 1.0)))
        out.append(v[i] + bis * radius / math.sin(half))
    return np.array(out)


# ------------------------------------------------------------------------------ the builder


def _proximity(
    params: PlantParams, mu: float, *, hydro: str | None = None, depth_hint: float = 0.0
) -> ProximityProperties:
    props = ProximityProperties()
    AddContactMaterial(
        dissipation=params.hunt_crossley_dissipation,
        point_stiffness=params.point_stiffness,
        friction=CoulombFriction(mu, mu),
        properties=props,
    )
    props.AddProperty("material", "relaxation_time", params.relaxation_time)
    if hydro == "rigid":
        AddRigidHydroelasticProperties(properties=props)
    elif hydro == "compliant":
        AddCompliantHydroelasticProperties(
            resolution_hint=max(depth_hint, 1e-3),
            hydroelastic_modulus=params.hydroelastic_modulus,
            properties=props,
        )
    return props


def add_planar_system(
    builder: DiagramBuilder, scenario: Scenario, params: PlantParams | None = None
) -> PlanarPlant:
    """Adds the scenario's plant and scene graph to ``builder`` (finalized; see module doc).

    Args:
        builder: the diagram builder to add to.
        scenario: the scenario.
        params: plant settings (defaults when ``None``).

    Returns:
        Handles with ``diagram = None`` (the caller builds it).
    """
    params = params or PlantParams()
    config = MultibodyPlantConfig(
        time_step=params.time_step,
        discrete_contact_approximation=params.discrete_contact_approximation,
        contact_model="hydroelastic_with_fallback"
        if params.contact_model == "hydroelastic"
        else "point",
    )
    plant, scene_graph = AddMultibodyPlant(config, builder)
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, -scenario.gravity])

    mus = [o.friction for o in scenario.obstacles] + [scenario.robot.friction]
    mu_O = max(max(mus), 1e-6)
    hydro = params.contact_model == "hydroelastic"

    # The object.
    obj_instance = plant.AddModelInstance("object")
    poly = scenario.object.polygon
    M_BBo_B = prism_spatial_inertia(
        poly, scenario.object.mass, scenario.object.inertia, params.object_depth
    )
    body = plant.AddRigidBody("object", obj_instance, M_BBo_B)
    shape, X_BG = prism_shape(poly.vertices, params.object_depth, "object")
    obj_geoms = [
        plant.RegisterCollisionGeometry(
            body,
            X_BG,
            shape,
            "object",
            _proximity(
                params,
                mu_O,
                hydro="compliant" if hydro else None,
                depth_hint=0.25 * min(poly.edge_lengths),
            ),
        )
    ]
    plant.RegisterVisualGeometry(body, X_BG, shape, "object_visual", OBJECT_RGBA)
    if not hydro and params.corner_radius > 0:
        for k, c in enumerate(inscribed_corner_centres(poly, params.corner_radius)):
            y_end = 0.5 * params.object_depth - params.corner_radius
            for side, y in (("a", -y_end), ("b", y_end)):
                X = RigidTransform([float(c[0]), y, float(c[1])])
                obj_geoms.append(
                    plant.RegisterCollisionGeometry(
                        body,
                        X,
                        Sphere(params.corner_radius),
                        f"corner_{k}{side}",
                        _proximity(params, mu_O),
                    )
                )
    R_x = RotationMatrix.MakeXRotation(math.pi / 2)
    F = plant.AddFrame(
        _fixed_frame("object_plane_parent", plant.world_frame(), RigidTransform(R_x))
    )
    Mf = plant.AddFrame(_fixed_frame("object_plane_child", body.body_frame(), RigidTransform(R_x)))
    joint = plant.AddJoint(PlanarJoint("object_planar", F, Mf))
    joint.set_default_pose([scenario.start[0], scenario.start[1]], scenario.start[2])

    # Obstacles.
    world = plant.world_body()
    obs_geoms: dict[str, GeometryId] = {}
    for o in scenario.obstacles:
        shape, X_WG = prism_shape(o.polygon.vertices, params.obstacle_depth, o.name)
        mu = combined_friction_partner(o.friction, mu_O)
        obs_geoms[o.name] = plant.RegisterCollisionGeometry(
            world,
            X_WG,
            shape,
            f"obstacle_{o.name}",
            _proximity(params, mu, hydro="rigid" if hydro else None),
        )
        plant.RegisterVisualGeometry(world, X_WG, shape, f"obstacle_{o.name}_visual", OBSTACLE_RGBA)

    # Fingers.
    fin_instance = plant.AddModelInstance("fingers")
    light = SpatialInertia.SolidSphereWithMass(params.finger_mass, params.finger_radius)
    finger_joints = []
    finger_bodies = []
    finger_geoms = []
    mu_r = combined_friction_partner(scenario.robot.friction, mu_O)
    gains = PdControllerGains(p=params.finger_kp, d=params.finger_kd)
    for i in range(scenario.robot.fingers):
        carriage = plant.AddRigidBody(f"finger{i}_carriage", fin_instance, light)
        tip = plant.AddRigidBody(f"finger{i}", fin_instance, light)
        jx = plant.AddJoint(
            PrismaticJoint(
                f"finger{i}_x", plant.world_frame(), carriage.body_frame(), [1.0, 0.0, 0.0]
            )
        )
        jz = plant.AddJoint(
            PrismaticJoint(f"finger{i}_z", carriage.body_frame(), tip.body_frame(), [0.0, 0.0, 1.0])
        )
        for j in (jx, jz):
            act = plant.AddJointActuator(
                f"{j.name()}_motor", j, effort_limit=scenario.robot.max_force
            )
            act.set_controller_gains(gains)
        finger_joints.append((jx, jz))
        finger_bodies.append(tip)
        finger_geoms.append(
            plant.RegisterCollisionGeometry(
                tip,
                RigidTransform(),
                Sphere(params.finger_radius),
                f"finger{i}",
                _proximity(params, mu_r),
            )
        )
        plant.RegisterVisualGeometry(
            tip, RigidTransform(), Sphere(params.finger_radius), f"finger{i}_visual", FINGER_RGBA
        )
    plant.set_gravity_enabled(fin_instance, False)
    plant.Finalize()

    # Fingers touch the object only.
    scene_graph.collision_filter_manager().Apply(
        CollisionFilterDeclaration()
        .ExcludeWithin(GeometrySet(finger_geoms))
        .ExcludeBetween(GeometrySet(finger_geoms), GeometrySet(list(obs_geoms.values())))
    )

    servo = None
    if params.finger_drive == "servo":
        acts = [plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices(fin_instance)]
        k_of = {int(a.joint().index()): k for k, a in enumerate(acts)}
        nq = plant.num_positions()
        servo = builder.AddSystem(
            FingerServo(
                [a.joint().position_start() for a in acts],
                [nq + a.joint().velocity_start() for a in acts],
                [(k_of[int(jx.index())], k_of[int(jz.index())]) for jx, jz in finger_joints],
                params.finger_kp,
                params.finger_kd,
                (1.0 - params.drive_reserve) * scenario.robot.max_force,
                plant.num_multibody_states(),
            )
        )
        servo.set_name("finger_servo")
        builder.Connect(plant.get_state_output_port(), servo.GetInputPort("plant_state"))
        builder.Connect(
            servo.GetOutputPort("desired_state"), plant.get_desired_state_input_port(fin_instance)
        )

    return PlanarPlant(
        diagram=None,
        plant=plant,
        scene_graph=scene_graph,
        object_instance=obj_instance,
        finger_instance=fin_instance,
        object_body=body,
        object_joint=joint,
        finger_joints=finger_joints,
        finger_bodies=finger_bodies,
        object_geometries=obj_geoms,
        obstacle_geometries=obs_geoms,
        finger_geometries=finger_geoms,
        params=params,
        object_friction=mu_O,
        servo=servo,
    )


def _fixed_frame(name: str, parent, X):  # noqa: ANN001, ANN202 - pydrake types
    from pydrake.multibody.tree import FixedOffsetFrame

    return FixedOffsetFrame(name, parent, X)


def build_planar_plant(
    scenario: Scenario, params: PlantParams | None = None
) -> tuple[PlanarPlant, Context]:
    """Builds a diagram of just the plant and scene graph, with a default context.

    The object starts at the scenario's start pose; the fingers' desired-state port
    (:meth:`PlanarPlant.desired_state_input_port`) is left for the caller to fix (with
    ``finger_drive="pd"`` a disconnected one disarms the PD controllers; the servo's must be
    fixed before the plant is advanced).

    Returns:
        ``(handles, diagram_context)``; ``handles.diagram`` is set.
    """
    builder = DiagramBuilder()
    handles = add_planar_system(builder, scenario, params)
    handles.diagram = builder.Build()
    return handles, handles.diagram.CreateDefaultContext()


__all__ = [
    "PlanarPlant",
    "PlantParams",
    "add_planar_system",
    "build_planar_plant",
    "combined_friction_partner",
    "inscribed_corner_centres",
    "polygon_second_moments",
    "prism_spatial_inertia",
    "prism_shape",
]
