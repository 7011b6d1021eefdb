"""A simulated demo recorded into a rosbag2 as the UR ROS 2 driver and ``ros2 bag record``
would record it: the tests of ``lfd demo import-bag`` (tests/test_ros2.py) make their
bags with :func:`write_driver_bag`, good and bad.

The demo's joints are taken as a continuous motion (a cubic spline through its 125 Hz
samples); the joint_state_broadcaster samples it at 500 Hz, each stamp jittered by the
controller's timing; the GPIO controller publishes IOStates (all 18 digital outputs);
the recorder receives each message a little later (its log time).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicSpline

from workcell.assembly import ARMS
from workcell.ros2_types import IO_STATES, JOINT_STATE, joint_names, typestore

EPOCH_NS = 1_765_000_000 * 1_000_000_000  # when the simulated recording starts (Dec 2025)


@dataclass
class DriverRecording:
    """How the simulated driver publishes and the recorder receives.

    ``per_arm``: each arm's driver in its own namespace (``/left/joint_states``, 6 joints a
    message, its own IO controller with the valve on pin 0) rather than one topic for both
    arms (12 joints a message, one IO controller, valves on pins 0 and 1)."""

    storage: str = "sqlite3"
    per_arm: bool = False
    joint_rate_hz: float = 500.0
    io_rate_hz: float = 10.0
    jitter_s: float = 2e-4  # the stamps' jitter (sigma), clipped at 2.5 sigma
    latency_s: float = 3e-4  # receive time - stamp, plus an exponential jitter of this mean
    prefixes: dict = field(default_factory=lambda: {"left": "left_", "right": "right_"})
    seed: int = 0
    # What a bad bag does: drop the right arm, a gap, other names, swapped stamps, no IO.
    only_left: bool = False
    gap_s: tuple = ()  # (from s, to s): no joint states in between
    names: list | None = None  # other joint names for the left arm (its six motions, then zeros)
    swap_at: int | None = None  # the joint states' stamps k and k + 1 swapped
    without_io: bool = False
    # Hostile recordings: values written into given messages, a clock before 1970, a cut recording.
    values: dict = field(default_factory=dict)  # joint-state message index -> {joint name: value (NaN, inf)}
    epoch_ns: int | None = None  # the joint states' clock at the start (default EPOCH_NS); <= 0: before 1970
    received_epoch_ns: int | None = None  # the recorder's clock at the start (default EPOCH_NS)
    joint_messages: int | None = None  # keep only the first so many joint-state messages of each topic
    io_messages: int | None = None  # and of IO messages


def _topics(recording: DriverRecording) -> dict:
    if recording.per_arm:
        return {"joints": {arm: f"/{arm}/joint_states" for arm in ARMS},
                "io": {arm: f"/{arm}/io_and_status_controller/io_states" for arm in ARMS},
                "pins": {arm: 0 for arm in ARMS}}
    return {"joints": {arm: "/joint_states" for arm in ARMS},
            "io": {arm: "/io_and_status_controller/io_states" for arm in ARMS}, "pins": {"left": 0, "right": 1}}


def import_options(recording: DriverRecording) -> list:
    """The ``lfd demo import-bag`` options that name this recording's topics and pins."""
    if not recording.per_arm:
        return []
    topics = _topics(recording)
    return ["--topic-left", topics["joints"]["left"], "--topic-right", topics["joints"]["right"],
            "--io-topic-left", topics["io"]["left"], "--io-topic-right", topics["io"]["right"],
            "--pin-left", "0", "--pin-right", "0"]


def joint_stamps(duration: float, recording: DriverRecording, rng) -> np.ndarray:
    """The broadcaster's stamps (s from the start): its rate, jittered, from 0 to ``duration``."""
    n = int(np.floor(duration * recording.joint_rate_hz))
    jitter = np.clip(rng.normal(0.0, recording.jitter_s, n + 1), -2.5 * recording.jitter_s, 2.5 * recording.jitter_s)
    jitter[0] = 0.0
    t = np.clip(np.arange(n + 1) / recording.joint_rate_hz + jitter, 0.0, duration)
    if t[-1] < duration:
        t = np.r_[t, duration]
    assert np.all(np.diff(t) > 0)
    return t


def motion(demo) -> dict:
    """arm -> the continuous joint motion through the demo's samples (CubicSpline, 6 outputs)."""
    return {arm: CubicSpline(demo.times - demo.times[0], demo.joints(arm)) for arm in ARMS}


