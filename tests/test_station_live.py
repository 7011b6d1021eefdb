"""The station's account of a live run, piece by piece: the pace of the simulation after
a pause, the rate the page shows, the names and colours, the words after a Stop."""

import time
from pathlib import Path
from types import SimpleNamespace

import pytest

from lfd.cell_view import obstacle_names, shown_colours
from lfd.execution_watch import PartPlace, TimelineSegment
from lfd.station.live import Halt, LiveExecution
from lfd.station.stop_summary import stop_summary


class _Page:
    """What LiveExecution changes of the page's state."""

    def __init__(self):
        self.execution: dict = {}

    def update_execution(self, **changes):
        self.execution.update(changes)


class _View:
    def decorate(self, places=None):
        pass

    def follow(self, places):
        pass

    def recolour(self):
        pass

    def send_again_if_due(self):
        pass


def test_the_rate_shown_is_the_simulated_time_over_the_wall_time_and_a_pause_starts_it_afresh():
    page = _Page()
    live = LiveExecution(page, _View(), 2.0, measured=lambda places, after: None)
    live.started([TimelineSegment("left_1", "approach", 0.0, 10.0, "left", "top_part")])
    start = time.perf_counter()
    while time.perf_counter() - start < 1.2:  # a simulation that keeps half the chosen rate
        live.advanced(1.0 * (time.perf_counter() - start), {})
        time.sleep(0.02)
    assert live.achieved_rate() == pytest.approx(1.0, rel=0.1)
    assert page.execution["behind"] and page.execution["segment"] == 0
    time.sleep(0.6)  # the go-ahead awaited: not counted against the simulation
    live.advanced(live.simulated_s, {})
    assert live.achieved_rate() is None


def test_a_protective_stop_is_told_by_its_subtask_its_action_and_the_part_on_the_cup():
    segment = TimelineSegment("left_2", "carry", 20.0, 24.0, "left", "left_side_part")
    cup = PartPlace(0.71, 0.22, 1.02, 0.0)
    halt = Halt("left_2", segment, {}, {"left": cup, "right": PartPlace(-0.05, -0.75, 1.05, 0.0)},
                {"left": "left_side_part", "right": None})
    outcome = SimpleNamespace(subtasks=[SimpleNamespace(key="left_1", part="top_part", fastened=True)],
                              stopped_after=None)
    summary = stop_summary(reason="Stop pressed", outcome=outcome, halt=halt,
                           order=["left_1", "left_2", "right_1", "right_2"], actions=[])
    assert summary["headline"] == "Stop pressed during left_2 (carry): the left arm's cup holds left_side_part"
    assert summary["held"] == [{"arm": "left", "part": "left_side_part"}]
    assert summary["arms"][0].startswith("the left arm stopped where it was, its cup at (0.71, 0.22, 1.02) m")
    assert summary["arms"][1].startswith("the right arm at rest")
    assert summary["not_done"] == ["left_2", "right_1", "right_2"]
    assert any("top_part fastened" in line for line in summary["next_steps"])
    assert any(line.startswith("New run") for line in summary["next_steps"])
    assert any(line.startswith("Bring the arm back") for line in summary["next_steps"])
    assert "left_side_part" in summary["next_steps"][0]  # it hangs on the cup: said first


def test_a_stop_between_subtasks_leaves_both_arms_at_rest():
    outcome = SimpleNamespace(subtasks=[SimpleNamespace(key="left_1", part="top_part", fastened=True)],
                              stopped_after="left_1")
    summary = stop_summary(reason="the driving browser went away", outcome=outcome, halt=None,
                           order=["left_1", "right_1"], actions=[])
    assert summary["headline"] == "the driving browser went away after left_1: both arms at rest, no cup holds a part"


def test_each_part_has_a_colour_of_its_own_and_an_obstacle_the_scenarios_name():
    blue = (0.2, 0.5, 0.85, 1.0)
    colours = shown_colours({"base_part": (0.6, 0.6, 0.7, 1.0), "left_side_part": blue, "right_side_part": blue})
    assert colours["left_side_part"] == blue and len(set(colours.values())) == 3
    scenario = [SimpleNamespace(name="tool_case", pose=SimpleNamespace(xy=(0.70, -0.20)))]
    perceived = [SimpleNamespace(position=(0.703, -0.198, 0.8)), SimpleNamespace(position=(0.2, 0.5, 0.8))]
    assert obstacle_names(perceived, scenario) == ["tool_case", "obstacle 2"]


@pytest.mark.slow
def test_after_a_pause_the_paced_simulation_goes_on_at_its_rate_rather_than_racing_to_catch_up():
    from workcell import load_scenario
    from workcell.execution import Executor, JointPlan
    from workcell.scenario import CHANGED_SCENARIO

    executor = Executor(load_scenario(CHANGED_SCENARIO), JointPlan({}), realtime_rate=1.0)
    assert executor.advance_to(0.3)
    time.sleep(1.0)  # a go-ahead awaited
    start = time.perf_counter()
    assert executor.advance_to(1.3)
    assert time.perf_counter() - start >= 0.9  # one simulated second took a wall second, not none


def test_the_name_cards_go_with_the_view_that_drew_them(tmp_path):
    """A station open all day makes a view per run: each view's card files are its own,
    in a temporary folder that goes once the view does."""
    import gc

    from pydrake.geometry import Meshcat, MeshcatParams

    from lfd.cell_view import CellView

    meshcat = Meshcat(MeshcatParams(host="localhost", port=None))
    view = CellView(meshcat, {"top_part": (0.8, 0.2, 0.2, 1.0)},
                    {"tool_case": PartPlace(x_m=0.5, y_m=0.1, z_m=0.05, yaw_deg=0.0)})
    folder = Path(view._card_folder.name)
    assert sorted(p.name for p in folder.iterdir()) == ["card_0.obj", "card_1.obj", "lfd_labels.mtl", "lfd_labels.png"]
    view.decorate({"top_part": PartPlace(x_m=0.4, y_m=0.0, z_m=0.1, yaw_deg=0.0)})
    assert meshcat.HasPath("/lfd_labels/top_part") and meshcat.HasPath("/lfd_labels/tool_case__obstacle_")
    del view
    gc.collect()
    assert not folder.exists()
