"""Obstacle shapes: a box or a mesh, read from a scenario, refused with the fix, written
back, and a mesh obstacle in the simulated world (drawn as itself, colliding as its hull)."""

import os
import shutil

import numpy as np
import pytest
import trimesh
import yaml
from pydrake.geometry import Box, Convex, Mesh

from models import MODELS_DIR
from verify.preview import legend
from workcell import DEFAULT_SCENARIO, ScenarioError, load_scenario, parse_scenario
from workcell.obstacle_shapes import SHAPES, BoxShape, MeshShape, parse_shape
from workcell.objects import scene_objects
from workcell.station import build_station

MESH_OBSTACLE_SCENARIO = MODELS_DIR / "scenarios" / "mesh_obstacle.yaml"
DRILL = MODELS_DIR / "obstacles" / "drill.obj"
DRILL_SIZE = (0.20, 0.06, 0.16)


@pytest.fixture
def scene_folder(tmp_path):
    """A folder with the default scene's data (as scenario.yaml is written there) and
    the drill's mesh beside it."""
    shutil.copy(DRILL, tmp_path / "drill.obj")
    return tmp_path


def _scenario_with(folder, obstacle: dict):
    data = yaml.safe_load(DEFAULT_SCENARIO.read_text())
    data["obstacles"] = [{"name": "tool", "xy": [0.70, -0.19], "yaw_deg": -30, **obstacle}]
    return parse_scenario(data, source=str(folder / "scenario.yaml"))


def _refused(folder, obstacle: dict, *fragments) -> str:
    with pytest.raises(ScenarioError) as err:
        _scenario_with(folder, obstacle)
    message = str(err.value)
    for fragment in fragments:
        assert fragment in message, message
    return message


def test_the_shipped_scene_has_a_mesh_obstacle_of_the_drills_bounding_box():
    scenario = load_scenario(MESH_OBSTACLE_SCENARIO)
    (drill,) = scenario.obstacles
    assert isinstance(drill.shape, MeshShape) and drill.shape.path == DRILL
    assert drill.size == pytest.approx(DRILL_SIZE, abs=1e-12)
    assert set(SHAPES) == {"size", "mesh"}


@pytest.mark.parametrize("name", ["drill.obj", "drill.stl"])
def test_a_mesh_named_beside_the_scenario_is_read(scene_folder, name):
    trimesh.load(DRILL).export(scene_folder / "drill.stl")
    scenario = _scenario_with(scene_folder, {"mesh": name})
    assert scenario.obstacles[0].shape.path == scene_folder / name
    assert scenario.obstacles[0].size == pytest.approx(DRILL_SIZE, abs=1e-6)  # an STL's floats are 32-bit


@pytest.mark.parametrize("obstacle", [{"size": [0.16, 0.06, 0.05]}, {"mesh": "drill.obj"}])
def test_a_shape_written_back_reads_as_the_same_shape(scene_folder, obstacle):
    shape = _scenario_with(scene_folder, obstacle).obstacles[0].shape
    assert shape.entry() == obstacle
    assert parse_shape("again", shape.entry(), scene_folder) == shape


def test_a_box_obstacle_is_a_box_shape(scene_folder):
    obstacle = _scenario_with(scene_folder, {"size": [0.16, 0.06, 0.05]}).obstacles[0]
    assert obstacle.shape == BoxShape((0.16, 0.06, 0.05)) and obstacle.size == (0.16, 0.06, 0.05)


def test_both_keys_or_neither_are_refused(scene_folder):
    _refused(scene_folder, {"size": [0.1, 0.1, 0.1], "mesh": "drill.obj"},
             "obstacles[0]: give either size", "or mesh (an OBJ or STL file), not both")
    _refused(scene_folder, {}, "obstacles[0]: give either size", "one of them")


def test_a_missing_mesh_file_is_refused(scene_folder):
    _refused(scene_folder, {"mesh": "hammer.obj"}, "obstacles[0].mesh", "no such file", "hammer.obj",
             "name an OBJ or STL file inside the scenario's folder")


def test_a_named_pipe_as_the_mesh_is_refused_unopened(scene_folder):
    os.mkfifo(scene_folder / "pipe.obj")
    _refused(scene_folder, {"mesh": "pipe.obj"}, "obstacles[0].mesh", "is a named pipe")


