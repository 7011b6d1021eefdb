"""The cell's wait for the go-ahead after a subtask: a browser that is still there is not
taken for gone because the simulation held up the answers to its polls."""

import threading
import time

from lfd.station.session import Control, StationOptions, StationSession


def _waiting_session(tmp_path, timeout: float) -> tuple:
    session = StationSession(StationOptions(out=str(tmp_path / "out")))
    session.control = Control(timeout=timeout)
    assert session.control.take("the driver")
    session.set_state(stage="waiting")
    answers: list = []
    return session, answers, threading.Thread(target=lambda: answers.append(session.wait_for_go_ahead()))


def test_a_browser_whose_last_poll_is_older_than_the_timeout_still_gives_the_go_ahead(tmp_path):
    session, answers, waiter = _waiting_session(tmp_path, timeout=0.5)
    time.sleep(0.7)  # a subtask ran: no poll was answered for longer than the timeout
    assert not session.control.alive()
    waiter.start()
    time.sleep(0.35)  # past the cell's first look at the control (0.2 s), within the timeout
    session.control.seen("the driver")  # the poll that waited behind the simulation is answered
    assert session.command("continue") is None
    waiter.join(timeout=5)
    assert answers == ["continue"]


def test_a_browser_that_went_away_is_gone_a_timeout_after_the_cell_began_to_wait(tmp_path):
    session, answers, waiter = _waiting_session(tmp_path, timeout=0.5)
    time.sleep(0.7)
    start = time.monotonic()
    waiter.start()
    waiter.join(timeout=5)
    assert answers == ["gone"] and time.monotonic() - start >= 0.5
