"""Property tests of the readers at the door: any mutation of a valid demo file or
scenario (bytes flipped, lines dropped or duplicated, values replaced by NaN, huge,
negative numbers or strings) is either read, to content that reads back the same, or
refused with a UserError; never another exception. Derandomised: CI sees the same
examples every run."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.bad_inputs import copy_database, shrunk, source_database
from workcell.errors import UserError
from workcell.scenario import DEFAULT_SCENARIO

SETTINGS = settings(derandomize=True, max_examples=120, deadline=None, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
REPLACEMENTS = ["nan", "NaN", "inf", "-inf", "Infinity", "-1", "0", "1e308", "-1e308", "1e999", "abc", "",
                "99999999999999999999999", '"x"', "null", "[]", "{}", "true", "\x1b[2J", "é", "0.5", "2"]
YAML_REPLACEMENTS = [".nan", ".inf", "-.inf", "1.0e+308", "-1", "0", "'x'", "[]", "{}", "null", "~", "*a",
                     "&a 1", "[[[[[[", "9" * 400, "true", "- x", ": :", "\t", "\x1b", "0x10", "1.0e-9"]


@pytest.fixture(scope="module")
def cell():
    from workcell import arm_kinematics, load_scenario

    scenario = load_scenario()
    return arm_kinematics(scenario.models), scenario.assembly


@pytest.fixture(scope="module")
def valid_demo(request, tmp_path_factory):
    """A valid demo file: demo 2 of the nine, every 40th sample (a few hundred lines)."""
    from lfd.database import RobotDatabase
    from lfd.demo import write_demo_file

    folder = tmp_path_factory.mktemp("properties")
    database = copy_database(source_database(request), folder / "robot.db")
    with RobotDatabase(database, read_only=True) as db:
        text = write_demo_file(db.demo(2), folder / "demo.csv").read_text()
    return shrunk(text, every=40)


def _mutation(replacements):
    """A strategy of one edit of a text's lines: (kind, line fraction, field fraction, value)."""
    return st.tuples(st.sampled_from(["flip", "drop", "duplicate", "replace", "swap"]),
                     st.floats(0, 1, exclude_max=True), st.floats(0, 1, exclude_max=True),
                     st.sampled_from(replacements), st.integers(1, 255))


def _apply(text: bytes, mutation, separators: bytes) -> bytes:
    kind, where, field, value, xor = mutation
    lines = text.split(b"\n")
    k = int(where * len(lines))
    if kind == "flip":
        position = int(where * len(text))
        return text[:position] + bytes([text[position] ^ xor]) + text[position + 1:]
    if kind == "drop":
        del lines[k]
    elif kind == "duplicate":
        lines.insert(k, lines[k])
    elif kind == "swap" and k + 1 < len(lines):
        lines[k], lines[k + 1] = lines[k + 1], lines[k]
    elif kind == "replace":
        fields = _fields(lines[k], separators)
        if fields:
            start, end = fields[int(field * len(fields))]
            lines[k] = lines[k][:start] + value.encode() + lines[k][end:]
    return b"\n".join(lines)


def _fields(line: bytes, separators: bytes) -> list:
    """(start, end) of each run of bytes between separators."""
    fields, start = [], 0
    for i, byte in enumerate(line + separators[:1]):
        if byte in separators:
            if i > start:
                fields.append((start, i))
            start = i + 1
    return fields


def _read_demo(path, cell):
    from lfd.demo import read_demo_file

    kinematics, assembly = cell
    return read_demo_file(path, kinematics=kinematics, assembly=assembly)


@SETTINGS
@given(mutations=st.lists(_mutation(REPLACEMENTS), min_size=1, max_size=3))
def test_a_mutated_demo_file_is_read_or_refused_with_a_user_error(mutations, valid_demo, cell, tmp_path_factory):
    from lfd.demo import write_demo_file

    content = valid_demo.encode()
    for mutation in mutations:
        content = _apply(content, mutation, b",: []{}\"")
    path = tmp_path_factory.getbasetemp() / "mutated.csv"
    path.write_bytes(content)
    try:
        demo = _read_demo(path, cell)
    except UserError:
        return
    again = _read_demo(write_demo_file(demo, path.with_name("again.csv")), cell)
    assert again.samples.tobytes() == demo.samples.tobytes()
    assert (again.teacher, again.seed, again.rate_hz, again.objects, again.meta) == \
        (demo.teacher, demo.seed, demo.rate_hz, demo.objects, demo.meta)
    if content == valid_demo.encode():
        assert path.with_name("again.csv").read_text() == valid_demo


def _scenario_content(scenario) -> tuple:
    return (scenario.parts, scenario.obstacles, scenario.models, scenario.camera, scenario.time_step,
            scenario.seed, tuple(scenario.table.center_xy), tuple(scenario.table.size_xy), scenario.table.top_z)


@SETTINGS
@given(mutations=st.lists(_mutation(YAML_REPLACEMENTS), min_size=1, max_size=3))
def test_a_mutated_scenario_is_read_or_refused_with_a_user_error(mutations, tmp_path_factory):
    from workcell import load_scenario

    content = DEFAULT_SCENARIO.read_bytes()
    for mutation in mutations:
        content = _apply(content, mutation, b" :,[]{}")
    path = tmp_path_factory.getbasetemp() / "mutated.yaml"
    path.write_bytes(content)
    try:
        scenario = load_scenario(path)
    except UserError:
        return
    assert _scenario_content(load_scenario(path)) == _scenario_content(scenario)
    if content == DEFAULT_SCENARIO.read_bytes():
        assert _scenario_content(scenario) == _scenario_content(load_scenario())
