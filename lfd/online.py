"""The online working phase for one scene: perceive, adapt, plan and verify, execute.

The stages :func:`lfd.run` (the collaborator's session) and :mod:`lfd.evaluation`
(many scenes) share. Each takes what the one before returned; none reaches back:

1. :func:`perceive_scene`: the head camera's picture, perception, identification.
2. :func:`plan_order`: every subtask of the chosen order adapted to the perceived scene
   (:mod:`lfd.adaptation`), then planned and verified on the whole cell
   (:mod:`verify.plan`). An adaptation that must stop (an obstacle on a target, a part
   missing) refuses the whole order with its reason.
3. :func:`execute_plan`: a passed plan in the simulator, subtask by subtask: after each
   one the human fastens the placed part and the collaborator may stop the robot. Every
   placement is measured against the demonstrated one (the SPEC's measure), and every
   contact the plan did not intend and every part pushed out of place is reported.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from lfd.adaptation import AdaptationError, adapt_subtask
from verify.plan import ScenePlan, execution_plan, placement_against_demos, plan_scene
from workcell.camera import DEFAULT_FRAMES

__all__ = ["PerceivedScene", "SubtaskExecution", "ExecutionOutcome", "perceive_scene", "plan_order",
           "execute_plan", "verdict_lines", "execution_line", "PLACEMENT_TOLERANCE_MM", "PLACEMENT_TOLERANCE_DEG"]

# A part is at its goal when it lies this close to where the demos placed it relative to
# its place object (SPEC: placement accuracy; issue 9: 3 mm and 2 degrees).
PLACEMENT_TOLERANCE_MM = 3.0
PLACEMENT_TOLERANCE_DEG = 2.0
# A part that no subtask is moving must stay where it is.
_DISTURBED_MM = 3.0


@dataclass
class PerceivedScene:
    """The scene as the robot sees it: identified parts by name, obstacles, stage times."""

    parts: dict
    obstacles: list
    missing: list
    seconds: float


def perceive_scene(scenario, originals: list, frames: int = DEFAULT_FRAMES) -> PerceivedScene:
    """Capture the head camera's depth (median of ``frames``), perceive and identify.

    ``originals`` are the demos' objects (:func:`lfd.identification.originals_from_demos`).
    """
    from lfd.identification import identify
    from workcell import build_station
    from workcell.camera import capture
    from workcell.perception import perceive_frame

    start = time.perf_counter()
    station = build_station(scenario)
    frame = capture(station, station.create_context(), frames=frames)
    result = perceive_frame(frame)
    found = identify(result.objects, originals, frame=frame, table_z=result.table_height)
    return PerceivedScene(found.parts, found.obstacles, list(found.missing), time.perf_counter() - start)


def plan_order(model, scenario, scene: PerceivedScene, order: list, kinematics: dict) -> tuple:
    """(ScenePlan, adapted subtasks, seconds) of ``order`` (subtask keys) in ``scene``.

    Raises
    ------
    AdaptationError
        When the learned paths cannot be adapted to the scene (the message says why).
    """
    if scene.missing:
        raise AdaptationError(f"the camera does not find {', '.join(scene.missing)} on the table: "
                              "put the part back in view, or teach the task without it")
    start = time.perf_counter()
    subtasks = [model.task.subtask(key) for key in order]
    adapted = [adapt_subtask(model[s.key], s, scene.parts, scene.obstacles,
                             shoulder=kinematics[s.arm].shoulder_position()) for s in subtasks]
    adapt_seconds = time.perf_counter() - start
    plan = plan_scene(scenario, adapted, subtasks, scene.parts, scene.obstacles, kinematics,
                      placements={key: model[key].placement for key in order})
    plan.seconds.update(perception=scene.seconds, adaptation=adapt_seconds)
    return plan, adapted


@dataclass
class SubtaskExecution:
    """One executed subtask: where its part came to rest and what the human could do."""

    key: str
    part: str
    demonstrated_mm: float  # against the demonstrated placement on its place object
    demonstrated_deg: float
    goal_mm: float  # against the catalogue goal on the base part
    goal_deg: float
    fastened: bool
    message: str = ""

    @property
    def at_goal(self) -> bool:
        return self.demonstrated_mm <= PLACEMENT_TOLERANCE_MM and self.demonstrated_deg <= PLACEMENT_TOLERANCE_DEG

    def to_dict(self) -> dict:
        return {"key": self.key, "part": self.part, "demonstrated_mm": self.demonstrated_mm,
                "demonstrated_deg": self.demonstrated_deg, "position_mm": self.goal_mm,
                "angle_deg": self.goal_deg, "fastened": self.fastened, "at_goal": self.at_goal,
                "message": self.message}


@dataclass
class ExecutionOutcome:
    """What the simulator did with a verified plan.

    Attributes
    ----------
    subtasks : list of SubtaskExecution
        In the order executed (fewer than planned when the collaborator stopped the robot).
    stopped_after : str or None
        The subtask after which the collaborator stopped the robot.
    collisions : list of (time s, body, body)
        Contacts the plan did not intend (an arm touching anything, a cup touching a part
        it is not moving, anything touching an obstacle).
    disturbed : list of (subtask key, part, mm)
        Parts that moved although no subtask was moving them.
    simulated_s, wall_s : float
    """

    subtasks: list = field(default_factory=list)
    stopped_after: str | None = None
    collisions: list = field(default_factory=list)
    disturbed: list = field(default_factory=list)
    simulated_s: float = 0.0
    wall_s: float = 0.0

    @property
    def complete(self) -> bool:
        return self.stopped_after is None

    @property
    def success(self) -> bool:
        """Every subtask ran, every part is at its goal and fastened, nothing hit anything."""
        return (self.complete and not self.collisions and not self.disturbed
                and all(s.at_goal and s.fastened for s in self.subtasks))

    def to_dict(self) -> dict:
        return {"success": self.success, "complete": self.complete, "stopped_after": self.stopped_after,
                "placement": {s.part: s.to_dict() for s in self.subtasks},
                "collisions": [{"time_s": t, "between": [a, b]} for t, a, b in self.collisions],
                "disturbed": [{"after": k, "part": p, "moved_mm": mm} for k, p, mm in self.disturbed],
                "simulated_s": self.simulated_s, "wall_s": self.wall_s}


def execute_plan(scenario, plan: ScenePlan, after_subtask=None, meshcat=None) -> ExecutionOutcome:
    """Run a verified ``plan`` in a fresh simulated cell of ``scenario``.

    After each subtask the arm is back at rest and the part has settled; its placement is
    measured, the human fastens it (refused when it is too far from its goal) and
    ``after_subtask(SubtaskExecution, remaining keys)`` is called: a false answer stops
    the robot there (the collaborator's confirmation).

    Raises
    ------
    verify.plan.NotVerifiedError
        When ``plan`` did not pass verification.
    """
    from workcell.execution import Executor, FasteningError

    start = time.perf_counter()
    joint_plan, boundaries = execution_plan(plan)
    executor = Executor(scenario, joint_plan, meshcat=meshcat)
    station, context = executor.station, executor.context
    outcome = ExecutionOutcome()
    poses = {name: station.part_pose(context, name) for name in station.part_bodies}
    for k, ((key, pick, t0, t1), planned) in enumerate(zip(boundaries, plan.subtasks)):
        executor.advance_to(t1 + 0.3)
        now = {name: station.part_pose(context, name) for name in station.part_bodies}
        for name, X in now.items():
            moved = 1000 * float(np.linalg.norm(X.translation() - poses[name].translation()))
            if name != pick and name not in executor.fastened and moved > _DISTURBED_MM:
                outcome.disturbed.append((key, name, moved))
        demonstrated = placement_against_demos(now[planned.place], now[pick], planned.placement,
                                               station.assembly.parts[pick].size)
        message = ""
        try:
            goal = executor.fasten(pick)
            fastened = True
        except FasteningError as err:
            goal, fastened, message = executor.placement_error(pick), False, str(err)
        done = SubtaskExecution(key, pick, demonstrated[0], demonstrated[1], 1000 * goal.position_m,
                                goal.angle_deg, fastened, message)
        outcome.subtasks.append(done)
        remaining = [s.key for s in plan.subtasks[k + 1:]]
        if after_subtask is not None and not after_subtask(done, remaining) and remaining:
            outcome.stopped_after = key
            break
        if remaining:  # the screws pull the fastened part (and the base) together before the next subtask
            executor.advance_to(boundaries[k + 1][2])
        poses = {name: station.part_pose(context, name) for name in station.part_bodies}
    outcome.collisions = executor.unintended_contacts([(pick, t0, t1) for _, pick, t0, t1 in boundaries])
    outcome.simulated_s = executor.time
    outcome.wall_s = time.perf_counter() - start
    return outcome


def verdict_lines(plan: ScenePlan) -> list:
    """One line per planned subtask (passed or not, clearance) and its first violations."""
    lines = []
    for s in plan.to_dict()["subtasks"]:
        clearance = "-" if s.get("min_clearance_m") is None else f"{1000 * s['min_clearance_m']:.1f} mm"
        lines.append(f"{s['key']:<8} {'passed' if s['passed'] else 'FAILED':<7} min clearance {clearance}")
        for violation in s["violations"][:3]:
            where = f" at {violation['time_s']:.2f} s" if "time_s" in violation else ""
            between = f" ({' / '.join(violation['between'])})" if "between" in violation else ""
            lines.append(f"         {violation['kind']}{where}{between}"
                         + (f": {violation['message']}" if "message" in violation else ""))
    return lines


def execution_line(done: SubtaskExecution) -> str:
    """One executed subtask: where its part lies against the demos and the catalogue goal."""
    return (f"{done.key}: {done.part} placed {done.demonstrated_mm:.2f} mm, {done.demonstrated_deg:.2f} deg from "
            f"where the demos placed it ({done.goal_mm:.2f} mm, {done.goal_deg:.2f} deg from the catalogue goal)"
            + ("; fastened" if done.fastened else f"; not fastened: {done.message}"))
