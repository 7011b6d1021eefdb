"""The whole arm kept clear: a subtask's motion whose arm links come too near an obstacle
on every branch, replaced where they do and only there (:func:`clear_whole_arm`).

Adaptation keeps the TCP, the gripper and the held part clear of the obstacles, not the
forearm or the wrist. This step finds the stretch of the joint waypoints where the arm
comes within ``margin`` of something (:class:`verify.arm_space.ArmSpace`, the test of
one configuration; a straight joint-space edge between two waypoints tested every
``resolution`` rad) and replaces the waypoints between the last clear one before it and
the next clear one after it:

1. by the same path shifted away (up, to either side, up and to either side; by 2, 4,
   6, 9 and 12 cm in turn, blended in and out over the stretch's first and last
   thirds), its poses solved by the path's own IK (:mod:`verify.path_ik`): the cup keeps
   the path's orientation within the path's angle tolerance, so a held part is carried
   upright as on the path;
2. or else, away from a held part only, by a joint-space detour between the two clear
   waypoints (:func:`verify.joint_detour.detour`: RRT-Connect, shortcut-smoothed), in
   which the cup's orientation is free.

Never near the grasp or the release: a stretch that reaches into ``contact_zone`` of
them, where the cup comes down onto the part and sets it down, is not replaced. The new
waypoints are timed by the same timing as every path (:func:`verify.timing.timed`), and
the motion is verified by the same verification as every other; the time window in which
the TCP leaves the learned path is the trajectory's ``detours``, which the path error
check leaves to the report (verification.json's ``left_path``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from verify.arm_space import ArmSpace, Nearness, Phase, phase_of_step
from verify.cup_orientation import contact_steps, spun_cup, steady_cup
from verify.joint_detour import DetourParameters, detour, edge_free
from verify.path_ik import PoseSolver, joint_waypoints
from verify.timing import joint_samples, timed
from verify.trajectory import ArmTrajectory, PlanningError, TrajectoryParameters
from workcell.kinematics import ArmKinematics
from workcell.poses import pose_from_row

__all__ = ["WholeArmParameters", "Cleared", "clear_whole_arm", "blocked_stretches"]


@dataclass(frozen=True)
class WholeArmParameters:
    """margin : m the arm keeps (:class:`verify.arm_space.ArmSpace`), beyond the obstacles'
    growth; resolution : rad between the configurations tested along an edge; shifts : m,
    the path's shifts tried in turn; spacing : m of TCP travel between a shifted stretch's
    waypoints; seed : of the detour's random samples."""

    margin: float = 0.01
    resolution: float = 0.02
    shifts: tuple[float, ...] = (0.02, 0.04, 0.06, 0.09, 0.12)
    spacing: float = 0.01
    seed: int = 0
    detour: DetourParameters = DetourParameters()


@dataclass
class Cleared:
    """What the step did: the new trajectory, or None and why not.

    Attributes
    ----------
    trajectory : ArmTrajectory or None
    reason : str
        Why no clear motion was found (empty when one was).
    stretch : tuple of int
        The path steps of the last clear waypoint before the (first) stretch and the next after the last.
    how : str
        What replaced each stretch, in words (empty when none was found).
    q_start, q_goal : arrays, shape (6,), or None
        The (first) stretch's clear ends in joint space.
    """

    trajectory: ArmTrajectory | None
    reason: str = ""
    stretch: tuple[int, int] = (0, 0)
    how: str = ""
    q_start: NDArray[np.float64] | None = None
    q_goal: NDArray[np.float64] | None = None


