"""Verification of one subtask's planned motion before it may run.

Checked on the full cell (:class:`verify.collision.CellChecker`) along the whole
trajectory: collisions and clearance, exact between samples by conservative advancement
(samples every ``resolution`` seconds to start with); joint positions, velocities and
accelerations against the UR10's limits; how far the TCP strays from the adapted path;
the distance to singularities (the smallest singular value of the TCP Jacobian).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import KW_ONLY, dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydrake.math import RigidTransform
from pydrake.multibody.tree import JacobianWrtVariable
from scipy.spatial import cKDTree

from verify.clearance_groups import ClearanceGroups, group_clearances
from verify.collision import INFLUENCE_DISTANCE, OBSTACLE_PADDING, ArmClearance, CellChecker, Contact, park
from verify.timing import joint_samples
from verify.trajectory import ArmTrajectory
from verify.unseen import hiding_obstacle
from workcell.kinematics import ArmKinematics
from workcell.poses import FloatVector, vector_length

__all__ = ["VerificationParameters", "SubtaskVerdict", "Violation", "ViolationKind", "verify_subtask",
           "distance_to_polyline"]

# What a Violation is of; verification.json and the refusals carry these words.
ViolationKind = Literal["collision", "joint position limit", "joint velocity limit", "joint acceleration limit",
                        "TCP off the adapted path", "near a singularity", "no seal", "planning"]


@dataclass(frozen=True)
class VerificationParameters:
    """resolution : s between first samples; min_clearance : m required (0: no contact);
    contact_zone : m around the grasp/release where the expected contacts are exempt;
    approach_zone : m around the grasp/release within which the table and the parts count
    as approached, not passed in transit (:mod:`verify.clearance_groups`: the report's
    grouping only, no check); max_path_error : m the TCP may stray from the adapted path; min_singular_value : of
    the TCP Jacobian (m/rad) below which the arm is too near a singularity;
    smallest_interval : s below which an uncertified interval counts as a contact."""

    resolution: float = 0.05
    min_clearance: float = 0.0
    contact_zone: float = 0.03
    approach_zone: float = 0.10
    max_path_error: float = 0.01
    min_singular_value: float = 0.02
    smallest_interval: float = 1e-4

    def to_dict(self) -> dict[str, float]:
        """The checks' own parameters as verification.json records them (``checks``), with
        the checker's obstacle growth and influence distance (m, s, m/rad as the keys say)."""
        return {"min_clearance_m": self.min_clearance, "obstacle_padding_m": OBSTACLE_PADDING,
                "contact_zone_m": self.contact_zone, "approach_zone_m": self.approach_zone,
                "influence_distance_m": INFLUENCE_DISTANCE, "max_path_error_m": self.max_path_error,
                "min_singular_value_m_per_rad": self.min_singular_value, "resolution_s": self.resolution}


@dataclass(frozen=True)
class Violation:
    """One thing verification found wrong with a motion.

    Attributes
    ----------
    kind : ViolationKind
        ``collision``, ``joint position limit``, ``joint velocity limit``, ``joint
        acceleration limit``, ``TCP off the adapted path``, ``near a singularity``, ``no
        seal`` (the gripper's cups would not seal on the part at the grasp,
        :mod:`verify.seal`) or ``planning`` (no joint trajectory: no IK solution, a
        branch flip).
    time_s : float or None
        When, from the subtask's start (None for ``planning``).
    between : tuple of str
        A collision's robot body and the other body.
    distance_m, ratio, singular_value : float or None
        The measured quantity, where the kind has one.
    message : str
        What a person reads (``planning``: why no trajectory was found).
    """

    kind: ViolationKind
    time_s: float | None = None
    _: KW_ONLY
    between: tuple[str, ...] = ()
    distance_m: float | None = None
    ratio: float | None = None
    singular_value: float | None = None
    message: str = ""

    def describe(self) -> str:
        """One line: the kind, when, between what, and the message."""
        where = "" if self.time_s is None else f" at {self.time_s:.2f} s"
        between = f" ({' / '.join(self.between)})" if self.between else ""
        return f"{self.kind}{where}{between}" + (f": {self.message}" if self.message else "")

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"kind": self.kind}
        if self.time_s is not None:
            out["time_s"] = self.time_s
        for key in ("distance_m", "ratio", "singular_value"):
            if getattr(self, key) is not None:
                out[key] = getattr(self, key)
        if self.between:
            out["between"] = list(self.between)
        if self.message:
            out["message"] = self.message
        return out


