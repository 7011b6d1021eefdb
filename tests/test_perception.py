"""Perception and identification: the head camera's depth image to identified boxes."""

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from lfd.identification import identify
from tests.bad_inputs import run_lfd
from workcell import ArmKinematics, build_station, cup_down
from workcell.camera import DEFAULT_FRAMES, capture
from workcell.errors import UserError
from workcell.objects import scene_objects, symmetric_yaw_difference
from workcell.perception import PerceptionError, perceive, perceive_frame
from workcell.obstacle_shapes import BoxShape
from workcell.scenario import ObjectPose, Obstacle
from workcell.scenes import random_scene

POSITION_TOLERANCE = 0.003  # m, identified parts
YAW_TOLERANCE = 1.5  # deg, modulo the part's symmetry
MEASURED_SIZE_TOLERANCE = 0.003  # m: free measurement, before identification
# What the colour camera's outlines give a fully seen part (docs/benchmarks.md: worst over 200 scenes
# 0.56 mm and 0.39 degrees): far inside the bounds above.
COLOUR_POSITION_TOLERANCE = 0.001  # m
COLOUR_YAW_TOLERANCE = 0.5  # deg


@pytest.fixture(scope="module")
def originals(default_station):
    """The demonstration scene's objects, as the demos record them."""
    return scene_objects(default_station, default_station.create_context())


def look(station, context=None, frames=5):
    context = station.create_context() if context is None else context
    frame = capture(station, context, frames=frames)
    result = perceive_frame(frame)
    return frame, result, {o.name: o for o in scene_objects(station, context)}


def errors(detected, truth):
    position = np.linalg.norm(np.asarray(detected.position) - truth.position)
    yaw = abs(math.degrees(symmetric_yaw_difference(detected.yaw, truth.yaw, truth.size)))
    return position, yaw


def test_the_default_scene_is_seen_and_identified(default_station, originals):
    frame, result, truth = look(default_station)
    assert result.table_height == pytest.approx(default_station.table_top_z, abs=0.001)
    assert len(result.objects) == 5
    found = identify(result.objects, originals, frame=frame, table_z=result.table_height)
    assert set(found.parts) == set(truth) and not found.obstacles and not found.missing
    for name, detected in found.parts.items():
        position, yaw = errors(detected, truth[name])
        assert position < POSITION_TOLERANCE and yaw < YAW_TOLERANCE, name


@pytest.mark.parametrize("seed", range(12))
def test_randomised_scenes(seed, default_scenario, default_station, originals):
    """Parts moved up to 10 cm and turned up to 45 degrees, 0-2 obstacles, noise on."""
    camera_xyz = default_station.plant.GetFrameByName("camera_optical").CalcPoseInWorld(
        default_station.plant.CreateDefaultContext()).translation()
    scenario = random_scene(default_scenario, np.random.default_rng(seed), camera_xyz=camera_xyz)
    station = build_station(scenario.with_seed(seed))
    frame, result, truth = look(station)
    found = identify(result.objects, originals, frame=frame, table_z=result.table_height)
    parts = set(scenario.parts)
    assert set(found.parts) == parts, f"missing {found.missing}"
    seen = {name for name in parts if any(
        not o.uncertain and np.linalg.norm(o.position[:2] - truth[name].position[:2]) < 0.02 for o in result.objects)}
    for name, detected in found.parts.items():
        position, yaw = errors(detected, truth[name])
        assert position < POSITION_TOLERANCE, (name, position)
        assert yaw < YAW_TOLERANCE, (name, yaw)
        if name in seen:
            assert position < COLOUR_POSITION_TOLERANCE and yaw < COLOUR_YAW_TOLERANCE, (name, position, yaw)
    # The two identical side parts are told apart by pose: each is where it really is.
    for name in ("left_side_part", "right_side_part"):
        assert np.linalg.norm(found.parts[name].position[:2] - truth[name].position[:2]) < 0.01
    # Every obstacle is reported as one, where it stands, its size measured.
    assert len(found.obstacles) == len(scenario.obstacles)
    for obstacle in scenario.obstacles:
        detected = min(found.obstacles, key=lambda o: np.linalg.norm(o.position[:2] - obstacle.pose.xy))
        assert np.linalg.norm(detected.position[:2] - obstacle.pose.xy) < 0.05
        if not detected.uncertain:  # obstacles may stand half hidden; then it says so
            assert np.linalg.norm(detected.position[:2] - obstacle.pose.xy) < 0.01
            assert np.all(np.abs(detected.size - truth[obstacle.name].size) < 0.01)
    # Free measurement (what identification works from) of the fully seen parts.
    for detected in result.objects:
        name = min(truth, key=lambda n: np.linalg.norm(truth[n].position[:2] - detected.position[:2]))
        if name in parts and not detected.uncertain:
            assert np.all(np.abs(detected.size - truth[name].size) < MEASURED_SIZE_TOLERANCE), name
            assert detected.measured_in_colour, name