def clear_whole_arm(trajectory: ArmTrajectory, path: NDArray[np.float64], ee_on: int, ee_off: int, *,
                    kinematics: ArmKinematics, space: ArmSpace, trajectory_parameters: TrajectoryParameters,
                    q_rest: NDArray[np.float64], parameters: WholeArmParameters | None = None) -> Cleared:
    """``trajectory`` (planned along ``path``, shape (n_steps, 8), grasping at step
    ``ee_on`` and releasing at ``ee_off``) with each stretch where the arm comes within
    the margin of something replaced, timed again with ``trajectory_parameters`` from
    and back to ``q_rest`` (6,) (see the module's steps), or None and the reason."""
    parameters = parameters or WholeArmParameters()
    steps, qs = np.asarray(trajectory.waypoint_steps, dtype=int), np.asarray(trajectory.waypoint_q, float)
    phases = [phase_of_step(int(s), ee_on, ee_off) for s in steps]
    contact = contact_steps(path, ee_on, ee_off, trajectory_parameters.contact_zone)
    blocked = _blocked_edges(qs, phases, space, parameters.resolution, contact[steps])
    if not blocked:
        return Cleared(None, "the waypoints and the edges between them keep the margin: the arm meets something "
                             "in the joint moves from rest or between the tested configurations")
    spun = spun_cup(steady_cup(path, ee_on, ee_off, contact), ee_on, ee_off, trajectory.cup_spin)
    stretches = _contiguous(blocked)
    replaced: list[tuple[int, int, NDArray[np.intp], NDArray[np.float64]]] = []  # (i0, j0, steps, joints)
    words, ends = [], []
    for first, last in stretches:
        i0, j0 = first, last + 1
        ends.append((qs[i0], qs[j0]))
        found = _replacement(spun, qs=qs, steps=steps, phases=phases, i0=i0, j0=j0, contact=contact,
                             space=space, kinematics=kinematics, trajectory_parameters=trajectory_parameters,
                             parameters=parameters, ee_on=ee_on, ee_off=ee_off)
        if isinstance(found, str):
            space.done()
            return Cleared(None, found, (int(steps[i0]), int(steps[j0])), q_start=qs[i0], q_goal=qs[j0])
        new_steps, new_q, how = found
        replaced.append((i0, j0, new_steps, new_q))
        words.append(f"path steps {int(steps[i0])} to {int(steps[j0])} replaced by {how}")
    space.done()
    step_pieces, q_pieces, start = [], [], 0
    for i0, j0, new_steps, new_q in replaced:
        step_pieces += [steps[start: i0 + 1], new_steps]
        q_pieces += [qs[start: i0 + 1], np.reshape(new_q, (-1, 6))]
        start = j0
    all_steps = np.concatenate([*step_pieces, steps[start:]]).astype(int)
    all_q = np.vstack([*q_pieces, qs[start:]])
    timed_trajectory, marks, timing, moves = timed(all_q, all_steps, ee_on=ee_on, ee_off=ee_off,
                                                   kinematics=kinematics, parameters=trajectory_parameters,
                                                   q_rest=q_rest)
    windows: list[tuple[float, float]] = []
    for q0, q1 in ends:
        t0 = _time_at(timed_trajectory, q0, after=windows[-1][1] if windows else 0.0)
        windows.append((t0, _time_at(timed_trajectory, q1, after=t0)))
    notes = [*trajectory.notes, "the whole arm kept clear: " + "; ".join(
        f"{w} ({t0:.2f} s to {t1:.2f} s off the learned path by design)" for w, (t0, t1) in zip(words, windows))]
    if timing != "toppra" and not any("Toppra failed" in n for n in notes):
        notes.append("Toppra failed on a segment: timed by the minimum-jerk fallback")
    cleared = replace(trajectory, trajectory=timed_trajectory, grasp_time=marks[0], release_time=marks[1],
                      waypoint_steps=all_steps, waypoint_q=all_q, timing=timing, joint_moves=moves, notes=notes,
                      detours=tuple(windows))
    first_stretch = (int(steps[stretches[0][0]]), int(steps[stretches[-1][1] + 1]))
    return Cleared(cleared, stretch=first_stretch, how="; ".join(words), q_start=ends[0][0], q_goal=ends[0][1])


