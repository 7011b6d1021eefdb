"""The simulated workcell as one Drake diagram, built from a scenario in one pass.

Contents: a discrete MultibodyPlant (SAP) with the torso, the table, two UR10 arms with
suction grippers, the assembly parts as free bodies (boxes, or meshes drawn as themselves
and colliding as their convex pieces) and the obstacles welded to the table (of their
shape's geometry, :mod:`workcell.obstacle_shapes`); a SceneGraph with a VTK renderer;
position control of both arms (Drake's implicit PD actuators, gains in the UR10 model,
plus gravity feed-forward); the suction grippers; the head camera with its noise model;
optionally meshcat.

Exported ports
--------------
inputs: ``left.desired_state``, ``right.desired_state`` (q, v of the arm, shape (12,)).
The suction is no port: :attr:`Station.suction` grips and releases between the plant's
steps (:class:`workcell.suction.Suction`), as the executor runs it.
outputs: ``plant_state``, ``body_poses``, ``held`` (part index per cup, -1 none),
``contact_results`` (of the state now: evaluating it solves the contact problem of the next
step), ``color_image`` and ``depth_image`` (noisy when the scenario says),
``color_image_hd`` (the colour camera's full resolution, through its lens when the camera's
profile has one, noisy likewise),
``color_image_ideal``, ``depth_image_ideal``, ``label_image`` (render label = plant body index), ``query_object``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from pydrake.common import MemoryFile
from pydrake.geometry import (
    AddContactMaterial,
    Box,
    ClippingRange,
    ColorRenderCamera,
    Convex,
    DepthRange,
    DepthRenderCamera,
    GeometryInstance,
    HalfSpace,
    IllustrationProperties,
    InMemoryMesh,
    MakeRenderEngineVtk,
    Mesh,
    Meshcat,
    MeshcatVisualizer,
    MeshcatVisualizerParams,
    PerceptionProperties,
    ProximityProperties,
    RenderCameraCore,
    RenderEngineVtkParams,
    RenderLabel,
    Rgba,
    Role,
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
from pydrake.multibody.tree import MultibodyConstraintId, RotationalInertia, SpatialInertia
from pydrake.systems.controllers import InverseDynamics
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Demultiplexer, MatrixGain
from pydrake.systems.sensors import CameraInfo, RgbdSensor

from workcell import arm_poses
from workcell.assembly import ARMS, Assembly, PartSpec
from workcell.camera import (
    RENDERER_NAME,
    CameraModel,
    ColorNoise,
    DepthNoise,
    make_cameras,
    make_color_camera,
)
from workcell.cell import add_cell
from workcell.lens import Distort, render_margin
from workcell.meshes import CONTINUOUS, render_obj, support_points
from workcell.pictures import OVERVIEW_EYE, OVERVIEW_TARGET
from workcell.scenario import Scenario, ScenarioError
from workcell.suction import HeldPart, HeldState, Suction, SuctionCup, add_couplings

__all__ = ["Station", "ArmHandles", "build_station", "goal_twins", "part_start_pose", "booked_identities",
           "REST_CONFIGURATION"]

REST_CONFIGURATION = arm_poses.REST
PART_FRICTION = CoulombFriction(static_friction=0.6, dynamic_friction=0.5)
POINT_STIFFNESS = 2.0e5  # N/m per contact point: a 1.5 kg part rests 0.06 mm deep
OBSTACLE_COLOR = (0.9, 0.75, 0.1, 1.0)  # what the cameras see of a tool left on the table
OBSTACLE_SHOWN_COLOR = (0.62, 0.18, 0.78, 1.0)  # what meshcat draws: no part's or gripper's colour
CORNER_RADIUS = 0.0005  # m


@dataclass
class ArmHandles:
    name: str
    arm: object  # ModelInstanceIndex of the UR10
    gripper: object  # ModelInstanceIndex of the suction gripper
    base_frame: object  # the UR10's base_link frame
    tool0: object
    tcp: object  # frame at the cup face, z out of the cup
    joints: list
    position_indices: np.ndarray  # into the plant's q, shape (6,)
    velocity_indices: np.ndarray  # into the plant's v, shape (6,)


@dataclass(kw_only=True)
class Station:
    diagram: Diagram
    plant: MultibodyPlant
    scene_graph: SceneGraph
    scenario: Scenario
    assembly: Assembly
    arms: dict  # "left"/"right" -> ArmHandles
    part_bodies: dict  # part name -> Body
    obstacle_bodies: dict
    fastening: dict  # part name -> [(X_BaseP, weld constraint id)]: its identity's goal and the goal's symmetric twins
    suction: Suction
    meshcat: Meshcat | None = None
    visualizer: MeshcatVisualizer | None = None  # when built with meshcat
    table_top_z: float = 0.0
    part_names: list = field(default_factory=list)  # index order of the ``held`` output
    # Body name -> the catalogue part it was perceived as: the goal it is fastened at and
    # measured against (its own name, unless identical parts were perceived the other way round).
    identity: dict = field(default_factory=dict)

    def body_of(self, part: str) -> str:
        """The body perceived as the catalogue part ``part``."""
        return next((body for body, seen_as in self.identity.items() if seen_as == part), part)

    def create_context(self):
        """A context in the scenario's initial state: arms at rest, nothing fastened."""
        context = self.diagram.CreateDefaultContext()
        plant_context = self.plant.GetMyMutableContextFromRoot(context)
        for welds in self.fastening.values():
            for _, constraint_id in welds:
                self.plant.SetConstraintActiveStatus(plant_context, constraint_id, False)
        for name, handles in self.arms.items():
            q = REST_CONFIGURATION[name]
            self.plant.SetPositions(plant_context, handles.arm, q)
            self.diagram.GetInputPort(f"{name}.desired_state").FixValue(context, np.r_[q, np.zeros(6)])
        return context

    def part_pose(self, context, part: str) -> RigidTransform:
        plant_context = self.plant.GetMyContextFromRoot(context)
        return self.plant.EvalBodyPoseInWorld(plant_context, self.part_bodies[part])

    def tcp_pose(self, context, arm: str) -> RigidTransform:
        plant_context = self.plant.GetMyContextFromRoot(context)
        return self.arms[arm].tcp.CalcPoseInWorld(plant_context)


