"""The bad-input corpus: every case runs ``lfd`` in this process and must end with exit
status 2, a message naming the problem, no traceback, and the robot database as it was
(the row counts of every table, the integrity check, the schema version, its bytes).

The bad files are made from valid ones in the test: a demo exported from the nine demos
(every tenth sample, so that it reads fast), the default scenario and the catalogue.
"""

from __future__ import annotations

import json

import pytest

from tests.bad_inputs import (
    CATALOGUE,
    DemoText,
    copy_database,
    object_list,
    run_lfd,
    shrunk,
    source_database,
    state,
)
from workcell.scenario import DEFAULT_SCENARIO


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("bad_input")


@pytest.fixture(scope="module")
def database(request, folder):
    """A copy of the nine demos' database at the current schema version."""
    from lfd.database import RobotDatabase

    path = copy_database(source_database(request), folder / "robot.db")
    RobotDatabase(path).close()  # migrated once here, so that no case migrates it
    return path


@pytest.fixture(scope="module")
def valid_demo(database, folder):
    """A valid demo file's text: demo 2 exported, every tenth sample."""
    from lfd.database import RobotDatabase
    from lfd.demo import write_demo_file

    with RobotDatabase(database, read_only=True) as db:
        text = write_demo_file(db.demo(2), folder / "exported.csv").read_text()
    path = folder / "valid.csv"
    path.write_text(shrunk(text))
    return path.read_text()


def refused(argv, capsys, database, *fragments, status=2):
    before = state(database)
    code, out, err = run_lfd(argv, capsys)
    assert code == status, f"status {code}: {err or out}"
    assert "Traceback" not in err, err
    for fragment in fragments:
        assert fragment in err, err
    assert state(database) == before
    return err


def test_the_valid_demo_reads(valid_demo, folder):
    """The corpus's base file is valid, so each case refuses what the case changed."""
    from lfd.demo import read_demo_file
    from workcell import arm_kinematics, load_scenario

    path = folder / "base.csv"
    path.write_text(valid_demo)
    scenario = load_scenario()
    demo = read_demo_file(path, kinematics=arm_kinematics(scenario.models), assembly=scenario.assembly)
    assert len(demo.samples) > 500 and demo.rate_hz == 12.5


# -- demo files -------------------------------------------------------------------------------

def _add_column(demo: DemoText, name: str) -> DemoText:
    """One more column ``name``, its values those of column t."""
    for i in range(demo.header_end, len(demo.lines) - 1):
        line = demo.lines[i]
        demo.lines[i] = f"{line},{name}" if i == demo.header_end else f"{line},{line.split(',')[0]}"
    return demo


def _rename_column(demo: DemoText, old: str, new: str) -> DemoText:
    demo.lines[demo.header_end] = demo.lines[demo.header_end].replace(old, new)
    return demo


def _objects(change):
    return lambda d: d.set_objects(object_list(d, change))


def _set(index, key, value):
    def change(objects):
        objects[index][key] = value
    return change


