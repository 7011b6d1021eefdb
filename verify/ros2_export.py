"""A verified plan as the UR ROS 2 driver's goals (``lfd export --format ros2``; docs/ros2.md).

Per subtask one ``trajectory_msgs/msg/JointTrajectory`` with the driver's joint names
(``ur_description``'s, with the arm's prefix) and the verified timing: points at some of
the plan's stored samples of its Toppra-timed trajectory (``time_from_start`` to the
nanosecond), each with its positions and the verified trajectory's velocities there. The
joint_trajectory_controller interpolates between points given with both by the cubic
Hermite of their positions and velocities; the plan's trajectory between two stored
samples is that Hermite too (``PiecewisePolynomial.CubicShapePreserving``). All the
samples (every 10 ms) would make a goal longer than one shell argument may be, so a
subtask keeps the fewest through which the controller's interpolation stays within
:data:`MAX_DEVIATION_RAD` of the verified trajectory (measured at every stored sample and
half way between two, and written down).

Written into one folder lfd owns, as one set (:func:`workcell.files.owned_set`: the user's
files there are left as they are; ``steps.yaml`` is removed first and written last):

- ``goals/NN_<key>.yaml``: the ``control_msgs/action/FollowJointTrajectory`` goal, for
  ``ros2 action send_goal <action> control_msgs/action/FollowJointTrajectory "$(cat FILE)"``;
- ``io/NN_<key>.yaml``: the subtask's suction switches as ``ur_msgs/srv/SetIO`` requests
  (fun 1 = FUN_SET_DIGITAL_OUT, the arm's pin, state 1.0 On / 0.0 Off), each with the
  time it is due from the goal's start;
- ``steps.yaml``: the order, and per step the action, the goal, the IO service and file;
- ``bag/``: one rosbag2 with every trajectory and every switch on the plan's timeline.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path

import numpy as np
import yaml
from rosbags.rosbag2 import StoragePlugin, Writer

from verify.plan import NotVerifiedError
from workcell.arm_poses import REST
from workcell.assembly import ARMS
from workcell.errors import UserError
from workcell.files import owned_set, write_atomically
from workcell.ros2_types import (
    FUN_SET_DIGITAL_OUT,
    JOINT_TRAJECTORY,
    SET_IO_REQUEST,
    duration_of,
    joint_names,
    typestore,
)

__all__ = ["CellNames", "ExportedSubtask", "export_plan", "subtask_points", "FORMAT", "EXPORT_FILES", "MAX_GOAL_BYTES",
           "MAX_DEVIATION_RAD", "DEVIATIONS_RAD", "GAP_S", "LEAD_IN_S", "BAG_TOPICS"]

FORMAT = "lfd-ros2-export 1"
EXPORT_FILES = ("steps.yaml", "goals", "io", "bag")  # what an export writes into its folder
# A goal goes to `ros2 action send_goal` as one shell argument, "$(cat FILE)": Linux takes
# at most 128 KiB (MAX_ARG_STRLEN) in one argument. The goal files stay under it.
MAX_GOAL_BYTES = 120 * 1024
# The goal's interpolation against the verified trajectory: the tightest of these whose goal
# fits one shell argument (1e-5 rad is 12 um at the UR10's 1.2 m reach; 1e-4 rad, 0.12 mm).
DEVIATIONS_RAD = (1e-5, 2e-5, 5e-5, 1e-4)
MAX_DEVIATION_RAD = DEVIATIONS_RAD[-1]
_POSITION_DIGITS = 10  # significant digits written: 5e-10 rad at most, within 2 pi
_VELOCITY_DIGITS = 7
GAP_S = 0.5  # the bag's timeline: before the first subtask and between two, as the simulator runs a plan
# Each goal's first point comes this late: the controller moves the arm from where it stands
# (at rest, or where its last subtask ended) to the verified trajectory's start, a few
# hundredths of a radian (the move the simulator makes in its GAP_S between subtasks; at
# most 0.08 rad in the first run's plan, so 1 s keeps it gentle: under 0.25 rad/s^2).
LEAD_IN_S = 1.0
BAG_TOPICS = {"trajectory": "/lfd/{arm}/joint_trajectory", "set_io": "/lfd/{arm}/set_io"}


class ExportError(UserError):
    """A verified plan that cannot be written as the driver's goals."""