def _spatial_inertia(spec: PartSpec) -> SpatialInertia:
    """The part's mass, centre of mass and inertia about it (a mesh part's from trimesh)."""
    inertia = spec.inertia
    assert inertia is not None, "set in PartSpec.__post_init__"
    return SpatialInertia.MakeFromCentralInertia(
        spec.mass, np.asarray(spec.center_of_mass, float),  # type: ignore[arg-type]  # pydrake's stub: ndarray[float64[m, 1]] fits no array
        RotationalInertia(inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2]))


def _contact_properties() -> ProximityProperties:
    properties = ProximityProperties()
    AddContactMaterial(dissipation=5.0, point_stiffness=POINT_STIFFNESS, friction=PART_FRICTION,
                       properties=properties)
    return properties


def _register_visual(plant, body, *, name, shape, color, shown_color=None) -> None:
    """Illustration and perception geometry (render label: the body's index); ``color``
    is what the cameras see, ``shown_color`` what meshcat draws (default: the same)."""
    if shown_color is None:
        plant.RegisterVisualGeometry(body, RigidTransform(), shape, f"{name}_visual", np.asarray(color))
        return
    visual = GeometryInstance(RigidTransform(), shape, f"{name}_visual")
    seen, shown = PerceptionProperties(), IllustrationProperties()
    seen.AddProperty("phong", "diffuse", Rgba(*color))
    seen.AddProperty("label", "id", RenderLabel(int(body.index())))
    shown.AddProperty("phong", "diffuse", Rgba(*shown_color))
    visual.set_perception_properties(seen)
    visual.set_illustration_properties(shown)
    plant.RegisterVisualGeometry(body, visual)


def _register_supports(plant, body, name, centres, properties) -> None:
    """Tiny spheres at ``centres`` (array shape (n, 3)): point contact on a flat face alone
    touches at one point, so a part resting on it rocks and sinks; the spheres give it a
    stable support polygon."""
    for i, centre in enumerate(centres):
        plant.RegisterCollisionGeometry(body, RigidTransform(centre), Sphere(CORNER_RADIUS),
                                        f"{name}_corner_{i}", properties)