@pytest.mark.parametrize("seed", [519, 582])
def test_untuned_scenes_are_measured_within_bounds_or_flagged(seed, default_scenario, default_station, originals):
    """Two of bench_perception.py's scenes no one tuned on, where a fully seen object was
    measured short and flagged certain. Seed 519: the colour fit put the base part's end
    16 mm in (the depth fit had it right), and identification took the base for an
    obstacle; now the footprint that covers both is taken. Seed 582: two boundary crossings put a tool's camera-facing end 18 mm
    inside its top face, and the image fits, started there, kept it 7 mm short. Every
    object flagged certain is measured within 3 mm, every part is identified where it
    stands, and every tool is covered within 2 mm."""
    camera_xyz = default_station.plant.GetFrameByName("camera_optical").CalcPoseInWorld(
        default_station.plant.CreateDefaultContext()).translation()
    scenario = random_scene(default_scenario, np.random.default_rng(seed), camera_xyz=camera_xyz)
    frame, result, truth = look(build_station(scenario.with_seed(seed)), frames=DEFAULT_FRAMES)
    for detected in result.objects:
        true = truth[min(truth, key=lambda n: np.linalg.norm(truth[n].position[:2] - detected.position[:2]))]
        if not detected.uncertain:
            assert np.all(np.abs(detected.size - true.size) < MEASURED_SIZE_TOLERANCE), (true.name, detected.size)
            assert np.linalg.norm(detected.position[:2] - true.position[:2]) < MEASURED_SIZE_TOLERANCE, true.name
    found = identify(result.objects, originals, frame=frame, table_z=result.table_height)
    assert set(found.parts) == set(scenario.parts), f"missing {found.missing}"
    for name, detected in found.parts.items():
        position, yaw = errors(detected, truth[name])
        assert position < POSITION_TOLERANCE and yaw < YAW_TOLERANCE, (name, position, yaw)
    assert len(found.obstacles) == len(scenario.obstacles)
    for obstacle in scenario.obstacles:
        assert min(_covered_by(d, obstacle) for d in found.obstacles) <= 0.002, obstacle.name


def test_without_colour_contrast_the_depth_alone_measures(default_station, originals):
    """A washed-out colour image (every pixel the table's colour, as a part painted like the
    table would look): no colour fit, the depth fit alone, within the issue's bounds."""
    context = default_station.create_context()
    frame = capture(default_station, context, frames=9)
    table_colour = np.round(np.array([0.78, 0.72, 0.6]) * 255).astype(np.uint8)  # models/workcell/table.urdf
    blank = replace(frame, color_hd=np.broadcast_to(table_colour, frame.color_hd.shape).copy())
    result = perceive_frame(blank)
    truth = {o.name: o for o in scene_objects(default_station, context)}
    assert len(result.objects) == 5 and not any(o.measured_in_colour for o in result.objects)
    found = identify(result.objects, originals, frame=blank, table_z=result.table_height)
    assert set(found.parts) == set(truth)
    for name, detected in found.parts.items():
        position, yaw = errors(detected, truth[name])
        assert position < POSITION_TOLERANCE and yaw < YAW_TOLERANCE, (name, position, yaw)


