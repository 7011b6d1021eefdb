"""The simulated dual-arm UR10 assembly cell on Drake.

Build a cell from a scenario (:func:`load_scenario`, :func:`build_station`), move its
arms (:class:`ArmKinematics`, :func:`pick_and_place_plan`) and run plans through the
simulator (:class:`Executor`).
"""

from workcell.assembly import ARMS, Assembly, PartSpec, load_assembly
from workcell.execution import (
    ExecutionResult,
    Executor,
    FasteningError,
    JointPlan,
    PlacementError,
    SuctionEvent,
    placement_error,
)
from workcell.kinematics import ArmKinematics, IKError, arm_kinematics, cup_down
from workcell.scenario import (
    DEFAULT_SCENARIO,
    Scenario,
    ScenarioError,
    load_scenario,
    parse_scenario,
)
from workcell.scripted import PickPlace, grasp_pose, pick_and_place_plan
from workcell.station import Station, build_station

__all__ = [
    "ARMS",
    "ArmKinematics",
    "arm_kinematics",
    "Assembly",
    "DEFAULT_SCENARIO",
    "ExecutionResult",
    "Executor",
    "FasteningError",
    "IKError",
    "JointPlan",
    "PartSpec",
    "PickPlace",
    "PlacementError",
    "Scenario",
    "ScenarioError",
    "Station",
    "SuctionEvent",
    "build_station",
    "cup_down",
    "grasp_pose",
    "load_assembly",
    "load_scenario",
    "parse_scenario",
    "pick_and_place_plan",
    "placement_error",
]
