"""After Stop: the arm brought back along the way it came, the rest of the order planned
again from the cell as it is, and executed on to the end, through the commands the
browser sends (the station's own session, in this process)."""

import json
import shutil
import time

import pytest

from lfd.station.session import StationOptions, StationSession

pytestmark = [pytest.mark.slow, pytest.mark.long]

_TIMEOUT_S = 600.0


def _wait(session: StationSession, *stages: str) -> dict:
    deadline = time.monotonic() + _TIMEOUT_S
    while time.monotonic() < deadline:
        state = session.state()
        assert state["stage"] != "error", state["error"]
        if state["stage"] in stages:
            return state
        time.sleep(0.02)
    raise AssertionError(f"the station never reached {stages}: it is {session.state()['stage']}")


def _back_at_rest(session: StationSession) -> dict:
    """The stop's summary once the way back is over (its headline says what it did)."""
    deadline = time.monotonic() + _TIMEOUT_S
    while time.monotonic() < deadline:
        state = session.state()
        if state["stage"] == "stopped" and "; then " in state["execution"]["stop"]["headline"]:
            return state["execution"]["stop"]
        time.sleep(0.02)
    raise AssertionError("the arm never came back")


def _send(session: StationSession, name: str, arguments: dict | None = None) -> None:
    refused = session.command(name, arguments)
    assert refused is None, refused


def _stop_during(session: StationSession, action: str) -> None:
    """Stop pressed once the simulator is in ``action`` of the first subtask."""
    deadline = time.monotonic() + _TIMEOUT_S
    while time.monotonic() < deadline:
        execution = session.state()["execution"] or {}
        k = execution.get("segment")
        if k is not None and execution["timeline"][k]["action"] == action:
            _send(session, "stop")
            return
        time.sleep(0.005)
    raise AssertionError(f"execution never reached {action}")


@pytest.fixture(scope="module")
def station(nine_demos, tmp_path_factory):
    """One station for the module's runs (each test starts a new run)."""
    folder = tmp_path_factory.mktemp("station_stop")
    shutil.copy(nine_demos, folder / "lfd.db")
    session = StationSession(StationOptions(db=str(folder / "lfd.db"), out=str(folder / "out"), realtime_rate=0.0))
    session.start()
    yield session, folder
    session.shutdown()


def _learned_order_verified(session: StationSession) -> None:
    """A new run (unless this is the station's first), the learned order planned."""
    state = _wait(session, "choose", "done")
    if state["stage"] == "done":
        _send(session, "new_run")
        while session.state()["stage"] != "choose" or session.state()["run"]["id"] == state["run"]["id"]:
            assert session.state()["stage"] != "error", session.state()["error"]
            time.sleep(0.02)
        state = session.state()
    _send(session, "order", {"sequence_id": next(o["id"] for o in state["orders"] if o["learned"])})
    _wait(session, "verified")


def _stopped_during(session: StationSession, action: str) -> dict:
    """The learned order executed and Stop pressed in ``action`` of its first subtask:
    the stop's summary."""
    _learned_order_verified(session)
    _send(session, "execute")
    _stop_during(session, action)
    return _wait(session, "stopped")["execution"]["stop"]


def test_a_part_stopped_on_its_cup_is_put_back_and_the_order_goes_on_from_there(station):
    session, folder = station
    stop = _stopped_during(session, "carry")
    assert stop["subtask"] == "left_1" and stop["held"] == [{"arm": "left", "part": "top_part"}]
    assert [a["command"] for a in stop["actions"]] == ["come_back", "end_run"]
    assert stop["actions"][0]["label"] == "Put top_part back where it was taken, the left arm to rest"
    _send(session, "plan_rest")  # not offered: the arm is not at rest yet
    deadline = time.monotonic() + 30
    while session.state()["refusal"] is None and time.monotonic() < deadline:
        time.sleep(0.02)
    state = session.state()
    assert state["stage"] == "stopped" and "bring it back first" in state["refusal"]["reason"]

    _send(session, "come_back")
    stop = _back_at_rest(session)
    assert "top_part is put back where the left arm took it" in stop["headline"], stop["headline"]
    assert stop["arms"] == ["both arms at rest"] and stop["held"] == []
    put_back_mm = float(stop["headline"].split("took it (")[1].split(" mm")[0])
    assert put_back_mm < 2.0  # where the camera saw it, within what planning allows for
    assert [a["command"] for a in stop["actions"]] == ["plan_rest", "end_run"]

    _send(session, "plan_rest")
    state = _wait(session, "verified")
    assert state["plan"]["order"] == ["left_1", "right_1", "left_2", "right_2"] and state["plan"]["passed"]
    _send(session, "execute")
    for _ in range(3):
        waiting_for = _wait(session, "waiting")["execution"]["waiting_for"]
        _send(session, "continue")
        while session.state()["execution"]["waiting_for"] == waiting_for:
            time.sleep(0.02)
    _wait(session, "rate")
    _send(session, "feedback", {"positive": True, "comment": ""})
    _wait(session, "done")
    execution = json.loads((folder / "out" / "run.json").read_text())["execution"]
    assert execution["success"] and not execution["collisions"]
    assert all(p["fastened"] and p["position_mm"] < 5.0 for p in execution["placement"].values())
    assert len(execution["placement"]) == 4
    assert "top_part is put back" in execution["carried_on_after_stop"][0]


def test_a_stop_after_the_release_retreats_fastens_the_part_and_plans_only_the_rest(station):
    session, folder = station
    stop = _stopped_during(session, "retreat")
    assert stop["actions"][0] == {"command": "come_back",
                                  "label": "Let the left arm retreat to rest (top_part stays placed)"}
    _send(session, "come_back")
    stop = _back_at_rest(session)
    assert "top_part stays where it was placed (fastened to the base)" in stop["headline"], stop["headline"]
    assert stop["done"] == ["left_1"] and stop["not_done"] == ["right_1", "left_2", "right_2"]
    _send(session, "plan_rest")
    state = _wait(session, "verified")
    assert state["plan"]["order"] == ["right_1", "left_2", "right_2"]
    _send(session, "end_run")
    _wait(session, "done")
    run = json.loads((folder / "out" / "run.json").read_text())
    assert run["stage"] == "interrupted" and run["interrupted_by"] == "Stop pressed"
    assert run["rest_of_order"]["fastened_before"] == ["top_part"]