def _new_instance(plant, name: str):
    """A model instance for a part or an obstacle, refused by name when the cell (or
    another object) already has one so called: not Drake's duplicate-name error. A
    scenario file is checked for this before (:func:`workcell.cell.reserved_names`);
    this guards scenes built in code."""
    if plant.HasModelInstanceNamed(name):
        raise ScenarioError(f"{name!r}: the cell already has a model instance of that name; rename the part or "
                            f"obstacle")
    return plant.AddModelInstance(name)


def _add_box(plant, name, *, size, color, mass=None, instance=None):
    """A box body with visual (illustration + perception, both ``color``) and collision
    geometry. Tiny spheres in its eight corners give it a stable support polygon (three
    times faster than compliant hydroelastic boxes, at the same resting height).
    """
    instance = _new_instance(plant, name) if instance is None else instance
    inertia = _spatial_inertia(PartSpec(name, np.asarray(size), mass, color)) if mass else SpatialInertia.Zero()
    body = plant.AddRigidBody(name, instance, inertia)
    shape = Box(*size)
    _register_visual(plant, body, name=name, shape=shape, color=color)
    properties = _contact_properties()
    plant.RegisterCollisionGeometry(body, RigidTransform(), shape, f"{name}_collision", properties)
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
    _register_supports(plant, body, name, corners * (np.asarray(size) / 2 - CORNER_RADIUS), properties)
    return body


def _add_mesh_part(plant, spec: PartSpec):
    """A mesh part: the mesh itself as its visual, its convex pieces (Drake ``Convex``:
    its hull, or an L-bracket's arms) for contact with spheres in the hull's bottom and
    top corners, inertia from trimesh."""
    assert spec.hull is not None and spec.collision_hulls is not None, "a mesh part has its hull and pieces"
    body = plant.AddRigidBody(spec.name, _new_instance(plant, spec.name), _spatial_inertia(spec))
    visual = InMemoryMesh()
    visual.mesh_file = MemoryFile(render_obj(spec.mesh_file), ".obj", f"{spec.name}.obj")
    _register_visual(plant, body, name=spec.name, shape=Mesh(visual), color=spec.color)
    properties = _contact_properties()
    pieces = spec.collision_hulls
    for i, piece in enumerate(pieces):
        suffix = "" if len(pieces) == 1 else f"_{i}"
        plant.RegisterCollisionGeometry(body, RigidTransform(), Convex(np.asarray(piece, float).T, f"{spec.name}{suffix}"),  # type: ignore[arg-type]  # pydrake's stub: ndarray[float64[m, 1]] fits no array
                                        f"{spec.name}_collision{suffix}", properties)
    _register_supports(plant, body, spec.name, _inset(support_points(spec.hull)), properties)
    return body


def _inset(points: np.ndarray) -> np.ndarray:
    """Support points (shape (n, 3), on the hull's bottom and top planes) moved a sphere's
    radius into the hull: towards the z axis and off their plane."""
    xy = points[:, :2]
    radial = np.linalg.norm(xy, axis=1, keepdims=True)
    inward = np.where(radial > CORNER_RADIUS, xy * (1 - CORNER_RADIUS / np.maximum(radial, 1e-12)), 0.0)
    return np.column_stack([inward, points[:, 2] - np.sign(points[:, 2]) * CORNER_RADIUS])


def part_start_pose(scenario: Scenario, part: str) -> RigidTransform:
    """Where the body of ``part`` starts in the simulator: its scenario pose, resting on
    the table unless the scenario gives its height."""
    return _object_pose(scenario.parts[part], scenario.assembly.parts[part].height, scenario.table.top_z)


def _object_pose(pose, height, table_top_z) -> RigidTransform:
    z = table_top_z + height / 2 if pose.z is None else pose.z
    return RigidTransform(RotationMatrix.MakeZRotation(math.radians(pose.yaw_deg)),
                          [pose.xy[0], pose.xy[1], z])  # type: ignore[call-overload]  # pydrake's stub lacks the (list) overload


