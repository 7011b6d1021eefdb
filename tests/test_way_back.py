"""The way back after a stop passes only through configurations verification checked, and
keeps within the UR10's limits, wherever the arm stopped."""

import numpy as np
import pytest

from workcell.objects import scene_objects
from lfd.online import OnlinePhase
from verify.timing import SEAM_MARGIN
from verify.way_back import way_back


@pytest.fixture(scope="module")
def planned(default_scenario, default_station, learned_model):
    originals = scene_objects(default_station, default_station.create_context())
    phase = OnlinePhase(default_scenario, originals, model=learned_model, frames=3)
    plan = phase.plan(phase.perceive(), ["left_1"])
    assert plan.passed
    subtask = plan.subtasks[0]
    plant = plan.scene.kinematics[subtask.arm].plant
    return subtask.trajectory, plant.GetVelocityUpperLimits(), plant.GetAccelerationUpperLimits()


def _samples(trajectory, dt=0.002):
    times = np.arange(trajectory.start_time(), trajectory.end_time() + dt / 2, dt)
    return times, np.array([trajectory.value(t).ravel() for t in times])


@pytest.mark.parametrize("where", ["approach", "carry", "retreat"])
def test_the_way_back_retraces_the_verified_motion_within_the_limits(planned, where):
    trajectory, v_limit, a_limit = planned
    stop = {"approach": 0.5 * trajectory.grasp_time,
            "carry": 0.5 * (trajectory.grasp_time + trajectory.release_time),
            "retreat": 0.5 * (trajectory.release_time + trajectory.end_time)}[where]
    way = way_back(trajectory, stop, v_limit=v_limit, a_limit=a_limit)
    assert way.kind == {"approach": "back from the approach", "carry": "put back", "retreat": "retreat"}[where]
    q = trajectory.trajectory
    _, verified = _samples(q, 0.001)
    times = np.asarray(way.trajectory.get_segment_times())  # its samples, every 10 ms
    back = np.array([way.trajectory.value(t).ravel() for t in times])
    assert np.abs(back[0] - q.value(stop).ravel()).max() < 1e-9  # from where it stopped
    end = q.value(q.end_time() if where == "retreat" else 0.0).ravel()
    assert np.abs(back[-1] - end).max() < 1e-9  # to rest
    # Every configuration on the way is one the verified trajectory passes through.
    off = np.array([np.abs(verified - b).max(axis=1).min() for b in back[::5]])
    assert off.max() < 2e-3, off.max()
    h = np.diff(times)[:, None]
    velocity = np.diff(back, axis=0) / h
    acceleration = np.abs(np.diff(velocity, axis=0)) / h[1:]
    assert (np.abs(velocity) <= SEAM_MARGIN * v_limit * 1.01).all()
    assert (acceleration <= a_limit).all()
    if where == "carry":  # the cup lets go where it took the part
        at_release = way.trajectory.value(way.release_time).ravel()
        assert np.abs(at_release - q.value(trajectory.grasp_time).ravel()).max() < 1e-6
    else:
        assert way.release_time is None
