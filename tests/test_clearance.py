"""The clearance verification reports is the clearance to the world, measured as Drake
measures it, with the pair named; the arm model's pairs that cannot meet are left out."""

import math
from dataclasses import replace

import numpy as np
import pytest
from pydrake.geometry import Role

from lfd.adaptation import adapt_subtask, path_clearance
from lfd.online import subtask_motions
from verify.collision import OBSTACLE_PADDING
from verify.plan import plan_scene
from workcell import arm_kinematics, build_station
from workcell.objects import SceneObject, scene_objects
from workcell.obstacle_shapes import BoxShape
from workcell.scenario import ObjectPose, Obstacle

pytestmark = pytest.mark.slow
TOWER = (0.06, 0.06, 0.40)  # m: a tall thing left on the table


def _objects(scenario):
    station = build_station(scenario)
    objects = {o.name: o for o in scene_objects(station, station.create_context())}
    return {n: o for n, o in objects.items() if n in scenario.parts}, [o for n, o in objects.items()
                                                                        if n not in scenario.parts]


def _tower_beside_the_carry(model, parts):
    """A tower beside the top part's carry, where the gripper and the held part pass 2 cm
    from it, the safety distance (the adaptation's own check: the part as a box, the
    gripper as its cylinder)."""
    subtask = model.task.subtask("left_1")
    adapted = adapt_subtask(model["left_1"], subtask, parts, obstacles=[])
    carry = adapted.path[adapted.ee_on: adapted.ee_off]
    i = int(np.argmax(carry[:, 3]))
    along = carry[min(i + 5, len(carry) - 1), 1:3] - carry[max(i - 5, 0), 1:3]
    along /= np.linalg.norm(along)
    across = np.array([-along[1], along[0]])
    for offset in np.arange(0.05, 0.30, 0.0025):
        xy = carry[i, 1:3] + offset * across
        tower = SceneObject("tower", (xy[0], xy[1], 0.8 + TOWER[2] / 2), math.atan2(along[1], along[0]), TOWER)
        gap = float(path_clearance(adapted.path, adapted.ee_on, adapted.ee_off, held_size=parts["top_part"].size,
                                   obstacles=[tower]).min())
        if gap >= 0.02:
            return tower, gap
    raise AssertionError("no place for the tower")


def test_a_tall_obstacle_beside_the_carry_is_the_reported_clearance(learned_model, default_scenario):
    parts, _ = _objects(default_scenario)
    tower, gap = _tower_beside_the_carry(learned_model, parts)
    assert 0.020 <= gap <= 0.030
    scenario = replace(default_scenario, obstacles=(Obstacle("tower", ObjectPose(
        xy=tuple(tower.position[:2]), yaw_deg=math.degrees(tower.yaw)), BoxShape(TOWER)),))
    parts, obstacles = _objects(scenario)
    subtask = learned_model.task.subtask("left_1")
    adapted = adapt_subtask(learned_model["left_1"], subtask, parts, obstacles=obstacles)
    assert not adapted.lifted  # the path need not rise: it passes beside the tower
    kinematics = arm_kinematics(scenario.models)
    plan = plan_scene(scenario, subtask_motions(learned_model, [adapted]), parts=parts, obstacles=obstacles,
                      kinematics=kinematics)
    verdict = plan.subtasks[0].verdict
    assert plan.passed
    closest = verdict.closest
    assert closest.other_body == "obstacle_0", closest  # the tower: nearer than the table, the torso, the base
    assert closest.distance < gap  # the wrist passes nearer than the gripper and the part the adaptation checks
    # Independently: Drake's signed distance on the simulator's own plant, the arm where
    # the trajectory has it then.
    station = build_station(scenario)
    context = station.create_context()
    plant = station.plant
    plant_context = plant.GetMyMutableContextFromRoot(context)
    q = plan.subtasks[0].trajectory.trajectory.value(closest.time).ravel()
    plant.SetPositions(plant_context, station.arms["left"].arm, q)
    query = station.diagram.GetOutputPort("query_object").Eval(context)
    inspector = query.inspector()
    robot = plant.GetBodyByName(closest.robot_body, station.arms["left"].arm)
    mine = set(plant.GetCollisionGeometriesForBody(robot))
    theirs = {g for g in plant.GetCollisionGeometriesForBody(station.obstacle_bodies["tower"])
              if inspector.GetShape(g).__class__.__name__ == "Box"}
    independent = min(query.ComputeSignedDistancePairClosestPoints(a, b).distance for a in mine for b in theirs)
    # Verification measures to the tower grown by the padding the robot keeps from obstacles.
    assert abs(independent - OBSTACLE_PADDING - closest.distance) < 0.001, (independent, closest.distance)
    assert all(inspector.GetProperties(g, Role.kProximity) is not None for g in mine)


