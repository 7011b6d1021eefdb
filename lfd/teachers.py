"""Simulated teachers: how a person guides the robot's TCP through a demonstration.

A teacher turns the task (which arm moves which part where) into a timed TCP path per
arm and a suction schedule, in the way a person does it in kinesthetic teaching: one arm
at a time from its rest pose, an approach from above, the cup pressed onto the part,
suction On, a carry over the table, the release beside or on the base part, suction Off,
and back to rest. The teacher's style, seeded, shapes every demo: speed and pauses,
smoothness (how much speed and via points wander), hand tremor, imprecise grasps and
placements, needless corrective motions near the targets, and now and then a real
mistake: a detour during the carry or a hesitant re-approach of the part.

Human reaching follows minimum-jerk profiles (Flash and Hogan 1985); tremor is
physiological, 6-12 Hz.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from workcell.objects import part_yaw_symmetry, symmetric_yaw_difference
from workcell.polygons import boundary_distance, footprints_gap, part_footprints

__all__ = ["TeacherStyle", "TEACHERS", "DemoScript", "SubtaskScript", "script_demo", "RATE_HZ"]

RATE_HZ = 125.0  # the UR10 controller's rate: the demos are sampled at it
ON_BASE_LIMIT = 0.004  # m: how far off a part laid on the base may land
CUP_SPARE = 0.022  # m from the grasp point to a face's edge that the cup's rim keeps: its 20 mm radius and 2 mm


@dataclass(frozen=True)
class TeacherStyle:
    """How one person demonstrates.

    Attributes
    ----------
    speed : float
        Typical TCP speed while moving freely, m/s.
    pause : float
        Typical pause at a grasp and at a release, s.
    smoothness : float
        In (0, 1]; lower wanders more in speed and via points.
    tremor : float
        RMS of hand tremor, m.
    grasp_sigma : float
        Std of where on the top face the cup lands, m.
    placement_sigma, placement_yaw_sigma : float
        Std of the release offset, m and rad.
    correction_probability : float
        Chance of needless corrective motions near each target.
    mistake_probability : float
        Chance per subtask of a real mistake (detour or hesitant re-approach).
    idle : tuple (min, max)
        Idle time at the start and the end of the demo, s.
    """

    name: str
    speed: float
    pause: float
    smoothness: float
    tremor: float
    grasp_sigma: float
    placement_sigma: float
    placement_yaw_sigma: float
    correction_probability: float
    mistake_probability: float
    idle: tuple = (0.5, 1.5)


TEACHERS = {
    "anna": TeacherStyle("anna", speed=0.2, pause=0.8, smoothness=0.9, tremor=0.0002,
                         grasp_sigma=0.002, placement_sigma=0.0015,
                         placement_yaw_sigma=math.radians(0.5), correction_probability=0.5,
                         mistake_probability=0.05, idle=(1.0, 2.0)),
    "ben": TeacherStyle("ben", speed=0.30, pause=0.4, smoothness=0.7, tremor=0.0004,
                        grasp_sigma=0.004, placement_sigma=0.004,
                        placement_yaw_sigma=math.radians(1.5), correction_probability=0.15,
                        mistake_probability=0.1, idle=(0.3, 0.8)),
    "chris": TeacherStyle("chris", speed=0.24, pause=1.0, smoothness=0.5, tremor=0.0007,
                          grasp_sigma=0.005, placement_sigma=0.005,
                          placement_yaw_sigma=math.radians(2.5), correction_probability=0.35,
                          mistake_probability=0.2, idle=(0.5, 2.5)),
}


@dataclass
class SubtaskScript:
    """What the teacher did in one subtask (for the record; the data is the path)."""

    arm: str
    part: str
    t_start: float
    t_grasp: float  # suction On
    t_release: float  # suction Off
    t_end: float
    grasp_offset: list  # where the cup landed off the grasp face's centre, part frame (m)
    placement_offset: list  # intended release offset from the goal: dx, dy (m), dyaw (rad)
    corrections: int
    t_return: float = 0.0  # the arm starts back to its rest pose
    mistake: str | None = None  # "detour" or "re-approach"
    mistake_interval: list | None = None  # [t0, t1] of the mistake


@dataclass(kw_only=True)
class DemoScript:
    """The teacher's whole demo: sampled TCP path per arm, when each arm moves, suction."""

    teacher: str
    times: np.ndarray  # shape (n,)
    tcp: dict  # arm -> list of n RigidTransform (at rest: the rest pose)
    moving: dict  # arm -> bool array, shape (n,)
    suction: list  # (time, arm, on)
    subtasks: list = field(default_factory=list)

    def summary(self) -> dict:
        return {"teacher": self.teacher, "subtasks": [asdict(s) for s in self.subtasks]}