def blocked_stretches(trajectory: ArmTrajectory, path: NDArray[np.float64], ee_on: int, ee_off: int, *,
                      space: ArmSpace, resolution: float,
                      contact_zone: float) -> list[tuple[NDArray[np.float64], NDArray[np.float64], Phase]]:
    """(the last clear waypoint's joints (6,), the next clear one's, the phase) of each
    stretch of ``trajectory``'s waypoints (planned along ``path``, shape (n_steps, 8))
    where the arm comes too near something, as :func:`clear_whole_arm` finds them
    (``contact_zone``, m: the trajectory parameters'): what the joint-space detour plans
    between (``bench/bench_wholearm.py`` races it there)."""
    steps, qs = np.asarray(trajectory.waypoint_steps, dtype=int), np.asarray(trajectory.waypoint_q, float)
    phases = [phase_of_step(int(s), ee_on, ee_off) for s in steps]
    blocked = _blocked_edges(qs, phases, space, resolution, contact_steps(path, ee_on, ee_off, contact_zone)[steps])
    return [(qs[a], qs[b + 1], phases[a]) for a, b in (_contiguous(blocked) if blocked else [])]


def _contiguous(edges: list[int]) -> list[tuple[int, int]]:
    """(first, last) of each run of consecutive edge indices in ``edges`` (increasing)."""
    runs = [[edges[0], edges[0]]]
    for e in edges[1:]:
        if e == runs[-1][1] + 1:
            runs[-1][1] = e
        else:
            runs.append([e, e])
    return [(a, b) for a, b in runs]


def _replacement(path, *, qs, steps, phases, i0: int, j0: int, contact, space: ArmSpace, kinematics: ArmKinematics,
                 trajectory_parameters: TrajectoryParameters, parameters: WholeArmParameters, ee_on: int,
                 ee_off: int) -> tuple[NDArray[np.intp], NDArray[np.float64], str] | str:
    """(path steps, joints (n, 6), how in words) of the waypoints that replace those
    between waypoints ``i0`` and ``j0`` (the stretch's clear ends), or why there are none."""
    near = _first_nearness(qs, phases, space, i0, j0 - 1)
    what = _nearness_words(near, space.margin) if near else "the arm"
    s0, s1 = int(steps[i0]), int(steps[j0])
    for end, k in (("first", i0), ("last", j0)):
        if space.nearest_blocking(qs[k], phases[k], margin=_path_margin(bool(contact[steps[k]])),
                                  tool_margin=0.0) is not None:
            return f"{what} at the path's {end} waypoint (step {int(steps[k])}), " \
                   f"{_where(int(steps[k]), contact, ee_on, ee_off)}"
    # The edges of the stretch are all of its first waypoint's phase unless it crosses the
    # grasp or the release, whose waypoints lie in the contact zone.
    inside = steps[i0 + 1: j0]
    phase = phases[i0]
    if np.any(contact[inside]) or any(p != phase for p in phases[i0 + 1: j0]):
        step = int(inside[np.flatnonzero(contact[inside])[0]]) if np.any(contact[inside]) else s0
        held = ee_on if abs(step - ee_on) <= abs(step - ee_off) else ee_off
        pose = _at_the_pose(path, held, space=space, solver=PoseSolver(kinematics, trajectory_parameters),
                            ee_on=ee_on, ee_off=ee_off) if contact[step] else ""
        return f"{what} between path steps {s0} and {s1}, {_where(step, contact, ee_on, ee_off)}{pose}"
    shifted = _shifted(path, qs=qs, steps=steps, i0=i0, j0=j0, contact=contact, phase=phase, space=space,
                       kinematics=kinematics, trajectory_parameters=trajectory_parameters, parameters=parameters)
    if shifted is not None:
        new_steps, new_q, shift = shifted
        return new_steps, new_q, f"the path shifted {100 * shift:g} cm away"
    if phase == "held":
        return f"{what} between path steps {s0} and {s1}, carrying the part: the path shifted by up to " \
               f"{100 * parameters.shifts[-1]:g} cm does not keep the margin, and a joint-space detour would tilt " \
               f"the held part"
    found = detour(qs[i0], qs[j0], free=space.free(phase, everything=True), lower=np.asarray(kinematics.lower, float),
                   upper=np.asarray(kinematics.upper, float),
                   rng=np.random.default_rng(parameters.seed),
                   parameters=replace(parameters.detour, resolution=parameters.resolution))
    if found is None:
        return f"{what} between path steps {s0} and {s1}: neither the path shifted by up to " \
               f"{100 * parameters.shifts[-1]:g} cm nor a joint-space detour " \
               f"({parameters.detour.max_samples} samples) keeps the margin"
    new_q = _subdivided(found, trajectory_parameters.max_joint_step / 3)[1:-1]
    new_steps = np.clip(np.rint(np.linspace(s0, s1, len(new_q) + 2)[1:-1]), s0, max(s0, s1 - 1)).astype(np.intp)
    return new_steps, new_q, f"a joint-space detour ({len(found)} nodes)"


