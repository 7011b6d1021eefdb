"""The placement measure in one frame convention: whatever a catalogue part's
proportions (longer along x or along y) and however far the base is turned, a part at
its demonstrated placement measures 0 mm and 0 degrees from it."""

import math
from types import SimpleNamespace

import pytest
from pydrake.math import RigidTransform, RotationMatrix

from lfd.learning import _demonstrated_placement
from workcell import build_station, load_scenario
from workcell.objects import placement_against, scene_objects
from workcell.scenario import DEFAULT_SCENARIO

CATALOGUE = DEFAULT_SCENARIO.parent.parent / "assembly" / "assembly.yaml"


def _scenario(tmp_path, base_yaw_deg: float, top_along_y: bool):
    """The default scene with its base turned; with ``top_along_y`` the catalogue gives the
    top part as the same box described turned: 60 mm along x, 120 mm along y, its goal
    yaw 90 degrees."""
    catalogue = CATALOGUE.read_text()
    if top_along_y:
        catalogue = catalogue.replace("size: [0.12, 0.06, 0.02]", "size: [0.06, 0.12, 0.02]").replace(
            "top_part: {xyz: [0.0, 0.0, 0.03], yaw_deg: 0.0}", "top_part: {xyz: [0.0, 0.0, 0.03], yaw_deg: 90.0}")
    (tmp_path / "assembly.yaml").write_text(catalogue)
    scene = DEFAULT_SCENARIO.read_text().replace("package://lfd_models/assembly/assembly.yaml",
                                                 str(tmp_path / "assembly.yaml"))
    scene = scene.replace("base_part: {xy: [0.80, 0.00], yaw_deg: 0}",
                          f"base_part: {{xy: [0.80, 0.00], yaw_deg: {base_yaw_deg}}}")
    (tmp_path / "scene.yaml").write_text(scene)
    return load_scenario(tmp_path / "scene.yaml")


@pytest.mark.parametrize("top_along_y", [False, True], ids=["longer along x", "longer along y"])
@pytest.mark.parametrize("base_yaw_deg", [12.0, 150.0, -120.0])
def test_a_part_at_its_demonstrated_placement_measures_zero(tmp_path, base_yaw_deg, top_along_y):
    scenario = _scenario(tmp_path, base_yaw_deg, top_along_y)
    station = build_station(scenario)
    context = station.create_context()
    plant = station.plant
    plant_context = plant.GetMyMutableContextFromRoot(context)
    X_base = station.part_pose(context, "base_part")
    # The demos leave the top part on the base, a little off its catalogue goal: 3 mm, 2 degrees.
    X_top = X_base @ scenario.assembly.goal["top_part"] @ RigidTransform(
        RotationMatrix.MakeZRotation(math.radians(2.0)), [0.003, 0.0, 0.0])
    plant.SetFreeBodyPose(plant_context, station.part_bodies["top_part"], X_top)
    objects = {o.name: o for o in scene_objects(station, context)}  # as a demo records them
    placement = _demonstrated_placement([SimpleNamespace(place_object=objects["base_part"],
                                                         placed=objects["top_part"])], "on")
    sizes = {name: spec.size for name, spec in scenario.assembly.parts.items()}
    X_top_now = station.part_pose(context, "top_part")
    mm, deg = placement_against(X_base, X_top_now, placement=placement, part_size=sizes["top_part"],
                                place_size=sizes["base_part"])
    assert mm < 1e-6 and deg < 1e-6, (mm, deg)
    # Turned 1.5 degrees and moved 2 mm on the base: measured as that, not 90 or 180 degrees off.
    X_moved = X_top_now @ RigidTransform(RotationMatrix.MakeZRotation(math.radians(1.5)), [0.0, 0.002, 0.0])
    mm, deg = placement_against(X_base, X_moved, placement=placement, part_size=sizes["top_part"],
                                place_size=sizes["base_part"])
    assert mm == pytest.approx(2.0, abs=1e-6) and deg == pytest.approx(1.5, abs=1e-6)


def test_a_place_object_recorded_at_either_wrap_of_its_yaw_gives_one_placement():
    # A plate longer along y lies at the wrap of the canonical yaw: the demos record it at
    # +90 or -90 degrees (the same box). A part 87 mm beside its catalogue +x side is 87 mm
    # beside it in the learned placement, not the mean of +87 and -87 mm.
    from workcell.objects import SceneObject

    plate = dict(name="plate", position=(0.8, 0.0, 0.8), size=(0.22, 0.10, 0.025))
    sensor = SceneObject("sensor", (0.887, 0.001, 0.8), 0.0, (0.07, 0.07, 0.05))
    labels = [SimpleNamespace(place_object=SceneObject(yaw=math.radians(yaw), **plate), placed=sensor)
              for yaw in (89.9, -89.9, 89.8, -90.0)]
    x, y, _, _ = _demonstrated_placement(labels, "beside")
    assert math.hypot(x, y) == pytest.approx(0.087, abs=2e-4), (x, y)
    # Measured against the plate turned either way, the part there is at its placement.
    X_plate = RigidTransform([0.8, 0.0, 0.8])  # the catalogue gives the plate 100 mm along x, 220 along y
    X_sensor = RigidTransform([0.887, 0.001, 0.8])
    for turn in (0.0, 180.0):
        X = X_plate @ RigidTransform(RotationMatrix.MakeZRotation(math.radians(turn)))
        mm, deg = placement_against(X, X_sensor, placement=(x, y, 0.0, 0.0), part_size=(0.07, 0.07, 0.05),
                                    place_size=(0.10, 0.22, 0.025))
        assert mm < 0.5 and deg < 0.5, (turn, mm, deg)
