"""A demonstration recorded on the real cell: a rosbag2 of the UR driver's topics -> a Demo.

``lfd demo import-bag`` (docs/ros2.md) reads a rosbag2 (sqlite3 or MCAP storage) with
``rosbags``, no ROS install needed:

- ``sensor_msgs/msg/JointState`` of both arms, by joint name (``left_shoulder_pan_joint``:
  ``ur_description``'s names with the arm's prefix, the driver's ``tf_prefix``), in any
  order within a message, from one topic for the cell (``/joint_states``) or one per arm
  (``/left/joint_states``). Their times are the messages' header stamps (the driver's
  clock).
- ``ur_msgs/msg/IOStates`` of the suction outputs (the digital output pin of each arm's
  valve). IOStates has no header: a message's time is when the bag received it, moved
  onto the driver's clock by the joint states' median delay (receive time - stamp).

Both arms' joints are resampled at the controller's rate (125 Hz) by linear
interpolation between the messages around each sample (the error is at most h^2/8
times the largest joint acceleration, h the messages' spacing: below a micro-radian at
the driver's 500 Hz); suction is a step, each sample taking the state of the latest IO
message at or before it. The TCP is forward kinematics of the joints through this
cell (world frame). The :class:`~lfd.demo.Demo` is then checked as a demo file is
(:func:`lfd.demo.check_demo`), and stored by the same path as ``lfd demo import``.

A bag that cannot give a demo is refused with a :class:`BagError` naming the problem and
the fix: not a bag, a topic missing or of another type, one arm only or joint names of
another robot, stamps out of order, a gap in the joint states, a missing IO pin; a joint
angle that is not finite, a stamp or receive time before 1970, a topic with one message
(each named by its topic, its index there and its stamp). Before rosbags opens anything,
every file of the bag it would open (the path given, metadata.yaml and the storage files
it lists) must be a regular file (a named pipe, a device or a folder is named as such and
never opened) of bounded size (:data:`MAX_METADATA_BYTES`, :data:`MAX_STORAGE_BYTES`).
A damaged or cut bag is named so (:mod:`lfd.bag_files`, which every reader of bags opens
them with).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lfd.bag_files import (
    MAX_METADATA_BYTES,
    MAX_STORAGE_BYTES,
    BagError,
    deserialized,
    open_bag,
    raw_messages,
    topic_connections,
)
from lfd.demo import Demo, check_demo
from workcell.assembly import ARMS
from workcell.errors import clip
from workcell.poses import rows_from_poses
from workcell.ros2_types import IO_STATES, JOINT_STATE, MAX_PIN, joint_names

__all__ = ["BagError", "BagTopics", "Recording", "bag_topics", "read_recording", "resample", "demo_from_bag",
           "RATE_HZ", "MAX_GAP_S", "MAX_METADATA_BYTES", "MAX_STORAGE_BYTES", "MAX_IO_GAP_S", "DEFAULT_JOINT_TOPIC", "DEFAULT_IO_TOPIC", "DEFAULT_PREFIXES",
           "DEFAULT_PINS"]

RATE_HZ = 125.0  # the UR10 (CB3) controller's rate: what every demo of lfd is sampled at
MAX_GAP_S = 0.1  # the longest wait between an arm's joint states that is interpolated over
MAX_IO_GAP_S = 1.0  # the longest wait between IO messages over which the suction state is held
DEFAULT_JOINT_TOPIC = "/joint_states"  # the driver's joint_state_broadcaster
DEFAULT_IO_TOPIC = "/io_and_status_controller/io_states"  # the driver's GPIO controller
DEFAULT_PREFIXES = {"left": "left_", "right": "right_"}  # the driver's tf_prefix of each arm
DEFAULT_PINS = {"left": 0, "right": 1}  # digital outputs 0 and 1 switch the two suction valves
_SHOWN_NAMES = 8
_STAMP = struct.Struct("<iI")  # builtin_interfaces/msg/Time in little-endian CDR


@dataclass(frozen=True)
class BagTopics:
    """Where each arm's data is in the bag.

    Attributes
    ----------
    joints, io : dict of arm -> str
        The JointState and the IOStates topic of each arm (both arms may share one).
    prefixes : dict of arm -> str
        The arm's joint-name prefix (``left_`` names ``left_shoulder_pan_joint``).
    pins : dict of arm -> int
        The digital output (``digital_out_states`` pin) that switches the arm's suction.
    """

    joints: dict
    prefixes: dict
    io: dict
    pins: dict

    def to_dict(self) -> dict:
        return {"joints": dict(self.joints), "prefixes": dict(self.prefixes), "io": dict(self.io),
                "pins": dict(self.pins)}


def bag_topics(topic: str | None = None, *, topic_left: str | None = None, topic_right: str | None = None,
               prefix_left: str = DEFAULT_PREFIXES["left"], prefix_right: str = DEFAULT_PREFIXES["right"],
               io_topic: str | None = None, io_topic_left: str | None = None, io_topic_right: str | None = None,
               pin_left: int = DEFAULT_PINS["left"], pin_right: int = DEFAULT_PINS["right"]) -> BagTopics:
    """The :class:`BagTopics` of the command's options: one joint-states topic for the cell
    (``topic``, default ``/joint_states``) or one per arm (``topic_left`` and ``topic_right``);
    likewise the IO. Refuses options that contradict each other."""
    if (topic_left is None) != (topic_right is None):
        raise BagError("give both --topic-left and --topic-right (each arm's JointState topic), or neither and "
                       "--topic for one topic that carries both arms")
    if topic_left is not None and topic is not None:
        raise BagError("give either --topic (one JointState topic for both arms) or --topic-left and --topic-right "
                       "(one per arm), not both")
    if topic_left is None:
        topic_left = topic_right = topic or DEFAULT_JOINT_TOPIC
    joints = {"left": topic_left, "right": topic_right}
    prefixes = {"left": prefix_left, "right": prefix_right}
    if joints["left"] == joints["right"] and prefix_left == prefix_right:
        raise BagError(f"both arms read {clip(topic_left)} with the prefix {prefix_left!r}: their joints would be the "
                       f"same; give each arm's prefix (--prefix-left, --prefix-right) or its own topic")
    io = {"left": io_topic_left or io_topic or DEFAULT_IO_TOPIC, "right": io_topic_right or io_topic or DEFAULT_IO_TOPIC}
    pins = {"left": pin_left, "right": pin_right}
    for arm, pin in pins.items():
        if not 0 <= pin <= MAX_PIN:
            raise BagError(f"--pin-{arm} {pin}: a digital output pin is 0 to {MAX_PIN}")
    if io["left"] == io["right"] and pin_left == pin_right:
        raise BagError(f"both arms' suction is pin {pin_left} of {clip(io['left'])}: give each arm's output "
                       f"(--pin-left, --pin-right) or its own IO topic (--io-topic-left, --io-topic-right)")
    return BagTopics(joints=joints, prefixes=prefixes, io=io, pins=pins)


@dataclass
class Recording:
    """What a bag recorded of both arms, on the driver's clock.

    Attributes
    ----------
    joint_times : dict of arm -> array, shape (n_arm,)
        Header stamps of the arm's joint states (s, increasing).
    joints : dict of arm -> array, shape (n_arm, 6)
        Joint positions (rad), shoulder pan to wrist 3.
    io_times : dict of arm -> array, shape (m_arm,)
        When each IO message was received, on the driver's clock (s, not decreasing).
    suction : dict of arm -> array of bool, shape (m_arm,)
        The suction output's state in each IO message.
    receive_delay_s : dict of arm -> float
        The median of receive time - header stamp of the arm's joint states.
    switching_pins : dict of arm -> list of int
        The digital outputs that switch on the arm's IO topic.
    """

    joint_times: dict
    joints: dict
    io_times: dict
    suction: dict
    receive_delay_s: dict
    switching_pins: dict


def _aligned(position: int, alignment: int) -> int:
    """CDR alignment: counted from the end of the 4-byte encapsulation header."""
    return 4 + -(-(position - 4) // alignment) * alignment


class _JointStateLayout:
    """Where the stamp and the positions lie in the CDR bytes of JointState messages laid
    out as one was (the same names, frame id and number of positions): such a message's
    bytes differ from it only there and in its velocities and efforts. A driver publishes
    thousands of them a minute; reading two fields by offset takes a microsecond, a full
    deserialization fifty. Every message whose bytes up to its positions differ is
    deserialized by rosbags, and its layout is checked against what rosbags read."""

    def __init__(self, raw: bytes, message):
        self.names = tuple(message.name)
        self.length = len(raw)
        at = 12  # the encapsulation header, then the stamp (int32 sec, uint32 nanosec)
        at += 4 + struct.unpack_from("<I", raw, at)[0]  # frame_id
        at = _aligned(at, 4)
        count = struct.unpack_from("<I", raw, at)[0]
        at += 4
        for _ in range(count):
            at = _aligned(at, 4)
            at += 4 + struct.unpack_from("<I", raw, at)[0]
        at = _aligned(at, 4)
        self.count = struct.unpack_from("<I", raw, at)[0]
        self.positions_at = _aligned(at + 4, 8)
        self.head = bytes(raw[:4])
        self.middle = bytes(raw[12: self.positions_at])
        if raw[:2] != b"\x00\x01" or not np.array_equal(self.positions(raw), np.asarray(message.position, float)):
            self.length = -1  # not little-endian CDR as expected: every message of it by rosbags

    def matches(self, raw) -> bool:
        return (len(raw) == self.length and raw[:4] == self.head
                and raw[12: self.positions_at] == self.middle)

    def stamp_ns(self, raw) -> int:
        sec, nanosec = _STAMP.unpack_from(raw, 4)
        return sec * 1_000_000_000 + nanosec

    def positions(self, raw) -> np.ndarray:
        return np.frombuffer(raw, "<f8", self.count, self.positions_at)


def _joint_messages(reader, connections: list, topic: str, where: str):
    """(index, receive ns, names, stamp ns, positions) of the JointState messages on ``connections``."""
    layout = None
    for k, (received, raw) in enumerate(raw_messages(reader, connections, where)):
        if layout is None or not layout.matches(raw):
            message = deserialized(raw, JOINT_STATE, topic, where)
            stamp = int(message.header.stamp.sec) * 1_000_000_000 + int(message.header.stamp.nanosec)
            positions = np.asarray(message.position, dtype=float)
            if len(positions) != len(message.name):
                raise BagError(f"{where}: message {k} on {clip(topic)} has {len(positions)} positions for "
                               f"{len(message.name)} joint names; the bag is damaged or not the driver's: record again")
            layout = _JointStateLayout(raw, message)
            yield k, received, layout.names, stamp, positions
        else:
            yield k, received, layout.names, layout.stamp_ns(raw), layout.positions(raw)


def _joint_states(reader, topic: str, arms: list, topics: BagTopics, where: str) -> dict:
    """arm -> (stamps ns (n,), received ns (n,), positions (n, 6)) of one JointState topic."""
    option = "--topic" if topics.joints["left"] == topics.joints["right"] else f"--topic-{arms[0]}"
    connections = topic_connections(reader, topic, JOINT_STATE, where, option)
    wanted = {arm: joint_names(topics.prefixes[arm]) for arm in arms}
    out: dict[str, tuple[list, list, list, list]] = {arm: ([], [], [], []) for arm in arms}
    seen: list[str] = []  # the joint names met, for the error that lists them
    orders: dict[tuple, dict[str, list[int]]] = {}  # message's names -> arm -> its joints' indices
    for k, received, names, stamp, positions in _joint_messages(reader, connections, topic, where):
        if names not in orders:
            if len(seen) < _SHOWN_NAMES:
                seen.extend(n for n in names if n not in seen)
            index = {name: i for i, name in enumerate(names)}
            orders[names] = {}
            for arm in arms:
                present = [n for n in wanted[arm] if n in index]
                if present and len(present) < 6:
                    missing = [n for n in wanted[arm] if n not in index]
                    raise BagError(f"{where}: message {k} on {clip(topic)} names {len(present)} of the {arm} arm's "
                                   f"6 joints (no {', '.join(missing)}); record the driver's joint states whole")
                if present:
                    orders[names][arm] = [index[n] for n in wanted[arm]]
        for arm, order in orders[names].items():
            stamps, receipts, rows, indices = out[arm]
            stamps.append(stamp)
            receipts.append(received)
            rows.append(positions[order])
            indices.append(k)
    for arm in arms:
        if not out[arm][0]:
            raise BagError(_no_joints_message(where, topic, arm, wanted=wanted[arm], seen=seen, topics=topics))
    found = {}
    for arm, (s, r, q, k) in out.items():
        found[arm] = (np.array(s, dtype=np.int64), np.array(r, dtype=np.int64), np.array(q))
        _check_joint_values(*found[arm], np.array(k), arm=arm, topic=topic, names=wanted[arm], where=where)
    return found


def _stamp_text(ns: int) -> str:
    """A stamp as ROS writes it: sec.nanosec (sec may be negative: before 1970)."""
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    return f"{sec}.{nanosec:09d} s"


def _check_joint_values(stamps: np.ndarray, received: np.ndarray, q: np.ndarray, indices: np.ndarray, *, arm: str,
                        topic: str, names: list, where: str) -> None:
    """Every joint angle an arm's messages give is finite, every stamp and receive time
    after 1970, and there are at least two messages: each refusal names the message by
    its index on the topic and its stamp."""
    bad = ~np.isfinite(q)
    if bad.any():
        row, joint = np.argwhere(bad)[0]
        raise BagError(f"{where}: message {indices[row]} on {clip(topic)} (stamped {_stamp_text(stamps[row])}) "
                       f"gives {names[joint]} = {q[row, joint]}, not a finite joint angle: the bag is damaged or "
                       f"was not written by the UR driver (a controller reports every joint's angle); record again")
    before = (stamps < 0) | ((stamps == 0) & np.any(stamps != 0))
    if before.any():
        row = int(np.flatnonzero(before)[0])
        raise BagError(f"{where}: message {indices[row]} on {clip(topic)} is stamped {_stamp_text(stamps[row])}, "
                       f"before 1970 (or not at all): the {arm} arm's joint states need the driver's clock; "
                       f"record again with the robot's clock set (the driver stamps each message)")
    if np.any(received <= 0):
        row = int(np.flatnonzero(received <= 0)[0])
        raise BagError(f"{where}: message {indices[row]} on {clip(topic)} was received at "
                       f"{_stamp_text(received[row])}, before 1970 (or not at all): the recording computer's clock "
                       f"was not set; record again with it set")
    if len(stamps) < 2:
        raise BagError(f"{where}: {clip(topic)} holds one message of the {arm} arm's joint states (message "
                       f"{indices[0]}, stamped {_stamp_text(stamps[0])}); a demo needs at least 2, spanning the "
                       f"whole demonstration: record it with the driver running from before the first grasp to "
                       f"after the last release")


def _no_joints_message(where: str, topic: str, arm: str, *, wanted: list, seen: list, topics: BagTopics) -> str:
    names = ", ".join(clip(n, 40) for n in seen[:_SHOWN_NAMES]) + (" ..." if len(seen) > _SHOWN_NAMES else "")
    prefixes = sorted({n[: -len("shoulder_pan_joint")] for n in seen if n.endswith("shoulder_pan_joint")})
    others = {topics.prefixes[a] for a in ARMS if a != arm and topics.joints[a] == topic}
    free = [p for p in prefixes if p not in others]
    if free:
        fix = f"the bag's UR joints have the prefix {' or '.join(map(repr, free))}: give the {arm} arm's with --prefix-{arm}"
    elif prefixes:
        fix = f"the bag holds the other arm's joints only ({', '.join(map(repr, prefixes))}): record both arms"
    else:
        fix = ("these are not a UR arm's joints (ur_description names them shoulder_pan_joint ... wrist_3_joint): "
               "record the UR driver's joint states")
    return (f"{where}: no JointState on {clip(topic)} names the {arm} arm's joints ({wanted[0]} ... {wanted[-1]}, "
            f"prefix {topics.prefixes[arm]!r}); its messages name {names or 'no joints'}. A demo needs both arms: "
            f"{fix}")


def _checked_stamps(stamps: np.ndarray, arm: str, topic: str, where: str) -> None:
    if stamps[0] == 0:
        raise BagError(f"{where}: the {arm} arm's joint states on {clip(topic)} have no header stamps (zero); record "
                       f"the UR driver's joint_state_broadcaster, which stamps them")
    step = np.diff(stamps)
    if np.any(step <= 0):
        k = int(np.flatnonzero(step <= 0)[0]) + 1
        raise BagError(f"{where}: the {arm} arm's joint states on {clip(topic)} are out of order: message {k} is "
                       f"stamped {(stamps[k] - stamps[k - 1]) * 1e-9:+.6f} s after the one before (it must be "
                       f"later); record again from one driver (two publishers on one topic, or a clock set back)")
    if np.any(step > MAX_GAP_S * 1e9):
        k = int(np.argmax(step))
        raise BagError(f"{where}: a gap of {step[k] * 1e-9:.3g} s in the {arm} arm's joint states on {clip(topic)} "
                       f"{(stamps[k] - stamps[0]) * 1e-9:.3f} s after the first (at most {MAX_GAP_S:g} s is "
                       f"interpolated over): messages were lost; record again (a lighter load on the recording "
                       f"computer, 'ros2 bag record' with a larger cache)")


def _io_states(reader, arm: str, topics: BagTopics, where: str) -> tuple:
    """(received ns (m,), suction on (m,), the digital outputs that switch) of the arm's IO topic and pin."""
    topic, pin = topics.io[arm], topics.pins[arm]
    option = "--io-topic" if topics.io["left"] == topics.io["right"] else f"--io-topic-{arm}"
    connections = topic_connections(reader, topic, IO_STATES, where, option)
    received_ns: list[int] = []
    states: list[bool] = []
    known: dict[bytes, dict[int, bool]] = {}  # message bytes -> pin -> state
    last: dict[int, bool] | None = None
    switching: set[int] = set()
    for k, (received, raw) in enumerate(raw_messages(reader, connections, where)):
        raw = bytes(raw)
        if raw not in known:  # the same bytes, the same states: a few distinct messages in a recording
            message = deserialized(raw, IO_STATES, topic, where)
            known[raw] = {int(d.pin): bool(d.state) for d in message.digital_out_states}
        outputs = known[raw]
        if outputs != last:
            switching.update(p for p in outputs if last is not None and outputs[p] != last.get(p))
            last = outputs
        if pin not in outputs:
            have = ", ".join(map(str, sorted(outputs))) or "none"
            raise BagError(f"{where}: IO message {k} on {clip(topic)} has no digital output pin {pin} (pins: {have}); "
                           f"give the {arm} suction valve's output with --pin-{arm}")
        received_ns.append(received)
        states.append(outputs[pin])
    times = np.array(received_ns, dtype=np.int64)
    if np.any(times <= 0):
        k = int(np.flatnonzero(times <= 0)[0])
        raise BagError(f"{where}: IO message {k} on {clip(topic)} was received at {_stamp_text(times[k])}, before "
                       f"1970 (or not at all): the recording computer's clock was not set; record again with it set")
    if len(times) < 2:
        raise BagError(f"{where}: {clip(topic)} holds one IO message (received at {_stamp_text(times[0])}); a demo "
                       f"needs at least 2, for the {arm} suction's state over the whole demonstration: record the "
                       f"driver's io_and_status_controller with the joint states")
    return times, np.array(states, dtype=bool), sorted(switching)