def test_a_part_hidden_by_an_arm_is_flagged_never_silently_wrong(default_station, default_scenario):
    """The left arm reaches over the top part, between it and the camera."""
    context = default_station.create_context()
    kinematics = ArmKinematics(default_scenario.models, "left")
    top = default_station.part_pose(context, "top_part").translation()
    q = kinematics.solve(cup_down(top + [0.0, 0.0, 0.06]), np.array([-0.4, -1.11, 2.23, -2.69, -1.571, -1.98]))
    plant_context = default_station.plant.GetMyMutableContextFromRoot(context)
    default_station.plant.SetPositions(plant_context, default_station.arms["left"].arm, q)
    labels = np.array(default_station.diagram.GetOutputPort("label_image").Eval(context).data)[:, :, 0]
    visible = np.count_nonzero(labels == int(default_station.part_bodies["top_part"].index()))
    assert 0.2 < visible / _visible_pixels(default_station, "top_part") < 0.9  # really half hidden
    frame, result, truth = look(default_station, context)
    near = [o for o in result.objects if np.linalg.norm(o.position[:2] - truth["top_part"].position[:2]) < 0.08]
    assert len(near) == 1  # reported, not lost
    for detected in near:
        position, yaw = errors(detected, truth["top_part"])
        size_error = np.max(np.abs(detected.size - truth["top_part"].size))
        accurate = position < 0.003 and yaw < 1.5 and size_error < MEASURED_SIZE_TOLERANCE
        assert accurate or detected.uncertain, (position, yaw, size_error)
        assert detected.occluded_fraction > 0 or accurate


def _visible_pixels(station, part):
    labels = np.array(station.diagram.GetOutputPort("label_image").Eval(station.create_context()).data)
    return int(np.count_nonzero(labels[:, :, 0] == int(station.part_bodies[part].index())))


def test_a_part_hidden_by_another_object_is_flagged(default_scenario, default_station):
    """A tall box stands between the camera and about half of the black part."""
    black = default_scenario.parts["black_part"]
    wall = Obstacle("wall", ObjectPose(xy=(black.xy[0] - 0.07, black.xy[1] + 0.05)), BoxShape((0.04, 0.06, 0.12)))
    station = build_station(replace(default_scenario, obstacles=(wall,)))
    visible = _visible_pixels(station, "black_part") / _visible_pixels(default_station, "black_part")
    assert 0.3 < visible < 0.8  # the scene is what the test says it is
    frame, result, truth = look(station)
    detected = min(result.objects, key=lambda o: np.linalg.norm(o.position[:2] - truth["black_part"].position[:2]))
    position, yaw = errors(detected, truth["black_part"])
    size_error = np.max(np.abs(detected.size - truth["black_part"].size))
    assert detected.uncertain or (position < 0.003 and yaw < 1.5 and size_error < MEASURED_SIZE_TOLERANCE)
    assert detected.occluded_fraction > 0.05