def _minimum_jerk(s: np.ndarray) -> np.ndarray:
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def _slerp(R0: RotationMatrix, R1: RotationMatrix, s: np.ndarray) -> list:
    q0, q1 = R0.ToQuaternion(), R1.ToQuaternion()
    return [RotationMatrix(q0.slerp(float(si), q1)) for si in s]


class _PathBuilder:
    """Accumulates minimum-jerk moves and holds of one arm's TCP, sampled at RATE_HZ."""

    def __init__(self, X_start: RigidTransform, t_start: float, style: TeacherStyle, rng):
        self.style = style
        self.rng = rng
        self.t = t_start
        self.X = X_start
        self.times: list = []
        self.poses: list = []

    def _duration(self, X_to: RigidTransform, speed_scale: float) -> float:
        distance = np.linalg.norm(X_to.translation() - self.X.translation())  # type: ignore[misc]  # pydrake's stub: its ndarray[float64[m, 1]] result is no array to numpy
        angle = (self.X.rotation().inverse() @ X_to.rotation()).ToAngleAxis().angle()
        wander = math.exp(self.rng.normal(0.0, 0.25 * (1 - self.style.smoothness)))
        # Minimum-jerk peak speed is 1.875 x the mean: size the mean from the typical speed.
        return max(0.25, (distance / (self.style.speed * speed_scale) + angle / 0.8) * wander)

    def move(self, X_to: RigidTransform, speed_scale: float = 1.0, duration: float | None = None):
        T = self._duration(X_to, speed_scale) if duration is None else duration
        n = max(2, int(round(T * RATE_HZ)))
        s = _minimum_jerk(np.arange(1, n + 1) / n)
        p0, p1 = np.asarray(self.X.translation(), float), np.asarray(X_to.translation(), float)
        rotations = _slerp(self.X.rotation(), X_to.rotation(), s)
        for k in range(n):
            self.times.append(self.t + (k + 1) / RATE_HZ)
            self.poses.append(RigidTransform(rotations[k], p0 + s[k] * (p1 - p0)))
        self.t += n / RATE_HZ
        self.X = X_to

    def via(self, X_mid: RigidTransform, X_to: RigidTransform, speed_scale: float = 1.0):
        """A move through a via point, as one gesture (the via point is passed, not held)."""
        self.move(X_mid, speed_scale)
        self.move(X_to, speed_scale)

    def hold(self, duration: float):
        n = max(1, int(round(duration * RATE_HZ)))
        for k in range(n):
            self.times.append(self.t + (k + 1) / RATE_HZ)
            self.poses.append(self.X)
        self.t += n / RATE_HZ


def _shifted(X: RigidTransform, dxyz) -> RigidTransform:
    return RigidTransform(X.rotation(), X.translation() + np.asarray(dxyz, dtype=float))


def _cup_down(xyz, yaw: float) -> RigidTransform:
    return RigidTransform(RotationMatrix.MakeZRotation(yaw) @ RotationMatrix.MakeXRotation(np.pi),
                          np.asarray(xyz, dtype=float))  # type: ignore[arg-type]  # pydrake's stub: ndarray[float64[m, 1]] fits no array


def _tremor(times: np.ndarray, rms: float, rng) -> np.ndarray:
    """Physiological tremor, shape (n, 3): three 6-12 Hz components per axis."""
    out = np.zeros((len(times), 3))
    for axis in range(3):
        for _ in range(3):
            frequency = rng.uniform(6.0, 12.0)
            out[:, axis] += np.sin(2 * np.pi * frequency * times + rng.uniform(0, 2 * np.pi))
    return out * rms / math.sqrt(1.5)  # 3 unit sines per axis: RMS sqrt(1.5)


