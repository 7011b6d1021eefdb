"""The cell's and the product's files as hostile input: a scenario, its catalogue, the
cell's model directives and every file they name (model files, included directives,
meshes, an OBJ's material library), each made from valid files in the test and then
broken one way.

Every case runs ``lfd scene show`` in this process and must end with exit status 2, the
message's words, no traceback, nothing written, and the folder of the files exactly as
it was. A named pipe (which blocks whoever opens it) or a device (which reads without
end) anywhere must be refused at once, by name.
"""

from __future__ import annotations

import contextlib
import gzip
import io
import os
import re
import time
import zipfile
from pathlib import Path

import pytest
import trimesh

from models import MODELS_DIR
from tests.bad_inputs import assert_clean_refusal, run_lfd, tree_state

CELL = MODELS_DIR / "cell" / "dual_ur10.dmd.yaml"
CATALOGUE = MODELS_DIR / "assembly" / "mesh_parts.yaml"
MESHES = MODELS_DIR / "assembly" / "meshes"

SCENARIO = """\
models:
  directives: {folder}/cell.dmd.yaml
  assembly: {folder}/catalogue.yaml
parts:
  base_part: {xy: [0.80, 0.00], yaw_deg: 0}
  cylinder: {xy: [0.62, 0.38], yaw_deg: 0}
  bracket: {xy: [0.62, -0.38], yaw_deg: 30}
obstacles:
  - {name: tool_case, xy: [0.95, 0.35], yaw_deg: 0, size: [0.16, 0.06, 0.05]}
camera: {width: 512, height: 424, focal_px: 365, near_m: 0.5, far_m: 4.5}
seed: 1
"""


def _base_files() -> dict:
    """Relative path -> content of a valid cell: scenario, catalogue, directives, meshes."""
    return {
        "scenario.yaml": SCENARIO,
        "catalogue.yaml": CATALOGUE.read_text(),
        "cell.dmd.yaml": CELL.read_text(),
        "meshes/cylinder.obj": (MESHES / "cylinder.obj").read_text(),
        "meshes/l_bracket.obj": (MESHES / "l_bracket.obj").read_text(),
    }


def _write(folder: Path, files: dict) -> None:
    for relative, content in files.items():
        path = folder / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content.replace("{folder}", str(folder)))


def _replace(relative: str, old: str, new: str):
    """A change of one file: ``old`` (which must be there) replaced by ``new``."""
    def change(files):
        assert old in files[relative], (relative, old)
        files[relative] = files[relative].replace(old, new)
    return change


def _sub(relative: str, pattern: str, new: str):
    def change(files):
        files[relative] = re.sub(pattern, new, files[relative])
    return change


def _both(*changes):
    def change(files):
        for one in changes:
            one(files)
    return change


def _put(relative: str, content):
    def change(files):
        files[relative] = content
    return change


def _special(kind: str, path: Path) -> None:
    """Make ``path`` a named pipe, a device (a link to /dev/zero, which never ends) or a folder."""
    if path.exists() or path.is_symlink():
        path.unlink()
    path.parent.mkdir(parents=True, exist_ok=True)
    if kind == "pipe":
        os.mkfifo(path)
    elif kind == "device":
        path.symlink_to("/dev/zero")
    else:
        path.mkdir()


@pytest.fixture(scope="module")
def valid(tmp_path_factory):
    """The valid cell the cases break: it loads (which also imports what lfd needs)."""
    from workcell import load_scenario

    from lfd.cli import main

    folder = tmp_path_factory.mktemp("valid") / "cell"
    _write(folder, _base_files())
    scenario = load_scenario(folder / "scenario.yaml")
    assert set(scenario.parts) == {"base_part", "cylinder", "bracket"} and len(scenario.obstacles) == 1
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        # the command's first run imports what it needs: not part of any case's time
        assert main(["scene", "show", "--scenario", str(folder / "absent.yaml"), "--html",
                     str(folder.parent / "absent.html")]) == 2
    return folder


def refused(tmp_path, capsys, change, *words, special=None, argv_scenario=None, within: float | None = None):
    """Write the valid cell with ``change`` applied into a fresh folder, make the special
    files, run ``lfd scene show`` on it, and check a clean refusal that left the folder
    as it was."""
    folder = tmp_path / "cell"
    files = _base_files()
    if change is not None:
        change(files)
    _write(folder, files)
    for kind, relative in special or ():
        _special(kind, folder / relative)
    out = tmp_path / "out"
    out.mkdir()
    before = tree_state(folder)
    scenario = argv_scenario(folder) if argv_scenario else folder / "scenario.yaml"
    start = time.monotonic()
    status, _, err = run_lfd(["scene", "show", "--scenario", scenario, "--html", out / "scene.html"], capsys)
    elapsed = time.monotonic() - start
    assert_clean_refusal(status, err, *words)
    assert tree_state(folder) == before
    assert list(out.iterdir()) == []
    if within is not None:
        assert elapsed < within, f"took {elapsed:.2f} s"
    return err


