"""A station open for a shift: what each run builds is given back once the run is done.

pydrake never frees a diagram that holds a Python system, nor what a callback kept in
C++ refers to. A run builds the camera's cell (its picture: in a child process at the
station), a cell to show the scene and the preview in, and the executor's cell; none may
stay behind in the station's process."""

import gc
import os
import weakref

import pytest

from lfd.camera_process import CameraProcess, take_picture
from workcell import build_station, load_scenario
from workcell.execution import Executor, JointPlan
from workcell.local_meshcat import local_meshcat
from workcell.scenario import CHANGED_SCENARIO

pytestmark = pytest.mark.slow

# What five more rounds of a run's cells may add to the resident set: the allocator's and
# meshcat's own bookkeeping settle within a few MB. One camera cell left behind a round
# would add some 50 MB a round, an executor's cell a few MB.
_ROUNDS = 5
_GROWTH_BOUND_MB = 15.0


def _resident_mb() -> float:
    with open("/proc/self/statm") as statm:
        return int(statm.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(CHANGED_SCENARIO)


@pytest.fixture(scope="module")
def meshcat():
    return local_meshcat()


def _all_freed(make) -> bool:
    """Whether everything ``make()`` returns (a list) is freed once dropped."""
    objects = make()
    refs = [weakref.ref(o) for o in objects]
    del objects
    gc.collect()
    return all(r() is None for r in refs)


def _shown_cell(scenario, meshcat) -> list:
    station = build_station(scenario, meshcat=meshcat, cameras=False)
    station.diagram.ForcedPublish(station.create_context())
    return [station.diagram, station.plant, station.suction]


def _executed_cell(scenario, meshcat) -> list:
    executor = Executor(scenario, JointPlan(trajectories={}), meshcat=meshcat, halt=lambda: False)
    assert executor.advance_to(0.05)
    return [executor, executor.diagram, executor.station.diagram]


def test_a_cell_without_the_camera_is_freed_once_dropped(scenario, meshcat):
    assert _all_freed(lambda: _shown_cell(scenario, meshcat))


def test_an_executor_that_can_be_halted_is_freed_once_dropped(scenario, meshcat):
    assert _all_freed(lambda: _executed_cell(scenario, meshcat))


def test_the_picture_taken_in_a_child_is_the_picture_taken_here(scenario):
    with CameraProcess() as camera:
        there = camera.picture(scenario, 1)
    here = take_picture(scenario, 1)
    for name in ("depth", "color", "robot_mask", "color_hd"):
        assert getattr(there, name).tobytes() == getattr(here, name).tobytes(), name
    for camera in ("camera", "color_camera"):
        mine, theirs = getattr(here, camera), getattr(there, camera)
        assert (theirs.fx, theirs.fy, theirs.cx, theirs.cy) == (mine.fx, mine.fy, mine.cx, mine.cy), camera
        assert theirs.X_WC.tobytes() == mine.X_WC.tobytes(), camera


def test_rounds_of_a_run_s_cells_leave_the_station_s_process_as_it_was(scenario, meshcat):
    """Each round builds what a station's run builds, as the station builds it: the
    picture (in a child), the scene shown in meshcat, the executor's cell in meshcat."""
    sizes = []
    with CameraProcess() as camera:
        for _ in range(1 + _ROUNDS):
            camera.picture(scenario, 1)
            _shown_cell(scenario, meshcat)
            _executed_cell(scenario, meshcat)
            gc.collect()
            sizes.append(_resident_mb())
    assert sizes[-1] - sizes[0] < _GROWTH_BOUND_MB, sizes