@dataclass
class SubtaskVerdict:
    """What verification found for one subtask (times from the subtask's start).

    The clearances: ``min_clearance_m`` and ``closest`` are the headline, the smallest
    distance of the moving arm (with its gripper and the held part) to anything it could
    hit: the table, the torso, the parts, the obstacles, the other arm. The held part's
    own clearance, the arm's clearance to itself and each body's smallest clearance are
    reported apart; ``clearance_groups`` keeps the clearance in transit (obstacles, the
    other arm, the torso, the table, the parts) apart from the intended approach at the
    grasp and at the release, each with its required margin. Pairs that cannot meet are left out by the cell's collision filters
    (models/cell/dual_ur10.dmd.yaml).
    """

    key: str
    arm: str
    passed: bool
    min_clearance_m: float
    closest: Contact | None
    violations: list[Violation] = field(default_factory=list)
    max_path_error_m: float = 0.0
    min_singular_value: float = math.inf
    max_velocity_ratio: float = 0.0
    max_acceleration_ratio: float = 0.0
    samples: int = 0
    min_clearance_by_sub_path_m: dict[str, float | None] = field(default_factory=dict)  # a, b, c
    min_self_clearance_m: float | None = None
    closest_self: Contact | None = None
    held_part_clearance_m: float | None = None
    closest_held: Contact | None = None
    body_clearance: dict[str, Contact] = field(default_factory=dict)  # robot body -> its closest approach
    path_error_curve: list[tuple[float, float]] = field(default_factory=list)  # (t, m)
    clearance_curve: list[tuple[float, float,
                                float]] = field(default_factory=list)  # (t, to the rest of the cell, within the arm)
    held_curve: list[tuple[float, float]] = field(default_factory=list)  # (t, the held part's clearance)
    clearance_groups: ClearanceGroups | None = None
    # Where the whole-arm step left the learned path (verify.whole_arm): the time windows
    # (s) and the TCP's largest distance from the path in them (mm); None: it followed it.
    left_path: dict[str, Any] | None = None
    # What the motion enters of the space a perceived tool hides from the camera
    # (verify.unseen), by that tool: its deepest sample (distance below zero). Not a
    # violation: the collaborator, who sees the cell, confirms that space is clear.
    hidden_space: dict[str, Contact] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        def contact(c):
            return None if c is None else {"time_s": c.time, "distance_m": c.distance, "robot_body": c.robot_body,
                                           "other_body": c.other_body}

        return {"key": self.key, "arm": self.arm, "passed": self.passed,
                "min_clearance_m": self.min_clearance_m, "closest": contact(self.closest),
                "held_part_clearance_m": self.held_part_clearance_m, "closest_held": contact(self.closest_held),
                "min_self_clearance_m": self.min_self_clearance_m, "closest_self": contact(self.closest_self),
                "body_clearance": {body: contact(c) for body, c in self.body_clearance.items()},
                "violations": [v.to_dict() for v in self.violations], "max_path_error_m": self.max_path_error_m,
                "min_singular_value_m_per_rad": self.min_singular_value,
                "max_velocity_ratio": self.max_velocity_ratio,
                "max_acceleration_ratio": self.max_acceleration_ratio, "samples_checked": self.samples,
                "min_clearance_by_sub_path_m": self.min_clearance_by_sub_path_m, "left_path": self.left_path,
                "hidden_space": {tool: contact(c) for tool, c in self.hidden_space.items()},
                "clearance": None if self.clearance_groups is None else self.clearance_groups.to_dict()}


