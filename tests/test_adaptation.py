"""Online adaptation of the learned Gaussians to new object poses and obstacles."""

import json
import math
from dataclasses import replace

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw

from lfd.adaptation import (
    AdaptationError,
    AdaptationParameters,
    adapt_subtask,
    path_clearance,
)
from tests.bad_inputs import run_lfd
from workcell import ARMS, ArmKinematics, build_station
from workcell.objects import SceneObject, scene_objects, symmetric_yaw_difference
from workcell.poses import pose_from_row
from workcell.scenes import random_scene

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def model(learned_model):
    return learned_model


@pytest.fixture(scope="module")
def shoulders(default_scenario):
    return {arm: ArmKinematics(default_scenario.models, arm).shoulder_position() for arm in ARMS}


def scene(scenario):
    station = build_station(scenario)
    objects = {o.name: o for o in scene_objects(station, station.create_context())}
    parts = {n: o for n, o in objects.items() if n in scenario.parts}
    return parts, [o for n, o in objects.items() if n not in scenario.parts], station.table_top_z


def carried(X, original: SceneObject, current: SceneObject) -> RigidTransform:
    """The pose X relative to ``original`` carried rigidly to ``current`` (smallest turn)."""
    turn = symmetric_yaw_difference(current.yaw, original.yaw, original.size)
    X_O = RigidTransform(RollPitchYaw(0, 0, original.yaw), original.position)
    X_C = RigidTransform(RollPitchYaw(0, 0, original.yaw + turn), current.position)
    return X_C @ X_O.inverse() @ X


def check_shape(adapted, table_z):
    path = adapted.path[:, 1:4]
    assert np.max(np.linalg.norm(np.diff(path, axis=0), axis=1)) < 0.015  # no sudden jumps
    assert path[:, 2].min() > table_z + 0.01  # never down at the table
    for index, target in ((adapted.ee_on, adapted.grasp), (adapted.ee_off, adapted.release)):
        window = path[max(0, index - 80): index + 80]
        assert window[:, 2].min() > target[2] - 0.001  # nothing below the grasp / release
        low = window[window[:, 2] < target[2] + 0.01]
        assert np.max(np.linalg.norm(low[:, :2] - target[:2], axis=1)) < 0.005  # from above
        # The last and first 4 cm go straight down to and up from the target.
        k = index
        while k > 0 and path[k - 1, 2] < target[2] + 0.04:
            k -= 1
        assert np.max(np.linalg.norm(path[k:index + 1, :2] - target[:2], axis=1)) < 1e-9


@pytest.mark.parametrize("seed", range(8))
def test_randomised_scenes(seed, model, default_scenario, shoulders):
    scenario = random_scene(default_scenario, np.random.default_rng(100 + seed), obstacles=(0, 0))
    parts, _, table_z = scene(scenario)
    for subtask in model.task.subtasks:
        m = model[subtask.key]
        adapted = adapt_subtask(m, subtask, parts, obstacles=[], shoulder=shoulders[subtask.arm])
        errors = adapted.errors()
        assert errors["grasp_error_mm"] < 2 and errors["grasp_error_deg"] < 1
        assert errors["release_error_mm"] < 2 and errors["release_error_deg"] < 1
        # The grasp is where the demos' grasp relative to the original object lands on the
        # current one (computed here as a rigid carry, independently of the algorithm).
        k_pick, k_place = m.holds[0][2], m.holds[1][2]
        expected = carried(pose_from_row(m.gmm.means[k_pick, 1:]), m.pick_object, parts[subtask.pick])
        got = pose_from_row(adapted.grasp)
        assert np.linalg.norm(got.translation() - expected.translation()) < 1e-9
        assert (got.rotation().inverse() @ expected.rotation()).ToAngleAxis().angle() < 1e-9
        # The release puts the part, held as it is grasped now, where the demos placed it
        # relative to the place object (height: the carried release's).
        pick, place = parts[subtask.pick], parts[subtask.place]
        X_PT = RigidTransform(RollPitchYaw(0, 0, pick.yaw), pick.position).inverse() @ got
        x, y, z, yaw = m.placement
        X_WPlace = RigidTransform(RollPitchYaw(0, 0, place.yaw), place.position)
        release = pose_from_row(adapted.release)
        period = math.pi / 2 if math.isclose(pick.size[0], pick.size[1]) else math.pi  # the part's symmetry
        candidates = [X_WPlace @ RigidTransform(RollPitchYaw(0, 0, yaw + k * period), [x, y, z]) @ X_PT
                      for k in range(-4, 5)]
        best = min(candidates, key=lambda X: (X.rotation().inverse() @ release.rotation()).ToAngleAxis().angle())
        assert np.linalg.norm(best.translation()[:2] - release.translation()[:2]) < 1e-9
        turn = RollPitchYaw(best.rotation()).yaw_angle() - RollPitchYaw(release.rotation()).yaw_angle()
        assert abs(math.remainder(turn, 2 * math.pi)) < 1e-9  # the turn about z; tilt: the demos' release
        carried_release = carried(pose_from_row(m.gmm.means[k_place, 1:]), m.place_object, place)
        assert abs(release.translation()[2] - carried_release.translation()[2]) < 1e-12
        check_shape(adapted, table_z)
        first = np.argmin(m.gmm.means[:, 0])
        assert np.array_equal(adapted.means[first], m.gmm.means[first])  # the first Gaussian stays