# Scenes of ``lfd evaluate --difficulty hard`` (seed 0) as its generator made them:
# parts as (x, y, yaw deg), obstacles as ((x, y, yaw deg), (l, w, h)), and the noise's seed.
_HARD_SCENES = {
    5: ({"base_part": (0.7093475514, -0.0856484057, -112.7200836657),
         "top_part": (0.5286113238, 0.3428908777, -25.4227840208),
         "black_part": (0.5376573650, -0.2897391240, 92.8704822622),
         "left_side_part": (0.9699155206, 0.4367595467, -150.1861730546),
         "right_side_part": (0.9778648224, -0.3040633164, 148.0052624859)},
        [((0.9395724363, -0.1996776584, -15.3194219064), (0.0680161573, 0.0325266760, 0.1514816117)),
         ((0.7855237606, -0.2406112432, -31.6962740477), (0.0777543945, 0.0361448832, 0.1756734931))],
        973030337),
    22: ({"base_part": (0.9160834055, 0.0297814617, 147.4365376583),
          "top_part": (0.6286856633, 0.4511277123, -173.3439282813),
          "black_part": (0.7151428131, -0.4120226728, -156.6957254184),
          "left_side_part": (0.8241002716, 0.3674548770, 120.0779628384),
          "right_side_part": (0.9176949172, -0.5121411667, 145.1178073903)},
         [((0.7436924383, -0.2299563101, 46.1609484985), (0.1644668022, 0.0381385510, 0.1497527752)),
          ((0.9160885493, 0.3564403043, -61.2253133349), (0.0935145036, 0.0336196895, 0.1383898068)),
          ((1.0701452668, -0.1034268561, 58.5560054093), (0.1451312004, 0.0471468654, 0.1109883115))],
         2128695403),
    43: ({"base_part": (0.8307249718, 0.1153933412, 84.1676530221),
          "top_part": (0.5420176165, 0.4690624242, 133.0804230774),
          "black_part": (0.5373216510, -0.3211709621, -64.4579727765),
          "left_side_part": (0.8676659096, 0.3596978378, -144.0709356978),
          "right_side_part": (0.8974895140, -0.5192480707, -120.7220155259)},
         [((0.8953576746, -0.2558469958, 33.9752381360), (0.0671919864, 0.0398460901, 0.1029336067)),
          ((0.6891174533, 0.2888638133, -14.1390388643), (0.1282961958, 0.0767858377, 0.1626727320)),
          ((0.6299938975, -0.1472171574, -45.9366054607), (0.1300193141, 0.0613807222, 0.2617557323))],
         1494261671),
    88: ({"base_part": (0.7741393948, 0.1146722968, 121.9366527753),
          "top_part": (0.5017717524, 0.2988737506, 91.6791819943),
          "black_part": (0.5626559184, -0.4222714229, 67.6163737973),
          "left_side_part": (1.0023613499, 0.5265388247, -140.0126946868),
          "right_side_part": (0.9150079409, -0.5046649798, 128.2901116380)},
         [((0.7645531413, -0.1790454237, 43.2084251170), (0.1718131397, 0.1088694991, 0.1774451285)),
          ((0.8176368964, 0.4360224431, 59.9506162031), (0.0841938422, 0.0673896359, 0.1511401720)),
          ((0.8613311091, -0.3419452648, -54.8408923938), (0.0703199460, 0.0399492010, 0.1204877756))],
         273023254),
}


def _hard_scene(default_scenario, index: int):
    """The station of hard scene ``index`` (:data:`_HARD_SCENES`)."""
    parts, obstacles, seed = _HARD_SCENES[index]
    scenario = replace(default_scenario, parts={n: ObjectPose(xy=p[:2], yaw_deg=p[2]) for n, p in parts.items()},
                       obstacles=tuple(Obstacle(f"obstacle_{k + 1}", ObjectPose(xy=pose[:2], yaw_deg=pose[2]), BoxShape(size))
                                       for k, (pose, size) in enumerate(obstacles)))
    return build_station(scenario.with_seed(seed))


def _covered_by(detected, obstacle) -> float:
    """How far (m) the true obstacle's footprint reaches outside the detected one's
    (negative: covered with room to spare)."""
    yaw = math.radians(obstacle.pose.yaw_deg)
    half = np.asarray(obstacle.size[:2]) / 2
    corners = np.array([[sx * half[0], sy * half[1]] for sx in (1, -1) for sy in (1, -1)])
    c, s = math.cos(yaw), math.sin(yaw)
    world = corners @ np.array([[c, s], [-s, c]]) + obstacle.pose.xy
    c, s = math.cos(detected.yaw), math.sin(detected.yaw)
    local = (world - detected.position[:2]) @ np.array([[c, -s], [s, c]])
    return float(np.max(np.abs(local) - detected.size[:2] / 2))