# -- named pipes, devices and folders wherever a file is read ---------------------------------

_INCLUDE = "\n- add_directives:\n    file: file://{folder}/included.dmd.yaml\n"
_INCLUDED = "directives:\n- add_model:\n    name: lamp\n    file: package://lfd_models/workcell/table.urdf\n"
_WITH_MTLLIB = "mtllib bracket.mtl\n" + (MESHES / "l_bracket.obj").read_text()

NESTED = {  # where a file is read -> (the change that names it, the path made special, words)
    "the scenario": (None, "scenario.yaml", "scenario"),
    "the catalogue": (None, "catalogue.yaml", "models.assembly"),
    "the cell's directives": (None, "cell.dmd.yaml", "models.directives"),
    "a model file of the directives": (
        _replace("cell.dmd.yaml", "package://lfd_models/workcell/torso.urdf", "file://{folder}/torso.urdf"),
        "torso.urdf", "add_model.file"),
    "an included directives file": (lambda files: files.__setitem__("cell.dmd.yaml", files["cell.dmd.yaml"] + _INCLUDE),
                                    "included.dmd.yaml", "add_directives.file"),
    "a mesh": (None, "meshes/l_bracket.obj", "parts.bracket.mesh"),
    "an OBJ's material library": (_put("meshes/l_bracket.obj", _WITH_MTLLIB), "meshes/bracket.mtl",
                                  "mtllib 'bracket.mtl'"),
}
KIND_WORDS = {"pipe": "is a named pipe", "device": "is a device", "folder": "is a folder"}


@pytest.mark.timeout(20)
@pytest.mark.parametrize("kind", list(KIND_WORDS))
@pytest.mark.parametrize("where", list(NESTED))
def test_a_pipe_a_device_or_a_folder_is_named_at_once_wherever_a_file_is_read(
        valid, tmp_path, capsys, where, kind):
    change, special, words = NESTED[where]
    refused(tmp_path, capsys, change, KIND_WORDS[kind], words, special=[(kind, special)], within=1.0)


@pytest.mark.timeout(20)
def test_a_device_given_as_the_scenario_is_named(valid, tmp_path, capsys):
    refused(tmp_path, capsys, None, "/dev/zero", "is a device", argv_scenario=lambda folder: "/dev/zero")


# -- names that lead out of the catalogue's folder --------------------------------------------

def _outside(tmp_path):
    (tmp_path / "outside.obj").write_text((MESHES / "l_bracket.obj").read_text())
    (tmp_path / "outside.mtl").write_text("newmtl a\nKd 1 0 0\n")


TRAVERSAL = {
    "a mesh up out of the folder": (_replace("catalogue.yaml", "meshes/l_bracket.obj", "../outside.obj"),
                                    "lies outside the folder"),
    "a mesh by an absolute path": (_replace("catalogue.yaml", "meshes/l_bracket.obj", "{folder}/../outside.obj"),
                                   "not a relative name inside the folder"),
    "a mesh in the home folder": (_replace("catalogue.yaml", "meshes/l_bracket.obj", "~/outside.obj"),
                                  "not a relative name inside the folder"),
    "a material library up out of the folder": (_put("meshes/l_bracket.obj", "mtllib ../../outside.mtl\n"
                                                     + (MESHES / "l_bracket.obj").read_text()),
                                                "lies outside the folder"),
    "a material library by an absolute path": (_put("meshes/l_bracket.obj", "mtllib /etc/passwd\n"
                                                    + (MESHES / "l_bracket.obj").read_text()),
                                               "not a relative name inside the folder"),
}


@pytest.mark.parametrize("case", list(TRAVERSAL))
def test_a_name_in_the_catalogue_or_a_mesh_stays_inside_its_folder(valid, tmp_path, capsys, case):
    _outside(tmp_path)
    change, words = TRAVERSAL[case]
    refused(tmp_path, capsys, change, words, "parts.bracket.mesh")


def test_a_mesh_linked_from_outside_the_folder_is_refused(valid, tmp_path, capsys):
    _outside(tmp_path)

    def link(files):
        files["catalogue.yaml"] = files["catalogue.yaml"].replace("meshes/l_bracket.obj", "meshes/linked.obj")
    folder = tmp_path / "cell"
    (folder / "meshes").mkdir(parents=True)
    (folder / "meshes" / "linked.obj").symlink_to(tmp_path / "outside.obj")
    refused(tmp_path, capsys, link, "lies outside the folder")