def test_the_papers_fig4_case(model, default_scenario, shoulders):
    """Pick object moved +0.02 m in x, place object unchanged (paper Fig. 4e-h)."""
    subtask = model.task.subtask("right_1")
    m = model["right_1"]
    current = {subtask.pick: replace(m.pick_object, position=(m.pick_object.position[0] + 0.02,
                                                              *m.pick_object.position[1:])),
               subtask.place: m.place_object}
    adapted = adapt_subtask(m, subtask, current, obstacles=[], shoulder=shoulders["right"])
    shift = adapted.means - m.gmm.means
    k_pick, k_place = m.holds[0][2], m.holds[1][2]
    assert np.allclose(shift[k_pick], [0, 0.02, 0, 0, 0, 0, 0, 0], atol=1e-12)
    # The place object did not move: the place Gaussian moves only to reconcile the
    # grasp with the demonstrated placement (their demos differ), under a millimetre.
    assert np.linalg.norm(shift[k_place, 1:4]) < 0.001 and shift[k_place, 0] == 0
    for k in adapted.moved["close_before_pick"] + adapted.moved["close_after_pick"]:
        assert np.allclose(shift[k], shift[k_pick], atol=1e-12)
    first, last = np.argmin(m.gmm.means[:, 0]), np.argmax(m.gmm.means[:, 0])
    assert np.allclose(shift[[first, last]], 0)
    blended = [k for k in adapted.moved["blended"] if m.gmm.means[k, 0] > m.gmm.means[k_pick, 0]]
    assert all(0 <= shift[k, 1] <= 0.02 + 1e-12 for k in blended)  # between pick and place: a blend
    assert adapted.moved["close_before_pick"] and adapted.errors()["grasp_error_mm"] < 1e-6
    assert abs(adapted.path[m.ee_on, 1] - m.path[m.ee_on, 1] - 0.02) < 1e-9


def obstacle(x, y, size, yaw=0.0, table_z=0.8):
    return SceneObject("obstacle", (x, y, table_z + size[2] / 2), yaw, tuple(size))


def test_obstacles_between_pick_and_place_and_beside_the_approach(model, default_scenario, shoulders):
    parts, _, table_z = scene(default_scenario)
    parameters = AdaptationParameters()
    for key, boxes in (
            ("right_1", [obstacle(0.71, -0.19, (0.12, 0.10, 0.25), math.radians(30))]),  # between
            ("left_1", [obstacle(0.70, 0.20, (0.10, 0.10, 0.30))]),                      # between
            ("right_1", [obstacle(0.62, -0.27, (0.08, 0.06, 0.20))])):                   # beside the approach
        subtask = model.task.subtask(key)
        m = model[key]
        held = parts[subtask.pick].size
        plain = adapt_subtask(m, subtask, parts, obstacles=[], shoulder=shoulders[subtask.arm])
        before = path_clearance(plain.path, m.ee_on, m.ee_off, held_size=held, obstacles=boxes)
        assert before.min() == 0.0, f"{key}: the unadapted path must collide for this test"
        adapted = adapt_subtask(m, subtask, parts, obstacles=boxes, parameters=parameters,
                                shoulder=shoulders[subtask.arm])
        after = path_clearance(adapted.path, m.ee_on, m.ee_off, held_size=held, obstacles=boxes)
        assert after.min() >= parameters.safety_distance and adapted.lifted
        assert adapted.errors()["grasp_error_mm"] < 2 and adapted.errors()["release_error_mm"] < 2
        check_shape(adapted, table_z)


