"""Collision verification of a planned motion on the full cell, exact between samples.

The checker's plant holds the torso, the table, both arms with their grippers (the
robot), every part as a free box and every obstacle welded. Drake's
``SceneGraphCollisionChecker`` measures the robot's clearance (arm against table, parts,
obstacles, the other arm and itself); the part held between grasp and release is added
to the gripper's body as a box (the checker reports robot-involved pairs only), and its
free box is moved out of the way meanwhile.

Certification between samples is conservative advancement: no point of the robot moves
more than ``sum_j R_j |dq_j|`` between two configurations, ``R_j`` bounding the distance
of any robot geometry outboard of joint j from its axis (:data:`JOINT_REACH`). An
interval whose motion bound is less than the clearances at its two ends is free; any
other is split in time until it is certified free or a sample touches (clearance below
zero), so a thin obstacle between two samples is still found. Expected contacts are
exempt: the cup with the pick object while within ``contact_zone`` of the grasp, and the
held part with the place object (and the cup with the placed part) within it of the
release.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import Box
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.tree import SpatialInertia, UnitInertia
from pydrake.planning import RobotDiagramBuilder, SceneGraphCollisionChecker

import models
from models import resolve
from workcell.assembly import ARMS

__all__ = ["CellChecker", "Contact", "JOINT_REACH", "motion_bound"]

# m: the farthest robot geometry outboard of each UR10 joint from that joint's axis, with
# the gripper (0.12 m past the flange) and a held part up to 0.22 m across.
JOINT_REACH = np.array([1.95, 1.85, 1.30, 0.70, 0.55, 0.40])
_PARK = RigidTransform([0.0, 0.0, -10.0])  # where a held part's free box waits


@dataclass(frozen=True)
class Contact:
    """The closest pair at one time of a motion."""

    time: float
    distance: float
    robot_body: str
    other_body: str


@dataclass
class CellChecker:
    """A collision checker of one scene (parts and obstacles as :class:`SceneObject`)."""

    checker: object
    plant: object
    context: object
    arm_instances: dict
    part_bodies: dict
    gripper_bodies: dict
    part_poses: dict = field(default_factory=dict)
    influence: float = 0.3

    @staticmethod
    def build(scenario, parts: dict, obstacles: list, influence: float = 0.3) -> "CellChecker":
        builder = RobotDiagramBuilder(time_step=0.0)
        plant = builder.plant()
        parser = builder.parser()
        models.add_package(parser)

        def load(url, prefix=None):
            from pydrake.multibody.parsing import Parser

            scoped = Parser(plant, prefix) if prefix else parser
            models.add_package(scoped)
            (instance,) = scoped.AddModels(str(resolve(url)))
            return instance

        torso = load(scenario.models.torso)
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("torso", torso))
        table = load(scenario.models.table)
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("table", table))
        arm_instances, gripper_bodies = {}, {}
        for arm in ARMS:
            robot = load(scenario.models.arm, prefix=arm)
            gripper = load(scenario.models.gripper, prefix=arm)
            plant.WeldFrames(plant.GetFrameByName(f"{arm}_arm_mount", torso), plant.GetFrameByName("base_link", robot))
            plant.WeldFrames(plant.GetFrameByName("tool0", robot), plant.GetFrameByName("gripper_body", gripper))
            arm_instances[arm] = (robot, gripper)
            gripper_bodies[arm] = [plant.get_body(b) for b in plant.GetBodyIndices(gripper)]
        part_bodies = {}
        for name, obj in parts.items():
            instance = plant.AddModelInstance(f"part_{name}")
            body = plant.AddRigidBody(name, instance, SpatialInertia(1.0, np.zeros(3), UnitInertia.SolidBox(*obj.size)))
            plant.RegisterCollisionGeometry(body, RigidTransform(), Box(*obj.size), f"{name}_box",
                                            _proximity())
            part_bodies[name] = body
        for k, obj in enumerate(obstacles):
            instance = plant.AddModelInstance(f"obstacle_{k}")
            body = plant.AddRigidBody(f"obstacle_{k}", instance, SpatialInertia(1.0, np.zeros(3), UnitInertia.SolidBox(*obj.size)))
            plant.RegisterCollisionGeometry(body, RigidTransform(), Box(*obj.size), f"obstacle_{k}_box", _proximity())
            plant.WeldFrames(plant.world_frame(), body.body_frame(), _pose(obj))
        plant.Finalize()
        diagram = builder.Build()
        robots = [instance for pair in arm_instances.values() for instance in pair]
        checker = SceneGraphCollisionChecker(model=diagram, robot_model_instances=robots,
                                             edge_step_size=0.05, env_collision_padding=0.0,
                                             self_collision_padding=0.0)
        context = plant.CreateDefaultContext()
        out = CellChecker(checker=checker, plant=plant, context=context, arm_instances=arm_instances,
                          part_bodies=part_bodies, gripper_bodies=gripper_bodies, influence=influence)
        for name, obj in parts.items():
            out.part_poses[name] = _pose(obj)
        return out

    def configuration(self, q_arms: dict, part_poses: dict | None = None) -> np.ndarray:
        """The full plant configuration for both arms' joints and the parts' poses."""
        for arm, q in q_arms.items():
            self.plant.SetPositions(self.context, self.arm_instances[arm][0], np.asarray(q, dtype=float))
        for name, body in self.part_bodies.items():
            X = (part_poses or {}).get(name, self.part_poses[name])
            self.plant.SetFreeBodyPose(self.context, body, X)
        return self.plant.GetPositions(self.context).copy()

    def hold(self, arm: str, part: str, X_TP: RigidTransform, size) -> None:
        """Attach the held part's box to the gripper (pose ``X_TP`` in the TCP frame)."""
        tcp = self.plant.GetFrameByName("tcp", self.arm_instances[arm][1])
        X_BP = tcp.GetFixedPoseInBodyFrame() @ X_TP
        self.checker.AddCollisionShapeToBody("held", tcp.body(), Box(*size), X_BP)

    def release(self) -> None:
        self.checker.RemoveAllAddedCollisionShapes("held")

    def clearance(self, q: np.ndarray, exempt: set, moving: str) -> tuple:
        """The closest non-exempt pairs within the influence distance (else that distance).

        Returns ``(distance, robot body, other body, inboard)`` of the closest pair that
        the moving arm's whole motion can close, and the same for the closest pair within
        the moving arm itself; ``inboard`` is the joint count up to that pair's inner body,
        so that only the joints beyond it can close it (see :func:`motion_bound`).
        """
        result = self.checker.CalcRobotClearance(q, self.influence)
        world = (self.influence, "", "", 0)
        own = (self.influence, "", "", 0)
        for distance, robot, other in zip(result.distances(), result.robot_indices(), result.other_indices()):
            robot_body, other_body = self.plant.get_body(robot), self.plant.get_body(other)
            a, b = robot_body.name(), other_body.name()
            if (a, b) in exempt or (b, a) in exempt:
                continue
            same_arm = (self._arm_of(robot_body) == moving and self._arm_of(other_body) == moving)
            if same_arm:
                inboard = min(_LINK_JOINTS.get(a, 6), _LINK_JOINTS.get(b, 6))
                if distance < own[0]:
                    own = (float(distance), a, b, inboard)
            elif distance < world[0]:
                world = (float(distance), a, b, 0)
        return world, own

    def _arm_of(self, body) -> str | None:
        for arm, instances in self.arm_instances.items():
            if body.model_instance() in instances:
                return arm
        return None


# Joints between the arm's base and each link (the gripper rides on the last).
_LINK_JOINTS = {"base_link": 0, "shoulder_link": 1, "upper_arm_link": 2, "forearm_link": 3,
                "wrist_1_link": 4, "wrist_2_link": 5, "wrist_3_link": 6}


def motion_bound(dq: np.ndarray, inboard: int = 0) -> float:
    """How far any robot point beyond joint ``inboard`` can move for joint changes ``dq``."""
    return float(JOINT_REACH[inboard:] @ np.abs(dq[inboard:]))


def _proximity():
    from pydrake.geometry import ProximityProperties

    return ProximityProperties()


def _pose(obj) -> RigidTransform:
    return RigidTransform(RollPitchYaw(0.0, 0.0, float(obj.yaw)), np.asarray(obj.position, dtype=float))


def park() -> RigidTransform:
    return _PARK