@dataclass(frozen=True)
class CellNames:
    """The real cell's names: joint prefixes, where each arm's controllers are, the pins.

    Attributes
    ----------
    prefixes : dict of arm -> str
        The driver's ``tf_prefix`` of each arm (``left_`` names ``left_shoulder_pan_joint``).
    namespaces : dict of arm -> str
        The namespace of each arm's driver (``/left``).
    controller : str
        The trajectory controller (the driver's ``scaled_joint_trajectory_controller``).
    io_services : dict of arm -> str
        The ``ur_msgs/srv/SetIO`` service that switches the arm's suction.
    pins : dict of arm -> int
        The digital output of each arm's suction valve.
    """

    prefixes: dict = field(default_factory=lambda: {"left": "left_", "right": "right_"})
    namespaces: dict = field(default_factory=lambda: {"left": "/left", "right": "/right"})
    controller: str = "scaled_joint_trajectory_controller"
    io_services: dict = field(default_factory=lambda: {arm: "/io_and_status_controller/set_io" for arm in ARMS})
    pins: dict = field(default_factory=lambda: {"left": 0, "right": 1})

    def action(self, arm: str) -> str:
        return f"{self.namespaces[arm].rstrip('/')}/{self.controller}/follow_joint_trajectory"

    def joints(self, arm: str) -> list:
        return joint_names(self.prefixes[arm])


@dataclass
class ExportedSubtask:
    """One subtask as the driver gets it.

    Attributes
    ----------
    key, arm : str
    times : array, shape (n,)
        The points' times in the verified trajectory (s; ``time_from_start`` is
        :data:`LEAD_IN_S` later).
    positions, velocities : array, shape (n, 6)
        rad, rad/s; shoulder pan to wrist 3.
    switches : list of (time s, on)
        The suction switches, from the verified trajectory's start.
    max_error_rad : float
        The largest deviation of the controller's interpolation from the verified trajectory.
    """

    key: str
    arm: str
    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    switches: list
    max_error_rad: float = 0.0
    lead_in_s: float = LEAD_IN_S

    @property
    def times_from_start(self) -> np.ndarray:
        """The points' ``time_from_start`` (s)."""
        return self.lead_in_s + self.times

    @property
    def due(self) -> list:
        """(time from the goal's start s, on) of each suction switch."""
        return [(self.lead_in_s + t, on) for t, on in self.switches]


def _hermite(times, positions, velocities, at) -> np.ndarray:
    """The cubic Hermite through (times, positions, velocities) at ``at`` (m,): shape (m, 6)."""
    k = np.clip(np.searchsorted(times, at, side="right") - 1, 0, len(times) - 2)
    h = (times[k + 1] - times[k])[:, None]
    s = (at - times[k])[:, None] / h
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    return (h00 * positions[k] + h10 * h * velocities[k] + h01 * positions[k + 1] + h11 * h * velocities[k + 1])


def _rounded(values: np.ndarray, digits: int) -> np.ndarray:
    """``values`` to ``digits`` significant digits, as the files write them."""
    return np.array([[float(f"{x:.{digits}g}") for x in row] for row in values])


def _errors(kept: np.ndarray, breaks, *, q, written_q, written_v, middles, q_middles) -> tuple:
    """The Hermite through the ``kept`` breaks (the values as written): its largest joint
    error against the trajectory at every break, (n,), and half way between two, (n - 1,)."""
    times, positions, velocities = breaks[kept], written_q[kept], written_v[kept]
    at_breaks = np.max(np.abs(_hermite(times, positions, velocities, breaks) - q), axis=1)
    at_middles = np.max(np.abs(_hermite(times, positions, velocities, middles) - q_middles), axis=1)
    return at_breaks, at_middles