def test_broken_assumptions_stop_with_the_reason(model, default_scenario, shoulders):
    parts, _, _ = scene(default_scenario)
    subtask = model.task.subtask("right_1")
    m = model["right_1"]
    black = parts["black_part"]
    on_target = obstacle(black.position[0] + 0.075, black.position[1], (0.06, 0.06, 0.1))
    with pytest.raises(AdaptationError, match="an obstacle on a target"):
        adapt_subtask(m, subtask, parts, obstacles=[on_target])
    missing = {n: o for n, o in parts.items() if n != "black_part"}
    with pytest.raises(AdaptationError, match="black_part is not on the table"):
        adapt_subtask(m, subtask, missing, obstacles=[])
    turned = dict(parts, black_part=replace(black, yaw=black.yaw + math.radians(30)))
    with pytest.raises(AdaptationError, match="wrist follows at most 20 deg"):
        adapt_subtask(m, subtask, turned, obstacles=[], parameters=AdaptationParameters(max_turn_deg=20))
    tower = obstacle(0.71, -0.19, (0.12, 0.10, 1.5))  # a shelf: over it is out of reach
    with pytest.raises(AdaptationError, match="leaves the arm's reach"):
        adapt_subtask(m, subtask, parts, obstacles=[tower], shoulder=shoulders["right"])


def test_cli_adapt(nine_demos, tmp_path, capsys):
    db = tmp_path / "robot.db"
    db.write_bytes(nine_demos.read_bytes())
    scenario = tmp_path / "scene.yaml"
    from models import resolve
    from workcell.scenario import DEFAULT_SCENARIO

    text = resolve(str(DEFAULT_SCENARIO)).read_text().replace(
        "obstacles: []", "obstacles:\n  - {name: toolbox, xy: [0.71, -0.19], yaw_deg: 30, size: [0.12, 0.10, 0.25]}")
    scenario.write_text(text.replace("black_part: {xy: [0.62, -0.38], yaw_deg: 0}",
                                     "black_part: {xy: [0.60, -0.42], yaw_deg: 25}"))
    status, out, err = run_lfd(["adapt", "--db", db, "--scenario", scenario, "--json", "--report",
                                tmp_path / "adaptation.html"], capsys)
    assert status == 0, err
    out = json.loads(out)
    assert [s["key"] for s in out["subtasks"]] == ["left_1", "right_1", "left_2", "right_2"]
    assert out["obstacles"] == 1
    for s in out["subtasks"]:
        for key in ("grasp_error_mm", "release_error_mm"):
            assert s[key] < 2
        for key in ("grasp_error_deg", "release_error_deg"):
            assert s[key] < 1
    black = next(s for s in out["subtasks"] if s["key"] == "right_1")
    assert black["lifted_mm"] and black["clearance_m"] >= 0.02
    assert (tmp_path / "adaptation.html").read_text().count("<img") == 4


def test_beside_a_tall_tool_the_path_comes_straight_down_from_above_it_but_never_from_its_rest_pose():
    """The straight stretch over a target reaches over a tall tool beside it where the path
    rises that high on that side; where it does not (a start at rest lower than the
    tool), it keeps its 4 cm, and the rest pose stays where it is."""
    from lfd.adaptation import AdaptationParameters, _straight_at_targets

    parameters = AdaptationParameters()
    n = 101
    path = np.zeros((n, 8))
    path[:, 0], path[:, 7] = np.arange(n), 1.0
    path[:, 1] = np.linspace(0.3, 0.8, n)  # coming in along x onto the target at step 60
    path[:, 3] = 0.86 + 0.30 * np.abs(np.arange(n) - 60) / 60  # 30 cm up at the start, at the end 12 cm
    tall = 0.20  # the tool beside the target rises 20 cm over it
    straight = _straight_at_targets(path, (60,), parameters, heights=(tall,))
    assert np.allclose(straight[21:60, 1], path[60, 1])  # the last 20 cm down (steps 21-59): over the target
    assert np.array_equal(straight[0], path[0])  # the start, at rest, where it was
    # After it the path rises 12 cm only: its 4 cm straight stretch, the end where it was.
    up = _straight_at_targets(path, (60,), parameters)
    assert np.array_equal(straight[61:], up[61:]) and np.array_equal(straight[-1], path[-1])