def test_on_the_changed_scene_no_reported_minimum_is_a_self_pair(learned_model, default_station):
    """The UR10 model's capsules of the forearm and wrist 2 sit 4.9 mm apart in every
    configuration: filtered as a pair that cannot meet, they no longer hide the world."""
    from lfd.online import OnlinePhase
    from workcell import load_scenario
    from workcell.scenario import MODELS_DIR

    scenario = load_scenario(MODELS_DIR / "scenarios" / "changed.yaml")
    originals = scene_objects(default_station, default_station.create_context())  # as the demos saw them
    phase = OnlinePhase(scenario, originals, model=learned_model, frames=3)
    plan = phase.plan(phase.perceive(), learned_model.task.order)
    arm_links = {"base_link", "shoulder_link", "upper_arm_link", "forearm_link", "wrist_1_link", "wrist_2_link",
                 "wrist_3_link", "gripper_body"}
    for s in plan.subtasks:
        closest = s.verdict.closest
        assert not ({closest.robot_body, closest.other_body} <= arm_links), (s.key, closest)
        assert closest.other_body in {"table", "torso", "base_part", "top_part", "black_part", "left_side_part",
                                      "right_side_part", "obstacle_0"}, (s.key, closest)
        # The arm's own clearance is reported apart and is not the 4.9 mm of the filtered pair.
        assert s.verdict.min_self_clearance_m > 0.006


def test_a_round_gripper_keeps_its_cylinder_clear_not_its_boxs_corners():
    """The round cup's body is a 90 mm cylinder: beside a tool on its diagonal it is as
    far from it as the cylinder is, not as near as the corners of the box round it."""
    from lfd.clearance import UprightBox, box_distances, cylinder_distances

    tool = UprightBox(np.array([[0.0, 0.0, 0.1]]), np.array([0.0]), np.array([0.10, 0.10, 0.20]))
    # A cylinder of radius 45 mm, 12 cm high, its axis 70 mm beyond the tool's corner on the diagonal.
    axis = np.array([[0.05 + 0.07 / math.sqrt(2), 0.05 + 0.07 / math.sqrt(2), 0.06]])
    assert cylinder_distances(axis, 0.045, 0.12, tool)[0] == pytest.approx(0.025, abs=1e-12)
    box = UprightBox(axis, np.array([0.0]), np.array([0.09, 0.09, 0.12]))
    assert box_distances(box, tool)[0] == pytest.approx(0.07 - 0.045 * math.sqrt(2), abs=1e-12)  # the corner: nearer
    above = axis + [0.0, 0.0, 0.25]  # its bottom 5 cm over the tool's top, beside it by 25 mm
    assert cylinder_distances(above, 0.045, 0.12, tool)[0] == pytest.approx(math.hypot(0.025, 0.05), abs=1e-12)
    inside = np.array([[0.02, 0.0, 0.06]])
    assert cylinder_distances(inside, 0.045, 0.12, tool)[0] == 0.0