def subtask_points(trajectory, tolerance: float = DEVIATIONS_RAD[0]) -> tuple:
    """The points of a verified trajectory (a PiecewisePolynomial through the stored
    samples, its breaks): the fewest breaks, found by splitting, through which the cubic
    Hermite of their positions and the trajectory's velocities stays within
    ``tolerance`` (rad) of the trajectory at every break and half way between two.

    Returns
    -------
    times : array, shape (m,)
        A subset of the breaks, the first and the last among them.
    positions, velocities : array, shape (m, 6)
        The trajectory's there, to 10 and 7 significant digits (as the files write them);
        the last velocities 0 (it ends at rest).
    error : float
        The largest deviation found (rad).
    """
    breaks = np.asarray(trajectory.get_segment_times())
    q = trajectory.vector_values(breaks).T
    v = trajectory.derivative(1).vector_values(breaks).T
    v[-1] = 0.0  # ends at rest (the plan's trajectory has zero end derivatives): the controller requires it
    written_q, written_v = _rounded(q, _POSITION_DIGITS), _rounded(v, _VELOCITY_DIGITS)  # as the files hold them
    middles = (breaks[:-1] + breaks[1:]) / 2
    q_middles = trajectory.vector_values(middles).T
    kept = np.array([0, len(breaks) - 1])
    while True:
        at_breaks, at_middles = _errors(kept, breaks, q=q, written_q=written_q, written_v=written_v, middles=middles,
                                        q_middles=q_middles)
        # Where to split: the break with the largest error, its own or beside it.
        score = at_breaks.copy()
        score[:-1] = np.maximum(score[:-1], at_middles)
        score[1:] = np.maximum(score[1:], at_middles)
        score[kept] = -1.0
        added = []
        for lo, hi in zip(kept[:-1], kept[1:]):
            if hi - lo > 1 and max(at_breaks[lo:hi + 1].max(), at_middles[lo:hi].max()) > tolerance:
                added.append(lo + 1 + int(np.argmax(score[lo + 1:hi])))
        if not added:
            break
        kept = np.unique(np.r_[kept, added])
    return breaks[kept], written_q[kept], written_v[kept], float(max(at_breaks.max(), at_middles.max()))


def _goal(names: list, subtask: ExportedSubtask) -> dict:
    """The FollowJointTrajectory goal of a subtask, as ``ros2 action send_goal`` reads YAML."""
    points = []
    for t, q, qd in zip(subtask.times_from_start, subtask.positions, subtask.velocities):
        sec, nanosec = duration_of(float(t))
        points.append({"positions": [float(v) for v in q], "velocities": [float(v) for v in qd],
                       "time_from_start": {"sec": sec, "nanosec": nanosec}})
    return {"trajectory": {"joint_names": list(names), "points": points}}


def _number(value: float) -> str:
    """A float as YAML reads it back as that float (PyYAML's floats need a point: 1.0e-05)."""
    text = repr(float(value))
    mantissa, e, exponent = text.partition("e")
    if e and "." not in mantissa:
        text = f"{mantissa}.0e{exponent}"
    return text


def _goal_text(names: list, subtask: ExportedSubtask) -> str:
    """The goal (:func:`_goal`) as YAML, a point a line (the file must stay small)."""
    goal = _goal(names, subtask)["trajectory"]
    lines = ["trajectory:", f"  joint_names: [{', '.join(goal['joint_names'])}]", "  points:"]
    for p in goal["points"]:
        lines.append(f"  - {{positions: [{', '.join(map(_number, p['positions']))}], "
                     f"velocities: [{', '.join(map(_number, p['velocities']))}], "
                     f"time_from_start: {{sec: {p['time_from_start']['sec']}, "
                     f"nanosec: {p['time_from_start']['nanosec']}}}}}")
    return "\n".join(lines) + "\n"