def _path_margin(in_contact: bool) -> float | None:
    """The links' margin a configuration of the path itself is tested with
    (:meth:`verify.arm_space.ArmSpace.nearest_blocking`; its tool always with 0: the
    adaptation sets where the tool goes): in the contact zone 0, touching, else the space's."""
    return 0.0 if in_contact else None


def _nearness_words(near: Nearness, margin: float) -> str:
    if near.distance < 0.0:
        return f"{near.robot_body} {-1000 * near.distance:.1f} mm into {near.other_body}"
    return f"{near.robot_body} {1000 * near.distance:.1f} mm from {near.other_body} (the margin: {1000 * margin:g} mm)"


def _where(step: int, contact: NDArray[np.bool_], ee_on: int, ee_off: int) -> str:
    if contact[step]:
        which = "grasp" if abs(step - ee_on) <= abs(step - ee_off) else "release"
        return f"within the approach to the {which}, where the path must hold"
    return "where no waypoint before or after it is clear"


def _at_the_pose(path: NDArray[np.float64], step: int, *, space: ArmSpace, solver: PoseSolver, ee_on: int,
                 ee_off: int) -> str:
    """What the arm's configurations at path step ``step``'s pose (its branches) meet, in
    words: whether any of them is clear (the contact zone's test: touching nothing)."""
    solutions = solver.every_solution(pose_from_row(path[step, 1:]))
    if not len(solutions):
        return ""
    phase = phase_of_step(step, ee_on, ee_off)
    met = [space.nearest_blocking(q, phase, margin=0.0) for q in solutions]
    if any(m is None for m in met):
        return ""
    which = "grasp" if abs(step - ee_on) <= abs(step - ee_off) else "release"
    nearest = max((m for m in met if m is not None), key=lambda m: m.distance)
    return f"; at the {which} each of the arm's {len(solutions)} configurations meets something " \
           f"(the least: {nearest.robot_body} {1000 * nearest.distance:+.1f} mm into {nearest.other_body})"


def _blocked_edges(qs: NDArray[np.float64], phases: list, space: ArmSpace, resolution: float,
                   in_contact: NDArray[np.bool_] | None = None) -> list[int]:
    """The edges k (waypoint k to k + 1) on which the arm comes within the margin,
    increasing; an edge between two waypoints of the contact zone (``in_contact``, per
    waypoint), where the path must hold whatever the step finds, is blocked only where
    the arm touches something: there the tool stands, by design, nearer a tool beside
    its target than the margin, and only verification's own test applies."""
    out = []
    for k in range(len(qs) - 1):
        held_still = in_contact is not None and bool(in_contact[k] and in_contact[k + 1])
        # The edge into the grasp's waypoint is before the grasp, the one into the
        # release's while held: each edge is of its first waypoint's phase.
        free = space.free(phases[k], margin=_path_margin(held_still), tool_margin=0.0)
        if not edge_free(qs[k], qs[k + 1], free, resolution):
            out.append(k)
    return out


