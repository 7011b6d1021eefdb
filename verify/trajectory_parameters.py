"""What the path-to-trajectory step of :mod:`verify.trajectory` is given and how it
refuses: its tolerances and limits (:class:`TrajectoryParameters`) and
:class:`PlanningError`."""

from __future__ import annotations

import math
from dataclasses import dataclass

from workcell.errors import UserError
from workcell.grippers import SUCTION_CUP

__all__ = ["PlanningError", "TrajectoryParameters"]


class PlanningError(UserError):
    """A path that cannot become a joint trajectory; the message says where and why."""


@dataclass(frozen=True)
class TrajectoryParameters:
    """Tolerances and limits of the path-to-trajectory step, with their defaults.

    position_tolerance : m, IK's TCP position tolerance (default 0.5 mm).
    angle_tolerance : rad, IK's orientation tolerance (default 0.5 deg).
    target_angle_tolerance : rad, the same at the grasp and the release and within
        ``contact_zone`` of them (default 0.05 deg): a cup tilted 0.5 deg there sets a side
        part down some 2 deg turned.
    contact_zone : m of TCP travel along the path before and after the grasp and the
        release (3 cm): where the cup comes down onto the part and lifts off it, and the
        held part onto its support. There, the cup keeps the grasp's (or the release's)
        orientation (:func:`verify.cup_orientation.steady_cup`) and the waypoints are
        solved within ``contact_position_tolerance`` (0.1 mm) and
        ``target_angle_tolerance``: a cup that comes down 0.5 deg tilted and wandering a
        millimetre sideways turns a side part some 2 deg as it touches it. (Waypoints added there to hold the TCP closer
        between them would make the timing slow the motion down by up to 2x: knots that
        close make the joint spline ring.)
    waypoint_tolerance : m, how far the path may be from its waypoints' polyline (1 mm).
    joint_path_tolerance : m, how far the TCP may stray from the path between two joint
        waypoints (their joint-space interpolation; 3 mm): where it strays farther, the
        path step halfway becomes a waypoint too.
    max_spacing : m, the most TCP travel between two waypoints (3 cm).
    max_joint_step : rad, the most a joint may turn between two waypoints (0.6 rad).
    velocity_scale, acceleration_scale : fractions of the UR10's limits to plan to.
    dwell : s, stillness at the grasp and the release.
    carry_acceleration : m/s^2, the most the TCP accelerates (each world axis) while it
        carries a part, or None (no limit but the joints'): keeps a heavy part's swing on
        the cup within bounds (set per part by :func:`verify.plan.plan_scene`).
    cup_spins : tuple of float
        Turns of the cup about its axis (rad) tried in turn while it holds the part when
        the arm cannot follow the path: those that seal alike
        (:attr:`workcell.grippers.Gripper.spins`; the round cup's by default).
    """

    position_tolerance: float = 0.0005
    angle_tolerance: float = math.radians(0.5)
    target_angle_tolerance: float = math.radians(0.05)
    contact_zone: float = 0.03
    contact_position_tolerance: float = 0.0001
    waypoint_tolerance: float = 0.001
    joint_path_tolerance: float = 0.003
    max_spacing: float = 0.03
    max_joint_step: float = 0.6
    velocity_scale: float = 0.5
    acceleration_scale: float = 0.5
    dwell: float = 0.3
    lever: float = 0.1
    carry_acceleration: float | None = None
    cup_spins: tuple[float, ...] = SUCTION_CUP.spins