def read_recording(path, topics: BagTopics) -> Recording:
    """Both arms' joint states and suction outputs from the rosbag2 at ``path`` (a bag
    folder, or its one ``.db3`` or ``.mcap`` file).

    Raises
    ------
    BagError
        Not a bag, or a file of it no regular file or too large; a topic missing or of
        another type; an arm's joints not in it; a joint angle not finite; a stamp or
        receive time before 1970; one message only; stamps out of order; a gap of more
        than :data:`MAX_GAP_S` in an arm's joint states; an IO message without the arm's
        pin, or a gap of more than :data:`MAX_IO_GAP_S` between IO messages.
    """
    path = Path(path)
    where = clip(path, 200)
    reader = open_bag(path)
    try:
        joints = {}
        for topic in dict.fromkeys(topics.joints.values()):
            arms = [arm for arm in ARMS if topics.joints[arm] == topic]
            joints.update(_joint_states(reader, topic, arms, topics, where))
        io = {arm: _io_states(reader, arm, topics, where) for arm in ARMS}
    finally:
        reader.close()
    recording = Recording({}, {}, {}, {}, {}, {})
    origin = min(int(joints[arm][0][0]) for arm in ARMS)  # ns; times in s from here keep their precision
    for arm in ARMS:
        stamps, received, q = joints[arm]
        _checked_stamps(stamps, arm, topics.joints[arm], where)
        delay = int(np.median(received - stamps))
        io_received, on, switching = io[arm]
        recording.switching_pins[arm] = switching
        gaps = np.diff(io_received)
        if len(gaps) and gaps.max() > MAX_IO_GAP_S * 1e9:
            k = int(np.argmax(gaps))
            raise BagError(f"{where}: a gap of {gaps[k] * 1e-9:.3g} s between the IO messages on "
                           f"{clip(topics.io[arm])} (at most {MAX_IO_GAP_S:g} s): the {arm} suction state is unknown "
                           f"there; record again with the driver's io_and_status_controller running")
        recording.joint_times[arm] = (stamps - origin) * 1e-9
        recording.joints[arm] = q
        recording.io_times[arm] = (io_received - delay - origin) * 1e-9
        recording.suction[arm] = on
        recording.receive_delay_s[arm] = delay * 1e-9
    return recording