DEMO_CASES = {
    # the three that broke the database
    "rate Infinity": (lambda d: d.set_header("rate_hz", "Infinity"), "rate_hz: Infinity is not a finite number"),
    "object position NaN": (_objects(_set(0, "position", [float("nan"), 0.0, 0.82])), "NaN is not a finite"),
    "empty object list": (lambda d: d.set_header("objects", "[]"), "expected a list of 1 to 64 objects"),
    # the header's values
    "rate -Infinity": (lambda d: d.set_header("rate_hz", "-Infinity"), "-Infinity is not a finite number"),
    "rate NaN": (lambda d: d.set_header("rate_hz", "NaN"), "NaN is not a finite number"),
    "rate 1e999": (lambda d: d.set_header("rate_hz", "1e999"), "beyond the range of a number"),
    "rate zero": (lambda d: d.set_header("rate_hz", "0"), "rate_hz: must be a positive number"),
    "rate negative": (lambda d: d.set_header("rate_hz", "-125"), "rate_hz: must be a positive number"),
    "rate a string": (lambda d: d.set_header("rate_hz", '"125"'), "rate_hz: expected a number"),
    "rate null": (lambda d: d.set_header("rate_hz", "null"), "rate_hz: expected a number"),
    "rate huge": (lambda d: d.set_header("rate_hz", "1e9"), "of at most 10000"),
    "rate off the samples": (lambda d: d.set_header("rate_hz", "125.0"), "the samples are 0.08 s apart"),
    "rate of 50 digits": (lambda d: d.set_header("rate_hz", "1" * 50), "a whole number of 50 digits"),
    "no rate line": (lambda d: d.drop_header("rate_hz"), "the header has no 'rate_hz' line"),
    "rate given twice": (lambda d: d.insert(4, "# rate_hz: 12.5"), "a second 'rate_hz' line"),
    "unknown header key": (lambda d: d.insert(2, "# operator: \"x\""), "unknown header key 'operator'"),
    "header not JSON": (lambda d: d.set_header("seed", "{oops"), "the value of 'seed' is not valid JSON"),
    "header nested deep": (lambda d: d.set_header("meta", "[" * 100000 + "]" * 100000), "nested too deeply"),
    "header key twice in JSON": (lambda d: d.set_header("meta", '{"a": 1, "a": 2}'), "the key 'a' is given twice"),
    "header line without value": (lambda d: d.insert(2, "# teacher"), "expected '# key: value'"),
    "teacher empty": (lambda d: d.set_header("teacher", '""'), "teacher: expected a name"),
    "teacher a number": (lambda d: d.set_header("teacher", "7"), "teacher: expected a name"),
    "teacher with escape codes": (lambda d: d.set_header("teacher", '"\\u001b[2J\\u001b[31mben"'),
                                  "teacher: expected a name"),
    "teacher too long": (lambda d: d.set_header("teacher", json.dumps("a" * 5000)), "(5000 characters)"),
    "seed negative": (lambda d: d.set_header("seed", "-1"), "seed: expected null"),
    "seed beyond SQLite": (lambda d: d.set_header("seed", str(2**64)), "seed: expected null"),
    "seed fractional": (lambda d: d.set_header("seed", "1.5"), "seed: expected null"),
    "seed true": (lambda d: d.set_header("seed", "true"), "seed: expected null"),
    "seed a string": (lambda d: d.set_header("seed", '"7"'), "seed: expected null"),
    "three arms": (lambda d: d.set_header("arms", '["left", "middle", "right"]'), "this cell has two arms"),
    "one arm twice": (lambda d: d.set_header("arms", '["left", "left"]'), "this cell has two arms"),
    "arms not a list": (lambda d: d.set_header("arms", '"left,right"'), "this cell has two arms"),
    "meta not an object": (lambda d: d.set_header("meta", "[1, 2]"), "meta: expected a JSON object"),
    # the objects
    "objects not a list": (lambda d: d.set_header("objects", '{"name": "x"}'), "expected a list of 1 to 64"),
    "object not a mapping": (lambda d: d.set_header("objects", "[1, 2]"), "each object is"),
    "object without size": (_objects(lambda o: o[0].pop("size")), "each object is"),
    "object with extra key": (_objects(_set(0, "colour", "red")), "each object is"),
    "object name empty": (_objects(_set(1, "name", "")), "objects[1].name: expected a name"),
    "object name not text": (_objects(_set(1, "name", 3)), "objects[1].name: expected a name"),
    "object name control": (_objects(_set(1, "name", "top\npart")), "objects[1].name: expected a name"),
    "object name twice": (_objects(_set(1, "name", "base_part")), "'base_part' is named twice"),
    "position Infinity": (_objects(_set(2, "position", [float("inf"), 0, 0.8])), "Infinity is not a finite"),
    "position two numbers": (_objects(_set(2, "position", [0.6, 0.3])), "expected a list of 3 numbers"),
    "position strings": (_objects(_set(2, "position", ["0.6", "0.3", "0.8"])), "position[0]: expected a number"),
    "position far away": (_objects(_set(2, "position", [620.0, 0.3, 0.8])), "of at most 10"),
    "position 1e308": (_objects(_set(2, "position", [1e308, 0.3, 0.8])), "of at most 10"),
    "yaw NaN": (_objects(_set(0, "yaw", float("nan"))), "NaN is not a finite"),
    "yaw out of range": (_objects(_set(0, "yaw", 3.0)), "outside (-pi/2, pi/2]"),
    "yaw a string": (_objects(_set(0, "yaw", "0.1")), "yaw: expected a number"),
    "size negative": (_objects(_set(3, "size", [0.05, -0.04, 0.06])), "must be a positive number"),
    "size zero": (_objects(_set(3, "size", [0.05, 0.04, 0])), "must be a positive number"),
    "size width over length": (_objects(_set(0, "size", [0.08, 0.2, 0.04])), "give length >= width"),
    "size huge": (_objects(_set(0, "size", [50.0, 0.2, 0.04])), "of at most 5"),
    "yaw symmetry a string": (_objects(_set(0, "yaw_symmetry", "2")), "yaw_symmetry: expected the order"),
    "yaw symmetry too high": (_objects(_set(0, "yaw_symmetry", 13)), "yaw_symmetry: expected the order"),
    "yaw symmetry true": (_objects(_set(0, "yaw_symmetry", True)), "yaw_symmetry: expected the order"),
    "continuous symmetry, a yaw": (_objects(lambda o: o[0].update(yaw_symmetry=0, yaw=0.3)),
                                   "for a part of continuous yaw symmetry; give 0"),
    "yaw outside the symmetry": (_objects(lambda o: o[0].update(yaw_symmetry=4, yaw=1.0)),
                                 "outside (-pi/4, pi/4]"),
    "a demonstrated part missing": (_objects(lambda o: o.pop(2)), "no black_part"),
    "the base part missing": (_objects(lambda o: o.pop(0)), "no base_part"),
    "too many objects": (_objects(lambda o: o.extend(
        {"name": f"o{i}", "position": [0.7, 0, 0.85], "yaw": 0.0, "size": [0.1, 0.1, 0.1]} for i in range(70))),
        "expected a list of 1 to 64"),
    # the samples
    "missing column": (lambda d: d.drop_column("right_qw"), "missing column 'right_qw'"),
    "column twice": (lambda d: _add_column(d, "t"), "column 't' is given twice"),
    "unknown column": (lambda d: _add_column(d, "pressure"), "unknown column 'pressure'"),
    "a column renamed": (lambda d: _rename_column(d, "left_suction", "left_vacuum"), "missing column 'left_suction'"),
    "NaN sample": (lambda d: d.set_value(40, "left_q3", "nan"), "left_q3 is nan"),
    "infinite sample": (lambda d: d.set_value(41, "right_x", "inf"), "right_x is inf"),
    "text in a sample": (lambda d: d.set_value(42, "left_z", "abc"), "left_z is not a number: 'abc'"),
    "a long text in a sample": (lambda d: d.set_value(42, "left_z", "x" * 100000), "(100000 characters)"),
    "a value too many": (lambda d: d.lines.__setitem__(d.header_end + 3, d.lines[d.header_end + 3] + ",0"),
                         "30 values for 29 columns"),
    "a value too few": (lambda d: d.lines.__setitem__(d.header_end + 3, d.lines[d.header_end + 3].rsplit(",", 1)[0]),
                        "28 values for 29 columns"),
    "an empty line": (lambda d: d.insert(d.header_end + 5, ""), "1 values for 29 columns"),
    "time backwards": (lambda d: d.set_value(20, "t", repr(d.value(10, "t"))), "time goes backwards"),
    "time stands still": (lambda d: d.set_value(20, "t", repr(d.value(19, "t"))), "time goes backwards or stands"),
    "non-unit quaternion": (lambda d: d.set_value(7, "left_qw", "0.5"), "left TCP quaternion has norm"),
    "suction 2": (lambda d: d.set_value(30, "right_suction", "2"), "right_suction must be 0 or 1"),
    "suction never switches": (lambda d: d.map_column("left_suction", lambda r, v: "0").map_column(
        "right_suction", lambda r, v: "0"), "the suction never switches"),
    "joint beyond its limit": (lambda d: d.set_value(12, "left_q3", "3.5"), "left_q3 = 3.5 rad is outside"),
    "TCP 1 cm off": (lambda d: d.set_value(15, "right_y", repr(d.value(15, "right_y") + 0.01)),
                     "the right TCP position is 10 mm from forward kinematics"),
    "TCP turned 10 degrees": (lambda d: d.rotate_tcp(16, "left", 10.0), "the left TCP orientation is 10 deg"),
    "another tool": (lambda d: d.map_column("left_z", lambda r, v: repr(v + 0.05)), "another tool or mount"),
    # the file as a whole
    "truncated": (lambda d: "\n".join(d.lines[: len(d.lines) // 2]) + "\n", "truncated"),
    "truncated mid-line": (lambda d: d.text()[: len(d.text()) // 2], "truncated"),
    "end count wrong": (lambda d: d.lines.__setitem__(-1, "# end: 3 samples"), "the file holds"),
    "end line garbled": (lambda d: d.lines.__setitem__(-1, "# end: many"), "expected '# end: N samples'"),
    "text after the end": (lambda d: d.lines.append("0,1,2"), "text after the '# end' line"),
    "two demos in one file": (lambda d: d.text() + d.text(), "text after the '# end' line"),
    "one sample": (lambda d: "\n".join(d.lines[: d.header_end + 2] + ["# end: 1 samples"]) + "\n",
                   "at least two samples"),
    "header only": (lambda d: "\n".join(d.lines[: d.header_end]) + "\n", "truncated (no column line"),
    "empty file": (lambda d: "", "not an lfd demo file"),
    "another format": (lambda d: "# lfd-demo 2\n" + "\n".join(d.lines[1:]), "not an lfd demo file"),
    "a byte-order mark": (lambda d: "\ufeff" + d.text(), "not an lfd demo file"),
    "a CSV of something else": (lambda d: "name,age\nanna,34\n", "not an lfd demo file"),
    "binary": (lambda d: bytes(range(256)) * 4, "not an lfd demo file"),
    "not UTF-8 inside": (lambda d: d.text().encode().replace(b"anna", b"\xff\xfe").replace(b"ben", b"b\xe9n"),
                         "not UTF-8 text"),
}


@pytest.mark.parametrize("case", list(DEMO_CASES))
def test_a_bad_demo_file_is_refused(case, valid_demo, database, folder, capsys):
    build, fragment = DEMO_CASES[case]
    demo = DemoText(valid_demo)
    result = build(demo)
    content = demo.text() if result is None or isinstance(result, DemoText) else result
    path = folder / "bad.csv"
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    err = refused(["demo", "import", "--db", database, path], capsys, database, str(path), fragment)
    assert len(err) < 1000, err  # no message echoes unbounded input


@pytest.mark.parametrize("case", ["missing file", "a folder", "too large"])
def test_a_demo_file_that_cannot_be_read(case, database, folder, capsys):
    path = {"missing file": folder / "absent.csv", "a folder": folder, "too large": folder / "huge.csv"}[case]
    if case == "too large":
        with open(path, "wb") as file:
            file.truncate(257 << 20)  # sparse: no disk used
    fragment = {"missing file": "cannot read", "a folder": "is a folder", "too large": "larger than 256 MiB"}[case]
    refused(["demo", "import", "--db", database, path], capsys, database, fragment)


def test_a_duplicate_import_is_reported_and_adds_nothing(valid_demo, database, folder, capsys):
    from lfd.database import RobotDatabase
    from lfd.demo import write_demo_file

    with RobotDatabase(database, read_only=True) as db:
        path = write_demo_file(db.demo(4), folder / "again.csv")
    refused(["demo", "import", "--db", database, path], capsys, database, "already demo 4", "nothing added")
    renamed = DemoText(path.read_text()).set_header("teacher", '"someone else"')
    path.write_text(renamed.text())
    refused(["demo", "import", "--db", database, path], capsys, database, "already demo 4")


# -- scenario and catalogue files -----------------------------------------------------------------

SCENARIO_CASES = {
    "binary": (b"\x00\x01\x02" * 100, "a binary file"),
    "not UTF-8": ("parts: {top_part: {xy: [0.6, 0.3]}} # caf\xe9".encode("latin-1"), "not UTF-8 text (byte"),
    "empty": ("", "is empty"),
    "a list": ("- a\n- b\n", "expected a mapping, got list"),
    "invalid YAML": ("parts: {top_part: {xy: [0.6, 0.3]\n", "not valid YAML"),
    "a tab": ("parts:\n\ttop_part: {xy: [0.6, 0.3]}\n", "not valid YAML"),
    "a control character": ("parts: \x1b[31m\n", "not valid YAML"),
    "a key twice": (lambda t: t.replace("time_step: 0.003", "time_step: 0.003\ntime_step: 0.004"),
                    "key 'time_step' is given twice (first on line"),
    "a part twice": (lambda t: t.replace("  top_part: {xy: [0.62, 0.38], yaw_deg: 0}",
                                         "  top_part: {xy: [0.62, 0.38], yaw_deg: 0}\n  top_part: {xy: [0.6, 0.3]}"),
                     "key 'top_part' is given twice"),
    "a key twice in a flow mapping": (lambda t: t.replace("{xy: [0.80, 0.00], yaw_deg: 0}",
                                                          "{xy: [0.80, 0.00], xy: [0.7, 0.0]}"), "key 'xy' is given twice"),
    "nested too deep": (lambda t: t + "extra: " + "[" * 200 + "]" * 200 + "\n", "nested more than 32 levels"),
    "an alias bomb": (lambda t: t + "".join(f"b{i}: &b{i} [{', '.join([f'*b{i - 1}'] * 9)}]\n" if i else
                                            "b0: &b0 [1, 2, 3, 4, 5, 6, 7, 8, 9]\n" for i in range(8)),
                      "expand to more than 100000 values"),
    "too many aliases": (lambda t: t + "a: &a 1\nb: [" + ", ".join(["*a"] * 150) + "]\n", "more than 100 aliases"),
    "a recursive alias": (lambda t: t + "loop: &loop [*loop]\n", "a recursive structure"),
    "too large": (lambda t: t + "#" * (1 << 20) + "\n", "larger than 1 MiB"),
    "unknown key": (lambda t: t + "partz: {}\n", "unknown key 'partz'"),
    "no parts": (lambda t: t.replace("parts:", "pieces:"), "unknown key 'pieces'"),
    "parts a list": (lambda t: t.replace("parts:\n", "parts: []\nold_parts:\n"), "unknown key 'old_parts'"),
    "an unknown part": (lambda t: t.replace("  top_part:", "  screw:"), "parts.screw: unknown part"),
    "xy strings": (lambda t: t.replace("xy: [0.62, 0.38]", "xy: ['0.62', '0.38']"), "xy[0]: expected a number"),
    "xy NaN": (lambda t: t.replace("xy: [0.62, 0.38]", "xy: [.nan, 0.38]"), "must be a finite number"),
    "xy infinite": (lambda t: t.replace("xy: [0.62, 0.38]", "xy: [.inf, 0.38]"), "must be a finite number"),
    "xy a huge integer": (lambda t: t.replace("xy: [0.62, 0.38]", "xy: [" + "9" * 400 + ", 0.38]"),
                          "too large for a number"),
    "xy three numbers": (lambda t: t.replace("xy: [0.62, 0.38]", "xy: [0.62, 0.38, 0.8]"),
                         "expected a list of 2 numbers"),
    "xy in millimetres": (lambda t: t.replace("xy: [0.62, 0.38]", "xy: [620, 380]"), "positions are in metres"),
    "yaw huge": (lambda t: t.replace("top_part: {xy: [0.62, 0.38], yaw_deg: 0}",
                                     "top_part: {xy: [0.62, 0.38], yaw_deg: 1.0e+9}"), "yaw is in degrees"),
    "z a string": (lambda t: t.replace("top_part: {xy: [0.62, 0.38], yaw_deg: 0}",
                                       "top_part: {xy: [0.62, 0.38], z: high}"), "z: expected a number"),
    "a part floating": (lambda t: t.replace("top_part: {xy: [0.62, 0.38], yaw_deg: 0}",
                                            "top_part: {xy: [0.62, 0.38], z: 100}"), "floats"),
    "a part in the table": (lambda t: t.replace("black_part: {xy: [0.62, -0.38], yaw_deg: 0}",
                                                "black_part: {xy: [0.62, -0.38], z: 0.81}"), "intersects the table"),
    "parts intersecting": (lambda t: t.replace("xy: [0.62, -0.38]", "xy: [0.83, 0.02]"), "intersects parts.base_part"),
    "obstacles a number": (lambda t: t.replace("obstacles: []", "obstacles: 3"), "obstacles: expected a list"),
    "obstacle name empty": (lambda t: t.replace("obstacles: []", "obstacles: [{name: '', xy: [0.8, 0.3], "
                                                                  "size: [0.1, 0.1, 0.1]}]"), "obstacles[0].name: expected a name"),
    "obstacle name a list": (lambda t: t.replace("obstacles: []", "obstacles: [{name: [a], xy: [0.8, 0.3], "
                                                                  "size: [0.1, 0.1, 0.1]}]"), "obstacles[0].name: expected a name"),
    "obstacle named as a part": (lambda t: t.replace("obstacles: []", "obstacles: [{name: top_part, xy: [0.8, 0.3], "
                                                                      "size: [0.1, 0.1, 0.1]}]"), "already used"),
    "obstacle size negative": (lambda t: t.replace("obstacles: []", "obstacles: [{name: box, xy: [0.8, 0.3], "
                                                                    "size: [0.1, -0.1, 0.1]}]"), "must be positive"),
    "camera a list": (lambda t: t.replace("camera:\n  enabled: true", "camera: []\nold_camera:\n  enabled: true"),
                      "unknown key 'old_camera'"),
    "camera width huge": (lambda t: t.replace("width: 512", "width: 1000000"), "above the most, 4096 px a side"),
    "camera width zero": (lambda t: t.replace("width: 512", "width: 0"), "must be at least 16"),
    "camera width fractional": (lambda t: t.replace("width: 512", "width: 512.5"), "expected an integer"),
    "camera near beyond far": (lambda t: t.replace("near_m: 0.5", "near_m: 5.0"), "must be below far_m"),
    "camera noise a string": (lambda t: t.replace("noise: true", "noise: 'yes'"), "expected true or false"),
    "models a list": (lambda t: t.replace("models:\n", "models: []\nold_models:\n"), "unknown key 'old_models'"),
    "models a missing file": (lambda t: t.replace("cell/dual_ur10.dmd.yaml", "cell/ur5.dmd.yaml"), "no such file"),
    "models another package": (lambda t: t.replace("package://lfd_models/cell", "package://drake/cell"),
                               "only package://lfd_models/ URLs"),
    "models a number": (lambda t: t.replace("package://lfd_models/cell/dual_ur10.dmd.yaml", "7"),
                        "expected a file path"),
    "models a former key": (lambda t: t.replace("  directives:", "  arm:"), "models.directives"),
    "time step zero": (lambda t: t.replace("time_step: 0.003", "time_step: 0"), "must be positive"),
    "time step coarse": (lambda t: t.replace("time_step: 0.003", "time_step: 1"), "too coarse"),
    "time step fine": (lambda t: t.replace("time_step: 0.003", "time_step: 1.0e-9"), "too fine"),
    "seed negative": (lambda t: t.replace("seed: 0 ", "seed: -1 "), "must be at least 0"),
    "seed beyond 32 bits": (lambda t: t.replace("seed: 0 ", "seed: 99999999999 "), "must be at most 4294967295"),
    "seed a string": (lambda t: t.replace("seed: 0 ", "seed: zero "), "expected an integer"),
}


CATALOGUE_CASES = {
    "binary": (lambda c: b"\xff\xd8\xff\xe0" * 50, "not UTF-8 text"),
    "empty": (lambda c: "", "is empty"),
    "a key twice": (lambda c: c.replace("base: base_part", "base: base_part\nbase: top_part"), "given twice"),
    "base not a part": (lambda c: c.replace("base: base_part", "base: table"), "base: 'table' is not one of"),
    "base a list": (lambda c: c.replace("base: base_part", "base: [base_part]"), "is not one of the parts"),
    "no parts": (lambda c: c.replace("parts:\n", "parts: {}\nold:\n"), "unknown key 'old'"),
    "one part": (lambda c: c[: c.index("parts:")] + "parts:\n  base_part:\n    size: [0.2, 0.08, 0.04]\n"
                 "    mass: 1.5\n    color: [0.6, 0.6, 0.6, 1.0]\ngoal: {}\ndemonstrated_sequence: []\n",
                 "at least one other"),
    "size negative": (lambda c: c.replace("size: [0.12, 0.06, 0.02]", "size: [0.12, -0.06, 0.02]"), "must be positive"),
    "size NaN": (lambda c: c.replace("size: [0.12, 0.06, 0.02]", "size: [.nan, 0.06, 0.02]"), "finite"),
    "mass zero": (lambda c: c.replace("mass: 0.35", "mass: 0"), "mass: 0 kg: must be positive"),
    "mesh not a mesh file": (lambda c: c.replace(
        "size: [0.12, 0.06, 0.02]", "mesh: package://lfd_models/assembly/meshes/make_meshes.py"), "an OBJ or STL file"),
    "colour three values": (lambda c: c.replace("color: [0.85, 0.2, 0.15, 1.0]", "color: [0.85, 0.2, 0.15]"),
                            "expected a list of 4 numbers"),
    "colour out of range": (lambda c: c.replace("color: [0.85, 0.2, 0.15, 1.0]", "color: [255, 0, 0, 1.0]"),
                            "RGBA values are in [0, 1]"),
    "a part named by a number": (lambda c: c.replace("  top_part:\n    size", "  7:\n    size"), "parts.7: expected a name"),
    "goal of an unknown part": (lambda c: c.replace("  top_part: {xyz", "  lid: {xyz"), "goal.lid: not a part"),
    "goal of the base": (lambda c: c.replace("  top_part: {xyz", "  base_part: {xyz"), "not a part other than"),
    "goal xyz two numbers": (lambda c: c.replace("xyz: [0.0, 0.0, 0.03]", "xyz: [0.0, 0.03]"), "list of 3 numbers"),
    "sequence empty": (lambda c: c[: c.index("demonstrated_sequence:")] + "demonstrated_sequence: []\n", "empty"),
    "sequence a mapping": (lambda c: c[: c.index("demonstrated_sequence:")] + "demonstrated_sequence: {a: 1}\n",
                           "expected a list"),
    "sequence part without goal": (lambda c: c.replace("{part: top_part, arm: left}", "{part: base_part, arm: left}"),
                                   "has no goal pose"),
    "sequence part a list": (lambda c: c.replace("{part: top_part, arm: left}", "{part: [top_part], arm: left}"),
                             "has no goal pose"),
    "sequence part twice": (lambda c: c.replace("{part: left_side_part, arm: left}", "{part: top_part, arm: left}"),
                            "demonstrated twice"),
    "sequence arm middle": (lambda c: c.replace("{part: top_part, arm: left}", "{part: top_part, arm: middle}"),
                            "must be one of"),
    "an alias bomb": (lambda c: c + "".join(f"b{i}: &b{i} [{', '.join([f'*b{i - 1}'] * 9)}]\n" if i else
                                            "b0: &b0 [1, 2, 3, 4, 5, 6, 7, 8, 9]\n" for i in range(8)),
                      "expand to more than"),
    "goal a list": (lambda c: c[: c.index("goal:")] + "goal: [1, 2]\n" + c[c.index("# The demonstrated task"):],
                    "goal: expected a mapping, got list"),
    "goal inside the base": (lambda c: c.replace("black_part: {xyz: [0.142, 0.0, 0.005]",
                                                 "black_part: {xyz: [0.0, 0.0, 0.005]"),
                             "goal.black_part: the assembled black_part intersects base_part"),
    "two goals at one place": (lambda c: c.replace("right_side_part: {xyz: [0.0, -0.062, 0.01]",
                                                   "right_side_part: {xyz: [0.0, 0.062, 0.01]"),
                               "the assembled right_side_part intersects left_side_part"),
}

CELL = DEFAULT_SCENARIO.parent.parent / "cell" / "dual_ur10.dmd.yaml"
CELL_CASES = {  # the cell's model directives; the model files in them written beside them
    "binary": (lambda d: b"\x00\xff" * 100, "a binary file (it holds NUL bytes), not a model-directives file"),
    "not YAML": (lambda d: "directives: [\n", "not valid YAML"),
    "an alias bomb": (lambda d: d + "".join(f"b{i}: &b{i} [{', '.join([f'*b{i - 1}'] * 9)}]\n" if i else
                                            "b0: &b0 [1, 2, 3, 4, 5, 6, 7, 8, 9]\n" for i in range(8)),
                      "expand to more than"),
    "no torso": (lambda d: d.replace("name: torso", "name: trunk"), "the cell's directives add no torso"),
    "a model file that is not XML": (lambda d: d.replace("package://lfd_models/workcell/torso.urdf", "file://{folder}/x.urdf"),
                                     "x.urdf:1: error: Failed to parse XML file"),
    "a model file given as a path": (lambda d: d.replace("package://lfd_models/workcell/torso.urdf", "{folder}/x.urdf"),
                                     "a package://lfd_models/... or file:///absolute/path URI"),
    "a model file of another package": (lambda d: d.replace("package://lfd_models/workcell/torso.urdf",
                                                            "package://drake_models/torso.urdf"),
                                        "Drake cannot build the cell from these directives"),
}


def _write(path, content):
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    return path


@pytest.mark.parametrize("case", list(SCENARIO_CASES))
def test_a_bad_scenario_is_refused(case, valid_demo, database, folder, capsys):
    content, fragment = SCENARIO_CASES[case]
    text = DEFAULT_SCENARIO.read_text()
    path = _write(folder / "scene.yaml", content(text) if callable(content) else content)
    demo = _write(folder / "good.csv", valid_demo)
    refused(["demo", "import", "--db", database, "--scenario", path, demo], capsys, database, str(path), fragment)


@pytest.mark.parametrize("case", list(CATALOGUE_CASES))
def test_a_bad_catalogue_is_refused(case, valid_demo, database, folder, capsys):
    change, fragment = CATALOGUE_CASES[case]
    catalogue = _write(folder / "assembly.yaml", change(CATALOGUE.read_text()))
    scene = DEFAULT_SCENARIO.read_text().replace("package://lfd_models/assembly/assembly.yaml", str(catalogue))
    path = _write(folder / "with_catalogue.yaml", scene)
    demo = _write(folder / "good.csv", valid_demo)
    refused(["demo", "import", "--db", database, "--scenario", path, demo], capsys, database, str(catalogue),
            fragment)


@pytest.mark.parametrize("case", list(CELL_CASES))
def test_a_bad_cell_description_is_refused(case, database, folder, capsys):
    change, fragment = CELL_CASES[case]
    _write(folder / "x.urdf", "not a model\n")
    changed = change(CELL.read_text())
    cell = _write(folder / "cell.dmd.yaml", changed.replace("{folder}", str(folder)) if isinstance(changed, str)
                  else changed)
    path = _write(folder / "with_cell.yaml", DEFAULT_SCENARIO.read_text().replace(
        "package://lfd_models/cell/dual_ur10.dmd.yaml", str(cell)))
    refused(["perceive", "--db", database, "--scenario", path], capsys, database, str(cell), fragment)


@pytest.mark.parametrize("case", ["missing", "a folder"])
def test_a_scenario_that_cannot_be_read(case, database, folder, capsys):
    path = folder / "absent.yaml" if case == "missing" else folder
    fragment = "no such file; give the scenario" if case == "missing" else "is a folder"
    refused(["perceive", "--db", database, "--scenario", path], capsys, database, fragment)
