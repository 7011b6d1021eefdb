"""Collision verification of a planned motion on the full cell, exact between samples.

The checker's plant holds the torso, the table, both arms with their grippers (the
robot), every part as a free body and every obstacle welded. A part is its box, or, when
the catalogue gives it as a mesh, the mesh's convex pieces (Drake ``Convex``: its hull, or
an L-bracket's arms, its notch free). Drake's
``SceneGraphCollisionChecker`` measures the robot's clearance (arm against table, parts,
obstacles, the other arm and itself); the part held between grasp and release is added
to the gripper's body as those same shapes (the checker reports robot-involved pairs
only), and its free body is moved out of the way meanwhile. An obstacle is its box
grown by :data:`OBSTACLE_PADDING`: a clearance to it is measured to that. What an obstacle
hides from the camera (:mod:`verify.unseen`) is a body of its own, ``hidden_by_<obstacle>``,
not grown.

Certification between samples is conservative advancement: no point of a robot body b
moves more than ``sum_k R_k(b) |dq_k|`` between two configurations, ``R_k(b)`` bounding
the distance of b's geometry from joint k's axis (the joint offsets between them plus
b's extent, :meth:`CellChecker.reach`; relative to an inner link of the same arm only the
joints between the two count). An interval is free when every body's bound is less than
its clearances at the two ends (and every pair's within the arm); any other is split in
time until it is certified free or a sample touches (clearance below zero), so a thin
obstacle between two samples is still found. A body or pair beyond the influence
distance (:data:`INFLUENCE_DISTANCE`) counts that as its clearance. Expected contacts are
exempt: the cup with the pick object while within ``contact_zone`` of the grasp, and the
held part with the place object (and the cup with the placed part) within it of the
release.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping, Sequence
from dataclasses import KW_ONLY, dataclass, field
from typing import cast

import numpy as np
from numpy.typing import NDArray
from pydrake.geometry import (
    Box,
    Capsule,
    CollisionFilterDeclaration,
    Convex,
    Cylinder,
    GeometrySet,
    ProximityProperties,
    QueryObject,
    Role,
    Sphere,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import BodyIndex, SpatialInertia, UnitInertia
from pydrake.planning import RobotDiagramBuilder, SceneGraphCollisionChecker
from pydrake.systems.framework import Context

from verify.unseen import hidden_body_name, hidden_volume, hiding_obstacle
from workcell.cell import add_cell
from workcell.objects import PlacedBox, upright_pose
from workcell.poses import FloatVector
from workcell.scenario import Scenario

__all__ = ["CellChecker", "ArmClearance", "Contact", "INFLUENCE_DISTANCE", "OBSTACLE_PADDING"]

# m: the distance within which the checker measures each pair of bodies. The cost of a
# query grows with the pairs within it (some 55 at 0.3 m, 14 at 0.15 m); at 0.15 m the
# samples 50 ms apart are still certified free between them as often as at 0.3 m.
INFLUENCE_DISTANCE = 0.15
# Where a held part's free box waits.
_PARK = RigidTransform([0.0, 0.0, -10.0])  # type: ignore[call-overload]  # pydrake's stub lacks the (list) overload
# m: what the robot keeps from an obstacle (a perceived tool) beyond touching it. The
# obstacle's box is grown by this on every side: perception measures a tool to about
# 2 mm and up to 4 mm short on a side it cannot see, and a verified motion that passed
# a tool by 0.5 mm touched it in the simulator (its tracking). Parts are not grown:
# a part is set down millimetres beside another by design.
OBSTACLE_PADDING = 0.005


@dataclass(frozen=True)
class Contact:
    """The closest pair at one time of a motion."""

    time: float
    distance: float
    robot_body: str
    other_body: str


@dataclass(frozen=True)
class ArmClearance:
    """The moving arm's clearances at one configuration (:meth:`CellChecker.clearance`),
    over its m robot bodies (the links, the gripper and a held part on it).

    Attributes
    ----------
    arm : str
        The moving arm.
    world : array, shape (m,)
        Each body's smallest distance (m) to anything not of the arm; the influence
        distance where nothing is nearer.
    other : array of int, shape (m,)
        The body index of what that is, -1 where nothing is within the influence distance.
    own : array, shape (m, m)
        Distances between the arm's bodies, pair (i, j) at i < j; the influence distance
        where the pair is farther or filtered.
    bodies : array of int, shape (m,)
        The bodies' indices in the checker's plant.
    names : list of str
        Body names by body index.
    influence : float
        m, the distance beyond which nothing is measured.
    across_body, across_other, across_distance : arrays, shape (p,)
        Every pair within the influence distance of a body of the arm (its place among
        the arm's bodies, int) and a body not of the arm (its body index, int), with its
        distance (m): what :mod:`verify.clearance_groups` sorts by what the arm passes.
    """

    arm: str
    _: KW_ONLY
    world: NDArray[np.float64]
    other: NDArray[np.intp]
    own: NDArray[np.float64]
    bodies: NDArray[np.intp]
    names: list[str]  # by int(body index)
    influence: float
    across_body: NDArray[np.intp] = field(default_factory=lambda: np.zeros(0, dtype=np.intp))
    across_other: NDArray[np.intp] = field(default_factory=lambda: np.zeros(0, dtype=np.intp))
    across_distance: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    hidden_body: NDArray[np.intp] = field(default_factory=lambda: np.zeros(0, dtype=np.intp))
    hidden_other: NDArray[np.intp] = field(default_factory=lambda: np.zeros(0, dtype=np.intp))
    hidden_distance: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))

    def hidden_entries(self) -> list[tuple[float, str, str]]:
        """(distance, robot body name, hidden body name) of each body of the arm inside
        what an obstacle hides from the camera (distance below zero: how deep)."""
        return [(float(d), self.names[self.bodies[b]], self.names[o])
                for b, o, d in zip(self.hidden_body, self.hidden_other, self.hidden_distance) if d < 0]

    def nearest(self) -> list[tuple[float, str, str]]:
        """(distance, robot body name, other body name) of each body with something
        within the influence distance."""
        return [(float(self.world[i]), self.names[self.bodies[i]], self.names[self.other[i]])
                for i in np.flatnonzero(self.other >= 0)]

    def pairs(self) -> list[tuple[float, str, str]]:
        """(distance, body name, body name) of each pair of the arm's bodies within the
        influence distance of each other."""
        i, j = np.nonzero(np.triu(self.own < self.influence, 1))
        return [(float(self.own[a, b]), self.names[self.bodies[a]], self.names[self.bodies[b]]) for a, b in zip(i, j)]


@dataclass(kw_only=True)
class CellChecker:
    """A collision checker of one scene (parts and obstacles as :class:`SceneObject`)."""

    checker: SceneGraphCollisionChecker
    plant: MultibodyPlant
    context: Context
    arm_instances: dict
    part_bodies: dict
    gripper_bodies: dict
    part_poses: dict = field(default_factory=dict)
    influence: float = INFLUENCE_DISTANCE
    obstacle_padding: float = OBSTACLE_PADDING  # m every obstacle's box is grown by
    extent: dict = field(default_factory=dict)  # robot body index -> geometry extent (m)
    _query_context: Context | None = None  # for part_clearance, made on first use
    _query_filter: tuple = (None, None)  # (the part it measures, its filter declaration's id)
    _geometry_names: dict = field(default_factory=dict)  # geometry id -> body name, in the query context
    _part_geometries: dict = field(default_factory=dict)  # part name -> its collision geometry ids
    part_shapes: dict = field(default_factory=dict)  # part name -> [(shape, pose in the part's frame)]
    body_names: list = field(default_factory=list)  # by int(body index)
    body_indices: dict = field(default_factory=dict)  # body name -> int(body index) of each body of that name
    # Per arm, made once in build: its robot bodies (int body indices, shape (m,)), where
    # each stands among them (shape (num_bodies,), -1: not the arm's), their reach_row
    # (m, 6) and pair_reach_row (m, m, 6).
    arm_bodies: dict = field(default_factory=dict)
    local_index: dict = field(default_factory=dict)
    arm_reach: dict = field(default_factory=dict)
    arm_pair_reach: dict = field(default_factory=dict)
    _reach_rows: dict = field(default_factory=dict)  # body or (inner, outer) pair -> shape (6,)
    # For configuration(), made once in build: the scene's configuration (num_positions,),
    # each arm's joints' position indices (6,), each part's first free-body position.
    _layout: tuple | None = None
    _positions: dict = field(default_factory=dict)  # id(pose) -> (pose, free body positions)
    # Per moving arm, made once in build: the checker's collision filters with every pair
    # that holds no body of that arm filtered (the resting arm against the world and
    # itself: a clearance query reports only the moving arm's pairs), and which is active.
    _moving_filters: dict = field(default_factory=dict)
    _filtered_for: str | None = None
    # Per moving arm: ArmClearance's world, other and own with nothing near (copied per
    # query); the exempt pairs' masks by set (_exempt_pairs).
    _nothing_near: dict = field(default_factory=dict)
    _exempt_masks: dict = field(default_factory=dict)
    _kinds: list = field(default_factory=list)  # body_kinds(), made on first use
    obstacle_names: dict = field(default_factory=dict)  # body name (obstacle_k) -> the scene's name of it
    _hidden: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))  # by int(body index)

    @staticmethod
    def build(scenario: Scenario, parts: Mapping[str, PlacedBox], obstacles: Sequence[PlacedBox],
              influence: float = INFLUENCE_DISTANCE,
              obstacle_padding: float = OBSTACLE_PADDING) -> "CellChecker":
        """The checker of a scene: the cell, ``parts`` (name -> SceneObject) as free
        bodies, ``obstacles`` (SceneObject) welded, each grown by ``obstacle_padding`` (m)
        on every side."""
        builder = RobotDiagramBuilder(time_step=0.0)
        plant = builder.plant()
        arm_instances = add_cell(plant, scenario.models.directives, parser=builder.parser(),
                                 gripper_model=scenario.models.gripper_model).arms
        gripper_bodies = {arm: [plant.get_body(b) for b in plant.GetBodyIndices(gripper)]
                          for arm, (_, gripper) in arm_instances.items()}
        part_bodies, part_shapes = {}, {}
        catalogue = scenario.assembly.parts
        for name, obj in parts.items():
            instance = plant.AddModelInstance(f"part_{name}")
            body = plant.AddRigidBody(name, instance, SpatialInertia(1.0, np.zeros(3), UnitInertia.SolidBox(*obj.size)))  # type: ignore[arg-type]  # pydrake's stub: ndarray[float64[m, 1]] fits no array
            part_shapes[name] = part_shapes_of(catalogue.get(name), name, obj.size)
            for i, (shape, X_PG) in enumerate(part_shapes[name]):
                suffix = "" if i == 0 else f"_{i}"
                plant.RegisterCollisionGeometry(body, X_PG, shape, f"{name}_shape{suffix}", _proximity())
            part_bodies[name] = body
        for k, obj in enumerate(obstacles):
            instance = plant.AddModelInstance(f"obstacle_{k}")
            body = plant.AddRigidBody(f"obstacle_{k}", instance, SpatialInertia(1.0, np.zeros(3), UnitInertia.SolidBox(*obj.size)))  # type: ignore[arg-type]  # pydrake's stub: ndarray[float64[m, 1]] fits no array
            padded = np.asarray(obj.size, dtype=float) + 2 * obstacle_padding
            plant.RegisterCollisionGeometry(body, RigidTransform(), Box(*padded), f"obstacle_{k}_box", _proximity())
            plant.WeldFrames(plant.world_frame(), body.body_frame(), upright_pose(obj))
            seen_from = getattr(obj, "seen_from", None)
            if seen_from is not None:
                hidden = plant.AddRigidBody(hidden_body_name(f"obstacle_{k}"), plant.AddModelInstance(f"obstacle_{k}_hidden"),
                                            SpatialInertia(1.0, np.zeros(3), UnitInertia.SolidSphere(1.0)))  # type: ignore[arg-type]  # pydrake's stub: ndarray[float64[m, 1]] fits no array
                plant.RegisterCollisionGeometry(hidden, RigidTransform(),
                                                Convex(hidden_volume(obj, seen_from).T, f"obstacle_{k}_hidden"),  # type: ignore[arg-type]  # pydrake's stub: ndarray[float64[m, 1]] fits no array
                                                f"obstacle_{k}_hidden", _proximity())
                plant.WeldFrames(plant.world_frame(), hidden.body_frame(), RigidTransform())
        plant.Finalize()
        diagram = builder.Build()
        robots = [instance for pair in arm_instances.values() for instance in pair]
        checker = SceneGraphCollisionChecker(model=diagram, robot_model_instances=robots,  # type: ignore[call-arg]  # pydrake's stub lacks the keyword constructor
                                             edge_step_size=0.05, env_collision_padding=0.0,
                                             self_collision_padding=0.0)
        context = plant.CreateDefaultContext()
        robot_bodies = [plant.get_body(b) for instance in robots for b in plant.GetBodyIndices(instance)]
        extent = _extents(plant, diagram, robot_bodies)
        for arm, grip in gripper_bodies.items():
            wrist = plant.GetBodyByName("wrist_3_link", arm_instances[arm][0])
            for body in grip:  # the gripper and a held part, about the wrist's frame
                offset = np.linalg.norm(plant.CalcRelativeTransform(plant.CreateDefaultContext(), wrist.body_frame(),
                                                                    body.body_frame()).translation())
                extent[body.index()] = offset + extent[body.index()] + HELD_PART_ALLOWANCE
        out = CellChecker(checker=checker, plant=plant, context=context, arm_instances=arm_instances,
                          part_bodies=part_bodies, gripper_bodies=gripper_bodies, influence=influence,
                          obstacle_padding=obstacle_padding, extent=extent, part_shapes=part_shapes)
        for name, obj in parts.items():
            out.part_poses[name] = upright_pose(obj)
        out.obstacle_names = {f"obstacle_{k}": str(getattr(obj, "name", f"obstacle_{k}"))
                              for k, obj in enumerate(obstacles)}
        out.body_names = [plant.get_body(BodyIndex(i)).name() for i in range(plant.num_bodies())]
        out._hidden = np.array([hiding_obstacle(name) is not None for name in out.body_names])
        for i, name in enumerate(out.body_names):
            out.body_indices.setdefault(name, []).append(i)
        for name, body in part_bodies.items():
            plant.SetFreeBodyPose(context, body, out.part_poses[name])
        position = np.arange(plant.num_positions(), dtype=float)
        out._layout = (plant.GetPositions(context).copy(),
                       {arm: plant.GetPositionsFromArray(instances[0], position).astype(int)  # type: ignore[arg-type]  # pydrake's stub: ndarray[float64[m, 1]] fits no array
                        for arm, instances in arm_instances.items()},
                       {name: body.floating_positions_start() for name, body in part_bodies.items()})
        nominal = checker.GetNominalFilteredCollisionMatrix()
        for arm in arm_instances:
            own = np.array([out._arm_of(plant.get_body(BodyIndex(i))) == arm for i in range(plant.num_bodies())])
            bodies = np.array([i for i in np.flatnonzero(own) if BodyIndex(int(i)) in extent])
            out.arm_bodies[arm] = bodies
            out.local_index[arm] = np.full(plant.num_bodies(), -1)
            out.local_index[arm][bodies] = np.arange(len(bodies))
            out.arm_reach[arm] = np.array([out.reach_row(BodyIndex(int(i))) for i in bodies])
            out.arm_pair_reach[arm] = np.array([[out.pair_reach_row(BodyIndex(int(i)), BodyIndex(int(j)))
                                                 for j in bodies] for i in bodies])
            filters = nominal.copy()
            filters[np.outer(~own, ~own) & (filters == 0)] = 1
            out._moving_filters[arm] = filters
            m = len(bodies)
            out._nothing_near[arm] = (np.full(m, influence), np.full(m, -1), np.full((m, m), influence))
        return out

    def configuration(self, q_arms: Mapping[str, NDArray[np.float64]],
                      part_poses: Mapping[str, RigidTransform] | None = None,
                      base: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
        """The full plant configuration, array shape (num_positions,), for both arms'
        joints (``q_arms``: arm -> array shape (6,)) and the parts' poses (``part_poses``:
        part -> RigidTransform; the scene's poses for the others), or ``base`` (such a
        configuration) with those changed.

        Written into a copy of the scene's configuration, not through the plant: setting
        five free bodies' poses on the plant cost a third of a clearance query's time."""
        assert self._layout is not None, "made in build"
        scene, arms, parts = self._layout
        q = (scene if base is None else base).copy()
        for arm, q_arm in q_arms.items():
            q[arms[arm]] = q_arm
        for name, X in (part_poses or {}).items():
            if name in parts:
                q[parts[name]: parts[name] + 7] = self._free_body_positions(X)
        return q

    def _free_body_positions(self, X: RigidTransform) -> np.ndarray:
        """A free body's positions (qw, qx, qy, qz, x, y, z), shape (7,), at pose ``X``, as
        the plant sets them; remembered for the poses a verification passes again and again."""
        hit = self._positions.get(id(X))
        if hit is None or hit[0] is not X:
            if len(self._positions) > 256:
                self._positions.clear()
            hit = (X, np.r_[X.rotation().ToQuaternion().wxyz(), X.translation()])
            self._positions[id(X)] = hit
        return hit[1]

    def hold(self, arm: str, part: str, X_TP: RigidTransform, size: FloatVector) -> None:
        """Attach the held part's shapes to the gripper (pose ``X_TP`` in the TCP frame): the
        part's own (a mesh part's convex pieces), or a box of ``size`` for a part the checker
        was not built with."""
        tcp = self.plant.GetFrameByName("tcp", self.arm_instances[arm][1])
        for shape, X_PG in self.part_shapes.get(part, [(Box(*size), RigidTransform())]):
            self.checker.AddCollisionShapeToBody("held", tcp.body(), shape, tcp.GetFixedPoseInBodyFrame() @ X_TP @ X_PG)

    def release(self) -> None:
        self.checker.RemoveAllAddedCollisionShapes("held")

    def part_clearance(self, part: str, q: NDArray[np.float64], ignore: Collection[str]) -> tuple[float, str]:
        """(distance m, the other body's name) of ``part``'s own box at configuration ``q``
        to the nearest body within the influence distance that is not in ``ignore``
        (body names); (influence, "") when nothing is that near.

        A direct signed-distance query on the checker's scene (not the checker's robot
        clearance, which counts a held part as a shape of the gripper): what the held
        part itself keeps from the world. ``q`` puts the part where it is held.
        """
        # A context of the model itself: the checker's own contexts filter every pair of
        # bodies that are not robot, the held part against the table among them. In it,
        # every pair without this part is filtered (the query measures the part's only).
        model = self.checker.model()
        if self._query_context is None:
            self._query_context = model.CreateDefaultContext()
            inspector = model.scene_graph().model_inspector()
            self._geometry_names = {g: self.plant.GetBodyFromFrameId(inspector.GetFrameId(g)).name()
                                    for g in inspector.GetAllGeometryIds(Role.kProximity)}
        own = self._part_geometries.get(part)
        if own is None:
            own = self._part_geometries[part] = frozenset(self.plant.GetCollisionGeometriesForBody(self.part_bodies[part]))
        if self._query_filter[0] != part:
            manager = model.scene_graph().collision_filter_manager(
                model.scene_graph().GetMyMutableContextFromRoot(self._query_context))
            if self._query_filter[1] is not None:
                manager.RemoveDeclaration(self._query_filter[1])
            others = [g for g in self._geometry_names if g not in own]
            self._query_filter = (part, manager.ApplyTransient(
                CollisionFilterDeclaration().ExcludeWithin(GeometrySet(others))))
        model.plant().SetPositions(model.plant().GetMyMutableContextFromRoot(self._query_context), q)  # type: ignore[arg-type]  # pydrake's stub: ndarray[float64[m, 1]] fits no array
        query = cast(QueryObject, model.scene_graph().get_query_output_port().Eval(
            model.scene_graph().GetMyContextFromRoot(self._query_context)))
        best = (self.influence, "")
        for pair in query.ComputeSignedDistancePairwiseClosestPoints(self.influence):
            if pair.distance < best[0]:
                other = pair.id_B if pair.id_A in own else pair.id_A
                name = self._geometry_names[other]
                if name not in ignore and hiding_obstacle(name) is None:
                    best = (float(pair.distance), name)
        return best

    def clearance(self, q: NDArray[np.float64], exempt: Collection[tuple[str, str]], moving: str) -> "ArmClearance":
        """Distances of the moving arm's bodies within the influence distance at the
        configuration ``q``: each body's smallest to anything that is not that arm
        (table, parts, obstacles, the other arm) and each pair's within the arm
        (:class:`ArmClearance`; ``influence`` where nothing is that near). Exempt pairs
        (of body names) are left out.

        In arrays over the pairs the checker reports (some 50 at 0.3 m): a loop over them
        in Python would cost four tenths of a query's time."""
        if self._filtered_for != moving:
            self.checker.SetCollisionFilterMatrix(self._moving_filters[moving])
            self._filtered_for = moving
        result = self.checker.CalcRobotClearance(q, self.influence)  # type: ignore[arg-type]  # pydrake's stub: ndarray[float64[m, 1]] fits no array
        bodies = self.arm_bodies[moving]
        n = len(self.body_names)
        world, other, own = (array.copy() for array in self._nothing_near[moving])
        if result.size() == 0:
            return ArmClearance(moving, world=world, other=other, own=own, bodies=bodies, names=self.body_names,
                                influence=self.influence)
        distance = result.distances()
        robot = np.fromiter(map(int, result.robot_indices()), dtype=int, count=result.size())
        another = np.fromiter(map(int, result.other_indices()), dtype=int, count=result.size())
        if exempt:
            keep = ~self._exempt_pairs(exempt)[robot * n + another]
            distance, robot, another = distance[keep], robot[keep], another[keep]
        local = self.local_index[moving]
        a, b = local[robot], local[another]
        inside = (a >= 0) & (b >= 0)
        np.minimum.at(own, (np.minimum(a, b)[inside], np.maximum(a, b)[inside]), distance[inside])
        # A body of the moving arm against anything else (the resting arm reported as
        # the robot body of the pair: its sides swapped).
        across = (a >= 0) ^ (b >= 0)
        body = np.where(a >= 0, a, b)[across]
        partner = np.where(a >= 0, another, robot)[across]
        distance = distance[across]
        # What an obstacle hides is no body to keep clear of: it is reported apart.
        hidden = self._hidden[partner]
        hidden_body, hidden_other, hidden_distance = body[hidden], partner[hidden], distance[hidden]
        body, partner, distance = body[~hidden], partner[~hidden], distance[~hidden]
        if len(distance):
            order = np.lexsort((distance, body))
            sorted_body = body[order]
            first = np.empty(len(order), dtype=bool)  # the nearest of each body: its first
            first[0] = True
            np.not_equal(sorted_body[1:], sorted_body[:-1], out=first[1:])
            nearest = order[first]
            world[body[nearest]] = distance[nearest]
            other[body[nearest]] = partner[nearest]
        return ArmClearance(moving, world=world, other=other, own=own, bodies=bodies, names=self.body_names,
                            influence=self.influence, across_body=body, across_other=partner,
                            across_distance=distance, hidden_body=hidden_body, hidden_other=hidden_other,
                            hidden_distance=hidden_distance)

    def _exempt_pairs(self, exempt) -> np.ndarray:
        """Which ordered pairs of bodies (i, j) are exempt, at ``i * num_bodies + j``, array
        of bool shape (num_bodies ** 2,), for the ``exempt`` pairs of body names (either
        body may be a pair's robot side); remembered per set, as a verification asks for
        the same few sets again and again."""
        key = frozenset(exempt)
        mask = self._exempt_masks.get(key)
        if mask is None:
            n, index = len(self.body_names), self.body_indices
            mask = np.zeros(n * n, dtype=bool)
            for a, b in exempt:
                for i in index.get(a, ()):
                    for j in index.get(b, ()):
                        mask[i * n + j] = mask[j * n + i] = True
            if len(self._exempt_masks) > 64:
                self._exempt_masks.clear()
            self._exempt_masks[key] = mask
        return mask

    def body_kinds(self) -> list[str]:
        """What each body of the checker's plant is, by int(body index): ``torso``,
        ``table``, ``part``, ``obstacle``, ``hidden`` (what an obstacle hides from the
        camera), the arm it belongs to (``left``, ``right``: its
        links and gripper) or ``world``."""
        if not self._kinds:
            parts = {body.index() for body in self.part_bodies.values()}
            for i in range(self.plant.num_bodies()):
                body = self.plant.get_body(BodyIndex(i))
                instance = self.plant.GetModelInstanceName(body.model_instance())
                arm = self._arm_of(body)
                self._kinds.append(arm if arm is not None else "part" if body.index() in parts else
                                   "hidden" if hiding_obstacle(body.name()) is not None else
                                   "obstacle" if instance.startswith("obstacle_") else
                                   instance if instance in ("torso", "table") else "world")
        return self._kinds

    def _arm_of(self, body) -> str | None:
        for arm, instances in self.arm_instances.items():
            if body.model_instance() in instances:
                return arm
        return None

    def link_of(self, index: BodyIndex) -> int:
        """How many of its arm's joints move robot body ``index`` (0: the base)."""
        body = self.plant.get_body(index)
        return _LINK_JOINTS.get(body.name(), 6)

    def reach(self, index: BodyIndex, joint: int) -> float:
        """A bound on the distance from joint ``joint``'s axis (1-6) to any point of body
        ``index`` (and, on the gripper, of a held part): the joint offsets between them
        plus the body's extent about its frame."""
        link = self.link_of(index)
        return float(sum(_LINK_OFFSETS[joint - 1: link - 1]) + self.extent[index])

    def reach_row(self, index: BodyIndex) -> NDArray[np.float64]:
        """:meth:`reach` of robot body ``index`` for joints 1-6, zero for the joints that
        do not move it, shape (6,): ``reach_row @ |dq|`` bounds how far the body moves."""
        if index not in self._reach_rows:
            link = self.link_of(index)
            self._reach_rows[index] = np.array([self.reach(index, k) if k <= link else 0.0 for k in range(1, 7)])
        return self._reach_rows[index]

    def pair_reach_row(self, a: BodyIndex, b: BodyIndex) -> NDArray[np.float64]:
        """Like :meth:`reach_row` for the motion of body ``b`` relative to body ``a`` of the
        same arm (or the other way round): only the joints between the two count, shape (6,)."""
        key = (a, b)
        if key not in self._reach_rows:
            inner, outer = sorted((a, b), key=self.link_of)
            lo, hi = self.link_of(inner), self.link_of(outer)
            self._reach_rows[key] = np.array([self.reach(outer, k) if lo < k <= hi else 0.0 for k in range(1, 7)])
        return self._reach_rows[key]