def write_driver_bag(demo, path, recording: DriverRecording) -> dict:
    """Write ``demo`` into a new rosbag2 at ``path`` as the driver would have recorded it.

    Returns what the test needs to check the import against: ``stamps`` (s, from the
    start), ``splines`` (arm -> CubicSpline) and ``topics``."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    store = typestore()
    rng = np.random.default_rng(recording.seed)
    t0 = float(demo.times[0])
    duration = float(demo.times[-1] - t0)
    splines = motion(demo)
    stamps = joint_stamps(duration, recording, rng)
    if recording.gap_s:
        stamps = stamps[(stamps < recording.gap_s[0]) | (stamps > recording.gap_s[1])]
    topics = _topics(recording)
    arms = ["left"] if recording.only_left else list(ARMS)
    names = {arm: joint_names(recording.prefixes[arm]) for arm in ARMS}
    q = {arm: splines[arm](stamps) for arm in ARMS}
    if recording.names is not None:  # another robot's joints: the arm's six motions, any more at 0
        names["left"] = list(recording.names)
        q["left"] = np.column_stack([q["left"], np.zeros((len(stamps), max(0, len(names["left"]) - 6)))])
    records = []  # (receive ns, topic, type, message)

    last = {}

    def receive(t_s: float, topic: str) -> int:
        """When the recorder gets a message published at ``t_s``: later, and in order on its topic (DDS)."""
        epoch = EPOCH_NS if recording.received_epoch_ns is None else recording.received_epoch_ns
        ns = epoch + int(round((t_s + recording.latency_s + rng.exponential(recording.latency_s)) * 1e9))
        last[topic] = max(ns, last.get(topic, -(1 << 62)) + 1000)
        return last[topic]

    stamp_times = stamps.copy()
    if recording.swap_at is not None:
        k = recording.swap_at
        stamp_times[[k, k + 1]] = stamp_times[[k + 1, k]]
    groups = [[arm] for arm in arms] if recording.per_arm else [arms]
    for group in groups:
        topic = topics["joints"][group[0]]
        # The broadcaster's own order: here alphabetical over the arms' names (never the arm's order).
        order = sorted((name, arm, j) for arm in group for j, name in enumerate(names[arm]))
        positions = np.column_stack([q[arm][:, j] for _, arm, j in order])
        template = JointStates(store, [name for name, _, _ in order])
        column = {name: i for i, (name, _, _) in enumerate(order)}
        epoch = EPOCH_NS if recording.epoch_ns is None else recording.epoch_ns
        for k, t in enumerate(stamps[:recording.joint_messages]):
            row = positions[k].copy()
            for name, value in recording.values.get(k, {}).items():
                if name in column:  # per arm: the arm's own topic
                    row[column[name]] = value
            records.append((receive(t, topic), topic, JOINT_STATE, template.cdr(epoch + int(round(stamp_times[k] * 1e9)),
                                                                              row)))
    if not recording.without_io:
        io_topics = sorted(set(topics["io"][arm] for arm in arms))
        period = 1.0 / recording.io_rate_hz
        io_times = np.arange(-period / 2, duration + period, period)
        io_times = io_times + np.clip(rng.normal(0.0, recording.jitter_s, len(io_times)), -5e-4, 5e-4)
        for topic in io_topics:
            for t in io_times[:recording.io_messages]:
                row = min(max(int(np.searchsorted(demo.times - t0, t, side="right")) - 1, 0), len(demo.times) - 1)
                out = [False] * 18
                for arm in arms:
                    if topics["io"][arm] == topic:
                        out[topics["pins"][arm]] = bool(demo.suction(arm)[row])
                records.append((receive(t, topic), topic, IO_STATES, io_states(store, tuple(out))))
    plugin = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP}[recording.storage]
    records.sort(key=lambda r: r[0])
    with Writer(path, version=8, storage_plugin=plugin) as writer:
        connections = {}
        for _, topic, msgtype, _ in records:
            if topic not in connections:
                connections[topic] = writer.add_connection(topic, msgtype, typestore=store)
        for received, topic, msgtype, message in records:
            writer.write(connections[topic], received, message)
    return {"stamps": stamps, "splines": splines, "topics": topics}


class JointStates:
    """JointState messages of fixed joint names in CDR, made fast: one message serialized
    by rosbags, then its stamp and positions written into a copy of its bytes (the layout
    of a message with the same names and frame id does not change)."""

    def __init__(self, store, names: list):
        T = store.types
        self.n = len(names)
        marker = np.arange(1, self.n + 1) * np.pi  # positions no other field holds
        message = T[JOINT_STATE](header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](
            sec=0x5EC5EC, nanosec=0x0A0A0A), frame_id=""), name=list(names), position=marker,
            velocity=np.zeros(self.n), effort=np.zeros(self.n))
        self.raw = bytes(store.serialize_cdr(message, JOINT_STATE))
        self.stamp_at = self.raw.index(np.array([0x5EC5EC, 0x0A0A0A], dtype="<u4").tobytes())
        self.position_at = self.raw.index(marker.astype("<f8").tobytes())
        self.store = store
        assert store.deserialize_cdr(self.raw, JOINT_STATE).position.tolist() == marker.tolist()

    def cdr(self, stamp_ns: int, positions: np.ndarray) -> bytes:
        raw = bytearray(self.raw)
        sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)  # builtin_interfaces/Time: int32 sec, uint32 nanosec
        raw[self.stamp_at: self.stamp_at + 8] = np.array([sec], "<i4").tobytes() + np.array([nanosec], "<u4").tobytes()
        raw[self.position_at: self.position_at + 8 * self.n] = np.asarray(positions, dtype="<f8").tobytes()
        return bytes(raw)


_IO = {}


def io_states(store, outputs: tuple) -> bytes:
    """An IOStates message as the driver's GPIO controller fills it (18 digital inputs
    and outputs, 2 analog in and out), in CDR; ``outputs``: the 18 digital outputs."""
    if outputs not in _IO:
        T = store.types
        message = T[IO_STATES](
            digital_in_states=[T["ur_msgs/msg/Digital"](pin=p, state=False) for p in range(18)],
            digital_out_states=[T["ur_msgs/msg/Digital"](pin=p, state=s) for p, s in enumerate(outputs)],
            flag_states=[],
            analog_in_states=[T["ur_msgs/msg/Analog"](pin=p, domain=1, state=0.0) for p in range(2)],
            analog_out_states=[T["ur_msgs/msg/Analog"](pin=p, domain=1, state=0.0) for p in range(2)])
        _IO[outputs] = bytes(store.serialize_cdr(message, IO_STATES))
    return _IO[outputs]