def _joint_checks(trajectory: ArmTrajectory, kinematics, verdict: SubtaskVerdict, dt: float = 0.005):
    times, q, v, a = joint_samples(trajectory.trajectory, dt)
    lower, upper = kinematics.plant.GetPositionLowerLimits(), kinematics.plant.GetPositionUpperLimits()
    # The UR10's limits as its model states them (acceleration: drake:acceleration in the
    # URDF, ours; UR publishes none), the same that planning times the motion within.
    v_max, a_max = kinematics.plant.GetVelocityUpperLimits(), kinematics.plant.GetAccelerationUpperLimits()
    outside = np.flatnonzero(np.any((q < lower - 1e-9) | (q > upper + 1e-9), axis=1))
    if len(outside):
        verdict.violations.append(Violation("joint position limit", float(times[outside[0]])))
    verdict.max_velocity_ratio = float(np.max(np.abs(v) / v_max))
    verdict.max_acceleration_ratio = float(np.max(np.abs(a) / a_max))
    if verdict.max_velocity_ratio > 1.0:
        k = int(np.argmax(np.max(np.abs(v) / v_max, axis=1)))
        verdict.violations.append(Violation("joint velocity limit", float(times[k]),
                                            ratio=verdict.max_velocity_ratio))
    if verdict.max_acceleration_ratio > 1.0:
        k = int(np.argmax(np.max(np.abs(a) / a_max, axis=1))) + 2
        verdict.violations.append(Violation("joint acceleration limit", float(times[k]),
                                            ratio=verdict.max_acceleration_ratio))
    return times, q


def distance_to_polyline(points: NDArray[np.float64], polyline: NDArray[np.float64]) -> NDArray[np.float64]:
    """Distance of each point (m, 3) to the polyline through ``polyline`` (n, 3), shape (m,).

    The path's samples are not the path: where it climbs or drops steeply they lie
    centimetres apart, and a TCP on the path between two of them is far from both.

    Exact, measured to the segments that can be nearest only: a point's nearest vertex
    bounds its distance ``u``, so its nearest segment's midpoint lies within ``u`` plus
    half the longest segment (measuring to every segment costs some twenty times as
    much)."""
    if len(polyline) < 2:
        return np.linalg.norm(points - polyline[0], axis=1)
    a, d = polyline[:-1], np.diff(polyline, axis=0)
    length2 = np.maximum(np.einsum("ij,ij->i", d, d), 1e-18)
    vertex_distance, _ = cKDTree(polyline).query(points)
    radius = vertex_distance + 0.5 * np.sqrt(length2.max()) + 1e-9
    candidates = cKDTree(a + 0.5 * d).query_ball_point(points, radius)
    counts = np.fromiter(map(len, candidates), dtype=np.intp, count=len(points))
    point = np.repeat(np.arange(len(points)), counts)
    segment = np.fromiter(itertools.chain.from_iterable(candidates), dtype=np.intp, count=int(counts.sum()))
    offset = points[point] - a[segment]
    t = np.clip(np.einsum("ij,ij->i", offset, d[segment]) / length2[segment], 0.0, 1.0)
    distance = np.linalg.norm(offset - t[:, None] * d[segment], axis=1)
    if counts.min() > 0:  # (always: the nearest vertex's segments are among them) each point's least
        return np.minimum.reduceat(distance, np.r_[0, np.cumsum(counts[:-1])])
    out = np.full(len(points), np.inf)
    np.minimum.at(out, point, distance)
    return out


