"""The online phase as one object: each stage's refusal is typed (stage, kind, a reason a
person can act on), and the phase's stages are timed in one place."""

from dataclasses import replace

import pytest

from lfd.online import OnlinePhase, RefusedError, StageClock, classify, seen_as_other_bodies, verification_refusal
from verify.plan import NotVerifiedError
from workcell.objects import scene_objects
from workcell.obstacle_shapes import BoxShape
from workcell.scenario import ObjectPose, Obstacle

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def originals(default_station):
    """The demonstration scene's objects, as the demos record them."""
    return scene_objects(default_station, default_station.create_context())


def test_a_missing_part_is_refused_by_perception(default_scenario, originals, learned_model):
    scenario = replace(default_scenario, parts={n: p for n, p in default_scenario.parts.items() if n != "top_part"})
    phase = OnlinePhase(scenario, originals, model=learned_model, frames=3)
    scene = phase.perceive()
    assert scene.missing == ["top_part"]
    with pytest.raises(RefusedError) as refused:
        phase.plan(scene, learned_model.task.order)
    refusal = refused.value.refusal
    assert (refusal.stage, refusal.kind) == ("perception", "part missing")
    assert "top_part" in refusal.reason and "put the part back" in refusal.reason
    assert classify(refusal) == ("refused_perception", refusal.reason)
    assert set(phase.clock.seconds) == {"perception"}  # adaptation never started


def test_an_obstacle_on_a_target_is_refused_by_adaptation(default_scenario, originals, learned_model):
    black = default_scenario.parts["black_part"]
    tool = Obstacle("tool", ObjectPose(xy=(black.xy[0] + 0.075, black.xy[1])), BoxShape((0.06, 0.06, 0.10)))
    phase = OnlinePhase(replace(default_scenario, obstacles=(tool,)), originals, model=learned_model, frames=3)
    scene = phase.perceive()
    assert len(scene.obstacles) == 1 and not scene.missing
    with pytest.raises(RefusedError) as refused:
        phase.plan(scene, learned_model.task.order)
    refusal = refused.value.refusal
    assert (refusal.stage, refusal.kind) == ("adaptation", "obstacle on a target")
    assert "right_1" in refusal.reason and "clear it away" in refusal.reason


def test_a_tall_box_beside_the_carry_is_refused_by_verification_and_the_other_arm_does_the_subtask(
        default_scenario, originals, learned_model):
    """Adaptation lifts the path over the box's top, but the right arm's forearm comes
    down beside it, and on the other wrist branch onto a board beyond the part: with the
    demos' arms only and each subtask in one motion, verification refuses, the refusal names the collision and the plan
    may not run. Left free to, the left arm does right_2, and its plan passes."""
    box = Obstacle("toolbox", ObjectPose(xy=(0.70, -0.20), yaw_deg=30), BoxShape((0.12, 0.10, 0.25)))
    board = Obstacle("board", ObjectPose(xy=(1.08, -0.40), yaw_deg=0), BoxShape((0.06, 0.12, 0.28)))
    clock = StageClock()
    scenario = replace(default_scenario, obstacles=(box, board))
    phase = OnlinePhase(scenario, originals, model=learned_model, frames=3, clock=clock, other_arm=False,
                        regrasp=False)
    scene = phase.perceive()
    plan = phase.plan(scene, ["right_2"])
    refusal = verification_refusal(plan)
    assert not plan.passed and refusal is not None
    assert (refusal.stage, refusal.kind) == ("verification", "collision")
    assert refusal.reason.startswith("right_2: collision at ")
    assert set(clock.seconds) == {"perception", "adaptation", "planning_and_verification"}
    with pytest.raises(NotVerifiedError, match="verification did not pass right_2"):
        phase.execute(plan)
    either = OnlinePhase(scenario, originals, model=learned_model, frames=3).plan(scene, ["right_2"])
    (done,) = either.subtasks
    assert either.passed and done.arm == "left"
    assert any(note.startswith("done by the left arm") and refusal.reason.split(": ", 1)[1][:30] in note
               for note in done.trajectory.notes), done.trajectory.notes


def test_identical_parts_named_the_other_way_round_are_placed_and_fastened(default_scenario, originals,
                                                                          learned_model):
    """The two side parts look the same: perception may name either one left. The body
    perceived as left_side_part (the body right_side_part) is the one the cup takes,
    placed, measured and fastened at the left goal, with no collision."""
    phase = OnlinePhase(default_scenario, originals, model=learned_model, frames=3)
    scene = phase.perceive()
    assert seen_as_other_bodies(scene) == {}
    parts = dict(scene.parts, left_side_part=scene.parts["right_side_part"],
                 right_side_part=scene.parts["left_side_part"])
    bodies = dict(scene.bodies, left_side_part="right_side_part", right_side_part="left_side_part")
    plan = phase.plan(replace(scene, parts=parts, bodies=bodies), ["left_2"])
    assert plan.passed
    outcome = phase.execute(plan, bodies=bodies)
    (done,) = outcome.subtasks
    assert (done.part, done.body) == ("left_side_part", "right_side_part")  # as the plan names it; as it was seen
    assert outcome.perceived_as == {"left_side_part": "right_side_part", "right_side_part": "left_side_part"}
    assert done.fastened and done.goal_mm < 3.0, done.message
    assert outcome.collisions == [] and outcome.disturbed == []


def test_a_perceived_box_of_no_width_is_refused_naming_where_it_is():
    """A fit that collapsed (a tool seen against the void past the table once came out
    9 x -0 x 11 cm) is refused by perception with where it is, before planning builds a
    shape of it (Drake stops on a box of negative size)."""
    import numpy as np

    from lfd.online import _refuse_degenerate
    from workcell.perception import DetectedObject

    collapsed = DetectedObject("box", position=np.array([1.045, -0.097, 0.855]), yaw=1.02,
                               size=np.array([0.09, -0.0004, 0.11]), n_pixels=412)
    whole = DetectedObject("box", position=np.array([0.70, -0.20, 0.925]), yaw=0.5, size=np.array([0.12, 0.10, 0.25]),
                           n_pixels=900)
    _refuse_degenerate([("an obstacle", whole)])
    with pytest.raises(RefusedError) as refused:
        _refuse_degenerate([("an obstacle", whole), ("an obstacle", collapsed)])
    refusal = refused.value.refusal
    assert (refusal.stage, refusal.kind) == ("perception", "wrong fit")
    assert "an obstacle at x 1.045, y -0.097 as 9.0 x -0.0 x 11.0 cm" in refusal.reason
    assert "take the picture again" in refusal.reason