def _look_at(eye, target) -> RigidTransform:
    """Camera pose (Drake convention: x right, y down, z forward) at ``eye`` facing ``target``."""
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return RigidTransform(RotationMatrix(np.column_stack([x, y, z])), eye)


def _add_sensor(builder, plant, scene_graph, *, frame, cameras, name: str):
    """An RgbdSensor at ``frame`` (a frame fixed to a body) with ``cameras`` (colour,
    depth render cameras), fed by the scene graph."""
    sensor = builder.AddSystem(RgbdSensor(plant.GetBodyFrameIdOrThrow(frame.body().index()),
                                          frame.GetFixedPoseInBodyFrame(), *cameras))
    sensor.set_name(name)
    builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())
    return sensor


def build_station(scenario: Scenario, meshcat: Meshcat | None = None, overview_camera: bool = False,
                  cameras: bool = True, *, bodies: Mapping[str, str] | None = None) -> Station:
    """Build the workcell diagram of ``scenario`` (see the module docstring for ports).

    ``bodies`` (catalogue part -> the body perceived as it, :func:`booked_identities`)
    books each body by the part it was perceived as: it is fastened at that part's goal
    (:attr:`Station.identity`). By default every body is the part of its own name.

    ``overview_camera`` adds a camera that looks at the whole cell from the front left
    (output ``overview_image``), for pictures of the scene. Without ``cameras`` the head
    camera is left out (and its renderer): for what only moves the cell, faster to build
    and lighter (a renderer holds some 70 MB), and freed once dropped: the camera's noise
    and lens are Python systems, and pydrake never frees a diagram that holds one.
    """
    assembly = scenario.assembly
    builder = DiagramBuilder()
    # The discrete plant with SAP contact (weld constraints need it), point contact. Its
    # outputs are not sampled: sampling computes every output (reaction forces, contact
    # results, ...) at every step for nothing that reads them, 12 % of a step; and the
    # plant steps in a discrete update.
    plant, scene_graph = AddMultibodyPlant(
        MultibodyPlantConfig(time_step=scenario.time_step, discrete_contact_approximation="sap",
                             contact_model="point", use_sampled_output_ports=False), builder)
    # The floor, so that a dropped part lands somewhere; then the cell from its directives.
    _add_floor(plant)
    cell = add_cell(plant, scenario.models.directives, gripper_model=scenario.models.gripper_model,
                    color_offset=scenario.camera.color_offset_m)
    # The parts as free boxes where the scenario puts them; the obstacles welded.
    part_bodies = _add_parts(plant, scenario, assembly)
    identity = booked_identities(list(part_bodies), bodies or {})
    obstacle_bodies = _add_obstacles(plant, scenario)
    # The human's fastening: a weld to the base part per goal pose, inactive until fastened.
    fastening = _add_fastening(plant, assembly, part_bodies, identity)
    # The cups' couplings to the parts, slack until a cup grips.
    tcps = {arm: plant.GetFrameByName("tcp", gripper) for arm, (_, gripper) in cell.arms.items()}
    couplings = add_couplings(plant, tcps, part_bodies)
    plant.Finalize()
    handles = {name: _arm_handles(plant, name, *instances) for name, instances in cell.arms.items()}
    # Arm control: desired states to the plant's PD actuators, gravity compensated.
    _add_arm_control(builder, plant, handles)
    suction = _add_suction(builder, plant, scenario=scenario, assembly=assembly, handles=handles,
                           part_bodies=part_bodies, couplings=couplings)
    if scenario.camera.enabled and cameras:
        _add_cameras(builder, plant, scene_graph, scenario=scenario, torso=cell.torso, overview_camera=overview_camera)
    visualizer = None
    if meshcat is not None:
        visualizer = MeshcatVisualizer.AddToBuilder(
            builder, scene_graph, meshcat, MeshcatVisualizerParams(role=Role.kIllustration))
    builder.ExportOutput(plant.get_state_output_port(), "plant_state")
    builder.ExportOutput(plant.get_body_poses_output_port(), "body_poses")
    builder.ExportOutput(plant.get_contact_results_output_port(), "contact_results")
    builder.ExportOutput(scene_graph.get_query_output_port(), "query_object")
    diagram = builder.Build()
    diagram.set_name("workcell")
    return Station(diagram=diagram, plant=plant, scene_graph=scene_graph, scenario=scenario, assembly=assembly,
                   arms=handles, part_bodies=part_bodies, obstacle_bodies=obstacle_bodies, fastening=fastening,
                   suction=suction, meshcat=meshcat, visualizer=visualizer, table_top_z=scenario.table.top_z,
                   part_names=list(part_bodies), identity=identity)