def _io_requests(subtask: ExportedSubtask, names: CellNames) -> list:
    out = []
    for t, on in subtask.due:
        sec, nanosec = duration_of(t)
        out.append({"due_s": float(t), "due": {"sec": sec, "nanosec": nanosec}, "service": names.io_services[subtask.arm],
                    "type": "ur_msgs/srv/SetIO",
                    "request": {"fun": FUN_SET_DIGITAL_OUT, "pin": int(names.pins[subtask.arm]),
                                "state": 1.0 if on else 0.0}})
    return out


def _exported(planned, names: CellNames) -> ExportedSubtask:
    """A verified subtask's points (:func:`subtask_points`) at the tightest deviation of
    :data:`DEVIATIONS_RAD` whose goal file is short enough for one shell argument."""
    trajectory = planned.trajectory
    switches = [(float(trajectory.grasp_time), True), (float(trajectory.release_time), False)]
    for tolerance in DEVIATIONS_RAD:
        times, q, qd, error = subtask_points(trajectory.trajectory, tolerance)
        subtask = ExportedSubtask(planned.key, planned.arm, times, q, qd, switches, error)
        size = len(_goal_text(names.joints(planned.arm), subtask).encode())
        if size <= MAX_GOAL_BYTES:
            return subtask
    raise ExportError(f"{planned.key}: its goal takes {len(times)} points to stay within {tolerance:g} rad of the "
                      f"verified trajectory, {size >> 10} KiB, more than one shell argument may hold "
                      f"({MAX_GOAL_BYTES >> 10} KiB): the subtask is too long for 'ros2 action send_goal'; plan it "
                      f"in a smaller scene, or send the trajectory from a program")


def _timeline(subtasks: list) -> list:
    """The start of each subtask on the bag's timeline (s): :data:`GAP_S` before the first
    and between two, as the simulator runs a plan."""
    starts, t = [], GAP_S
    for s in subtasks:
        starts.append(t)
        t += float(s.times_from_start[-1]) + GAP_S
    return starts


def _write_bag(folder: Path, subtasks: list, names: CellNames, epoch_ns: int, storage: str) -> None:
    store = typestore()
    JointTrajectory = store.types[JOINT_TRAJECTORY]
    Point = store.types["trajectory_msgs/msg/JointTrajectoryPoint"]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    Duration = store.types["builtin_interfaces/msg/Duration"]
    SetIO = store.types[SET_IO_REQUEST]
    plugin = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP}[storage]
    records = []
    for start, s in zip(_timeline(subtasks), subtasks):
        points = [Point(positions=np.asarray(q, dtype=np.float64), velocities=np.asarray(qd, dtype=np.float64),
                        accelerations=np.empty(0, dtype=np.float64), effort=np.empty(0, dtype=np.float64),
                        time_from_start=Duration(*duration_of(float(t))))
                  for t, q, qd in zip(s.times_from_start, s.positions, s.velocities)]
        message = JointTrajectory(header=Header(stamp=Time(sec=0, nanosec=0), frame_id=""),
                                  joint_names=names.joints(s.arm), points=points)
        records.append((start, BAG_TOPICS["trajectory"].format(arm=s.arm), JOINT_TRAJECTORY, message))
        for t, on in s.due:
            request = SetIO(fun=FUN_SET_DIGITAL_OUT, pin=int(names.pins[s.arm]), state=1.0 if on else 0.0)
            records.append((start + t, BAG_TOPICS["set_io"].format(arm=s.arm), SET_IO_REQUEST, request))
    with Writer(folder, version=8, storage_plugin=plugin) as writer:
        connections = {}
        for arm in ARMS:
            for kind, msgtype in (("trajectory", JOINT_TRAJECTORY), ("set_io", SET_IO_REQUEST)):
                topic = BAG_TOPICS[kind].format(arm=arm)
                connections[topic] = writer.add_connection(topic, msgtype, typestore=store)
        for t, topic, msgtype, message in sorted(records, key=lambda r: r[0]):
            writer.write(connections[topic], epoch_ns + int(round(t * 1e9)), store.serialize_cdr(message, msgtype))