def _path_and_singularity(times, q, path, *, trajectory, kinematics, verdict, parameters):
    tcp_positions, jacobians = [], []
    plant, context = kinematics.plant, kinematics.context
    for qk in q[::4]:
        plant.SetPositions(context, qk)
        tcp_positions.append(kinematics.tcp.CalcPoseInWorld(context).translation())
        jacobians.append(plant.CalcJacobianSpatialVelocity(context, JacobianWrtVariable.kQDot, kinematics.tcp,
                                                           np.zeros(3), plant.world_frame(), plant.world_frame()))
    singular = np.linalg.svd(np.array(jacobians), compute_uv=False)[:, -1]
    # In a joint move into or out of the other wrist branch the TCP leaves the path by
    # design, and wrist 2 passes through zero (a singularity only for a Cartesian motion:
    # a joint move is defined in joints); collisions and limits are still checked there.
    sampled = times[::4]
    on_path = np.ones(len(sampled), dtype=bool)
    for t0, t1 in trajectory.joint_moves:
        on_path &= ~((sampled > t0) & (sampled < t1))
    errors = distance_to_polyline(np.array(tcp_positions), path[:, 1:4])
    # A stretch the whole-arm step replaced leaves the path by design: its deviation is
    # reported (left_path), not held to the path's tolerance.
    off_path = np.zeros(len(sampled), dtype=bool)
    for t0, t1 in trajectory.detours:
        off_path |= (sampled >= t0) & (sampled <= t1)
    if off_path.any():
        windows = [[float(t0), float(t1)] for t0, t1 in trajectory.detours]
        verdict.left_path = {"windows_s": windows, "max_tcp_deviation_mm": 1000 * float(errors[off_path].max())}
    on_path &= ~off_path
    verdict.max_path_error_m = float(errors[on_path].max())
    verdict.path_error_curve = [(float(t), float(e)) for t, e in zip(sampled[on_path], errors[on_path])]
    verdict.min_singular_value = float(singular[on_path].min())
    if verdict.max_path_error_m > parameters.max_path_error:
        k = int(np.flatnonzero(on_path)[np.argmax(errors[on_path])]) * 4
        verdict.violations.append(Violation("TCP off the adapted path", float(times[k]),
                                            distance_m=verdict.max_path_error_m))
    if verdict.min_singular_value < parameters.min_singular_value:
        k = int(np.flatnonzero(on_path)[np.argmin(singular[on_path])]) * 4
        verdict.violations.append(Violation("near a singularity", float(times[k]),
                                            singular_value=verdict.min_singular_value))