def booked_identities(body_names: list, bodies: Mapping[str, str]) -> dict:
    """Body name -> the catalogue part it is booked as, for every one of ``body_names``:
    as ``bodies`` (part -> the body perceived as it) says; a body no part was perceived as
    by its own name, or where a perceived body took that, by a name no body took.

    Raises
    ------
    ValueError
        When ``bodies`` names a body that is not one of ``body_names``, or one body twice.
    """
    unknown = sorted(set(bodies.values()) - set(body_names))
    if unknown or len(set(bodies.values())) != len(bodies):
        raise ValueError(f"the perceived parts' bodies {dict(bodies)} are not one body each of {body_names}")
    identity = {body: part for part, body in bodies.items()}
    unseen = [body for body in body_names if body not in identity]
    untaken = [name for name in body_names if name not in bodies]
    identity.update({body: body for body in unseen if body in untaken})
    identity.update(zip([body for body in unseen if body not in identity],
                        [name for name in untaken if name not in unseen]))
    return {body: identity.get(body, body) for body in body_names}


def _add_floor(plant) -> None:
    floor = ProximityProperties()
    AddContactMaterial(dissipation=5.0, point_stiffness=POINT_STIFFNESS, friction=PART_FRICTION,
                       properties=floor)
    plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform(), HalfSpace(), "floor", floor)


def _add_parts(plant, scenario: Scenario, assembly: Assembly) -> dict:
    """Part name -> free body, at its scenario pose."""
    bodies = {}
    for name, pose in scenario.parts.items():
        spec = assembly.parts[name]
        body = (_add_mesh_part(plant, spec) if spec.shape == "mesh"
                else _add_box(plant, name, size=spec.size, color=spec.color, mass=spec.mass))
        plant.SetDefaultFloatingBaseBodyPose(body, part_start_pose(scenario, name))
        bodies[name] = body
    return bodies


def _add_obstacles(plant, scenario: Scenario) -> dict:
    """Obstacle name -> body welded to the world where it stands, with its shape's
    geometry (:mod:`workcell.obstacle_shapes`: a box, a mesh drawn as itself and colliding
    as its convex hull)."""
    bodies = {}
    for obstacle in scenario.obstacles:
        name = obstacle.name
        geometry = obstacle.shape.geometry(name, support_radius=CORNER_RADIUS)
        body = plant.AddRigidBody(name, _new_instance(plant, name), SpatialInertia.Zero())
        _register_visual(plant, body, name=name, shape=geometry.visual, color=OBSTACLE_COLOR,
                         shown_color=OBSTACLE_SHOWN_COLOR)
        properties = _contact_properties()
        plant.RegisterCollisionGeometry(body, RigidTransform(), geometry.collision, f"{name}_collision", properties)
        _register_supports(plant, body, name, geometry.supports, properties)
        plant.WeldFrames(plant.world_frame(), body.body_frame(),
                         _object_pose(obstacle.pose, obstacle.size[2], scenario.table.top_z))
        bodies[name] = body
    return bodies