def test_a_missing_material_library_and_a_real_one_are_fine(valid, tmp_path):
    """Colours are the catalogue's: a material library is read if it is there, a plain file."""
    from workcell import load_scenario

    for name, library in (("missing", None), ("present", "newmtl a\nKd 1 0 0\n")):
        folder = tmp_path / name
        files = _base_files()
        files["meshes/l_bracket.obj"] = _WITH_MTLLIB
        if library:
            files["meshes/bracket.mtl"] = library
        _write(folder, files)
        assert load_scenario(folder / "scenario.yaml").assembly.parts["bracket"].shape == "mesh"


# -- bytes that are not the format the suffix says --------------------------------------------

def _zip_bytes() -> bytes:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        archive.writestr("l_bracket.obj", (MESHES / "l_bracket.obj").read_text())
    return buffer.getvalue()


def _binary_stl() -> bytes:
    return trimesh.creation.box(extents=[0.06, 0.05, 0.03]).export(file_type="stl")


FORMATS = {
    "a zip archive named .obj": ("bad.obj", _zip_bytes(), "the file is a zip archive, not an OBJ mesh (text)"),
    "a gzip archive named .obj": ("bad.obj", gzip.compress((MESHES / "l_bracket.obj").read_bytes()),
                                  "the file is a gzip archive"),
    "a PNG named .stl": ("bad.stl", b"\x89PNG\r\n\x1a\n" + bytes(200), "the file is a PNG image, not an STL mesh"),
    "a zip archive named .stl": ("bad.stl", _zip_bytes(), "the file is a zip archive, not an STL mesh"),
    "an OBJ with NUL bytes": ("bad.obj", b"v 0 0 0\n\0\0\0\n", "a binary file (it holds NUL bytes), but an OBJ "
                                                                 "file is text"),
    "a truncated binary STL": ("bad.stl", _binary_stl()[:-10], "neither a binary STL (its header counts 12 "
                                                               "triangles (684 bytes), the file has 674)"),
    "a text STL that is no STL": ("bad.stl", b"hello, this is not a mesh\n" * 10, "nor an ASCII STL"),
    "a tiny STL": ("bad.stl", b"\x01\x02", "shorter than an STL header"),
}


@pytest.mark.parametrize("case", list(FORMATS))
def test_a_mesh_whose_bytes_are_not_its_format_is_refused_with_the_reason(valid, tmp_path, capsys, case):
    name, content, words = FORMATS[case]
    change = _both(_replace("catalogue.yaml", "meshes/l_bracket.obj", f"meshes/{name}"),
                   _put(f"meshes/{name}", content))
    refused(tmp_path, capsys, change, "not a readable mesh", words, f"meshes/{name}")


# -- include cycles ---------------------------------------------------------------------------

def _append(relative: str, text: str):
    def change(files):
        files[relative] = files[relative] + text
    return change


CYCLES = {
    "includes itself": (_append("cell.dmd.yaml", "\n- add_directives:\n    file: file://{folder}/cell.dmd.yaml\n"),
                        "cell.dmd.yaml includes itself (via"),
    "through another file": (_both(_append("cell.dmd.yaml", _INCLUDE),
                                   _put("included.dmd.yaml", "directives:\n- add_directives:\n"
                                                             "    file: file://{folder}/cell.dmd.yaml\n")),
                             "includes itself (via"),
    "in a namespace": (_both(_append("cell.dmd.yaml", _INCLUDE),
                             _put("included.dmd.yaml", "directives:\n- add_directives:\n"
                                                       "    file: file://{folder}/included.dmd.yaml\n"
                                                       "    model_namespace: again\n")),
                       "included.dmd.yaml includes itself (via"),
}


@pytest.mark.parametrize("case", list(CYCLES))
def test_directives_that_include_themselves_are_named_as_such(valid, tmp_path, capsys, case):
    change, words = CYCLES[case]
    err = refused(tmp_path, capsys, change, words, "remove the add_directives")
    assert "table" not in err.split("includes itself")[0].rsplit("/", 1)[-1]


# -- names the cell takes ---------------------------------------------------------------------