def resample(recording: Recording, rate_hz: float = RATE_HZ, where: str = "the bag") -> tuple:
    """The recording at ``rate_hz`` over the time both arms' joints and suction are known.

    Returns
    -------
    times : array, shape (n,)
        From 0 (s).
    joints : dict of arm -> array, shape (n, 6)
        Linearly interpolated between the joint states around each sample.
    suction : dict of arm -> array, shape (n,)
        1.0 On, 0.0 Off: the state of the latest IO message at or before each sample.
    start : float
        The first sample's time in the recording's times (s).
    """
    start = max(max(recording.joint_times[arm][0], recording.io_times[arm][0]) for arm in ARMS)
    end = min(min(recording.joint_times[arm][-1], recording.io_times[arm][-1] + MAX_IO_GAP_S) for arm in ARMS)
    count = int(np.floor((end - start) * rate_hz + 1e-9)) + 1
    if end <= start or count < 2:
        raise BagError(f"{where}: the arms' joint states and IO messages are not recorded at the same time (they "
                       f"overlap {max(end - start, 0.0):.3g} s); record both arms and their IO in one bag")
    times = np.arange(count) / rate_hz
    at = start + times
    joints, suction = {}, {}
    for arm in ARMS:
        t, q = recording.joint_times[arm], recording.joints[arm]
        joints[arm] = np.column_stack([np.interp(at, t, q[:, j]) for j in range(6)])
        latest = np.searchsorted(recording.io_times[arm], at + 1e-12, side="right") - 1
        suction[arm] = recording.suction[arm][latest].astype(float)
    return times, joints, suction, start