def _add_fastening(plant, assembly: Assembly, part_bodies: dict, identity: dict) -> dict:
    """Body name -> [(X_BaseP, weld constraint id)]: a weld to the base part at each pose
    the body fits the goal of the part it is booked as (``identity``: body -> part) in
    (offsets are fixed once the plant is finalised), all inactive (see
    :meth:`Station.create_context`): the goal and its twins by the part's symmetry, and
    those of the goal at the base's other end, turned by the base's own symmetry (a
    camera cannot tell a box's two ends apart, nor can the human: the assembly is the
    same built on either)."""
    fastening: dict[str, list[tuple[RigidTransform, MultibodyConstraintId]]] = {}
    body_of = {part: body for body, part in identity.items()}
    if assembly.base not in body_of:
        return fastening
    base_body = part_bodies[body_of[assembly.base]]
    for name in assembly.goal:
        if name in body_of:
            body = body_of[name]
            fastening[body] = [(X_BaseP, plant.AddWeldConstraint(base_body, X_BaseP, part_bodies[body],
                                                                 RigidTransform()))
                               for X_BaseP in goal_twins(assembly, name)]
    return fastening


def goal_twins(assembly: Assembly, part: str) -> list:
    """Every pose of ``part`` in the base part's frame that fits its goal (RigidTransforms):
    the goal turned by the part's symmetries, at each of the base's symmetric twins."""
    base_turns = [0.0] if assembly.parts[assembly.base].yaw_symmetry == CONTINUOUS else \
        _symmetric_turns(assembly.parts[assembly.base])
    return [RigidTransform(RotationMatrix.MakeZRotation(base_turn)) @ assembly.goal[part]
            @ RigidTransform(RotationMatrix.MakeZRotation(turn))
            for base_turn in base_turns for turn in _symmetric_turns(assembly.parts[part])]


_ROUND_TURN_DEG = 5.0  # a round part is fastened as it lies, to this much


def _symmetric_turns(spec: PartSpec) -> list:
    """The turns about z (rad, in [0, 2 pi)) that map the part onto itself; a round part's
    every 5 degrees (weld offsets are fixed once the plant is finalised)."""
    assert spec.yaw_symmetry is not None, "set in PartSpec.__post_init__"
    order = round(360 / _ROUND_TURN_DEG) if spec.yaw_symmetry == CONTINUOUS else spec.yaw_symmetry
    return [2 * math.pi * k / order for k in range(order)]


def _arm_handles(plant, name: str, arm, gripper) -> ArmHandles:
    joints = [plant.get_joint(j) for j in plant.GetJointIndices(arm) if plant.get_joint(j).num_positions() == 1]
    return ArmHandles(name=name, arm=arm, gripper=gripper, base_frame=plant.GetFrameByName("base_link", arm),
                      tool0=plant.GetFrameByName("tool0", arm), tcp=plant.GetFrameByName("tcp", gripper),
                      joints=joints, position_indices=np.array([j.position_start() for j in joints]),
                      velocity_indices=np.array([j.velocity_start() for j in joints]))


def _add_arm_control(builder, plant, handles: dict) -> None:
    """Desired states to the plant's PD actuators, and the torques that cancel gravity on
    the arms (as the UR controller's payload model) as their feed-forward: Drake's
    gravity compensation of the whole plant, the arms' joints picked out of it."""
    gravity = builder.AddSystem(InverseDynamics(plant, InverseDynamics.InverseDynamicsMode.kGravityCompensation))
    gravity.set_name("gravity_compensation")
    builder.Connect(plant.get_state_output_port(), gravity.get_input_port_estimated_state())
    indices = np.concatenate([h.velocity_indices for h in handles.values()])
    pick = builder.AddSystem(MatrixGain(np.eye(plant.num_velocities())[indices]))
    builder.Connect(gravity.get_output_port_generalized_force(), pick.get_input_port())
    split = builder.AddSystem(Demultiplexer([6] * len(handles)))
    builder.Connect(pick.get_output_port(), split.get_input_port(0))
    for i, (name, h) in enumerate(handles.items()):
        builder.ExportInput(plant.get_desired_state_input_port(h.arm), f"{name}.desired_state")
        builder.Connect(split.get_output_port(i), plant.get_actuation_input_port(h.arm))


