"""Catalogue parts given as meshes: the checks of the file, what is measured of it (with
trimesh), and the parts in the simulator (real Drake plant, suction and collision checker)."""

import math

import numpy as np
import pytest
import trimesh
import yaml
from pydrake.math import RigidTransform, RotationMatrix
from shapely.geometry import Point, Polygon

from models import MODELS_DIR
from verify.collision import OBSTACLE_PADDING, CellChecker
from workcell import ArmKinematics, Executor, PickPlace, ScenarioError, load_assembly, load_scenario, pick_and_place_plan
from workcell.arm_poses import REST
from workcell.assembly import DEFAULT_ASSEMBLY
from workcell.kinematics import cup_down
from workcell.meshes import CONTINUOUS, load_part_mesh
from workcell.objects import SceneObject, scene_objects
from workcell.station import build_station
from workcell.suction import CUP_RADIUS, HeldPart, SuctionParams, seal_grasp_face

MESHES = MODELS_DIR / "assembly" / "meshes"
MESH_SCENARIO = MODELS_DIR / "scenarios" / "mesh_parts.yaml"
# The parts as models/assembly/meshes/make_meshes.py writes them.
RADIUS, TALL = 0.035, 0.05
LENGTH, WIDTH, THICK, ARM = 0.10, 0.08, 0.03, 0.045
MASS = 0.3


def catalogue_with(tmp_path, mesh_name: str, **extra) -> str:
    """A catalogue file in ``tmp_path`` whose part ``widget`` is the mesh ``mesh_name``
    (a file beside the catalogue)."""
    data = yaml.safe_load((MODELS_DIR / "assembly" / "mesh_parts.yaml").read_text())
    for part in ("cylinder", "bracket"):
        data["parts"][part]["mesh"] = f"package://lfd_models/assembly/{data['parts'][part]['mesh']}"
    data["parts"]["widget"] = {"mesh": mesh_name, "mass": 0.2, "color": [0.5, 0.5, 0.5, 1.0], **extra}
    path = tmp_path / "catalogue.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


def _write(mesh: trimesh.Trimesh, path) -> None:
    path.write_text(trimesh.exchange.obj.export_obj(mesh, include_normals=False, include_texture=False))


def _open_box(path):
    box = trimesh.creation.box(extents=[0.05, 0.04, 0.03])
    box.update_faces(np.arange(len(box.faces)) != 0)  # one triangle of a side missing
    _write(box, path)


def _two_cubes(path):
    cube = trimesh.creation.box(extents=[0.03, 0.03, 0.03])
    _write(trimesh.util.concatenate([cube, cube.copy().apply_translation([0.1, 0, 0])]), path)


def _millimetres(path):
    _write(trimesh.creation.cylinder(radius=RADIUS, height=TALL).apply_scale(1000.0), path)


def _kilometres(path):
    _write(trimesh.creation.cylinder(radius=RADIUS, height=TALL).apply_scale(0.001), path)


def _inside_out(path):
    mesh = trimesh.creation.cylinder(radius=RADIUS, height=TALL)
    mesh.invert()
    _write(mesh, path)


def _flat(path):
    """A closed surface of four triangles that lie in one plane: no volume."""
    path.write_text("v 0 0 0\nv 0.05 0 0\nv 0 0.05 0\nv 0.015 0.015 0\n"
                    "f 1 3 2\nf 1 2 4\nf 2 3 4\nf 3 1 4\n")


def _garbage(path):
    path.write_bytes(np.random.default_rng(0).bytes(3000))


@pytest.mark.parametrize("name, write, message", [
    ("open.obj", _open_box, "not watertight"),
    ("two.obj", _two_cubes, "2 separate bodies"),
    ("mm.obj", _millimetres, "looks like millimetres: its bounding box is 70 x 70 x 50 m"),
    ("km.obj", _kilometres, "smaller than 5 mm: give it in metres"),
    ("inside_out.obj", _inside_out, "wound inside out"),
    ("flat.obj", _flat, "degenerate"),
    ("garbage.stl", _garbage, "not a readable mesh"),
    ("garbage.obj", _garbage, "not a readable mesh"),
    ("part.ply", lambda path: path.write_text("ply\n"), "an OBJ or STL file"),
])
def test_a_bad_mesh_is_refused_naming_the_file_and_the_fix(tmp_path, name, write, message):
    write(tmp_path / name)
    with pytest.raises(ScenarioError) as refused:
        load_assembly(catalogue_with(tmp_path, name))
    text = str(refused.value)
    assert message in text
    assert "catalogue.yaml: parts.widget.mesh" in text and str(tmp_path / name) in text