def demo_from_bag(path, topics: BagTopics, *, kinematics: dict, objects: list, teacher: str, assembly=None,
                  rate_hz: float = RATE_HZ, cell: str | None = None) -> Demo:
    """The demo a rosbag2 recorded, checked as an imported demo file is.

    Parameters
    ----------
    path : str or Path
        The bag (folder, or its ``.db3`` or ``.mcap`` file).
    topics : BagTopics
    kinematics : dict of arm -> workcell.ArmKinematics
        The cell's: the TCP (world frame) is their forward kinematics of the joints.
    objects : list of SceneObject
        The objects on the table at the start.
    teacher : str
    assembly : workcell.Assembly, optional
        The catalogue whose demonstrated parts must be among ``objects``.
    cell : str, optional
        The cell's directives: the joint path must not pass into its collision geometry.

    Raises
    ------
    BagError, lfd.demo.DemoFileError
        Naming the bag, the topic, message or sample, the problem and the fix.
    """
    where = clip(Path(path), 200)
    recording = read_recording(path, topics)
    times, joints, suction, start = resample(recording, rate_hz, where)
    if not any(np.any(np.diff(suction[arm])) for arm in ARMS):
        others = sorted(set().union(*recording.switching_pins.values()))
        pins = " and ".join(f"{arm} pin {topics.pins[arm]} of {clip(topics.io[arm])}" for arm in ARMS)
        raise BagError(f"{where}: the suction never switches ({pins}): a demo grasps and releases a part; "
                       + (f"the outputs that switch in the bag are pins {', '.join(map(str, others))}: give the "
                          f"valves' with --pin-left and --pin-right" if others else
                          "no digital output switches in the bag: was the suction recorded?"))
    samples = np.empty((len(times), 29))
    samples[:, 0] = times
    for k, arm in enumerate(ARMS):
        samples[:, 1 + 6 * k: 7 + 6 * k] = joints[arm]
        samples[:, 13 + 7 * k: 20 + 7 * k] = rows_from_poses([kinematics[arm].tcp_pose(q) for q in joints[arm]])
        samples[:, 27 + k] = suction[arm]
    meta = {"source": "rosbag2", "bag": Path(path).name, "topics": topics.to_dict(), "rate_hz": rate_hz,
            "start_s": float(start), "receive_delay_s": recording.receive_delay_s,
            "messages": {arm: {"joint_states": len(recording.joint_times[arm]), "io_states":
                               len(recording.io_times[arm])} for arm in ARMS}}
    demo = Demo(teacher=teacher, seed=None, rate_hz=rate_hz, samples=samples, objects=list(objects), meta=meta)
    return check_demo(demo, where, kinematics=kinematics, assembly=assembly, cell=cell)