def test_a_small_part_whose_near_side_a_tall_tool_hides_is_found(default_scenario, originals):
    """Hard scene 5: a tall tool in front hides the right side part's camera-facing
    side faces, though none of its top face's corners; what is left of its top face's
    boundary is depth steps, mostly smeared over more unreliable pixels than a crossing
    allows. It is found, where it is."""
    frame, result, truth = look(_hard_scene(default_scenario, 5), frames=DEFAULT_FRAMES)
    found = identify(result.objects, originals, frame=frame, table_z=result.table_height)
    assert not found.missing
    for name, detected in found.parts.items():
        position, yaw = errors(detected, truth[name])
        assert position < POSITION_TOLERANCE and yaw < YAW_TOLERANCE, (name, position, yaw)
    assert len(found.obstacles) == 2


def test_a_turned_part_behind_a_tall_tool_is_measured_at_its_yaw(default_scenario, originals):
    """Hard scene 43: a 16 cm tool stands between the camera and the left side part
    (5 x 4 cm, turned 36 degrees), hiding its near sides; the little of its outline
    the depth image shows put its yaw 41 degrees off, and a fit to the colour image
    from there stopped 27 degrees off. Fitted from yaws all round, it is where it is."""
    frame, result, truth = look(_hard_scene(default_scenario, 43), frames=DEFAULT_FRAMES)
    found = identify(result.objects, originals, frame=frame, table_z=result.table_height)
    assert not found.missing
    hidden = found.parts["left_side_part"]
    assert "position" in hidden.uncertain  # the scene is what the test says it is
    for name, detected in found.parts.items():
        position, yaw = errors(detected, truth[name])
        assert position < POSITION_TOLERANCE and yaw < YAW_TOLERANCE, (name, position, yaw)
    position, yaw = errors(hidden, truth["left_side_part"])
    assert position < COLOUR_POSITION_TOLERANCE and yaw < COLOUR_YAW_TOLERANCE, (position, yaw)


def test_a_part_measured_turned_by_its_hidden_sides_is_identified(default_scenario, originals):
    """Hard scene 88: a 15 cm tool in front of the left side part hides its near
    sides; measured from the rest, its footprint came out turned 49 degrees, 6.2 cm
    long, longer than the part. It is identified all the same, as the part left over
    (the tools are not taken for it), and fitted where it is."""
    frame, result, truth = look(_hard_scene(default_scenario, 88), frames=DEFAULT_FRAMES)
    raw = min(result.objects, key=lambda o: np.linalg.norm(o.position[:2] - truth["left_side_part"].position[:2]))
    assert raw.size[0] > 0.05 + 0.010  # longer than a certain match allows: the scene is what it says
    found = identify(result.objects, originals, frame=frame, table_z=result.table_height)
    assert not found.missing and len(found.obstacles) == 3
    for name, detected in found.parts.items():
        position, yaw = errors(detected, truth[name])
        assert position < POSITION_TOLERANCE and yaw < YAW_TOLERANCE, (name, position, yaw)
    position, yaw = errors(found.parts["left_side_part"], truth["left_side_part"])
    assert position < COLOUR_POSITION_TOLERANCE and yaw < COLOUR_YAW_TOLERANCE, (position, yaw)


def test_an_obstacle_with_no_data_past_its_far_sides_covers_what_was_seen(default_scenario, originals):
    """Hard scene 22, the depth sensor reporting no return (0) for the void past the
    table's far edge: the tool there shows its top face's boundary on one long side
    alone. Its footprint is never of no width: the sides that nothing located are
    uncertain and reach as far as its top face, within about a pixel of the tool's."""
    station = _hard_scene(default_scenario, 22)
    frame = capture(station, station.create_context(), frames=DEFAULT_FRAMES)
    frame = replace(frame, depth=np.where(np.isinf(frame.depth), 0.0, frame.depth).astype(frame.depth.dtype))
    result = perceive_frame(frame)
    assert all(np.all(o.size > 0.01) for o in result.objects)
    found = identify(result.objects, originals, frame=frame, table_z=result.table_height)
    assert not found.missing and len(found.obstacles) == 3
    tool = station.scenario.obstacles[2]
    detected = min(found.obstacles, key=lambda o: np.linalg.norm(o.position[:2] - tool.pose.xy))
    assert {"length", "width"} <= set(detected.uncertain)
    assert _covered_by(detected, tool) < 0.007  # a pixel of the top face, seen at a grazing angle


