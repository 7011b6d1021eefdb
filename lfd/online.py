"""The online working phase as one object: perceive, offer orders, plan, execute, rate.

:class:`OnlinePhase` holds what the phase works with (the learned model, the demos'
objects, the scene's scenario, the arms' kinematics) and offers the paper's stages in
order; every front end is a thin layer over it (``lfd run`` and the station through the
run layer :mod:`lfd.session`, which keeps a run's record and files; ``lfd evaluate`` over
many scenes; the step commands ``lfd perceive/adapt/plan/execute``):

1. :meth:`~OnlinePhase.perceive`: the head camera's picture, perception, identification.
2. :meth:`~OnlinePhase.offered` / :meth:`~OnlinePhase.choose`: the orders on offer (the
   learned one and those rated positive) and the collaborator's choice or suggestion,
   checked against the task's dependencies (:mod:`lfd.sequences`).
3. :meth:`~OnlinePhase.plan`: every subtask of the order adapted to the perceived scene
   (:mod:`lfd.adaptation`), then planned and verified on the whole cell (:mod:`verify.plan`).
4. :meth:`~OnlinePhase.execute`: a verified plan in the simulator, subtask by subtask;
   after each one the human fastens the placed part and the collaborator may stop the
   robot (the ``after_subtask`` callback). Every placement is measured against the
   demonstrated one, and every contact the plan did not intend is reported. Each part is
   the simulator body it was perceived as (:attr:`PerceivedScene.bodies`, found right
   after perception: of identical parts, perception may take either for the other).
5. :meth:`~OnlinePhase.rate`: the collaborator's feedback on the order.

Where a stage cannot go on it raises :class:`RefusedError` carrying a :class:`Refusal`
(stage, kind, and a reason a person can act on); a plan that verification refused is
returned (its reports are worth writing) and :func:`verification_refusal` says why. Each
stage's wall time is booked on the phase's :class:`StageClock`.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from itertools import chain, islice
from typing import Literal

import numpy as np

from lfd.adaptation import AdaptationError, AdaptationKind, AdaptationParameters, AdaptedSubtask, adapt_subtask
from lfd.camera_process import take_picture
from lfd.database import SequenceInfo
from lfd.learning import SubtaskModel
from lfd.execution_watch import ExecutionWatch, cup_places, execution_timeline, part_places
from lfd.identification import UNEXPLAINED_DISTANCE, identify
from lfd.other_arm import borrowed_model, other_arm
from lfd.outcomes import (
    OUTCOMES,
    PLACEMENT_TOLERANCE_DEG,
    PLACEMENT_TOLERANCE_MM,
    ExecutionOutcome,
    SubtaskExecution,
    classify,
    execution_line,
    perceived_as_line,
)
from lfd.regrasp import set_down_key, set_down_model, set_down_part, set_down_support, subtask_of
from lfd.rgbd_bags import SceneBag
from lfd.scene_bag_records import bag_record
from lfd.stopped_cell import StoppedCell, come_back, way_back_timeline
from verify.plan import SubtaskMotion, arm_blocked, execution_plan, plan_scene, verify_scene
from verify.plan_files import PlanContext
from verify.preview import frame_table
from verify.set_down import SetDownSpot, set_down_spots
from verify.verification import ViolationKind
from workcell.camera import DEFAULT_FRAMES, Frame
from workcell.errors import UserError
from workcell.execution import Executor, FasteningError
from workcell.kinematics import arm_kinematics
from workcell.objects import SceneObject, part_yaw_symmetry, placement_against
from workcell.obstacle_shapes import BoxShape
from workcell.perceived_bodies import BodyMatchError, bodies_perceived
from workcell.perception import DetectedObject, PerceptionError, PerceptionResult, known_outlines, perceive_frame
from workcell.perception.hidden_sides import MAX_REACH_M, reach_hidden_sides
from workcell.perception.detect import PerceptionParams
from workcell.perception.table import read_depth_image
from workcell.scenario import ObjectPose, Obstacle, Scenario
from workcell.station import build_station

__all__ = ["Refusal", "RefusedError", "StageClock", "PerceivedScene", "SubtaskExecution", "ExecutionOutcome",
           "OnlinePhase", "OUTCOMES", "classify", "missing_parts_refusal", "verification_refusal", "subtask_motions", "plan_context",
           "refuse_unverified", "verified_again",
           "verdict_lines", "hidden_space_question", "execution_line", "perceived_as_line", "seen_as_other_bodies", "PLACEMENT_TOLERANCE_MM", "PLACEMENT_TOLERANCE_DEG"]

# A part that no subtask is moving must stay where it is.
_DISTURBED_MM = 3.0

RefusalStage = Literal["perception", "adaptation", "verification"]
# What a refusal is of: what adaptation or verification found, or what perception or a
# stored plan's own record lacks.
RefusalKind = AdaptationKind | ViolationKind | Literal["part missing", "part not clear", "wrong fit", "tool hidden",
                                                        "body unclear", "nothing to perceive", "not verified",
                                                        "unknown"]


@dataclass(frozen=True)
class Refusal:
    """Why the online phase does not go on.

    Attributes
    ----------
    stage : RefusalStage
        ``perception``, ``adaptation`` or ``verification``.
    kind : RefusalKind
        A few words: ``part missing``, ``obstacle on a target``, ``collision``, ...
    reason : str
        What a person reads: the problem and what to do about it.
    """

    stage: RefusalStage
    kind: RefusalKind
    reason: str

    def to_dict(self) -> dict:
        return {"stage": self.stage, "kind": self.kind, "reason": self.reason}


class RefusedError(UserError):
    """A stage of the online phase refused to go on (:attr:`refusal` says why)."""

    def __init__(self, refusal: Refusal):
        super().__init__(refusal.reason)
        self.refusal = refusal


class StageClock:
    """Wall time per stage of a run, booked in one place.

    ``check`` runs after every stage (``lfd run`` raises a Ctrl-C there that a callback
    from Drake's C++ code swallowed). ``current`` names the stage under way, and after a
    stage raised, that stage.
    """

    def __init__(self, check=None):
        self.start = time.perf_counter()
        self.seconds: dict = {}
        self.check = check or (lambda: None)
        self.current: str | None = None  # the stage under way, or the one an error ended

    @contextmanager
    def stage(self, name: str):
        started = time.perf_counter()
        self.current = name
        try:
            yield
        finally:
            self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - started
        self.current = None  # not reached when the stage raised: it stays the one that did
        self.check()

    def elapsed(self) -> str:
        return f"[{time.perf_counter() - self.start:6.1f} s]"


@dataclass
class PerceivedScene:
    """The scene as the robot sees it.

    Attributes
    ----------
    parts : dict of name -> DetectedObject
        Identified parts, poses refined with their known size.
    obstacles : list of DetectedObject
    missing : list of str
        Parts of the demos that the camera does not find.
    detections : workcell.perception.PerceptionResult
        Every object found, before identification (with the table and the warnings).
    frame : workcell.camera.Frame
        The pictures it was found in.
    bodies : dict of name -> str
        Each identified part's body in the simulator (the body nearest where it was
        perceived, :func:`workcell.perceived_bodies.bodies_perceived`): execution carries,
        fastens, measures and records that body as the part. Empty for a bag's picture
        (not the simulator's scene): each part is the body of its own name.
    """

    parts: dict[str, DetectedObject]
    obstacles: list[DetectedObject]
    missing: list[str]
    detections: PerceptionResult
    frame: Frame
    seconds: float = 0.0
    bodies: dict[str, str] = field(default_factory=dict, kw_only=True)


_REACH_ENDS = {"seen past": "to where the camera sees past it", "another object": "up to the object beside it",
               "reach": f"the most a hidden side is taken ({100 * MAX_REACH_M:.0f} cm)"}


def _reached_where_hidden(obstacles: list, parts: list, frame: Frame, notes: list) -> list:
    """``obstacles`` with each side perception could not measure pushed out as far as the
    depth image lets it reach unseen (:func:`workcell.perception.hidden_sides.reach_hidden_sides`);
    a note in ``notes`` for each side pushed."""
    if not any(o.uncertain for o in obstacles):
        return obstacles
    image = read_depth_image(frame.depth, frame.camera, frame.robot_mask, PerceptionParams().depth_step)
    objects = [*parts, *obstacles]
    reached = []
    for obstacle in obstacles:
        grown, sides = reach_hidden_sides(obstacle, image, others=objects)
        for side in sides:
            notes.append(f"the tool at x {obstacle.position[0]:.3f}, y {obstacle.position[1]:.3f}: its {side.side} side "
                         f"is hidden from the camera; taken {1000 * side.pushed_m:.0f} mm farther out, "
                         f"{_REACH_ENDS[side.stopped_by]}")
        reached.append(grown)
    return reached


def seen_as_other_bodies(scene: PerceivedScene) -> dict[str, str]:
    """The parts of ``scene`` perceived as another body than their own name's: part -> body."""
    return {part: body for part, body in scene.bodies.items() if body != part}


_SMALLEST_SIZE_M = 0.002  # a perceived box thinner than this in any direction is a wrong fit


def _refuse_merged(merged: dict) -> None:
    """Refuse a part the camera saw merged with something lying against it
    (:attr:`lfd.identification.Identification.merged`): its pose, fitted to the whole,
    cannot be trusted, and every part placed on or beside it would follow it."""
    if not merged:
        return

    name, share = next(iter(merged.items()))
    raise RefusedError(Refusal("perception", "part not clear",
                               f"the camera sees {name} merged with something lying against it ({100 * share:.0f}% "
                               f"of the outline it found lies more than {100 * UNEXPLAINED_DISTANCE:g} cm beyond "
                               f"{name}'s size): move what touches {name} away from it"))


def _refuse_degenerate(objects: list) -> None:
    """Refuse a scene in which perception measured an object no solid box can be (a
    size that is not a number, or under 2 mm): planning and verification would build
    shapes of it, and Drake stops on a box of negative size. ``objects``: (what to call
    it, DetectedObject) pairs."""
    for what, obj in objects:
        size = np.asarray(obj.size, dtype=float)
        if not np.all(np.isfinite(size)) or size.min() < _SMALLEST_SIZE_M:
            where = np.asarray(obj.position, dtype=float)[:2]
            raise RefusedError(Refusal(
                "perception", "wrong fit",
                f"perception measured {what} at x {where[0]:.3f}, y {where[1]:.3f} as "
                f"{' x '.join(f'{100 * v:.1f}' for v in size)} cm, which no solid object is: take the picture "
                f"again (lfd perceive --png shows what the camera found)"))


def missing_parts_refusal(missing: list, remedy: str = "or teach the task without it") -> Refusal:
    """The refusal of a scene in which the camera does not find the parts ``missing``;
    ``remedy`` follows "put the part back in view"."""
    return Refusal("perception", "part missing", f"the camera does not find {', '.join(missing)} on the table: put "
                                                 f"the part back in view, {remedy}")


def verification_refusal(plan) -> Refusal | None:
    """Why verification refused ``plan`` (its first failing subtask, the collisions named
    first), or None if it passed."""
    failure = plan.first_failure()
    if failure is None:
        return None
    subtask, _ = failure
    violations = sorted(subtask.violations, key=lambda v: v.kind != "collision")
    kind: RefusalKind = violations[0].kind if violations else "unknown"
    described = list(dict.fromkeys(v.describe() for v in violations))  # in order, once each
    return Refusal("verification", kind, f"{subtask.key}: " + ("; ".join(described[:3]) or kind))


def refuse_unverified(stored, use: str) -> None:
    """Refuse a stored plan (:class:`verify.plan_files.StoredPlan`) whose own verification
    refused a subtask, or the whole plan, for what it was to be (``use``: "executed",
    "exported")."""
    claimed = [s["key"] for s in stored.verification.get("subtasks", []) if not s.get("passed")]
    if claimed or not stored.verification.get("passed"):
        raise RefusedError(Refusal("verification", "not verified",
                                   f"{stored.folder}: verification did not pass "
                                   f"{', '.join(claimed) or 'the plan'}; the plan may not be {use}: plan again "
                                   f"(lfd plan) in a scene where it passes"))


def verified_again(stored, scenario, *, kinematics: dict, parts: dict, obstacles: list, scene_words: str,
                   consequence: str):
    """The stored plan's trajectories verified again in the scene of ``parts`` and
    ``obstacles`` (nothing in its files is trusted but the trajectories, which are
    checked): the verify.plan.ScenePlan. Raises RefusedError, naming the violation, the
    scene (``scene_words``) and the ``consequence``, when it does not pass."""
    plan = verify_scene(scenario, stored.motions, stored.trajectories, parts=parts, obstacles=obstacles,
                        kinematics=kinematics)
    refusal = verification_refusal(plan)
    if refusal is not None:
        raise RefusedError(Refusal("verification", refusal.kind,
                                   f"the plan in {stored.folder} does not pass verification {scene_words}: "
                                   f"{refusal.reason}; {consequence}"))
    return plan


def plan_context(phase, order: list, folder, links: dict | None = None):
    """What a plan's pages say it is (:class:`verify.plan_files.PlanContext`)."""
    model = phase.model
    demos = sorted(model.demo_ids)
    span = f"{demos[0]}-{demos[-1]}" if demos == list(range(demos[0], demos[-1] + 1)) else ", ".join(map(str, demos))
    described = f"model {model.model_id}, learned from demos {span}" if model.model_id is not None else \
        f"learned from demos {span}"
    return PlanContext(scenario=phase.scenario.source, model=described, order=list(order), links=dict(links or {}),
                       scene_bag={} if phase.bag is None else bag_record(phase.bag))


# The set-down spots a subtask's regrasp is planned at, at most, over its pairs of arms.
_SPOTS_TRIED = 4


def subtask_motions(model, adapted: list) -> list:
    """What verification needs of each adapted subtask (:class:`verify.plan.SubtaskMotion`):
    a regrasp's first motion keyed :func:`lfd.regrasp.set_down_key`, its placement the spot's."""
    motions = []
    for a in adapted:
        subtask = model.task.subtask(a.key)
        motions.append(SubtaskMotion(key=set_down_key(a.key) if a.set_down else a.key, arm=a.arm, pick=subtask.pick,
                                     place=subtask.place, relation=subtask.relation, path=a.path, ee_on=a.ee_on,
                                     ee_off=a.ee_off, placement=tuple(a.set_down or model[a.key].placement),
                                     set_down=bool(a.set_down)))
    return motions


class OnlinePhase:
    """The online phase in one scene.

    Parameters
    ----------
    scenario : workcell.scenario.Scenario
        The scene (the simulated cell builds it; a real cell would be its pictures).
    originals : list of SceneObject
        The demos' objects, to identify the perceived ones against
        (:func:`lfd.identification.originals_from_demos`).
    model : lfd.learning.LearnedModel, optional
        What was learned; needed from :meth:`plan` on.
    frames : int
        Depth frames the camera's picture filters (median).
    clock : StageClock, optional
    bag : lfd.rgbd_bags.SceneBag, optional
        Take the picture from this recording instead of the simulator's camera (the
        scenario's objects are then not looked at: the scenario gives the cell and the
        catalogue).
    picture : callable, optional
        ``picture(scenario, frames)`` takes the simulator camera's picture (a
        workcell.camera.Frame): by default in this process
        (:func:`lfd.camera_process.take_picture`); a process that lives long takes it in a
        child (:func:`lfd.camera_process.picture_in_child`), which gives its memory back.
    other_arm : bool
        Whether a subtask its demos' arm cannot do (its links meet something on every
        branch) is given to the other arm (:mod:`lfd.other_arm`; default); False keeps
        every subtask on the arm its demos used, and such a subtask refused.
    regrasp : bool
        Whether such a subtask, where no arm does it in one motion, is done in two: the
        part set down on a clear spot and picked up again there, on another branch or by
        the other arm (with ``other_arm``) (:mod:`lfd.regrasp`; default).
    """

    def __init__(self, scenario, originals: list, *, model=None, frames: int = DEFAULT_FRAMES,
                 clock: StageClock | None = None, adaptation=None, bag: SceneBag | None = None,
                 picture: Callable[[Scenario, int], Frame] = take_picture, other_arm: bool = True,
                 regrasp: bool = True):
        self.scenario, self.originals, self.model, self.frames = scenario, originals, model, frames
        self.other_arm, self.regrasp = other_arm, regrasp
        self.bag = bag
        self.picture = picture
        self.clock = clock or StageClock()
        self.adaptation = adaptation  # lfd.adaptation.AdaptationParameters, None: the defaults
        self._kinematics: dict | None = None
        self.stopped: StoppedCell | None = None  # the cell the last execution's stop left, kept

    @property
    def kinematics(self) -> dict:
        """Arm name -> :class:`workcell.kinematics.ArmKinematics` of the scene's cell."""
        if self._kinematics is None:
            self._kinematics = arm_kinematics(self.scenario.models)
        return self._kinematics

    @property
    def adaptation_parameters(self) -> AdaptationParameters:
        """The adaptation's thresholds (``adaptation``, or the defaults) with the scene's
        gripper as its envelope."""
        return replace(self.adaptation or AdaptationParameters(), gripper_envelope=self.scenario.gripper.envelope,
                       gripper_round=self.scenario.gripper.round_body)

    def perceive(self) -> PerceivedScene:
        """Take the head camera's picture (median of ``frames`` depth frames), or the
        phase's bag's, find and identify the objects, and (the simulator's picture) which
        body each part is. Raises RefusedError when the camera sees no table or an empty
        one, or a part that is no one body of the simulator's; lfd.bag_files.BagError when
        the bag holds no picture."""
        start = time.perf_counter()
        with self.clock.stage("perception"):
            notes: list = []
            if self.bag is None:
                frame, assembly = self.picture(self.scenario, self.frames), self.scenario.assembly
            else:
                picture = self.bag.picture(self.scenario.models, self.frames)
                frame, notes, assembly = picture.frame, picture.notes, self.scenario.assembly
            try:
                result = perceive_frame(frame, known=known_outlines(assembly.parts))
            except PerceptionError as err:
                raise RefusedError(Refusal("perception", "nothing to perceive", str(err))) from err
            result.warnings.extend(notes)
            found = identify(result.objects, self.originals, frame=frame, table_z=result.table_height)
            found.obstacles = _reached_where_hidden(found.obstacles, list(found.parts.values()), frame, result.warnings)
        _refuse_degenerate([*found.parts.items(), *(("an obstacle", o) for o in found.obstacles)])
        _refuse_merged(found.merged)
        bodies = {} if self.bag is not None else _bodies(self.scenario, found.parts)
        return PerceivedScene(found.parts, found.obstacles, list(found.missing), result, frame,
                              time.perf_counter() - start, bodies=bodies)

    def show(self, scene: PerceivedScene, meshcat) -> None:
        """What the robot believes is on the table, in ``meshcat``: the cell with the parts
        and obstacles where perception put them (the parts in their identities' colours,
        the obstacles in the obstacles' colour)."""
        def pose(obj):
            return ObjectPose(xy=(float(obj.position[0]), float(obj.position[1])),
                              yaw_deg=float(np.degrees(obj.yaw)), z=float(obj.position[2]))

        believed = replace(self.scenario, parts={name: pose(obj) for name, obj in scene.parts.items()},
                           obstacles=tuple(Obstacle(f"obstacle_{k + 1}", pose(obj),
                                                    BoxShape(tuple(float(v) for v in obj.size)))
                                           for k, obj in enumerate(scene.obstacles)))
        meshcat.Delete()
        station = build_station(believed, meshcat=meshcat, cameras=False)
        station.diagram.ForcedPublish(station.create_context())
        frame_table(meshcat)

    def offered(self, library) -> list:
        """The orders on offer (SequenceInfo): those rated positive, then the learned one."""
        return library.offered() or [library.learned()]

    def choose(self, library, order) -> SequenceInfo:
        """The SequenceInfo of ``order`` (subtask keys, pick IDs or part names, a list or
        one comma-separated string), checked against the task and stored.

        Raises
        ------
        lfd.sequences.SequenceError
            When the order leaves out a subtask, repeats one, or breaks a dependency.
        """
        return library.suggest(order)

    def adapt(self, scene: PerceivedScene, order: list, *, fastened: dict | None = None,
              arms: Mapping[str, str] | None = None, set_downs: Mapping[str, SetDownSpot] | None = None) -> list:
        """The learned paths of ``order`` (subtask keys) adapted to ``scene``
        (:class:`lfd.adaptation.AdaptedSubtask` list); the parts of ``fastened`` (name ->
        the position (3,) it was fastened near) are at their goals on the base already;
        the subtasks of ``arms`` (key -> arm) done by that arm, not the demos' (on a path
        borrowed from one of its own subtasks, :func:`lfd.other_arm.borrowed_model`); those
        of ``set_downs`` (key -> :class:`verify.set_down.SetDownSpot`) in two motions, the
        part set down at the spot by its first arm and picked up again by its second
        (:mod:`lfd.regrasp`). Raises RefusedError."""
        if scene.missing:
            raise RefusedError(missing_parts_refusal(scene.missing))
        with self.clock.stage("adaptation"):
            adapted = []
            # The scene as each subtask will find it: a part an earlier subtask placed is
            # where the human fastens it, at its goal on the base (a later part may go on it).
            current = self.with_fastened(scene.parts, fastened or {})
            assembly, base = self.scenario.assembly, self.scenario.assembly.base
            for key in order:
                subtask = self.model.task.subtask(key)
                spot = (set_downs or {}).get(key)
                if spot is not None:
                    adapted.append(self._set_down(scene, subtask, current, spot))
                    current[subtask.pick] = set_down_part(current[subtask.pick], spot.xy,
                                                          scene.detections.table_height)
                arm = spot.arms[1] if spot is not None else (arms or {}).get(key, subtask.arm)
                adapted.append(self._adapted(subtask, self._subtask_model(key, arm), current, scene.obstacles))
                placed = adapted[-1].placed
                assert placed is not None  # adapt_subtask always says where the part is released
                current[subtask.pick] = (assembly.fastened_object(subtask.pick, current[base], placed.position)
                                         if subtask.pick in assembly.goal and base in current else placed)
        return adapted

    def _adapted(self, subtask, model: SubtaskModel, current: dict, obstacles: list, *,
                 also_in_the_way: tuple = ()) -> AdaptedSubtask:
        """``subtask``'s ``model`` adapted to the objects of ``current``; the other parts,
        waiting on the table or placed already, are in the way too. Raises RefusedError."""
        others = [o for name, o in current.items() if name not in (subtask.pick, subtask.place)]
        try:
            return adapt_subtask(model, subtask, current, obstacles=obstacles, parameters=self.adaptation_parameters,
                                 shoulder=self.kinematics[model.arm].shoulder_position(),
                                 parts_in_the_way=[*others, *also_in_the_way])
        except AdaptationError as err:
            raise RefusedError(Refusal("adaptation", err.kind, str(err))) from err

    def _set_down(self, scene: PerceivedScene, subtask, current: dict, spot: SetDownSpot) -> AdaptedSubtask:
        """The first motion of ``subtask``'s regrasp: its part set down at ``spot`` by the
        spot's first arm (:mod:`lfd.regrasp`), the place object in the way."""
        table_z = scene.detections.table_height
        pick_now, place_now = current[subtask.pick], current[subtask.place]
        model = set_down_model(self._subtask_model(subtask.key, spot.arms[0]), place_now=place_now, spot_xy=spot.xy,
                               part_yaw=float(pick_now.yaw), table_z=table_z, part_height=float(pick_now.size[2]))
        support = set_down_support(place_now, subtask.relation, table_z)
        down = self._adapted(subtask, model, {**current, subtask.place: support}, scene.obstacles,
                             also_in_the_way=(place_now,))
        return replace(down, set_down=tuple(model.placement))

    def _subtask_model(self, key: str, arm: str) -> SubtaskModel:
        """Subtask ``key``'s learned model, or with another arm than its demos', the one
        that arm borrows (raises RefusedError when it has none)."""
        own = self.model[key]
        if arm == own.arm:
            return own
        borrowed = borrowed_model(self.model, key, arm)
        if borrowed is None:
            raise RefusedError(Refusal("adaptation", "adaptation", f"{key}: the {arm} arm has no learned subtask "
                                                                   f"that places a part on {own.place_object.name}"))
        return borrowed

    def with_fastened(self, parts: dict, fastened: dict) -> dict:
        """``parts`` (name -> perceived object) with those of ``fastened`` (name -> the
        position (3,) it was fastened near, in the order fastened) where the human
        fastened them: at their goals on the base as perceived."""
        current: dict[str, DetectedObject | SceneObject] = dict(parts)
        assembly, base = self.scenario.assembly, self.scenario.assembly.base
        for name, near in fastened.items():
            current[name] = assembly.fastened_object(name, current[base], np.asarray(near, float))
        return current

    def plan(self, scene: PerceivedScene, order: list, progress=None, *, fastened: dict | None = None):
        """Adapt, plan and verify ``order`` in ``scene``: a verify.plan.ScenePlan, passed or
        not (:func:`verification_refusal`), carrying what it was planned in (its
        ``scene``: the motions, parts, obstacles, scenario and kinematics);
        ``progress(label, done, total)`` as it goes; the parts of ``fastened`` are at
        their goals on the base already (the rest of an order after a stop). Raises
        RefusedError when adaptation refuses."""
        adapted = self.adapt(scene, order, fastened=fastened)
        motions = subtask_motions(self.model, adapted)
        parts = self.with_fastened(scene.parts, fastened or {})
        with self.clock.stage("planning_and_verification"):
            plan = plan_scene(self.scenario, motions, parts=parts, obstacles=scene.obstacles,
                              kinematics=self.kinematics, progress=progress)
        arms: dict[str, str] = {}
        if self.other_arm:
            plan, arms = self._other_arms(plan, scene, order, fastened=fastened, parts=parts)
        if self.regrasp:
            plan = self._regrasps(plan, scene, order, fastened=fastened, parts=parts, arms=arms)
        plan.seconds.update(perception=scene.seconds, adaptation=self.clock.seconds["adaptation"])
        return plan

    def _other_arms(self, plan, scene: PerceivedScene, order: list, *, fastened: dict | None, parts: dict):
        """(``plan`` with each subtask whose arm's links meet something on every branch
        done by the other arm, in order, where that arm's plan passes and the scene's
        fails fewer subtasks, the subtasks so given: key -> arm); the subtask's notes say
        why (ours: :mod:`lfd.other_arm`)."""
        arms: dict[str, str] = {}
        for blocked in [s for s in plan.subtasks if arm_blocked(s)]:
            other = other_arm(blocked.arm)
            try:
                adapted = self.adapt(scene, order, fastened=fastened, arms={**arms, blocked.key: other})
            except RefusedError:
                continue  # the other arm's path is refused: the demos' arm's refusal stands
            with self.clock.stage("planning_and_verification"):
                again = plan_scene(self.scenario, subtask_motions(self.model, adapted), parts=parts,
                                   obstacles=scene.obstacles, kinematics=self.kinematics)
            if not again.subtask(blocked.key).passed or again.failures >= plan.failures:
                continue
            arms[blocked.key] = other
            why = blocked.violations[0].describe() if blocked.violations else "its links meet something"
            trajectory = again.subtask(blocked.key).trajectory
            assert trajectory is not None  # it passed
            trajectory.notes.append(f"done by the {other} arm, not the {blocked.arm} arm of the demos (on the path "
                                    f"of its own subtask most like it): the {blocked.arm} arm was refused: {why}")
            plan = again
        return plan, arms

    def _regrasps(self, plan, scene: PerceivedScene, order: list, *, fastened: dict | None, parts: dict,
                  arms: dict[str, str]):
        """``plan`` with each subtask whose arm's links still meet something on every
        branch done in two motions where that passes and the scene fails fewer subtasks:
        its part set down on a clear spot (:func:`verify.set_down.set_down_spots`, at most
        ``_SPOTS_TRIED`` tried) and picked up again, by its own arm on another branch or
        (with ``other_arm``) with the other arm at either end (ours: :mod:`lfd.regrasp`)."""
        set_downs: dict[str, SetDownSpot] = {}
        for blocked in [s for s in plan.subtasks if arm_blocked(s) and not s.set_down]:
            own = blocked.arm
            pairs = [(own, own)]
            if self.other_arm:
                other = other_arm(own)
                pairs += [(other, own), (own, other), (other, other)]
            spots = chain.from_iterable(set_down_spots(plan, blocked.key, arms=pair) for pair in pairs)
            for spot in islice(spots, _SPOTS_TRIED):
                try:
                    adapted = self.adapt(scene, order, fastened=fastened, arms=arms,
                                         set_downs={**set_downs, blocked.key: spot})
                except RefusedError:
                    continue
                with self.clock.stage("planning_and_verification"):
                    again = plan_scene(self.scenario, subtask_motions(self.model, adapted), parts=parts,
                                       obstacles=scene.obstacles, kinematics=self.kinematics)
                down, up = again.subtask(set_down_key(blocked.key)), again.subtask(blocked.key)
                if not (down.passed and up.passed) or again.failures >= plan.failures:
                    continue
                set_downs[blocked.key] = spot
                why = blocked.violations[0].describe() if blocked.violations else "its links meet something"
                assert up.trajectory is not None  # it passed
                up.trajectory.notes.append(
                    f"regrasped: set down at x {spot.xy[0]:.3f}, y {spot.xy[1]:.3f} m by the {spot.arms[0]} arm and "
                    f"picked up again by the {spot.arms[1]} arm; in one motion the {own} arm was refused: {why}")
                plan = again
                break
        return plan

    def verify_stored(self, stored) -> tuple:
        """(ScenePlan, PerceivedScene): a stored plan's trajectories verified again, in the
        scene the camera sees now, before they may run (the execution gate: nothing in
        the plan's files is trusted but its trajectories, which are checked).

        ``stored`` is a :class:`verify.plan_files.StoredPlan`; the phase's originals are
        its parts. Raises RefusedError when a part is missing, when the plan's own
        verification refused a subtask, or when the check fails now.
        """
        refuse_unverified(stored, "executed")
        scene = self.perceive()
        if scene.missing:
            raise RefusedError(Refusal("perception", "part missing",
                                       f"the camera does not find {', '.join(scene.missing)}, which the plan moves"))
        with self.clock.stage("verification_before_execution"):
            plan = verified_again(stored, self.scenario, kinematics=self.kinematics, parts=scene.parts,
                                  obstacles=scene.obstacles,
                                  scene_words="in the scene now", consequence="nothing was executed")
        return plan, scene

    def execute(self, plan, after_subtask=None, meshcat=None, halt=None, realtime_rate: float = 0.0, *,
                watch: ExecutionWatch | None = None, bodies: Mapping[str, str] | None = None,
                carry_on: bool = False) -> ExecutionOutcome:
        """Run a verified ``plan`` in a fresh simulated cell of the scenario, or with
        ``carry_on`` in the cell the last stop left (:attr:`stopped`, both arms at rest:
        the rest of an order planned again from there).

        ``bodies`` (the plan's scene's :attr:`PerceivedScene.bodies`) says which body each
        part the plan names is: that body is carried, measured, fastened at the part's goal
        and recorded as the part (by default each part is the body of its own name).

        After each subtask the arm is back at rest and the part has settled; its placement
        is measured, the human fastens it (refused when it is too far from its goal) and
        ``after_subtask(SubtaskExecution, remaining keys)`` is called: a false answer stops
        the robot there (the collaborator's go-ahead). ``halt``, a callable asked every
        simulator step, stops the cell where it is when it answers true (Stop pressed);
        ``realtime_rate`` paces the simulation (0: as fast as it can), ``meshcat`` shows it
        (brought up to date before ``after_subtask`` is called) and ``watch`` is told its
        timeline, its simulated time and the parts' places (:mod:`lfd.execution_watch`).

        A stop keeps the cell in :attr:`stopped` (:mod:`lfd.stopped_cell`): the arm
        may come back to rest (:meth:`come_back`) and the rest of the order be planned
        and executed on from there.

        Raises
        ------
        verify.plan.NotVerifiedError
            When ``plan`` did not pass verification.
        """
        cell = None
        if carry_on:
            if self.stopped is None or not self.stopped.at_rest:
                raise RuntimeError("OnlinePhase.execute: carry_on needs a stopped cell with both arms at rest")
            cell = self.stopped.executor
        done_before = [] if self.stopped is None or not carry_on else list(self.stopped.done)
        fastened_before = {} if self.stopped is None or not carry_on else dict(self.stopped.fastened)
        self.stopped = None
        with self.clock.stage("execution"):
            outcome, self.stopped = _execute(self.scenario, plan, after_subtask=after_subtask, meshcat=meshcat,
                                             halt=halt, realtime_rate=realtime_rate, watch=watch, bodies=bodies or {},
                                             cell=cell)
        if self.stopped is not None:
            self.stopped.done[:0] = done_before
            self.stopped.fastened = {**fastened_before, **self.stopped.fastened}
        return outcome

    def come_back(self, *, halt=None, realtime_rate: float = 0.0, watch: ExecutionWatch | None = None):
        """The arm the last stop left during its subtask back to rest along the way it
        came (:func:`lfd.stopped_cell.come_back`): a :class:`lfd.stopped_cell.WayBackOutcome`."""
        cell = self.stopped
        if cell is None or cell.at_rest:
            raise RuntimeError("OnlinePhase.come_back: no arm stopped during a subtask")
        if watch is not None:
            watch.started(way_back_timeline(cell))
        with self.clock.stage("execution"):
            way = come_back(cell, halt=halt, realtime_rate=realtime_rate,
                            on_advance=None if watch is None else _WatchClock(watch))
        if watch is not None:
            station, context = cell.executor.station, cell.executor.context
            watch.settled(way.subtask, part_places(station, context), cup_places(station, context))
        return way

    def rate(self, library, sequence_id: int, positive: bool, comment: str = ""):
        """Store the collaborator's feedback on an order: only positively rated orders
        are offered again."""
        return library.feedback(sequence_id, positive, comment)


def _bodies(scenario, parts: dict) -> dict[str, str]:
    """Each perceived part's simulator body (:func:`bodies_perceived`); refused when a
    part is no one body."""
    try:
        return bodies_perceived(scenario, {name: obj.position for name, obj in parts.items()})
    except BodyMatchError as err:
        raise RefusedError(Refusal("perception", "body unclear", str(err))) from err


def _execute(scenario, plan, *, after_subtask, meshcat, halt, realtime_rate, watch: ExecutionWatch | None = None,
             bodies: Mapping[str, str], cell: Executor | None = None) -> tuple[ExecutionOutcome, StoppedCell | None]:
    """(what the simulator did, the cell a stop left or None). ``cell``: go on in this
    executor's cell (both arms at rest, its bodies as they were perceived) rather than a
    fresh one."""
    start = time.perf_counter()
    clock = None if watch is None else _WatchClock(watch)
    if cell is None:
        joint_plan, boundaries = execution_plan(plan)
        executor = Executor(scenario, joint_plan, meshcat=meshcat, halt=halt, realtime_rate=realtime_rate,
                            on_advance=clock, bodies=bodies)
    else:
        executor = cell
        joint_plan, boundaries = execution_plan(plan, start=executor.time)
        executor.halt, executor.realtime_rate, executor.on_advance = halt, realtime_rate, clock
        executor.continue_with(joint_plan)
    contacts_before = len(executor.contacts)
    station, context = executor.station, executor.context
    if watch is not None:
        watch.started(execution_timeline(plan, boundaries))
    outcome = ExecutionOutcome(perceived_as=dict(sorted((part, body) for body, part in station.identity.items()
                                                        if part != body)))
    poses = {name: station.part_pose(context, name) for name in station.part_bodies}
    moved = []  # (body the subtask moves, t0, t1) of every subtask begun
    stopped: StoppedCell | None = None
    for k, ((key, pick, t0, t1), planned) in enumerate(zip(boundaries, plan.subtasks)):
        if not executor.advance_to(t1 + 0.3):
            outcome.halted_during = subtask_of(key)
            into = executor.time - t0
            stopped = StoppedCell(executor=executor, plan=plan, subtask=key if 0.0 < into < t1 - t0 else None,
                                  stopped_at=into, poses_before=dict(poses), done=[s.key for s in outcome.subtasks],
                                  fastened=_fastened(outcome))
            held = executor.part_held(planned.arm, t0, executor.time)  # what the cup had in hand when it halted
            moved.append((held or station.body_of(pick), t0, t1))
            _tell_halted(watch, executor, key)
            break
        body = station.body_of(pick)
        moved.append((body, t0, t1))
        _disturbed(executor, key, body=body, poses=poses, outcome=outcome)
        # A part set down for a regrasp waits on the table for the next motion: nobody
        # fastens it, and the collaborator is asked after the subtask, not half of it.
        done = None if planned.set_down else _measured(executor, key, pick=pick, body=body, planned=planned,
                                                      outcome=outcome)
        executor.show_now()  # what the collaborator is told of, the view shows first
        if watch is not None:
            watch.settled(key, part_places(station, context), cup_places(station, context))
        remaining = [s.key for s in plan.subtasks[k + 1:] if not s.set_down]
        if done is not None and after_subtask is not None and not after_subtask(done, remaining) and remaining:
            outcome.stopped_after = key
            stopped = _at_rest(executor, plan, poses, outcome)
            break
        # The screws pull the fastened part (and the base) together before the next subtask.
        if remaining and not executor.advance_to(boundaries[k + 1][2]):
            outcome.halted_during = remaining[0]
            stopped = _at_rest(executor, plan, poses, outcome)
            _tell_halted(watch, executor, remaining[0])
            break
        poses = {name: station.part_pose(context, name) for name in station.part_bodies}
    executor.show_now()
    moved += [(station.body_of(pick), t0, t1) for _, pick, t0, t1 in boundaries[len(moved):]]
    new_contacts = executor.contacts[contacts_before:]
    outcome.collisions = [c for c in executor.unintended_contacts(moved) if c in new_contacts]
    outcome.simulated_s = executor.time
    outcome.wall_s = time.perf_counter() - start
    return outcome, stopped


def _at_rest(executor, plan, poses: dict, outcome: ExecutionOutcome) -> StoppedCell:
    """The cell a stop left between two subtasks: both arms at rest, nothing held."""
    return StoppedCell(executor=executor, plan=plan, subtask=None, stopped_at=0.0, poses_before=dict(poses),
                       done=[s.key for s in outcome.subtasks], fastened=_fastened(outcome))


def _fastened(outcome: ExecutionOutcome) -> dict:
    """Part -> where it lies (3,), for each part the human fastened in ``outcome``."""
    return {s.part: s.pose.translation() for s in outcome.subtasks if s.fastened}


def _tell_halted(watch: ExecutionWatch | None, executor, key: str) -> None:
    """The watch told where a protective stop left the cell, once the view shows it."""
    executor.show_now()
    if watch is None:
        return
    station, context, now = executor.station, executor.context, executor.time
    step = station.scenario.time_step
    bodies = {arm: executor.part_held(arm, now - 2 * step, now) for arm in station.arms}
    held = {arm: None if body is None else station.identity[body] for arm, body in bodies.items()}
    watch.halted(key, part_places(station, context), cup_places(station, context), held)


class _WatchClock:
    """The executor's ``on_advance``: the watch told the simulated time and the parts'
    places some 30 times a wall second (the simulator strides far more often)."""

    PERIOD_S = 1 / 30

    def __init__(self, watch: ExecutionWatch):
        self.watch = watch
        self._next = 0.0

    def __call__(self, executor) -> None:
        now = time.perf_counter()
        if now >= self._next:
            self._next = now + self.PERIOD_S
            self.watch.advanced(executor.time, part_places(executor.station, executor.context))


def _disturbed(executor, key: str, *, body: str, poses: dict, outcome: ExecutionOutcome) -> None:
    """The parts a motion just done moved that it should not have (all but its own
    ``body`` and those fastened), by more than :data:`_DISTURBED_MM` from ``poses``."""
    station, context = executor.station, executor.context
    for name in station.part_bodies:
        moved = 1000 * float(np.linalg.norm(station.part_pose(context, name).translation() - poses[name].translation()))
        if name != body and name not in executor.fastened and moved > _DISTURBED_MM:
            outcome.disturbed.append((key, name, moved))


def _measured(executor, key: str, *, pick: str, body: str, planned, outcome: ExecutionOutcome) -> SubtaskExecution:
    """A subtask just done: where its part lies against the demos and the catalogue
    goal, and the human's fastening of it. ``pick`` is the part as the plan names it,
    ``body`` the simulator's body perceived as it (of two identical parts perception
    may have named either): fastened at ``pick``'s goal."""
    station, context = executor.station, executor.context
    now = {name: station.part_pose(context, name) for name in station.part_bodies}
    parts = station.assembly.parts
    demonstrated = placement_against(now[station.body_of(planned.place)], now[body], placement=planned.placement,
                                     part_size=parts[pick].size,
                                     place_size=parts[planned.place].size, part_symmetry=part_yaw_symmetry(parts[pick]),
                                     place_symmetry=part_yaw_symmetry(parts[planned.place]))
    message = ""
    try:
        goal = executor.fasten(body)
        fastened = True
    except FasteningError as err:
        goal, fastened, message = executor.placement_error(body), False, str(err)
    done = SubtaskExecution(key, pick, demonstrated[0], demonstrated[1], 1000 * goal.position_m, goal.angle_deg,
                            fastened, message, pose=now[body], body=body)
    outcome.subtasks.append(done)
    return done


def verdict_lines(plan) -> list:
    """One line per planned subtask (passed or not, its clearance to the world and the
    pair) and its first violations."""
    lines = []
    for s in plan.subtasks:
        closest = None if s.verdict is None else s.verdict.closest
        clearance = "-" if closest is None else \
            f"{1000 * closest.distance:.1f} mm ({closest.robot_body} / {closest.other_body})"
        lines.append(f"{s.key:<8} {'passed' if s.passed else 'FAILED':<7} clearance {clearance}")
        lines += [f"         {violation.describe()}" for violation in s.violations[:3]]
        for tool, entry in ({} if s.verdict is None else s.verdict.hidden_space).items():
            lines.append(f"         goes {-1000 * entry.distance:.0f} mm into what {tool} hides from the camera "
                         f"at {entry.time:.2f} s ({entry.robot_body})")
    return lines


def hidden_space_question(plan) -> str | None:
    """What the collaborator must confirm before ``plan`` runs: that the space its motions
    enter behind perceived tools, where the camera cannot see, is clear (None when they
    enter none). The camera sees a tool's top and near sides only: another tool may stand
    unseen behind it."""
    hidden = plan.hidden_space()
    if not hidden:
        return None
    where = "; ".join(f"{', '.join(keys)} behind {tool}" for tool, keys in hidden.items())
    return (f"the plan goes where the camera cannot see ({where}): another tool may stand there unseen. "
            f"Look behind {'it' if len(hidden) == 1 else 'them'}: is that space clear?")