def test_a_part_with_both_size_and_mesh_or_a_missing_mesh_is_refused(tmp_path):
    _write(trimesh.creation.box(extents=[0.05, 0.04, 0.03]), tmp_path / "box.obj")
    with pytest.raises(ScenarioError, match="either size .* or mesh .*not both"):
        load_assembly(catalogue_with(tmp_path, "box.obj", size=[0.05, 0.04, 0.03]))
    with pytest.raises(ScenarioError, match="parts.widget.mesh: no such file"):
        load_assembly(catalogue_with(tmp_path, "nowhere.obj"))


def test_an_stl_part_beside_the_catalogue_loads_and_is_recentred(tmp_path):
    mesh = trimesh.creation.box(extents=[0.06, 0.05, 0.03]).apply_translation([1.0, 2.0, 0.5])
    mesh.export(tmp_path / "block.stl")  # STL: every triangle with its own three vertices
    part = load_assembly(catalogue_with(tmp_path, "block.stl")).parts["widget"]
    assert part.shape == "mesh" and part.mesh_file == tmp_path / "block.stl"
    np.testing.assert_allclose(part.size, [0.06, 0.05, 0.03], atol=1e-6)  # STL keeps float32
    np.testing.assert_allclose(part.center_of_mass, 0.0, atol=1e-6)
    np.testing.assert_allclose(load_part_mesh(part.mesh_file, "test").bounds, [[-0.03, -0.025, -0.015],
                                                                               [0.03, 0.025, 0.015]], atol=1e-6)
    assert part.yaw_symmetry == 2
    (centre, area), = part.grasp_faces
    np.testing.assert_allclose(centre, [0, 0, 0.015], atol=1e-6)


def test_a_part_without_a_face_the_cup_fits_on_is_refused(tmp_path):
    _write(trimesh.creation.box(extents=[0.06, 0.03, 0.03]), tmp_path / "thin.obj")  # 30 mm < the 40 mm cup
    with pytest.raises(ScenarioError, match="no flat upward face .* large enough for the 40 mm suction cup"):
        load_assembly(catalogue_with(tmp_path, "thin.obj"))


@pytest.fixture(scope="module")
def mesh_parts():
    return load_assembly("package://lfd_models/assembly/mesh_parts.yaml").parts


def _l_rectangles():
    """The L (frame at its bounding box centre) as two rectangles: (x0, x1, y0, y1)."""
    x0, y0 = -LENGTH / 2, -WIDTH / 2
    return [(x0, x0 + LENGTH, y0, y0 + ARM), (x0, x0 + ARM, y0 + ARM, y0 + WIDTH)]


def _analytic_l():
    """(volume, centre of mass, inertia about it) of the uniform L-bracket of MASS."""
    boxes = [((x1 - x0), (y1 - y0), np.array([(x0 + x1) / 2, (y0 + y1) / 2, 0.0])) for x0, x1, y0, y1 in _l_rectangles()]
    volumes = np.array([a * b * THICK for a, b, _ in boxes])
    masses = MASS * volumes / volumes.sum()
    com = sum(m * c for m, (_, _, c) in zip(masses, boxes)) / MASS
    inertia = np.zeros((3, 3))
    for m, (a, b, c) in zip(masses, boxes):
        own = m / 12 * np.diag([b**2 + THICK**2, a**2 + THICK**2, a**2 + b**2])
        r = c - com
        inertia += own + m * (r @ r * np.eye(3) - np.outer(r, r))
    return volumes.sum(), com, inertia


def test_the_mass_properties_are_the_analytic_ones(mesh_parts):
    cylinder, bracket = mesh_parts["cylinder"], mesh_parts["bracket"]
    assert load_part_mesh(cylinder.mesh_file, "test").volume == pytest.approx(math.pi * RADIUS**2 * TALL, rel=0.01)
    np.testing.assert_allclose(cylinder.center_of_mass, 0.0, atol=1e-6)
    side = MASS * (3 * RADIUS**2 + TALL**2) / 12
    np.testing.assert_allclose(cylinder.inertia, np.diag([side, side, MASS * RADIUS**2 / 2]), rtol=0.01, atol=1e-9)

    volume, com, inertia = _analytic_l()
    assert load_part_mesh(bracket.mesh_file, "test").volume == pytest.approx(volume, rel=0.01)
    np.testing.assert_allclose(bracket.center_of_mass, com, atol=0.01 * np.linalg.norm(com))
    np.testing.assert_allclose(bracket.inertia, inertia, atol=0.01 * np.abs(inertia).max())
    assert abs(bracket.inertia[0, 1]) > 1e-6  # the L's product of inertia is there