_OBSTACLE = "name: tool_case"
RESERVED = {
    "an obstacle named table": (_replace("scenario.yaml", _OBSTACLE, "name: table"), "obstacles[0].name: 'table'"),
    "an obstacle named torso": (_replace("scenario.yaml", _OBSTACLE, "name: torso"), "'torso' is a name the cell"),
    "an obstacle named left_arm": (_replace("scenario.yaml", _OBSTACLE, "name: left_arm"), "'left_arm'"),
    "an obstacle named right_gripper": (_replace("scenario.yaml", _OBSTACLE, "name: right_gripper"),
                                        "'right_gripper'"),
    "an obstacle named as the head camera's frame": (_replace("scenario.yaml", _OBSTACLE, "name: camera_optical"),
                                                     "'camera_optical' is a name the cell takes"),
    "an obstacle named as an arm's mount": (_replace("scenario.yaml", _OBSTACLE, "name: left_arm_mount"),
                                            "'left_arm_mount'"),
    "an obstacle named as Drake's world": (_replace("scenario.yaml", _OBSTACLE, "name: WorldModelInstance"),
                                           "'WorldModelInstance'"),
    "a part named torso": (_both(_sub("catalogue.yaml", r"(?<![/_])bracket", "torso"),
                                 _sub("scenario.yaml", r"(?<![/_])bracket", "torso")),
                           "catalogue.yaml: parts.torso: 'torso' is a name the cell takes", "rename the part"),
    "a part named table": (_both(_sub("catalogue.yaml", r"(?<![/_])cylinder", "table"),
                                 _sub("scenario.yaml", r"(?<![/_])cylinder", "table")),
                           "parts.table: 'table' is a name the cell takes"),
    "an obstacle named as an extra model of the directives": (
        _both(_append("cell.dmd.yaml", "\n- add_model:\n    name: lamp\n"
                                       "    file: package://lfd_models/workcell/table.urdf\n"),
              _replace("scenario.yaml", _OBSTACLE, "name: lamp")), "'lamp' is a name the cell takes"),
    "an obstacle named as a model of an included file": (
        _both(_append("cell.dmd.yaml", _INCLUDE), _put("included.dmd.yaml", _INCLUDED),
              _replace("scenario.yaml", _OBSTACLE, "name: lamp")), "'lamp' is a name the cell takes"),
}


@pytest.mark.parametrize("case", list(RESERVED))
def test_a_name_the_cell_takes_is_refused_by_name_before_drake(valid, tmp_path, capsys, case):
    change, *words = RESERVED[case]
    err = refused(tmp_path, capsys, change, *words, "model instances and frames")
    assert "RuntimeError" not in err and "duplicate" not in err.lower()


# -- bounds: what this cell can hold ----------------------------------------------------------

_BASE_SIZE = "size: [0.20, 0.08, 0.04]"
_BASE_MASS = "mass: 1.5"
_CYLINDER_GOAL = "cylinder: {xyz: [-0.05, 0.0, 0.045], yaw_deg: 0.0}"
_BRACKET_GOAL = "bracket: {xyz: [0.152, 0.0, -0.005], yaw_deg: 0.0}"
_TOOL_SIZE = "size: [0.16, 0.06, 0.05]"
_CYLINDER_POSE = "cylinder: {xy: [0.62, 0.38], yaw_deg: 0}"


def _catalogue(old, new):
    return _replace("catalogue.yaml", old, new)


def _scenario(old, new):
    return _replace("scenario.yaml", old, new)