class _MovingCell:
    """The cell as one subtask moves it: the arm at time t, the pick part on the table,
    held (a shape of the gripper) or placed, and the contacts expected at that moment."""

    def __init__(self, trajectory: ArmTrajectory, kinematics, *, cell: CellChecker, other_q: dict, pick: str,
                 place: str, X_TP: RigidTransform, held_size, part_poses: dict, parameters):
        self.trajectory, self.kinematics, self.cell = trajectory, kinematics, cell
        self.other_q, self.pick, self.place = other_q, pick, place
        self.X_TP, self.held_size, self.part_poses, self.parameters = X_TP, held_size, part_poses, parameters
        self.arm = trajectory.arm
        self.X_grasp = kinematics.tcp_pose(self.q(trajectory.grasp_time))
        self.X_release = kinematics.tcp_pose(self.q(trajectory.release_time))
        self.placed = self.X_release @ X_TP
        self.gripper = {b.name() for b in cell.gripper_bodies[self.arm]}
        self._attached = None
        self._bases: dict[str, np.ndarray] = {}  # phase -> what holds still in it (_still_part_of)

    def q(self, t: float) -> np.ndarray:
        return self.trajectory.trajectory.value(min(max(t, 0.0), self.trajectory.end_time)).ravel()

    def _state(self, t):
        """(full configuration, exempt pairs, holding, arm joints) at time t."""
        trajectory, zone, pick, place, gripper = (self.trajectory, self.parameters.contact_zone, self.pick,
                                                  self.place, self.gripper)
        qa = self.q(t)
        held = trajectory.grasp_time <= t < trajectory.release_time
        p = self.kinematics.tcp_pose(qa).translation()
        near_grasp = vector_length(p - self.X_grasp.translation()) < zone
        near_release = vector_length(p - self.X_release.translation()) < zone
        exempt = set()
        if t < trajectory.grasp_time:
            phase = "before"
            if near_grasp:
                exempt |= {(g, pick) for g in gripper}
        elif held:
            # The held part is a shape of the gripper: it stands on the table (or the place
            # object) at the grasp and the release.
            phase = "held"
            if near_release:
                exempt |= {(g, place) for g in gripper} | {(g, "table") for g in gripper}
            if near_grasp:
                exempt |= {(g, pick) for g in gripper} | {(g, "table") for g in gripper}
        else:
            phase = "after"
            if near_release:
                exempt |= {(g, pick) for g in gripper} | {(g, place) for g in gripper}
        return self.cell.configuration({self.arm: qa}, base=self._still_part_of(phase)), exempt, held, qa

    def _still_part_of(self, phase: str) -> np.ndarray:
        """The configuration, shape (num_positions,), of what holds still in ``phase``
        ("before" the grasp, "held", "after" the release): the other arms, and the parts
        with the pick part on the table, parked (a shape of the gripper) or placed. Made
        once a phase: at every sample only the moving arm's joints change."""
        if phase not in self._bases:
            poses = dict(self.part_poses)
            if phase == "held":
                poses[self.pick] = park()
            elif phase == "after":
                poses[self.pick] = self.placed
            self._bases[phase] = self.cell.configuration(dict(self.other_q), poses)
        return self._bases[phase]

    def clearance_at(self, t: float) -> tuple[ArmClearance, NDArray[np.float64]]:
        """(:class:`verify.collision.ArmClearance`, arm joints (6,)) at time t."""
        config, exempt, held, qa = self._state(t)
        if held != self._attached:
            self.cell.release()
            if held:
                self.cell.hold(self.arm, self.pick, self.X_TP, self.held_size)
            self._attached = held
        return self.cell.clearance(config, exempt, self.arm), qa

    def let_go(self) -> None:
        self.cell.release()
        self._attached = None

    def held_clearance(self, t: float) -> tuple[float, str]:
        """(distance m, the other body) of the held part itself at time t (while held),
        the gripper and the contacts expected at the grasp and the release left out."""
        qa = self.q(t)
        X_WT = self.kinematics.tcp_pose(qa)
        p = X_WT.translation()
        ignore = self.gripper | {"wrist_3_link"}  # what the part hangs from, rigidly
        if vector_length(p - self.X_grasp.translation()) < self.parameters.contact_zone:
            ignore.add("table")
        if vector_length(p - self.X_release.translation()) < self.parameters.contact_zone:
            ignore |= {"table", self.place}
        config = self.cell.configuration({self.arm: qa}, {self.pick: X_WT @ self.X_TP},
                                         base=self._still_part_of("held"))
        return self.cell.part_clearance(self.pick, config, ignore)


def _smallest(result) -> tuple:
    """(to the rest of the cell, within the arm) of one clearance result."""
    clearance, _ = result
    return float(clearance.world.min()), float(clearance.own.min())


def _certified(cell: CellChecker, r0, r1, margin: float) -> bool:
    """Every body's (and self pair's) motion bound below its clearances at both ends
    (a body or pair beyond the influence distance has that distance as its clearance)."""
    (c0, q0), (c1, q1) = r0, r1
    dq = np.abs(q1 - q0)
    arm = c0.arm
    if np.any(cell.arm_reach[arm] @ dq >= c0.world + c1.world - 2 * margin):
        return False
    # The pairs' lower triangle holds the influence distance: checked against it, it
    # passes where the upper one does.
    return not np.any(cell.arm_pair_reach[arm] @ dq >= c0.own + c1.own - 2 * margin)