def _release_offset(style, rng, *, goal_xyz_in_base, base_size, part_size, yaw_slack):
    """A release offset (dx, dy in the base frame, dyaw) that never pushes into the base.

    The person feels the base part: a part placed beside it is pressed towards it until
    it nearly touches, so across the base's face it lands just outside its goal (by the
    room a part turned a little by ``dyaw`` and the grasp's ``yaw_slack`` needs, plus a
    quarter of the teacher's scatter), never inside it; along the face it scatters freely.
    """
    dx, dy = rng.normal(0.0, style.placement_sigma, 2)
    dx, dy = np.clip([dx, dy], -2.0 * style.placement_sigma, 2.0 * style.placement_sigma)
    dyaw = float(np.clip(rng.normal(0.0, style.placement_yaw_sigma),
                         -2.0 * style.placement_yaw_sigma, 2.0 * style.placement_yaw_sigma))
    # A turned part reaches further towards the base by about half its extent x the turn.
    clearance = 0.5 * max(part_size[:2]) * math.sin(abs(dyaw) + yaw_slack) + 0.0005
    half = np.asarray(base_size[:2]) / 2
    beside_x = abs(goal_xyz_in_base[0]) > half[0]  # beside the base's x end
    beside_y = abs(goal_xyz_in_base[1]) > half[1]  # beside a long side
    if beside_x:
        dx = math.copysign(0.25 * abs(dx) + clearance, goal_xyz_in_base[0])
    if beside_y:
        dy = math.copysign(0.25 * abs(dy) + clearance, goal_xyz_in_base[1])
    if not (beside_x or beside_y):
        # On the base: it must stay on it, square enough for the parts that go beside it.
        dx, dy = np.clip([dx, dy], -ON_BASE_LIMIT, ON_BASE_LIMIT)
        dyaw = float(np.clip(dyaw, -math.radians(1.0), math.radians(1.0)))
    return float(dx), float(dy), dyaw


def script_demo(style: TeacherStyle, assembly, objects: dict, *, rest_tcp: dict, rng,
                table_top_z: float, sequence=None) -> DemoScript:
    """The teacher's TCP paths and suction schedule for the whole task.

    Parameters
    ----------
    style : TeacherStyle
    assembly : workcell.Assembly
    objects : dict of name -> RigidTransform
        Where the parts lie at the demo's start.
    rest_tcp : dict of arm -> RigidTransform
        The TCP pose of each arm at rest.
    rng : numpy.random.Generator
    table_top_z : float
    sequence : list of SubtaskSpec, optional
        Default: the assembly's demonstrated order.
    """
    sequence = list(assembly.demonstrated_sequence if sequence is None else sequence)
    t = rng.uniform(*style.idle)
    paths: dict[str, list[tuple[np.ndarray, list[RigidTransform]]]] = {arm: [] for arm in rest_tcp}  # arm -> (times, poses)
    suction, subtasks = [], []
    let_go: dict[str, RigidTransform] = {}  # part -> where the teacher let it go
    for spec in sequence:
        builder = _PathBuilder(rest_tcp[spec.arm], t, style, rng)
        targets = _targets(style, assembly, spec, objects=objects, X_rest=rest_tcp[spec.arm], rng=rng, let_go=let_go)
        let_go[spec.part] = targets.X_target
        t_grasp, mistake, mistake_interval, corrections = _to_grasp(builder, targets, style, rng, rest_tcp[spec.arm])
        t_release, detour, corrections_above = _carry(builder, targets, style=style, rng=rng, mistake=mistake,
                                                      X_WBase=objects[assembly.base],
                                                      base_size=assembly.parts[assembly.base].size)
        t_return = _back_to_rest(builder, targets, style, rng, rest_tcp[spec.arm])
        suction += [(t_grasp, spec.arm, True), (t_release, spec.arm, False)]
        paths[spec.arm].append((np.array(builder.times), builder.poses))
        subtasks.append(SubtaskScript(spec.arm, spec.part, t, t_grasp, t_release, builder.t,
                                      [float(targets.offset_xy[0]), float(targets.offset_xy[1])],
                                      list(targets.release_offset), corrections + corrections_above, t_return,
                                      mistake, detour or mistake_interval))
        t = builder.t + rng.uniform(0.3, 1.0) * (1.5 - style.smoothness)
    t_end = t + rng.uniform(*style.idle)
    times = np.arange(0.0, t_end, 1.0 / RATE_HZ)
    tcp, moving = {}, {}
    for arm, segments in paths.items():
        tcp[arm], moving[arm] = _sampled(segments, rest_tcp[arm], times, style, rng)
    return DemoScript(teacher=style.name, times=times, tcp=tcp, moving=moving,
                      suction=suction, subtasks=subtasks)