BOUNDS = {
    "a part 2 m long": (_catalogue(_BASE_SIZE, "size: [2.0, 0.08, 0.04]"), "parts.base_part.size[0]: 2 m",
                        "above the most, 1 m"),
    "a part 1e-300 m thin": (_catalogue(_BASE_SIZE, "size: [0.20, 0.08, 1.0e-300]"), "size[2]: 1e-300 m",
                             "below the least, 0.005 m"),
    "a part of negative size": (_catalogue(_BASE_SIZE, "size: [0.20, -0.08, 0.04]"), "size[1]: -0.08 m",
                                "must be positive"),
    "a part of NaN size": (_catalogue(_BASE_SIZE, "size: [.nan, 0.08, 0.04]"), "size[0]", "finite"),
    "a part of infinite size": (_catalogue(_BASE_SIZE, "size: [0.20, .inf, 0.04]"), "size[1]", "finite"),
    "a part of 1e30 kg": (_catalogue(_BASE_MASS, "mass: 1.0e+30"), "parts.base_part.mass: 1e+30 kg",
                          "above the most, 9 kg"),
    "a part of 1e-300 kg": (_catalogue(_BASE_MASS, "mass: 1.0e-300"), "mass: 1e-300 kg", "below the least, 0.001 kg"),
    "a part of 10 kg": (_catalogue(_BASE_MASS, "mass: 10.0"), "mass: 10 kg", "the suction cup holds 88 N"),
    "a part of NaN kg": (_catalogue(_BASE_MASS, "mass: .nan"), "parts.base_part.mass", "finite"),
    "a part of infinite mass": (_catalogue(_BASE_MASS, "mass: .inf"), "parts.base_part.mass", "finite"),
    "a mesh part of 1e-300 kg": (_catalogue("mass: 0.3\n    color: [0.15", "mass: 1.0e-300\n    color: [0.15"),
                                 "parts.cylinder.mass: 1e-300 kg", "below the least"),
    "a goal 1000 m from the base": (_catalogue(_CYLINDER_GOAL, "cylinder: {xyz: [1000.0, 0.0, 0.045], yaw_deg: 0.0}"),
                                    "goal.cylinder.xyz: 1000 m from the base part", "above the most, 1 m"),
    "a goal 1e300 m from the base": (_catalogue(_CYLINDER_GOAL, "cylinder: {xyz: [0.0, 1.0e+300, 0.0], yaw_deg: 0.0}"),
                                     "goal.cylinder.xyz: 1e+300 m", "above the most, 1 m"),
    "a goal 2 m under the base": (_catalogue(_CYLINDER_GOAL, "cylinder: {xyz: [0.0, 0.0, -2.0], yaw_deg: 0.0}"),
                                  "goal.cylinder.xyz: 2 m", "in metres"),
    "a goal of NaN": (_catalogue(_CYLINDER_GOAL, "cylinder: {xyz: [.nan, 0.0, 0.045], yaw_deg: 0.0}"),
                      "goal.cylinder.xyz[0]", "finite"),
    "a goal at infinity": (_catalogue(_CYLINDER_GOAL, "cylinder: {xyz: [-.inf, 0.0, 0.045], yaw_deg: 0.0}"),
                           "goal.cylinder.xyz[0]", "finite"),
    "a goal turned 1e300 degrees": (_catalogue(_BRACKET_GOAL,
                                               "bracket: {xyz: [0.152, 0.0, -0.005], yaw_deg: 1.0e+300}"),
                                    "goal.bracket.yaw_deg: 1e+300 degrees", "above the most, 360 degrees"),
    "a goal turned NaN degrees": (_catalogue(_BRACKET_GOAL, "bracket: {xyz: [0.152, 0.0, -0.005], yaw_deg: .nan}"),
                                  "goal.bracket.yaw_deg", "finite"),
    "a colour of NaN": (_catalogue("color: [0.62, 0.64, 0.68, 1.0]", "color: [.nan, 0.64, 0.68, 1.0]"),
                        "parts.base_part.color[0]", "finite"),
    "an obstacle 2 m long": (_scenario(_TOOL_SIZE, "size: [2.0, 0.06, 0.05]"), "obstacles[0].size[0]: 2 m",
                             "above the most, 1.5 m"),
    "an obstacle 1e-300 m thin": (_scenario(_TOOL_SIZE, "size: [0.16, 1.0e-300, 0.05]"),
                                  "obstacles[0].size[1]: 1e-300 m",
                                  "below the least, 0.005 m"),
    "an obstacle of NaN size": (_scenario(_TOOL_SIZE, "size: [0.16, 0.06, .nan]"), "obstacles[0].size[2]", "finite"),
    "an obstacle of infinite size": (_scenario(_TOOL_SIZE, "size: [.inf, 0.06, 0.05]"), "obstacles[0].size[0]",
                                     "finite"),
    "an obstacle at NaN": (_scenario("xy: [0.95, 0.35]", "xy: [0.95, .nan]"), "obstacles[0].xy[1]", "finite"),
    "a part at NaN": (_scenario(_CYLINDER_POSE, "cylinder: {xy: [.nan, 0.38], yaw_deg: 0}"), "parts.cylinder.xy[0]",
                      "finite"),
    "a part at infinity": (_scenario(_CYLINDER_POSE, "cylinder: {xy: [0.62, -.inf], yaw_deg: 0}"),
                           "parts.cylinder.xy[1]", "finite"),
    "a part turned infinitely": (_scenario(_CYLINDER_POSE, "cylinder: {xy: [0.62, 0.38], yaw_deg: .inf}"),
                                 "parts.cylinder.yaw_deg", "finite"),
    "a part at height NaN": (_scenario(_CYLINDER_POSE, "cylinder: {xy: [0.62, 0.38], yaw_deg: 0, z: .nan}"),
                             "parts.cylinder.z", "finite"),
    "a part at height 1e300": (_scenario(_CYLINDER_POSE, "cylinder: {xy: [0.62, 0.38], yaw_deg: 0, z: 1.0e+300}"),
                               "parts.cylinder.z", "floats"),
    "a time step of NaN": (_scenario("seed: 1", "seed: 1\ntime_step: .nan"), "time_step", "finite"),
    "a focal length of 1e300 px": (_scenario("focal_px: 365", "focal_px: 1.0e+300"), "camera.focal_px: 1e+300 px",
                                   "above the most, 100000 px"),
    "a focal length of 1e-300 px": (_scenario("focal_px: 365", "focal_px: 1.0e-300"), "camera.focal_px: 1e-300 px",
                                    "below the least, 10 px"),
    "a focal length of NaN": (_scenario("focal_px: 365", "focal_px: .nan"), "camera.focal_px", "finite"),
    "a focal length of infinity": (_scenario("focal_px: 365", "focal_px: .inf"), "camera.focal_px", "finite"),
    "a colour focal length of 0": (_scenario("focal_px: 365", "focal_px: 365, color_focal_px: 0"),
                                   "camera.color_focal_px: 0 px", "must be positive"),
    "a depth range to 1e300 m": (_scenario("far_m: 4.5", "far_m: 1.0e+300"), "camera.far_m: 1e+300 m",
                                 "above the most, 20 m"),
    "a depth range to infinity": (_scenario("far_m: 4.5", "far_m: .inf"), "camera.far_m", "finite"),
    "a depth range from NaN": (_scenario("near_m: 0.5", "near_m: .nan"), "camera.near_m", "finite"),
    "a depth range from 1e-300 m": (_scenario("near_m: 0.5", "near_m: 1.0e-300"), "camera.near_m: 1e-300 m",
                                    "below the least, 0.01 m"),
}