def _epoch_ns(created: str) -> int:
    """The bag's start: when the plan was made (ns since 1970), so that one plan gives one bag."""
    try:
        return int(datetime.fromisoformat(created).timestamp()) * 1_000_000_000
    except (TypeError, ValueError):
        return 0


def export_plan(plan, out, *, names: CellNames | None = None, created: str = "", source: str = "",
                storage: str = "sqlite3") -> list:
    """Write a verified plan's goals, IO requests, steps and bag into ``out`` as one set.

    Parameters
    ----------
    plan : verify.plan.ScenePlan
        A plan that passed verification (the caller's gate: ``lfd export`` verifies the
        stored trajectories again first).
    out : str or Path
    names : CellNames, optional
    created, source : str
        When the plan was made and its folder, for ``steps.yaml`` and the bag's start time.
    storage : str
        The bag's storage, ``sqlite3`` (ROS 2 Humble's default) or ``mcap``.

    Returns
    -------
    list of ExportedSubtask
    """
    if not plan.passed:
        failed = [s.key for s in plan.subtasks if not s.passed]
        raise NotVerifiedError(f"verification did not pass {', '.join(failed)}: the plan may not be exported; plan again")
    if not plan.subtasks:
        raise ExportError("the plan holds no motions: there is nothing to export; plan again")
    names = names or CellNames()
    subtasks = [_exported(s, names) for s in plan.subtasks]
    stems = [f"{k + 1:02d}_{s.key}" for k, s in enumerate(subtasks)]
    expect = [*EXPORT_FILES] + [f"{f}/{stem}.yaml" for stem in stems for f in ("goals", "io")]
    step_entries: list[dict] = []  # one a subtask, filled as its files are written
    steps = {"format": FORMAT, "plan": source, "created": created, "order": [s.key for s in subtasks],
             "before": {"rest_positions": {arm: {"joint_names": names.joints(arm),
                                                 "positions": [float(v) for v in REST[arm]]} for arm in ARMS},
                        "note": "both arms at rest, suction off, before the first goal; each goal moves its arm "
                                f"from where it stands to its start_positions in its first {LEAD_IN_S:g} s "
                                f"(lead_in_s), then follows the verified trajectory"},
             "steps": step_entries}
    with owned_set(out, what="export folder", last="steps.yaml", purpose="exported into", expect=expect) as folder:
        for k, s in enumerate(subtasks):
            stem = f"{k + 1:02d}_{s.key}"
            write_atomically(folder / "goals" / f"{stem}.yaml", _goal_text(names.joints(s.arm), s))
            io = _io_requests(s, names)
            write_atomically(folder / "io" / f"{stem}.yaml",
                             yaml.safe_dump({"subtask": s.key, "arm": s.arm, "requests": io}, sort_keys=False,
                                            default_flow_style=None))
            step_entries.append({"subtask": s.key, "arm": s.arm, "action": names.action(s.arm),
                                 "action_type": "control_msgs/action/FollowJointTrajectory",
                                 "goal": f"goals/{stem}.yaml", "io": f"io/{stem}.yaml",
                                 "duration_s": float(s.times_from_start[-1]), "points": len(s.times),
                                 "lead_in_s": s.lead_in_s,
                                 "start_positions": [float(v) for v in s.positions[0]],
                                 "max_interpolation_error_rad": s.max_error_rad,
                                 "switches": [{"due_s": r["due_s"], "service": r["service"],
                                               "request": r["request"]} for r in io]})
        write_atomically(folder / "steps.yaml", yaml.safe_dump(steps, sort_keys=False, default_flow_style=None,
                                                               width=10_000))
        _write_bag(folder / "bag", subtasks, names, _epoch_ns(created), storage)
    return subtasks