def test_a_mesh_outside_the_scenarios_folder_is_refused(scene_folder):
    _refused(scene_folder, {"mesh": "../drill.obj"}, "obstacles[0].mesh", "outside the folder",
             "name a mesh relative to the scenario's folder")


def test_an_open_mesh_is_refused(scene_folder):
    mesh = trimesh.creation.box(extents=[0.1, 0.05, 0.08])
    mesh.update_faces(np.arange(len(mesh.faces)) != 0)  # one triangle off: a hole
    (scene_folder / "open.obj").write_text(trimesh.exchange.obj.export_obj(mesh, include_normals=False))
    _refused(scene_folder, {"mesh": "open.obj"}, "obstacles[0].mesh", "not watertight", "close it")
    two = trimesh.util.concatenate([trimesh.creation.box(extents=[0.03] * 3),
                                    trimesh.creation.box(extents=[0.03] * 3).apply_translation([0.1, 0, 0])])
    (scene_folder / "two.obj").write_text(trimesh.exchange.obj.export_obj(two, include_normals=False))
    _refused(scene_folder, {"mesh": "two.obj"}, "2 separate bodies; an obstacle is one piece")


def test_a_mesh_too_big_is_refused(scene_folder):
    mesh = trimesh.creation.box(extents=[1.2, 0.3, 0.2])
    (scene_folder / "bench.obj").write_text(trimesh.exchange.obj.export_obj(mesh, include_normals=False))
    _refused(scene_folder, {"mesh": "bench.obj"}, "obstacles[0].mesh", "larger than 1 m on a side",
             "no obstacle of this cell; give it in metres")
    in_millimetres = trimesh.creation.box(extents=[200.0, 60.0, 160.0])
    (scene_folder / "mm.obj").write_text(trimesh.exchange.obj.export_obj(in_millimetres, include_normals=False))
    _refused(scene_folder, {"mesh": "mm.obj"}, "looks like millimetres", "scale it by 0.001")


def test_a_mesh_obstacle_on_a_part_is_refused_by_its_bounding_box(scene_folder):
    _refused(scene_folder, {"mesh": "drill.obj", "xy": [0.62, -0.30]}, "obstacles[0] (tool): intersects parts.black_part")


def test_the_station_draws_the_mesh_and_collides_with_its_hull():
    station = build_station(load_scenario(MESH_OBSTACLE_SCENARIO), cameras=False)
    plant, inspector = station.plant, station.scene_graph.model_inspector()
    body = station.obstacle_bodies["drill"]
    (visual,) = plant.GetVisualGeometriesForBody(body)
    (collision,) = plant.GetCollisionGeometriesForBody(body)
    assert isinstance(inspector.GetShape(visual), Mesh) and isinstance(inspector.GetShape(collision), Convex)
    assert "drill (obstacle)" in [name for name, _ in legend(station)]  # the preview draws what the station holds
    context = station.create_context()
    query = station.diagram.GetOutputPort("query_object").Eval(context)
    X_WB = plant.EvalBodyPoseInWorld(plant.GetMyContextFromRoot(context), body)

    def distance(p_B):
        found = [d for d in query.ComputeSignedDistanceToPoint(X_WB @ np.asarray(p_B, float), threshold=1.0)
                 if d.id_G == collision]
        return found[0].distance

    assert distance([0.0, 0.0, 0.0]) < -0.02  # inside the housing
    assert distance([0.0, 0.0, 0.09]) == pytest.approx(0.01, abs=1e-6)  # 1 cm over its top
    # Under the housing's front end: inside the bounding box, outside the hull.
    assert distance([0.095, 0.0, -0.075]) > 0.02
    # Known from the plant (no camera), the drill is its bounding box standing on the table.
    (drill,) = [o for o in scene_objects(station, context) if o.name == "drill"]
    assert drill.size == pytest.approx(DRILL_SIZE, abs=1e-9)
    assert drill.position[2] == pytest.approx(station.table_top_z + DRILL_SIZE[2] / 2, abs=1e-9)


def test_a_box_obstacle_is_a_box_in_the_station():
    scenario = load_scenario(MODELS_DIR / "scenarios" / "changed.yaml")
    station = build_station(scenario, cameras=False)
    inspector = station.scene_graph.model_inspector()
    body = station.obstacle_bodies["tool_case"]
    shapes = [inspector.GetShape(g) for g in station.plant.GetCollisionGeometriesForBody(body)]
    assert isinstance(shapes[0], Box) and len(shapes) == 9  # the box and its eight corner spheres