def _first_nearness(qs, phases, space: ArmSpace, first: int, last: int) -> Nearness | None:
    """What is too near at the stretch's worst waypoint or edge midpoint."""
    found: list[Nearness] = []
    for k in range(first, last + 1):
        for q in (qs[k], 0.5 * (qs[k] + qs[k + 1]), qs[k + 1]):
            phase = phases[k]
            near = space.nearest_blocking(q, phase)
            if near is not None:
                found.append(near)
    return min(found, key=lambda n: n.distance) if found else None


def _shifted(path: NDArray[np.float64], *, qs, steps, i0: int, j0: int, contact, phase, space: ArmSpace,
             kinematics: ArmKinematics, trajectory_parameters: TrajectoryParameters,
             parameters: WholeArmParameters) -> tuple[NDArray[np.intp], NDArray[np.float64], float] | None:
    """(steps, joints (n, 6), shift m) of the stretch between waypoints ``i0`` and ``j0``
    along the path shifted away, the first that keeps the margin, or None."""
    s0, s1 = int(steps[i0]), int(steps[j0])
    if s1 - s0 < 2:
        return None
    travel = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(path[s0: s1 + 1, 1:4], axis=0), axis=1))]
    inner = np.unique(np.searchsorted(travel, np.arange(parameters.spacing, travel[-1], parameters.spacing)))
    inner = s0 + inner[(inner > 0) & (inner < s1 - s0)]
    if not len(inner):
        return None
    u = (inner - s0) / (s1 - s0)
    share = np.clip(np.minimum(u, 1.0 - u) * 3.0, 0.0, 1.0)
    share = share * share * (3 - 2 * share)  # smoothstep: no jolt where the shift starts
    chord = path[s1, 1:3] - path[s0, 1:3]
    side = np.array([-chord[1], chord[0], 0.0]) / max(float(np.linalg.norm(chord)), 1e-9)
    up = np.array([0.0, 0.0, 1.0])
    directions = [up, side, -side, (up + side) / math.sqrt(2), (up - side) / math.sqrt(2)]
    solver = PoseSolver(kinematics, trajectory_parameters)
    free = space.free(phase, everything=True)
    for shift in parameters.shifts:
        for direction in directions:
            moved = path.copy()
            moved[inner, 1:4] += shift * share[:, None] * direction
            try:
                q = joint_waypoints(moved, inner, solver, qs[i0], contact)
            except PlanningError:
                continue
            if np.abs(q[0] - qs[i0]).max() > trajectory_parameters.max_joint_step or \
                    np.abs(q[-1] - qs[j0]).max() > trajectory_parameters.max_joint_step:
                continue
            chain = np.vstack([qs[i0], q, qs[j0]])
            if all(free(c) for c in q) and all(edge_free(a, b, free, parameters.resolution)
                                               for a, b in zip(chain[:-1], chain[1:])):
                return inner.astype(np.intp), q, shift
    return None


def _subdivided(path: NDArray[np.float64], longest: float) -> NDArray[np.float64]:
    """``path`` (n, 6) with nodes added along its edges so that none is longer than
    ``longest`` rad in any joint (the timing's spline then stays near the straight edges)."""
    out = [path[0]]
    for a, b in zip(path[:-1], path[1:]):
        pieces = max(1, int(np.ceil(np.abs(b - a).max() / longest)))
        out += [a + (b - a) * (k / pieces) for k in range(1, pieces + 1)]
    return np.array(out)


def _time_at(trajectory, q: NDArray[np.float64], after: float) -> float:
    """s: when ``trajectory``, from ``after`` on, passes nearest to the joints ``q`` (6,)
    (sampled every 5 ms; it passes through them, a waypoint of its spline)."""
    times, samples, _, _ = joint_samples(trajectory)
    later = times >= after
    return float(times[later][int(np.argmin(np.linalg.norm(samples[later] - q, axis=1)))])
