"""ROS 2 message types of a real UR cell, without a ROS install (docs/ros2.md).

The bridge to a real cell reads rosbag2 recordings of the Universal Robots ROS 2 driver
(``lfd demo import-bag``) and writes the driver's goals (``lfd export --format ros2``).
Both go through :func:`typestore`: ``rosbags``' store of the ROS 2 Humble message
types (``sensor_msgs/msg/JointState``, ``trajectory_msgs/msg/JointTrajectory``, ...)
with the ``ur_msgs`` types the driver's IO controller speaks registered from their
``.msg``/``.srv`` text as the ``ur_msgs`` package (2.0, ROS 2) defines them.

Joint names are ``ur_description``'s, each with the arm's prefix (the driver's
``tf_prefix``: ``left_shoulder_pan_joint``). Their angles are those of UR's DH convention,
which ``models/ur10/ur10.urdf`` follows exactly (no offsets, the same signs): a joint
value goes from the driver to lfd and back unchanged.
"""

from __future__ import annotations

from functools import lru_cache

from rosbags.typesys import Stores, get_types_from_msg, get_typestore

__all__ = ["typestore", "joint_names", "UR_JOINTS", "JOINT_STATE", "IO_STATES", "JOINT_TRAJECTORY", "SET_IO_REQUEST",
           "FUN_SET_DIGITAL_OUT", "MAX_PIN", "UR_MSGS", "seconds_of", "duration_of"]

# ur_description's joint names, in the order of the arm's joint positions (shoulder pan
# to wrist 3); models/generate_ur10.py names the URDF's joints the same.
UR_JOINTS = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint",
             "wrist_3_joint")

JOINT_STATE = "sensor_msgs/msg/JointState"
JOINT_TRAJECTORY = "trajectory_msgs/msg/JointTrajectory"
IO_STATES = "ur_msgs/msg/IOStates"
SET_IO_REQUEST = "ur_msgs/srv/SetIO_Request"
FUN_SET_DIGITAL_OUT = 1  # ur_msgs/srv/SetIO: FUN_SET_DIGITAL_OUT
MAX_PIN = 17  # SetIO's pins: digital out 0-7, configurable 8-15, tool out 16-17

# The definitions as ur_msgs 2.0.0 (ros-industrial/ur_msgs, the ROS 2 branch) has them.
_DIGITAL = """\
uint8 pin
bool state
"""
_ANALOG = """\
uint8 CURRENT=0
uint8 VOLTAGE=1

uint8 pin
uint8 domain # can be VOLTAGE or CURRENT
float32 state
"""
_IO_STATES = """\
Digital[] digital_in_states
Digital[] digital_out_states
Digital[] flag_states
Analog[] analog_in_states
Analog[] analog_out_states
"""
# srv/SetIO.srv's request (above its "---"); its comments shortened, its fields and constants as they are.
_SET_IO_REQUEST = """\
# pin mapping
# analog out
int8 PIN_AOUT0 = 0
int8 PIN_AOUT1 = 1

# digital out
int8 PIN_DOUT0 = 0
int8 PIN_DOUT1 = 1
int8 PIN_DOUT2 = 2
int8 PIN_DOUT3 = 3
int8 PIN_DOUT4 = 4
int8 PIN_DOUT5 = 5
int8 PIN_DOUT6 = 6
int8 PIN_DOUT7 = 7

# configurable out
int8 PIN_CONF_OUT0 = 8
int8 PIN_CONF_OUT1 = 9
int8 PIN_CONF_OUT2 = 10
int8 PIN_CONF_OUT3 = 11
int8 PIN_CONF_OUT4 = 12
int8 PIN_CONF_OUT5 = 13
int8 PIN_CONF_OUT6 = 14
int8 PIN_CONF_OUT7 = 15

# digital tool output
int8 PIN_TOOL_DOUT0 = 16
int8 PIN_TOOL_DOUT1 = 17

# valid function values
int8 FUN_SET_DIGITAL_OUT = 1
int8 FUN_SET_FLAG = 2
int8 FUN_SET_ANALOG_OUT = 3
int8 FUN_SET_TOOL_VOLTAGE = 4

# valid values for 'state' when setting digital IO or flags
int8 STATE_OFF = 0
int8 STATE_ON = 1

# valid 'state' values when setting tool voltage
int8 STATE_TOOL_VOLTAGE_0V = 0
int8 STATE_TOOL_VOLTAGE_12V = 12
int8 STATE_TOOL_VOLTAGE_24V = 24

# request fields
int8 fun
int8 pin
float32 state
"""
_SET_IO_RESPONSE = """\
bool success
"""
UR_MSGS = {"ur_msgs/msg/Digital": _DIGITAL, "ur_msgs/msg/Analog": _ANALOG, "ur_msgs/msg/IOStates": _IO_STATES,
           "ur_msgs/srv/SetIO_Request": _SET_IO_REQUEST, "ur_msgs/srv/SetIO_Response": _SET_IO_RESPONSE}


@lru_cache(maxsize=1)
def typestore():
    """rosbags' ROS 2 Humble typestore with the ``ur_msgs`` types registered (one per process)."""
    store = get_typestore(Stores.ROS2_HUMBLE)
    types = {}
    for name, text in UR_MSGS.items():
        # The msg parser files every type under msg/; a service's request and response are
        # messages named under srv/ (as ROS 2's IDL of a .srv names them).
        (definition,) = get_types_from_msg(text, name).values()
        types[name] = definition
    store.register(types)
    return store


def joint_names(prefix: str = "") -> list:
    """The driver's names of one arm's six joints, shoulder pan to wrist 3, with ``prefix``."""
    return [prefix + name for name in UR_JOINTS]


def seconds_of(sec: int, nanosec: int) -> float:
    """A ``builtin_interfaces`` Time or Duration (sec, nanosec) in seconds."""
    return sec + nanosec * 1e-9


def duration_of(seconds: float) -> tuple:
    """(sec, nanosec) of a non-negative time in seconds, to the nanosecond."""
    total = int(round(seconds * 1e9))
    return total // 1_000_000_000, total % 1_000_000_000