# Joints between the arm's base and each link (the gripper rides on the last).
_LINK_JOINTS = {"base_link": 0, "shoulder_link": 1, "upper_arm_link": 2, "forearm_link": 3,
                "wrist_1_link": 4, "wrist_2_link": 5, "wrist_3_link": 6}
# m: from each joint's origin to the next one's (UR10 DH: d1, a2, a3, d4, d5).
_LINK_OFFSETS = (0.1273, 0.612, 0.5723, 0.163941, 0.1157)
HELD_PART_ALLOWANCE = 0.25  # m beyond the gripper's geometry for a held part (base part: 0.22)


def part_shapes_of(spec, name: str, size) -> list:
    """[(Drake shape, its pose in the part's frame)] of a part seen with bounding box
    ``size``: a box of that size, or, for a mesh part of the catalogue (``spec``, a
    :class:`workcell.assembly.PartSpec`), its convex pieces
    (:attr:`~workcell.assembly.PartSpec.collision_hulls`).

    A scene object's frame may be the part's turned by 90 degrees about z, its size
    listed length first (:func:`workcell.objects.canonical_box`): the pieces are turned back."""
    if spec is None or spec.shape != "mesh":
        return [(Box(*size), RigidTransform())]
    length, width = spec.size[:2]
    swapped = (size[0] >= size[1]) != (length >= width) and abs(length - width) > 0.02 * max(length, width)
    turn = RotationMatrix.MakeZRotation(-np.pi / 2 if swapped else 0.0)
    pieces = spec.collision_hulls if spec.collision_hulls is not None else (spec.hull,)
    return [(Convex(np.asarray(piece, float).T, name if i == 0 else f"{name}_{i}"), RigidTransform(turn, np.zeros(3)))  # type: ignore[arg-type]  # pydrake's stub: ndarray[float64[m, 1]] fits no array
            for i, piece in enumerate(pieces)]


def _shape_radius(shape) -> float:
    if isinstance(shape, Sphere):
        return shape.radius()
    if isinstance(shape, Capsule):
        return shape.length() / 2 + shape.radius()
    if isinstance(shape, Cylinder):
        return float(np.hypot(shape.length() / 2, shape.radius()))
    if isinstance(shape, Box):
        return float(np.linalg.norm([shape.width(), shape.depth(), shape.height()]) / 2)
    return 1.0  # unknown shapes: a generous bound


def _extents(plant, diagram, bodies) -> dict:
    """Body index -> the farthest collision geometry point from the body's frame (m)."""
    inspector = diagram.scene_graph().model_inspector()
    out = {}
    for body in bodies:
        r = 0.0
        for geometry in plant.GetCollisionGeometriesForBody(body):
            X = inspector.GetPoseInFrame(geometry)
            r = max(r, float(np.linalg.norm(X.translation())) + _shape_radius(inspector.GetShape(geometry)))
        out[body.index()] = r
    return out


def _proximity():
    return ProximityProperties()


def park() -> RigidTransform:
    return _PARK