def _touching(result, at: float, margin: float) -> Contact | None:
    clearance, _ = result
    if clearance.world.min() > margin and clearance.own.min() > margin:
        return None
    for distance, robot_name, other_name in clearance.nearest():
        if distance <= margin:
            return Contact(float(at), distance, robot_name, other_name)
    for distance, a, b in clearance.pairs():
        if distance <= margin:
            return Contact(float(at), distance, a, b)
    return None


def _find_contacts(moving: _MovingCell, samples, verdict: SubtaskVerdict, parameters) -> tuple:
    """Conservative advancement over the sampled intervals: each is certified free, or
    split until a sample touches (or the interval is too short to certify). Returns the
    contacts and every sample evaluated, in time: [(t, (ArmClearance, joints))]."""
    cell, margin = moving.cell, parameters.min_clearance
    results = [moving.clearance_at(t) for t in samples]
    verdict.samples = len(samples)
    seen = list(zip((float(t) for t in samples), results))
    contacts = []
    stack = list(zip(samples[:-1], samples[1:], results[:-1], results[1:]))
    while stack:
        t0, t1, r0, r1 = stack.pop()
        contact = _touching(r0, t0, margin) or _touching(r1, t1, margin)
        if contact:
            contacts.append(contact)
            continue
        if _certified(cell, r0, r1, margin):
            continue
        if t1 - t0 < parameters.smallest_interval:
            contacts.append(Contact(float(t0), min(_smallest(r0)), "uncertified", "interval"))
            continue
        tm = 0.5 * (t0 + t1)
        rm = moving.clearance_at(tm)
        verdict.samples += 1
        seen.append((float(tm), rm))
        stack += [(t0, tm, r0, rm), (tm, t1, rm, r1)]
    moving.let_go()
    seen.sort(key=lambda sample: sample[0])
    return contacts, seen


def _record_clearance(moving: _MovingCell, seen: list, contacts: list, verdict: SubtaskVerdict) -> None:
    """The clearance curves, the headline (smallest to the world, the pair named), the
    held part's, the arm's to itself, each body's closest approach and the collisions,
    into ``verdict``."""
    trajectory, influence = moving.trajectory, moving.cell.influence
    verdict.clearance_curve = [(t, *_smallest(r)) for t, r in seen]
    closest: Contact | None = None
    closest_self: Contact | None = None
    bodies: dict[str, Contact] = {}  # robot body name -> its closest approach
    for t, (clearance, _) in seen:
        for distance, robot_name, other_name in clearance.nearest():
            if closest is None or distance < closest.distance:
                closest = Contact(t, distance, robot_name, other_name)
            if robot_name not in bodies or distance < bodies[robot_name].distance:
                bodies[robot_name] = Contact(t, distance, robot_name, other_name)
        for distance, robot_name, hidden_name in clearance.hidden_entries():
            tool = hiding_obstacle(hidden_name) or hidden_name
            tool = moving.cell.obstacle_names.get(tool, tool)
            if tool not in verdict.hidden_space or distance < verdict.hidden_space[tool].distance:
                verdict.hidden_space[tool] = Contact(t, distance, robot_name, hidden_name)
        # Only a sample with a pair nearer than the nearest so far can name a new one.
        if clearance.own.min() < (influence if closest_self is None else closest_self.distance):
            for distance, a, b in clearance.pairs():
                if closest_self is None or distance < closest_self.distance:
                    closest_self = Contact(t, distance, a, b)
    held = [t for t, _ in seen if trajectory.grasp_time <= t < trajectory.release_time]
    verdict.held_curve = [(t, moving.held_clearance(t)[0]) for t in held[::2]]
    if verdict.held_curve:
        t_held = min(verdict.held_curve, key=lambda c: c[1])[0]
        distance, other = moving.held_clearance(t_held)
        verdict.held_part_clearance_m = distance
        verdict.closest_held = Contact(t_held, distance, f"{moving.pick} (held)", other)
        # Where the gripper's closest approach is its held part's, name the part.
        if closest is not None and closest.robot_body in moving.gripper and distance <= closest.distance + 5e-4 \
                and trajectory.grasp_time <= closest.time < trajectory.release_time and other == closest.other_body:
            closest = Contact(closest.time, closest.distance, verdict.closest_held.robot_body, other)
    verdict.closest = closest or Contact(0.0, influence, "", "")
    verdict.min_clearance_m = verdict.closest.distance
    verdict.closest_self = closest_self
    verdict.min_self_clearance_m = None if closest_self is None else closest_self.distance
    verdict.body_clearance = dict(sorted(bodies.items(), key=lambda kv: kv[1].distance))
    for name, (lo, hi) in (("a", (0.0, trajectory.grasp_time)), ("b", (trajectory.grasp_time, trajectory.release_time)),
                           ("c", (trajectory.release_time, trajectory.end_time + 1e-9))):
        inside = [c[1] for c in verdict.clearance_curve if lo <= c[0] < hi]
        verdict.min_clearance_by_sub_path_m[name] = float(min(inside)) if inside else None
    parameters = moving.parameters
    verdict.clearance_groups = group_clearances(
        seen, [moving.kinematics.tcp_pose(qa).translation() for _, (_, qa) in seen], cell=moving.cell,
        arm=moving.arm, pick=moving.pick, grasp_time=trajectory.grasp_time, release_time=trajectory.release_time,
        grasp_point=moving.X_grasp.translation(), release_point=moving.X_release.translation(),
        approach_zone=parameters.approach_zone, required=parameters.min_clearance,
        contact_zone=parameters.contact_zone)
    for contact in sorted(contacts, key=lambda c: c.time)[:10]:
        verdict.violations.append(Violation("collision", contact.time, between=(contact.robot_body, contact.other_body),
                                            distance_m=contact.distance))