@dataclass(frozen=True)
class _Targets:
    """Where one subtask's cup goes: the grasp (pressed on the top face), the release
    (the part at its goal, off by the teacher's imprecision), and above each."""

    X_grasp: RigidTransform
    X_release: RigidTransform
    X_target: RigidTransform  # where the part is let go
    X_above_grasp: RigidTransform
    X_above_release: RigidTransform
    carry: float  # m above the grasp while carrying
    offset_xy: np.ndarray  # where on the top face the cup lands (part frame)
    release_offset: tuple  # (dx, dy, dyaw) of the release from the goal
    part_size: np.ndarray


def _targets(style: TeacherStyle, assembly, spec, *, objects: dict, X_rest: RigidTransform, rng,
             let_go: dict) -> _Targets:
    part = assembly.parts[spec.part]
    size = part.size
    symmetry = part_yaw_symmetry(part)
    X_WP, X_WBase = objects[spec.part], objects[assembly.base]
    yaw_part = RollPitchYaw(X_WP.rotation()).yaw_angle()
    # Where the cup lands: near the grasp face's centre, its rim on the face; and the
    # cup's yaw (the wrist turns the least that the part's symmetry allows from its rest yaw).
    face = part.grasp_point
    offset_xy = np.clip(rng.normal(0.0, style.grasp_sigma, 2), -_grasp_scatter(part), _grasp_scatter(part))
    rest_yaw = RollPitchYaw(X_rest.rotation()).yaw_angle()  # cup down: roll = pi
    grasp_yaw_error = math.radians(float(np.clip(rng.normal(0.0, 0.7), -1.5, 1.5)))
    grasp_yaw = yaw_part + symmetric_yaw_difference(rest_yaw, yaw_part, size) + grasp_yaw_error
    top = X_WP @ (face + [offset_xy[0], offset_xy[1], 0.0])
    press = 0.001
    X_grasp = _cup_down(top - [0, 0, press], grasp_yaw)
    X_PT = X_WP.inverse() @ _cup_down(top, grasp_yaw)  # cup on the part
    # The release: the part's goal on the base (in the notch of a part placed before it:
    # where that part was let go), turned the least from where it lies, off by the
    # teacher's imprecision, and let go a little above its support.
    X_goal = assembly.goal_pose(spec.part, X_WBase)
    host = assembly.nested_in(spec.part)
    if host in let_go:
        X_in_notch = let_go[host] @ assembly.goal[host].inverse() @ assembly.goal[spec.part]
        X_goal = RigidTransform(X_in_notch.rotation(), np.r_[X_in_notch.translation()[:2], X_goal.translation()[2]])
    goal_yaw = RollPitchYaw(X_goal.rotation()).yaw_angle()
    target_yaw = yaw_part + symmetric_yaw_difference(goal_yaw, yaw_part, size, symmetry)
    yaw_slack = abs(grasp_yaw_error) + math.radians(0.5)
    if host in let_go:
        dx, dy, dyaw = _release_in_notch(style, rng, assembly=assembly, part=spec.part, host=host,
                                         yaw_slack=yaw_slack)
        shift = let_go[host].rotation() @ np.array([dx, dy, 0.0])
    else:
        dx, dy, dyaw = _release_offset(style, rng, goal_xyz_in_base=assembly.goal[spec.part].translation(),
                                       base_size=assembly.parts[assembly.base].size, part_size=size,
                                       yaw_slack=yaw_slack)
        shift = X_WBase.rotation() @ np.array([dx, dy, 0.0])
    drop = rng.uniform(0.0005, 0.0025)
    X_target = RigidTransform(RotationMatrix.MakeZRotation(target_yaw + dyaw),
                              X_goal.translation() + shift + [0, 0, drop])
    X_release = X_target @ X_PT
    approach = rng.uniform(0.08, 0.14)
    carry = max(approach, 0.12) + rng.uniform(0.0, 0.06)  # above the assembly
    return _Targets(X_grasp, X_release, X_target, _shifted(X_grasp, [0, 0, approach]),
                    _shifted(X_release, [0, 0, carry]), carry, offset_xy, (dx, dy, dyaw), np.asarray(size))


