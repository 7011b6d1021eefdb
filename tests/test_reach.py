"""Each arm reaches, cup down, every part of the default scene and the assembly area,
with at least 10 cm of reach to spare (the target pushed 10 cm further from the arm's base
is still reachable)."""

import itertools

import numpy as np
import pytest
from pydrake.math import RigidTransform

from workcell import ArmKinematics, cup_down, grasp_pose
from workcell.arm_poses import WORK

SPARE = 0.10  # m


def targets(station, context):
    assembly = station.assembly
    out = {}
    for name in station.part_bodies:
        X = grasp_pose(station.part_pose(context, name), assembly.parts[name].height)
        out[f"grasp {name}"] = X
        out[f"above {name}"] = RigidTransform(X.rotation(), X.translation() + [0, 0, 0.12])
    X_WBase = station.part_pose(context, assembly.base)
    for name in assembly.goal:
        X = grasp_pose(assembly.goal_pose(name, X_WBase), assembly.parts[name].height)
        out[f"release {name}"] = X
    # The assembly area: 30 x 30 cm around the base, from the table to 12 cm above the
    # tallest part, the cup turned up to 45 degrees either way.
    base_xy = X_WBase.translation()[:2]
    for dx, dy, z, yaw in itertools.product((-0.15, 0.15), (-0.15, 0.15), (0.0, 0.18),
                                            (-np.pi / 4, np.pi / 4)):
        xyz = [base_xy[0] + dx, base_xy[1] + dy, station.table_top_z + 0.005 + z]
        out[f"area {dx:+.2f} {dy:+.2f} {z:.2f} {np.degrees(yaw):+.0f}"] = cup_down(xyz, yaw)
    return out


@pytest.mark.parametrize("arm", ["left", "right"])
def test_arm_reaches_parts_and_assembly_area_with_spare(default_station, default_scenario, arm):
    kinematics = ArmKinematics(default_scenario.models, arm)
    base = kinematics.base.CalcPoseInWorld(kinematics.context).translation()
    context = default_station.create_context()
    for label, X in targets(default_station, context).items():
        outward = X.translation()[:2] - base[:2]
        outward /= np.linalg.norm(outward)
        X_far = RigidTransform(X.rotation(), X.translation() + np.r_[SPARE * outward, 0.0])
        for X_target in (X, X_far):
            q = kinematics.solve(X_target, WORK[arm])
            X_reached = kinematics.tcp_pose(q)
            assert np.linalg.norm(X_reached.translation() - X_target.translation()) < 2e-4, label
            down = X_reached.rotation().col(2) @ [0, 0, -1]
            assert down > np.cos(np.radians(0.1)), label