@pytest.mark.parametrize("case", list(BOUNDS))
def test_a_value_beyond_what_the_cell_holds_is_refused_naming_field_value_and_bound(valid, tmp_path, capsys, case):
    change, *words = BOUNDS[case]
    refused(tmp_path, capsys, change, *words)


# -- names: printable ASCII only --------------------------------------------------------------

NAMES = {
    "an obstacle with a Greek omicron": (_scenario(_OBSTACLE, "name: t\u03bfol_case"), "obstacles[0].name",
                                          "character 2 '\u03bf' (U+03BF) is not allowed"),
    "an obstacle with a Cyrillic a": (_scenario(_OBSTACLE, "name: tool_c\u0430se"), "(U+0430)"),
    "an obstacle with a space": (_scenario(_OBSTACLE, "name: tool case"), "character 5 ' ' (U+0020)"),
    "an obstacle with an emoji": (_scenario(_OBSTACLE, "name: tool_\U0001f527"), "(U+1F527)"),
    "an obstacle with an escape sequence": (_scenario(_OBSTACLE, 'name: "tool\\e[2J"'), "character 5 (U+001B)"),
    "an obstacle with a zero-width space": (_scenario(_OBSTACLE, "name: tool\u200bcase"), "(U+200B)"),
    "an obstacle starting with a digit": (_scenario(_OBSTACLE, "name: 1tool"), "character 1 '1' (U+0031)"),
    "an obstacle with a dot": (_scenario(_OBSTACLE, "name: tool.case"), "character 5 '.' (U+002E)"),
    "an obstacle of 65 characters": (_scenario(_OBSTACLE, "name: " + "t" * 65), "65 characters long"),
    "an obstacle named by a number": (_scenario(_OBSTACLE, "name: 42"), "expected a name"),
    "a part with a Greek omicron": (_both(_sub("catalogue.yaml", r"(?<![/_])bracket", "br\u03bfcket"),
                                          _sub("scenario.yaml", r"(?<![/_])bracket", "br\u03bfcket")),
                                    "catalogue.yaml: parts.br\u03bfcket", "(U+03BF)"),
    "a part with a Cyrillic i": (_both(_sub("catalogue.yaml", r"(?<![/_])cylinder", "cyl\u0456nder"),
                                       _sub("scenario.yaml", r"(?<![/_])cylinder", "cyl\u0456nder")),
                                 "character 4 '\u0456' (U+0456)"),
    "a scenario part that looks like the catalogue's": (_sub("scenario.yaml", r"(?<![/_])cylinder", "cyl\u0456nder"),
                                                        "scenario.yaml: parts.cyl\u0456nder", "(U+0456)"),
}


@pytest.mark.parametrize("case", list(NAMES))
def test_a_name_that_is_not_printable_ascii_is_refused_naming_the_code_point(valid, tmp_path, capsys, case):
    change, *words = NAMES[case]
    refused(tmp_path, capsys, change, *words)


def test_every_shipped_name_is_printable_ascii():
    from workcell import load_scenario

    pattern = re.compile(r"[A-Za-z][A-Za-z0-9_-]{0,63}")
    for path in sorted((MODELS_DIR / "scenarios").rglob("*.yaml")):
        scenario = load_scenario(path)
        names = [*scenario.assembly.parts, *(o.name for o in scenario.obstacles)]
        assert all(pattern.fullmatch(n) for n in names), (path, names)


# -- limits the machine can hold --------------------------------------------------------------