def _grasp_scatter(part) -> np.ndarray:
    """How far (m, along the part's x and y) the cup may land off the grasp face's centre
    with its rim on the face, array shape (2,): a box's top to its edges, a mesh part's
    face within the circle its centre keeps from the face's edge."""
    if part.shape == "box":
        return np.maximum(np.asarray(part.size[:2]) / 2 - CUP_SPARE, 0.0)
    room = boundary_distance(part.grasp_point[:2], part.grasp_outlines[0]) - CUP_SPARE
    return np.full(2, max(room, 0.0) / math.sqrt(2))


def _release_in_notch(style, rng, *, assembly, part: str, host: str, yaw_slack: float) -> tuple:
    """A release offset (dx, dy in the host's frame, dyaw) of a part set into the notch of
    ``host``: the person sees the notch and keeps the part off its walls, so the scatter
    is cut to the room the notch leaves around the part's goal (less what a part turned
    by ``dyaw`` and the grasp's ``yaw_slack`` needs)."""
    dx, dy = rng.normal(0.0, style.placement_sigma, 2)
    dyaw = float(np.clip(rng.normal(0.0, style.placement_yaw_sigma),
                         -2.0 * style.placement_yaw_sigma, 2.0 * style.placement_yaw_sigma))
    X_in_host = assembly.goal[host].inverse() @ assembly.goal[part]
    spec = assembly.parts[part]
    at_goal = part_footprints(spec, X_in_host.translation()[:2], math.degrees(RollPitchYaw(X_in_host.rotation()).yaw_angle()))
    room = footprints_gap(at_goal, part_footprints(assembly.parts[host], np.zeros(2), 0.0))
    turned = 0.5 * max(spec.size[:2]) * math.sin(abs(dyaw) + yaw_slack) + 0.0005
    reach = max(room - turned, 0.0)
    norm = math.hypot(dx, dy)
    if norm > reach:
        dx, dy = dx * reach / norm, dy * reach / norm
    return float(dx), float(dy), dyaw


def _to_grasp(builder: _PathBuilder, targets: _Targets, style: TeacherStyle, rng, X_rest: RigidTransform) -> tuple:
    """Start arm moving: from rest to above the part through a raised midpoint, perhaps a
    hesitant re-approach, down onto the part, suction On, the pause. Returns (grasp
    time, the mistake planned for this subtask or None, the re-approach's interval or
    None, corrective motions)."""
    lateral = rng.normal(0.0, 0.04 * (1 - style.smoothness) + 0.005, 3)
    mid = 0.5 * (X_rest.translation() + targets.X_above_grasp.translation()) + lateral  # type: ignore[misc]  # pydrake's stub: its ndarray[float64[m, 1]] result is no array to numpy
    mid[2] = max(mid[2], targets.X_above_grasp.translation()[2] + 0.05)
    builder.via(RigidTransform(targets.X_above_grasp.rotation(), mid), targets.X_above_grasp)
    mistake, interval = None, None
    if rng.random() < style.mistake_probability:
        mistake = str(rng.choice(["detour", "re-approach"]))
    if mistake == "re-approach":
        t0 = builder.t
        builder.move(_shifted(targets.X_grasp, [rng.normal(0, 0.01), rng.normal(0, 0.01), 0.03]), 0.5)
        builder.hold(rng.uniform(0.3, 0.8))
        builder.move(_shifted(targets.X_above_grasp, [0, 0, rng.uniform(0.0, 0.05)]), 0.7)
        builder.hold(rng.uniform(0.3, 0.8))
        interval = [t0, builder.t]
    corrections = _approach(builder, targets.X_above_grasp, targets.X_grasp, style=style, rng=rng)
    builder.hold(0.15)
    t_grasp = builder.t
    builder.hold(style.pause * rng.uniform(0.6, 1.4))
    return t_grasp, mistake, interval, corrections