def test_an_obstacle_seen_against_the_void_past_the_table_is_measured(default_scenario, originals):
    """Hard scene 22: a tool near the table's far edge, whose top face the camera sees
    against nothing (beyond the depth sensor's range) on three sides and beside its
    side face on the fourth. Its footprint is never of no width: it covers the tool."""
    station = _hard_scene(default_scenario, 22)
    frame, result, truth = look(station, frames=DEFAULT_FRAMES)
    assert all(np.all(o.size > 0.01) for o in result.objects)
    found = identify(result.objects, originals, frame=frame, table_z=result.table_height)
    assert not found.missing and len(found.obstacles) == 3
    tool = station.scenario.obstacles[2]
    detected = min(found.obstacles, key=lambda o: np.linalg.norm(o.position[:2] - tool.pose.xy))
    assert _covered_by(detected, tool) < 0.001
    # Seen whole: measured as a fully seen box is.
    assert not detected.uncertain
    assert np.linalg.norm(detected.position[:2] - tool.pose.xy) < POSITION_TOLERANCE
    assert np.all(np.abs(detected.size - truth[tool.name].size) < MEASURED_SIZE_TOLERANCE)


def test_an_empty_table_and_no_table_are_refused_with_a_reason(default_scenario, default_station):
    empty = build_station(replace(default_scenario, parts={}))
    frame = capture(empty, empty.create_context())
    with pytest.raises(PerceptionError, match="the table is empty"):
        perceive(frame.depth, frame.camera, robot_mask=frame.robot_mask)
    with pytest.raises(PerceptionError, match="no table in view"):
        perceive(np.zeros_like(frame.depth), frame.camera)
    assert issubclass(PerceptionError, UserError)  # the user can change the scene


@pytest.mark.slow
def test_lfd_perceive_identifies_against_the_demos(nine_demos, tmp_path, capsys):
    status, out, err = run_lfd(["perceive", "--db", nine_demos, "--json", "--png", tmp_path / "p.png"], capsys)
    assert status == 0, err
    report = json.loads(out)
    assert set(report["identification"]["parts"]) == {
        "base_part", "top_part", "black_part", "left_side_part", "right_side_part"}
    assert report["identification"]["obstacles"] == [] and report["identification"]["missing"] == []
    ids = report["identification"]["ids"]
    assert ids["black_part"] == ["right_pick_1"] and ids["left_side_part"] == ["left_pick_2"]
    assert ids["base_part"] == ["left_place_1", "right_place_1", "left_place_2", "right_place_2"]
    assert (tmp_path / "p.png").stat().st_size > 20_000


def test_morphology_is_scipys():
    """The shifted-array morphology that perception uses gives what scipy.ndimage gives."""
    from scipy import ndimage

    from workcell.perception._morphology import dilate_cross, dilate_square3, erode_cross, open_square2

    rng = np.random.default_rng(0)
    for shape in [(1, 1), (1, 6), (2, 2), (5, 3), (40, 57)]:
        for share in (0.0, 0.02, 0.3, 0.7, 0.97, 1.0):
            mask = rng.random(shape) < share
            assert np.array_equal(dilate_square3(mask),
                                  ndimage.maximum_filter(mask, size=3, mode="constant", cval=False))
            assert np.array_equal(open_square2(mask), ndimage.binary_opening(mask, structure=np.ones((2, 2))))
            for iterations in (1, 2, 3, 7):
                assert np.array_equal(dilate_cross(mask, iterations), ndimage.binary_dilation(mask, iterations=iterations))
                assert np.array_equal(erode_cross(mask, iterations), ndimage.binary_erosion(mask, iterations=iterations))
