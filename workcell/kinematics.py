"""Kinematics of one arm with its gripper: forward kinematics and Drake IK for TCP poses.

Each :class:`ArmKinematics` holds a small plant with just the torso, that arm and its
gripper, from the cell's directives (:mod:`workcell.cell`), so IK does not carry the
rest of the cell. The TCP is the
centre of the cup face, its z axis out of the cup; "cup down" means TCP z along world -z.
"""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.solvers import Solve

from workcell import arm_poses
from workcell.assembly import ARMS
from workcell.cell import add_cell
from workcell.errors import UserError

__all__ = ["ArmKinematics", "IKError", "cup_down", "arm_kinematics"]


class IKError(UserError):
    """No joint configuration reaches the asked TCP pose within the tolerances."""


def cup_down(xyz, yaw: float = 0.0) -> RigidTransform:
    """TCP pose at ``xyz`` with the cup pointing straight down, turned by ``yaw`` (rad)."""
    R = RotationMatrix.MakeZRotation(yaw) @ RotationMatrix.MakeXRotation(np.pi)
    return RigidTransform(R, np.asarray(xyz, dtype=float))  # type: ignore[arg-type]  # pydrake's stub: ndarray[float64[m, 1]] fits no array


class ArmKinematics:
    """Forward and inverse kinematics of the ``arm`` ("left" or "right") of a scenario."""

    def __init__(self, model_files, arm: str):
        self.arm_name = arm
        plant = MultibodyPlant(0.0)
        robot, gripper = add_cell(plant, model_files.directives, arms=(arm,), table=False,
                                  gripper_model=model_files.gripper_model).arms[arm]
        plant.Finalize()
        self.plant = plant
        self.context = plant.CreateDefaultContext()
        self.tcp = plant.GetFrameByName("tcp", gripper)
        self.tool0 = plant.GetFrameByName("tool0", robot)
        self.base = plant.GetFrameByName("base_link", robot)
        self.lower = plant.GetPositionLowerLimits()
        self.upper = plant.GetPositionUpperLimits()

    def shoulder_position(self) -> np.ndarray:
        """World position of the shoulder joint's centre (the UR10's d1 above its base), (3,)."""
        return self.base.CalcPoseInWorld(self.context) @ np.array([0.0, 0.0, 0.1273])

    def tcp_pose(self, q) -> RigidTransform:
        """World pose of the TCP at joint positions ``q``, shape (6,)."""
        self.plant.SetPositions(self.context, np.asarray(q, dtype=float))  # type: ignore[arg-type]  # pydrake's stub: ndarray[float64[m, 1]] fits no array
        return self.tcp.CalcPoseInWorld(self.context)

    def track(self, poses: list, q0, position_tolerance: float = 1e-5,
              max_iterations: int = 10, damping: float = 1e-4) -> np.ndarray:
        """Differential IK along a TCP path: joints, shape (n, 6), for ``poses`` (n poses).

        Each sample starts from the previous solution and takes damped least-squares
        Newton steps on the 6-D pose error until the TCP is within
        ``position_tolerance`` (m, and the same in rad): the arm follows the TCP as it does
        when a person guides it, staying on its configuration branch.

        Raises
        ------
        IKError
            When a sample cannot be reached (out of reach or through a singularity).
        """
        plant, context = self.plant, self.context
        world = plant.world_frame()
        q = np.asarray(q0, dtype=float).copy()
        out = np.empty((len(poses), 6))
        for i, X_target in enumerate(poses):
            for _ in range(max_iterations):
                plant.SetPositions(context, q)  # type: ignore[arg-type]  # pydrake's stub: ndarray[float64[m, 1]] fits no array
                X = self.tcp.CalcPoseInWorld(context)
                rotation_error = (X_target.rotation() @ X.rotation().inverse()).ToAngleAxis()
                error = np.r_[rotation_error.angle() * rotation_error.axis(),
                              X_target.translation() - X.translation()]
                if np.max(np.abs(error)) < position_tolerance:
                    break
                J = plant.CalcJacobianSpatialVelocity(
                    context, JacobianWrtVariable.kQDot, self.tcp, np.zeros(3), world, world)  # type: ignore[arg-type]  # pydrake's stub: ndarray[float64[m, 1]] fits no array
                dq = J.T @ np.linalg.solve(J @ J.T + damping * np.eye(6), error)  # type: ignore[misc]  # pydrake's stub: its ndarray[float64[m, 1]] result is no array to numpy
                q = np.clip(q + dq, self.lower, self.upper)
            else:
                raise IKError(
                    f"{self.arm_name} arm: cannot follow the TCP path at sample {i} "
                    f"({np.round(X_target.translation(), 4).tolist()}): out of reach or through "
                    f"a singularity (pose error {np.max(np.abs(error)):.2g})"
                )
            out[i] = q
        return out

    def solve(self, X_WT: RigidTransform, q_seed, position_tolerance: float = 1e-4,
              angle_tolerance: float = 1e-3) -> np.ndarray:
        """Joint positions, shape (6,), that put the TCP at ``X_WT``, nearest ``q_seed``.

        The solver starts from ``q_seed``, then from the arm's working configuration
        (elbow up, cup down) pulled towards ``q_seed``.

        Raises
        ------
        IKError
            When the pose is out of reach within the tolerances (m, rad).
        """
        q_seed = np.asarray(q_seed, dtype=float)
        for start in (q_seed, arm_poses.WORK[self.arm_name]):
            q = self._solve_from(X_WT, q_seed, start, position_tolerance, angle_tolerance)
            if q is not None:
                return q
        p = X_WT.translation()
        raise IKError(
            f"{self.arm_name} arm: no configuration puts the TCP at "
            f"{np.round(p, 4).tolist()} (within {position_tolerance * 1000:g} mm, "
            f"{np.degrees(angle_tolerance):g} deg); the pose is out of the arm's reach"
        )

    def _solve_from(self, X_WT, q_seed, q_start, position_tolerance, angle_tolerance):
        ik = InverseKinematics(self.plant, self.plant.CreateDefaultContext())
        p = X_WT.translation()
        ik.AddPositionConstraint(self.tcp, np.zeros(3), self.plant.world_frame(),
                                 p - position_tolerance, p + position_tolerance)
        ik.AddOrientationConstraint(self.tcp, RotationMatrix(), self.plant.world_frame(),
                                    X_WT.rotation(), angle_tolerance)
        q = ik.q()
        ik.prog().AddQuadraticErrorCost(np.eye(6), q_seed, q)
        ik.prog().SetInitialGuess(q, q_start)
        result = Solve(ik.prog())
        return result.GetSolution(q) if result.is_success() else None


def arm_kinematics(models) -> dict:
    """ArmKinematics of both arms of a cell with ``models`` (a scenario's), by arm name."""
    return {arm: ArmKinematics(models, arm) for arm in ARMS}