def test_the_outline_keeps_the_notch_and_the_symmetry_is_the_parts(mesh_parts):
    bracket, cylinder = mesh_parts["bracket"], mesh_parts["cylinder"]
    outline = Polygon(bracket.outline)
    assert len(bracket.outline) == 6
    assert outline.area == pytest.approx(LENGTH * WIDTH - (LENGTH - ARM) * (WIDTH - ARM), rel=1e-6)
    assert outline.exterior.is_ccw
    assert not outline.contains(Point(LENGTH / 2 - 0.01, WIDTH / 2 - 0.01))  # the notch's corner
    assert len(cylinder.outline) >= 32
    assert Polygon(cylinder.outline).area == pytest.approx(math.pi * RADIUS**2, rel=0.01)
    assert bracket.yaw_symmetry == 1
    assert cylinder.yaw_symmetry == CONTINUOUS == 0
    boxes = load_assembly(DEFAULT_ASSEMBLY).parts
    assert boxes["base_part"].yaw_symmetry == 2 and boxes["black_part"].yaw_symmetry == 4
    np.testing.assert_allclose(boxes["base_part"].outline, [[-0.1, -0.04], [0.1, -0.04], [0.1, 0.04], [-0.1, 0.04]])


def test_grasp_faces_are_the_tops_where_a_cup_fits_never_the_notch(mesh_parts):
    bracket, cylinder = mesh_parts["bracket"], mesh_parts["cylinder"]
    (centre, area), = cylinder.grasp_faces
    np.testing.assert_allclose(centre, [0, 0, TALL / 2], atol=1e-9)
    assert area == pytest.approx(math.pi * RADIUS**2, rel=0.01)
    (centre, area), = bracket.grasp_faces
    assert centre[2] == pytest.approx(THICK / 2)
    assert area == pytest.approx(LENGTH * WIDTH - (LENGTH - ARM) * (WIDTH - ARM), rel=1e-6)
    l_shape = Polygon(bracket.outline)
    assert l_shape.contains(Point(centre[:2]).buffer(CUP_RADIUS))  # the whole cup on the L, none over the notch
    # A box's grasp face is its top.
    (top, top_area), = load_assembly(DEFAULT_ASSEMBLY).parts["top_part"].grasp_faces
    np.testing.assert_allclose(top, [0, 0, 0.01])
    assert top_area == pytest.approx(0.12 * 0.06)


def test_a_cup_seals_on_the_bracket_only_with_its_whole_disc_on_the_face(mesh_parts):
    held = HeldPart.of(mesh_parts["bracket"], body_index=0)
    params = SuctionParams()
    down = RotationMatrix.MakeXRotation(math.pi)

    def seal(x, y, z=THICK / 2):
        return seal_grasp_face(RigidTransform(down, [x, y, z]), held.faces, params)

    (centre, _), = mesh_parts["bracket"].grasp_faces
    assert seal(*centre[:2]) is not None
    assert seal(0.0, -WIDTH / 2 + ARM / 2) is not None  # on the long arm
    assert seal(0.0, 0.0) is None  # the bounding box's centre: half the cup over the notch
    assert seal(0.03, 0.03) is None  # in the notch
    assert seal(*centre[:2], z=THICK / 2 + 0.01) is None  # a centimetre above


@pytest.fixture(scope="module")
def mesh_scenario():
    return load_scenario(MESH_SCENARIO)