def _obstacles(count: int) -> str:
    grid = [(0.43 + 0.075 * (i % 10), 0.46 + 0.05 * (i // 10)) for i in range(count)]
    return "obstacles:\n" + "".join(f"  - {{name: box{i}, xy: [{x:.3f}, {y:.3f}], size: [0.03, 0.03, 0.03]}}\n"
                                    for i, (x, y) in enumerate(grid))


def _with_obstacles(count: int):
    return _sub("scenario.yaml", r"obstacles:\n  - .*\n", _obstacles(count))


LIMITS = {
    "51 obstacles": (_with_obstacles(51), "obstacles: 51 obstacles, above the most, 50"),
    "400 obstacles": (_with_obstacles(400), "400 obstacles, above the most, 50"),
    "a depth camera 8192 px wide": (_scenario("width: 512", "width: 8192"), "camera.width: 8192 px",
                                    "above the most, 4096 px a side", "memory"),
    "a colour camera of 8192 x 8192": (_scenario("width: 512", "width: 512, color_width: 8192, color_height: 8192"),
                                       "camera.color_width: 8192 px", "above the most, 4096 px"),
    "a depth camera of 4096 x 4096": (_scenario("width: 512, height: 424", "width: 4096, height: 4096"),
                                      "width x height: 4096 x 4096 px (16.8 Mpx)", "above the most, 9.4 Mpx"),
    "a colour camera of 4096 x 4096": (_scenario("width: 512", "width: 512, color_width: 4096, color_height: 4096"),
                                       "color_width x color_height: 4096 x 4096 px", "memory"),
}


@pytest.mark.parametrize("case", list(LIMITS))
def test_more_than_the_machine_holds_is_refused_with_the_documented_maximum(valid, tmp_path, capsys, case):
    change, *words = LIMITS[case]
    refused(tmp_path, capsys, change, *words)


def test_fifty_obstacles_and_a_4k_camera_are_fine(valid, tmp_path):
    from workcell import load_scenario

    files = _base_files()
    _with_obstacles(50)(files)
    _scenario("width: 512", "width: 512, color_width: 4096, color_height: 2304")(files)
    _write(tmp_path, files)
    scenario = load_scenario(tmp_path / "scenario.yaml")
    assert len(scenario.obstacles) == 50 and scenario.camera.color_width == 4096


# -- meshes: wrong numbers and wrong units ----------------------------------------------------

def _bracket_vertices(change) -> str:
    """The bracket's OBJ with ``change(k, [x, y, z])`` applied to each vertex line."""
    lines, k = [], 0
    for line in (MESHES / "l_bracket.obj").read_text().splitlines():
        if line.startswith("v "):
            k += 1
            line = "v " + " ".join(change(k, [float(v) for v in line.split()[1:4]]))
        lines.append(line)
    return "\n".join(lines) + "\n"


def _foil() -> str:
    box = trimesh.creation.box(extents=[0.1, 0.08, 1e-7])
    return trimesh.exchange.obj.export_obj(box, include_normals=False, include_texture=False)


MESH_NUMBERS = {
    "a NaN vertex": (_bracket_vertices(lambda k, v: ["nan" if k == 3 else repr(c) for c in v]),
                     "vertex 3 is not finite"),
    "an infinite vertex": (_bracket_vertices(lambda k, v: ["inf" if k == 1 else repr(c) for c in v]),
                           "vertex 1 is not finite"),
    "a vertex at 1e298 m": (_bracket_vertices(lambda k, v: [("1e298" if k == 2 else repr(c)) for c in v]),
                            "coordinates up to 1e+298 m: not a part of this cell"),
    "a mesh in millimetres": (_bracket_vertices(lambda k, v: [repr(1000 * c) for c in v]),
                              "looks like millimetres: its bounding box is 100 x 80 x 30 m", "scale it by 0.001"),
    "a mesh 3 m across": (_bracket_vertices(lambda k, v: [repr(30 * c) for c in v]),
                          "larger than 1 m on a side"),
    "a foil 0.1 um thin": (_foil(), "thinner than 5 mm on a side"),
}


@pytest.mark.parametrize("case", list(MESH_NUMBERS))
def test_a_mesh_of_wrong_numbers_is_refused_for_the_right_reason(valid, tmp_path, capsys, case):
    content, *words = MESH_NUMBERS[case]
    err = refused(tmp_path, capsys, _put("meshes/l_bracket.obj", content), *words, "parts.bracket.mesh")
    assert "watertight" not in err and "intersects" not in err


_URDF_WITH_MESH = """<?xml version="1.0"?>
<robot name="torso">
  <link name="torso">
    <visual><geometry><mesh filename="torso_mesh.obj"/></geometry></visual>
  </link>
</robot>
"""


@pytest.mark.timeout(20)
@pytest.mark.parametrize("kind", list(KIND_WORDS))
def test_a_mesh_a_model_file_names_is_checked_before_drake_opens_it(valid, tmp_path, capsys, kind):
    change = _both(_replace("cell.dmd.yaml", "package://lfd_models/workcell/torso.urdf", "file://{folder}/torso.urdf"),
                   _put("torso.urdf", _URDF_WITH_MESH))
    refused(tmp_path, capsys, change, "torso.urdf names torso_mesh.obj", KIND_WORDS[kind],
            special=[(kind, "torso_mesh.obj")], within=1.0)


_LEFT_MOUNT = "translation: [0.10, 0.30, 1.00]"


@pytest.mark.parametrize("value", [".nan", ".inf", "-.inf"])
def test_a_non_finite_number_in_the_cell_directives_is_refused_before_drake(valid, tmp_path, capsys, value):
    change = _replace("cell.dmd.yaml", _LEFT_MOUNT, f"translation: [0.10, {value}, 1.00]")
    refused(tmp_path, capsys, change, "directives[6].add_frame.X_PF.translation[1]", "is not a finite number")


@pytest.mark.parametrize("value", [".nan", ".inf"])
def test_a_non_finite_angle_in_the_cell_directives_is_refused_before_drake(valid, tmp_path, capsys, value):
    change = _replace("cell.dmd.yaml", "rotation: !Rpy { deg: [0.0, 0.0, 180.0] }",
                      f"rotation: !Rpy {{ deg: [0.0, {value}, 180.0] }}")
    refused(tmp_path, capsys, change, "add_frame.X_PF.rotation.deg[1]", "is not a finite number")


def test_directives_that_include_a_file_billions_of_times_are_refused_at_once(valid, tmp_path, capsys):
    """Ten files that each include the next ten times stand for 10^10 inclusions."""
    def change(files):
        files["cell.dmd.yaml"] += "".join("\n- add_directives:\n    file: file://{folder}/level0.dmd.yaml\n"
                                          for _ in range(10))
        for level in range(10):
            inner = "".join(f"- add_directives:\n    file: file://{{folder}}/level{level + 1}.dmd.yaml\n"
                            for _ in range(10)) if level < 9 else ""
            files[f"level{level}.dmd.yaml"] = "directives:\n" + (inner or "- add_frame: {name: f, X_PF: "
                                                                  "{base_frame: world, translation: [0, 0, 0]}}\n")
    refused(tmp_path, capsys, change, "more than 64 add_directives in all", within=2.0)


@pytest.mark.parametrize("label", ["table", "torso", "left_gripper"])
def test_a_scene_built_in_code_with_a_name_the_cell_takes_is_refused_by_name(valid, label):
    """Scenes not read from a file (randomised ones) meet the same refusal in the station."""
    from dataclasses import replace

    from workcell import ScenarioError, load_scenario
    from workcell.scenario import Obstacle
    from workcell.station import build_station

    scenario = load_scenario(valid / "scenario.yaml")
    obstacle = replace(scenario.obstacles[0], name=label)
    assert isinstance(obstacle, Obstacle)
    with pytest.raises(ScenarioError, match=f"'{label}': the cell already has a model instance of that name"):
        build_station(replace(scenario, obstacles=(obstacle,)), cameras=False)


@pytest.mark.timeout(20)
@pytest.mark.parametrize("kind", ["pipe", "device"])
def test_a_texture_of_the_material_library_is_never_opened(valid, tmp_path, kind):
    """Colours are the catalogue's: a texture the material library names (here a named pipe
    or a device, which would block or never end) is left out, and the part loads."""
    from workcell import load_scenario

    files = _base_files()
    files["meshes/l_bracket.obj"] = _WITH_MTLLIB
    files["meshes/bracket.mtl"] = "newmtl a\nKd 1 0 0\nmap_Kd texture.png\n"
    _write(tmp_path, files)
    _special(kind, tmp_path / "meshes" / "texture.png")
    start = time.monotonic()
    assert load_scenario(tmp_path / "scenario.yaml").assembly.parts["bracket"].shape == "mesh"
    assert time.monotonic() - start < 5.0


def test_an_edited_included_directives_file_is_read_again(valid, tmp_path):
    """The cell is kept while its files stay the same: an included file's too."""
    from workcell import ScenarioError, load_scenario

    files = _base_files()
    files["cell.dmd.yaml"] += _INCLUDE
    files["included.dmd.yaml"] = _INCLUDED
    _write(tmp_path, files)
    assert load_scenario(tmp_path / "scenario.yaml").obstacles[0].name == "tool_case"
    (tmp_path / "included.dmd.yaml").write_text(_INCLUDED.replace("name: lamp", "name: tool_case"))
    with pytest.raises(ScenarioError, match="'tool_case' is a name the cell takes"):
        load_scenario(tmp_path / "scenario.yaml")