def _carry(builder: _PathBuilder, targets: _Targets, *, style: TeacherStyle, rng, mistake, X_WBase,
           base_size) -> tuple:
    """Carry: up, over (a detour when that is the mistake), down to the release, suction
    Off, the pause. Returns (release time, the detour's interval or None, corrections)."""
    builder.move(_shifted(targets.X_grasp, [0, 0, targets.carry]), 0.6)
    X_lift, X_above_release = builder.X, targets.X_above_release
    detour = None
    if mistake == "detour":
        t0 = builder.t
        p_lift, p_release = np.asarray(X_lift.translation(), float), np.asarray(X_above_release.translation(), float)
        side = np.array([-(p_release - p_lift)[1], (p_release - p_lift)[0], 0.0])
        side = side / (np.linalg.norm(side) + 1e-9) * rng.uniform(0.15, 0.22) * rng.choice([-1, 1])
        mid = 0.5 * (p_lift + p_release) + side + [0, 0, rng.uniform(0.05, 0.1)]
        # Keep the detour over the table, clear of the robot.
        mid[0] = np.clip(mid[0], 0.45, 1.1)
        mid[1] = np.clip(mid[1], -0.6, 0.6)
        builder.move(RigidTransform(X_lift.rotation(), mid), 0.8)
        builder.hold(rng.uniform(0.2, 0.6))
        detour = [t0, builder.t]
    lateral = rng.normal(0.0, 0.03 * (1 - style.smoothness), 3)
    mid = 0.5 * (builder.X.translation() + X_above_release.translation()) + lateral  # type: ignore[misc]  # pydrake's stub: its ndarray[float64[m, 1]] result is no array to numpy
    mid[2] = max(mid[2], X_above_release.translation()[2] + 0.03)
    builder.via(RigidTransform(X_above_release.rotation(), mid), X_above_release)
    # Corrections above the release happen clear of the base part's top.
    base_top = X_WBase.translation()[2] + base_size[2] / 2
    part_bottom = targets.X_target.translation()[2] - targets.part_size[2] / 2
    clear = max(0.01, base_top - part_bottom + 0.005)
    corrections = _approach(builder, X_above_release, targets.X_release, style=style, rng=rng, clear_height=clear)
    builder.hold(0.2)
    t_release = builder.t
    builder.hold(style.pause * rng.uniform(0.6, 1.4))
    return t_release, detour, corrections


def _back_to_rest(builder: _PathBuilder, targets: _Targets, style: TeacherStyle, rng, X_rest: RigidTransform) -> float:
    """Move away and stop at rest; returns when the way back to rest begins."""
    builder.move(_shifted(targets.X_release, [0, 0, rng.uniform(0.08, 0.14)]), 0.6)
    t_return = builder.t
    lateral = rng.normal(0.0, 0.04 * (1 - style.smoothness) + 0.005, 3)
    mid = 0.5 * (builder.X.translation() + X_rest.translation()) + lateral  # type: ignore[misc]  # pydrake's stub: its ndarray[float64[m, 1]] result is no array to numpy
    mid[2] = max(mid[2], builder.X.translation()[2] + 0.05)
    builder.via(RigidTransform(X_rest.rotation(), mid), X_rest)
    return t_return


def _sampled(segments: list, X_rest: RigidTransform, times: np.ndarray, style: TeacherStyle, rng) -> tuple:
    """One arm's TCP poses at ``times`` (at rest outside its segments, with the hand's
    tremor inside them) and where it moves, array of bool."""
    poses = [X_rest] * len(times)
    mask = np.zeros(len(times), dtype=bool)
    for seg_times, seg_poses in segments:
        idx = np.clip(np.round(seg_times * RATE_HZ).astype(int), 0, len(times) - 1)
        tremor = _tremor(seg_times, style.tremor, rng)
        # Tremor fades in and out as the hand takes and leaves the robot.
        fade = np.minimum(1.0, np.minimum(seg_times - seg_times[0], seg_times[-1] - seg_times) / 0.3)
        for k, i in enumerate(idx):
            poses[i] = _shifted(seg_poses[k], tremor[k] * fade[k])
            mask[i] = True
    return poses, mask


def _approach(builder: _PathBuilder, X_above: RigidTransform, X_target: RigidTransform,
              *, style: TeacherStyle, rng, clear_height: float = 0.01) -> int:
    """Down from above to a target, with the teacher's needless corrections near it.

    The corrections wobble sideways ``clear_height`` (plus up to 1 cm) above the target,
    where what the cup holds cannot catch on a neighbour; then the cup goes straight down.
    """
    corrections = 0
    if rng.random() < style.correction_probability:
        corrections = int(rng.integers(1, 3))
    builder.move(_shifted(X_target, [0, 0, clear_height + 0.01 + rng.uniform(0, 0.01)]), 0.5)
    for _ in range(corrections):
        wobble = rng.normal(0.0, 0.008, 2)
        builder.move(_shifted(X_target, [wobble[0], wobble[1], clear_height + rng.uniform(0, 0.01)]), 0.3)
        builder.hold(rng.uniform(0.1, 0.4))
    builder.move(_shifted(X_target, [0, 0, clear_height]), 0.4)
    builder.move(X_target, 0.25)
    return corrections