def test_mesh_parts_dropped_on_the_table_rest_at_their_height_and_stay(tmp_path, mesh_scenario):
    from pydrake.systems.analysis import Simulator

    data = yaml.safe_load(MESH_SCENARIO.read_text())
    top = mesh_scenario.table.top_z
    heights = {name: spec.height for name, spec in mesh_scenario.assembly.parts.items()}
    for name in ("cylinder", "bracket"):
        data["parts"][name]["z"] = float(top + heights[name] / 2 + 0.005)  # let go 5 mm above the table
    data["camera"] = {"enabled": False}
    path = tmp_path / "dropped.yaml"
    path.write_text(yaml.safe_dump(data))
    station = build_station(load_scenario(path), cameras=False)
    context = station.create_context()
    start = {name: station.part_pose(context, name) for name in ("cylinder", "bracket")}
    simulator = Simulator(station.diagram, context)
    simulator.AdvanceTo(1.0)
    landed = {name: station.part_pose(context, name) for name in start}
    simulator.AdvanceTo(1.5)
    for name, X0 in start.items():
        X = station.part_pose(context, name)
        assert abs(X.translation()[2] - (top + heights[name] / 2)) < 0.001, name
        assert np.linalg.norm(X.translation()[:2] - X0.translation()[:2]) < 0.001, name
        assert np.degrees(np.arccos(min(1.0, X.rotation().matrix()[2, 2]))) < 0.5, name
        assert np.linalg.norm(X.translation() - landed[name].translation()) < 1e-4, name  # and stays


def test_the_cup_picks_the_cylinder_up_by_its_top(mesh_scenario):
    scenario = mesh_scenario
    station = build_station(scenario, cameras=False)
    X_WP = station.part_pose(station.create_context(), "cylinder")
    (centre, _), = scenario.assembly.parts["cylinder"].grasp_faces
    X_grasp = cup_down(X_WP @ centre)
    X_release = cup_down(X_WP @ centre + [0.0, -0.1, 0.0])
    plan = pick_and_place_plan(ArmKinematics(scenario.models, "left"), PickPlace("left", X_grasp, X_release),
                               speed=1.0, dwell=0.2)
    executor = Executor(scenario, plan)
    on, _ = (e.time for e in plan.suction)
    executor.advance_to(on + 0.6)  # sealed and raised
    X_lifted = executor.station.part_pose(executor.context, "cylinder")
    workcell = executor.station.diagram
    held = workcell.GetOutputPort("held").Eval(workcell.GetMyContextFromRoot(executor.context))
    assert X_lifted.translation()[2] > X_WP.translation()[2] + 0.03
    assert executor.station.part_names[int(held[0])] == "cylinder"  # the left cup holds it


def test_the_checker_sees_a_mesh_part_and_a_held_one_as_their_convex_hull(mesh_scenario):
    """A box beside the cylinder's bounding-box corner clears the round part by 14 mm
    (less the obstacles' padding); as a box the cylinder would touch it."""
    station = build_station(mesh_scenario, cameras=False)
    parts = {o.name: o for o in scene_objects(station, station.create_context())}
    cylinder = parts["cylinder"]
    corner = np.asarray(cylinder.position) + [RADIUS, RADIUS, 0.0]
    tool = SceneObject("tool", tuple(corner + [0.025, 0.025, 0.0]), 0.0, (0.05, 0.05, TALL))
    checker = CellChecker.build(mesh_scenario, parts, [tool])
    q = checker.configuration(REST)
    distance, other = checker.part_clearance("cylinder", q, ignore={"table"})
    assert other == "obstacle_0"
    # To the tool's box grown by the padding the robot keeps from obstacles: its corner,
    # grown that much each way, comes sqrt(2) times as much nearer along the diagonal.
    grown = math.sqrt(2) * OBSTACLE_PADDING
    assert distance == pytest.approx(math.hypot(RADIUS, RADIUS) - RADIUS - grown, abs=0.001)

    # Held under the left cup at rest, its hull (not its box) is what the gripper carries.
    kinematics = ArmKinematics(mesh_scenario.models, "left")
    X_WT = kinematics.tcp_pose(REST["left"])
    X_TP = RigidTransform(RotationMatrix.MakeXRotation(math.pi), [0.0, 0.0, TALL / 2])
    X_WP = X_WT @ X_TP
    beside = SceneObject("tool", tuple(X_WP.translation() + [RADIUS + 0.025, RADIUS + 0.025, 0.0]), 0.0,
                         (0.05, 0.05, TALL))
    checker = CellChecker.build(mesh_scenario, parts, [beside])
    checker.hold("left", "cylinder", X_TP, cylinder.size)
    clearance = checker.clearance(checker.configuration(REST), set(), "left")
    to_tool = [d for d, _, other in clearance.nearest() if other == "obstacle_0"]
    assert to_tool
    assert min(to_tool) == pytest.approx(math.hypot(RADIUS, RADIUS) - RADIUS - grown, abs=0.002)
