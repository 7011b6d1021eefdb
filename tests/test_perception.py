"""Perception on the default scene (work in progress: what already holds)."""

import math

import numpy as np
import pytest

from workcell.camera import capture
from workcell.objects import scene_objects, symmetric_yaw_difference
from workcell.perception import PerceptionError, perceive


@pytest.fixture(scope="module")
def detections(default_station):
    context = default_station.create_context()
    frame = capture(default_station, context)
    truth = {o.name: o for o in scene_objects(default_station, context)}
    result = perceive(frame.depth, frame.camera, frame.robot_mask)
    matched = {}
    for obj in result.objects:
        name = min(truth, key=lambda n: np.linalg.norm(np.array(truth[n].position[:2]) - obj.position[:2]))
        matched[name] = obj
    return result, truth, matched


def test_every_part_is_found_once_on_the_table_plane(detections, default_station):
    result, truth, matched = detections
    assert len(result.objects) == len(truth) == len(matched)
    assert result.table_height == pytest.approx(default_station.table_top_z, abs=0.001)
    for name, obj in matched.items():
        assert abs(obj.size[2] - truth[name].size[2]) < 0.001, name  # height above the table
        assert np.linalg.norm(obj.position[:2] - truth[name].position[:2]) < 0.005, name


def test_large_parts_are_measured_to_millimetres(detections):
    _, truth, matched = detections
    for name in ("base_part", "top_part", "black_part"):
        obj, real = matched[name], truth[name]
        assert np.linalg.norm(obj.position - real.position) < 0.003, name
        assert np.all(np.abs(obj.size - np.array(real.size)) < 0.003), name
        assert abs(math.degrees(symmetric_yaw_difference(obj.yaw, real.yaw, real.size))) < 1.5, name


def test_an_empty_view_is_refused_with_a_reason(default_station):
    context = default_station.create_context()
    frame = capture(default_station, context)
    with pytest.raises(PerceptionError, match="no table in view"):
        perceive(np.zeros_like(frame.depth), frame.camera)