def _add_suction(builder, plant, *, scenario: Scenario, assembly: Assembly, handles: dict,
                 part_bodies: dict, couplings: dict) -> Suction:
    cups = [SuctionCup(name, handles[name].tcp.body().index(), handles[name].tcp.GetFixedPoseInBodyFrame())
            for name in ARMS]
    parts = [HeldPart.of(assembly.parts[n], body.index()) for n, body in part_bodies.items()]
    held_state = HeldState(builder, len(cups))
    builder.ExportOutput(held_state.held_output(), "held")
    return Suction(plant, cups=cups, parts=parts, couplings=couplings, held_state=held_state,
                   time_step=scenario.time_step, params=scenario.gripper.suction_params())


def _add_cameras(builder, plant, scene_graph, *, scenario: Scenario, torso, overview_camera: bool) -> None:
    """The head camera (depth, registered colour, labels), the colour camera beside it
    (through its lens, when the camera's profile has one), their noise, and optionally
    the overview camera."""
    camera = scenario.camera
    profile = camera.profile
    scene_graph.AddRenderer(RENDERER_NAME, MakeRenderEngineVtk(RenderEngineVtkParams()))
    sensor = _add_sensor(builder, plant, scene_graph, frame=plant.GetFrameByName("camera_optical", torso),
                         cameras=make_cameras(camera), name="head_camera")
    builder.ExportOutput(sensor.color_image_output_port(), "color_image_ideal")
    builder.ExportOutput(sensor.depth_image_32F_output_port(), "depth_image_ideal")
    builder.ExportOutput(sensor.label_image_output_port(), "label_image")
    # The camera's own colour camera, beside the depth camera (its depth is never read).
    lens = profile.color_distortion
    color_width, color_height = camera.color_width, camera.color_height
    pinhole = CameraModel(camera.color_focal_px, camera.color_focal_px, color_width / 2, color_height / 2,
                          np.eye(4))
    margin = 0 if lens is None else render_margin(pinhole, lens, color_width, color_height)
    hd_sensor = _add_sensor(builder, plant, scene_graph, frame=plant.GetFrameByName("color_optical", torso),
                            cameras=make_color_camera(camera, margin), name="color_camera")
    hd_port = hd_sensor.color_image_output_port()
    if lens is not None:
        distort = builder.AddSystem(Distort(pinhole, lens, width=color_width, height=color_height, margin=margin))
        distort.set_name("color_lens")
        builder.Connect(hd_port, distort.get_input_port(0))
        hd_port = distort.get_output_port(0)
    if overview_camera:
        _add_overview_camera(builder, scene_graph)
    noise_model = profile.depth_noise(camera.focal_px)
    depth = sensor.depth_image_32F_output_port()
    if camera.noise:
        noise = builder.AddSystem(DepthNoise(camera.width, camera.height, scenario.seed, noise_model))
        noise.set_name("depth_noise")
        builder.Connect(depth, noise.get_input_port(0))
        depth = noise.get_output_port(0)
    builder.ExportOutput(depth, "depth_image")
    for port, size, stream, name in (
            (sensor.color_image_output_port(), (camera.width, camera.height), 1, "color_image"),
            (hd_port, (color_width, color_height), 2, "color_image_hd")):
        if camera.noise:
            noise = builder.AddSystem(ColorNoise(*size, scenario.seed, noise_model, stream=stream))
            noise.set_name(f"{name}_noise")
            builder.Connect(port, noise.get_input_port(0))
            port = noise.get_output_port(0)
        builder.ExportOutput(port, name)


def _add_overview_camera(builder, scene_graph) -> None:
    """A camera looking at the whole cell from the front left (output ``overview_image``)."""
    info = CameraInfo(width=960, height=720, fov_y=math.radians(45))
    core = RenderCameraCore(RENDERER_NAME, info, ClippingRange(0.05, 20.0), RigidTransform())
    overview = builder.AddSystem(RgbdSensor(
        scene_graph.world_frame_id(), _look_at(OVERVIEW_EYE, OVERVIEW_TARGET),
        ColorRenderCamera(core, False), DepthRenderCamera(core, DepthRange(0.1, 19.0))))
    overview.set_name("overview_camera")
    builder.Connect(scene_graph.get_query_output_port(), overview.query_object_input_port())
    builder.ExportOutput(overview.color_image_output_port(), "overview_image")