def verify_subtask(key: str, trajectory: ArmTrajectory, path: NDArray[np.float64], *, kinematics: ArmKinematics,
                   cell: CellChecker, other_q: dict[str, NDArray[np.float64]], pick: str, place: str,
                   X_TP: RigidTransform, held_size: FloatVector, part_poses: dict[str, RigidTransform],
                   parameters: VerificationParameters | None = None) -> tuple[SubtaskVerdict, RigidTransform]:
    """Verify one subtask's motion; returns (verdict, where the part will be placed).

    Parameters
    ----------
    trajectory : ArmTrajectory
    path : array, shape (n_steps, 8)
        The adapted path it follows.
    other_q : dict of arm -> joints of the arms that hold still.
    X_TP : RigidTransform
        The pick part in the TCP frame once grasped.
    part_poses : dict of name -> RigidTransform
        Where the parts are when the subtask starts.
    """
    parameters = parameters or VerificationParameters()
    verdict = SubtaskVerdict(key=key, arm=trajectory.arm, passed=True, min_clearance_m=math.inf, closest=None)
    times, q = _joint_checks(trajectory, kinematics, verdict)
    _path_and_singularity(times, q, path, trajectory=trajectory, kinematics=kinematics, verdict=verdict,
                          parameters=parameters)
    moving = _MovingCell(trajectory, kinematics, cell=cell, other_q=other_q, pick=pick, place=place, X_TP=X_TP,
                         held_size=held_size, part_poses=part_poses, parameters=parameters)
    samples = np.r_[np.arange(0.0, trajectory.end_time, parameters.resolution), trajectory.end_time]
    # No interval may cross a grasp or a release (the held part appears or goes).
    samples = np.union1d(samples, [trajectory.grasp_time - 1e-6, trajectory.grasp_time,
                                   trajectory.release_time - 1e-6, trajectory.release_time])
    contacts, seen = _find_contacts(moving, samples, verdict, parameters)
    _record_clearance(moving, seen, contacts, verdict)
    verdict.passed = not verdict.violations
    return verdict, moving.placed
