"""The collaborator's station, driven in a real browser (Debian's Chromium through
Selenium) and through its HTTP API, against a real server process and database."""

import http.cookiejar
import json
import re
import shutil
import signal
import sqlite3
import subprocess
import time
import urllib.request

import pytest

from tests.conftest import LFD
from tests.waiting import until
from workcell.scenario import CHANGED_SCENARIO

pytestmark = pytest.mark.slow


@pytest.fixture
def trained(first_run, tmp_path):
    """A copy of the first run's database: its demos, its model, the learned order rated positive."""
    shutil.copy(first_run[0] / "lfd.db", tmp_path / "lfd.db")
    return tmp_path


class Station:
    """``lfd station`` in its own process, on a free port."""

    def __init__(self, folder, *options, realtime_rate: float = 0):
        self.folder = folder
        self.process = subprocess.Popen(LFD + ["station", "--realtime-rate", str(realtime_rate), *map(str, options)],
                                        cwd=folder,
                                        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        line = self.process.stdout.readline()
        found = re.search(r"station at (http://127\.0\.0\.1:\d+/)", line)
        assert found, line + self.process.stderr.read()
        self.url = found.group(1)

    def stop(self, sig=signal.SIGINT):
        self.process.send_signal(sig)
        self.process.wait(timeout=60)


class Client:
    """A browser's side of the API, with its own cookie."""

    def __init__(self, url):
        self.url = url
        self.opener = urllib.request.build_opener(urllib.request.HTTPCookieProcessor(http.cookiejar.CookieJar()))
        self.opener.open(url).read()

    def state(self) -> dict:
        return json.loads(self.opener.open(self.url + "api/state").read())

    def post(self, path, body=None, method="POST"):
        request = urllib.request.Request(self.url + path, data=json.dumps(body or {}).encode(), method=method,
                                         headers={"Content-Type": "application/json"})
        try:
            return 200, json.loads(self.opener.open(request).read())
        except urllib.error.HTTPError as err:
            return err.code, json.loads(err.read())

    def go_ahead(self) -> None:
        """Continue, and the cell seen to take it: it no longer waits for that subtask (a
        wait for the next "waiting" could otherwise see this one)."""
        waiting_for = self.state()["execution"]["waiting_for"]
        assert self.post("api/command/continue")[0] == 200
        until(lambda: self.state()["execution"]["waiting_for"] != waiting_for, f"the go-ahead for {waiting_for}")

    def wait(self, *stages, timeout=400) -> dict:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            state = self.state()
            if state["stage"] in stages:
                return state
            assert state["stage"] != "error", state["error"]
            time.sleep(0.3)
        raise AssertionError(f"the station never reached {stages}: {self.state()['stage']}")


def _database(folder):
    connection = sqlite3.connect(folder / "lfd.db")
    connection.row_factory = sqlite3.Row
    return connection


@pytest.fixture
def browser():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    from tests.test_pages import CHROMEDRIVER, CHROMIUM

    options = webdriver.ChromeOptions()
    options.binary_location = str(CHROMIUM)
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--use-gl=swiftshader",
                 "--enable-unsafe-swiftshader", "--disable-quic", "--no-first-run", "--disable-sync",
                 "--disable-background-networking", "--disable-component-update", "--window-size=1500,950"):
        options.add_argument(flag)
    drivers = []

    def open_one():
        drivers.append(webdriver.Chrome(service=Service(str(CHROMEDRIVER)), options=options))
        return drivers[-1]

    yield open_one
    for driver in drivers:
        if driver.service.process is not None and driver.service.process.poll() is None:  # not closed by the test
            driver.quit()


def _stage(driver):
    return driver.execute_script("return state && state.stage")


def _wait(driver, *stages, timeout=400):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        stage = _stage(driver)
        if stage in stages:
            return stage
        time.sleep(0.3)
    raise AssertionError(f"the page never reached {stages}: {_stage(driver)}")


def _text(driver, element_id):
    """The element's text once it has one (a refusal appears when the server answers)."""
    return until(lambda: driver.find_element("id", element_id).text, f"text in #{element_id}")


def _go_ahead(driver):
    """Continue pressed, and the cell seen to take it (see :meth:`Client.go_ahead`)."""
    waiting_for = driver.execute_script("return state.execution.waiting_for")
    driver.find_element("id", "continue").click()
    until(lambda: driver.execute_script("return state.execution.waiting_for") != waiting_for,
          f"the go-ahead for {waiting_for}")


def _take_control(driver):
    driver.find_element("id", "take").click()
    until(lambda: "You drive the cell" in driver.find_element("id", "banner").text, "control of the cell", timeout=10)


@pytest.mark.long
def test_a_whole_session_in_the_browser(trained, browser):
    """A suggested order, planned, watched, executed with the go-ahead after each
    subtask, rated negative with a comment: all of it in the robot database, and the
    order no longer offered. A second browser watches and cannot take over."""
    station = Station(trained)
    try:
        page = browser()
        page.get(station.url)
        _wait(page, "choose")
        _take_control(page)
        watcher = Client(station.url)
        code, answer = watcher.post("api/control")
        assert code == 409 and "another browser drives the cell" in answer["reason"]
        assert watcher.post("api/command/execute")[0] == 409
        page.find_element("id", "compose").send_keys("right_1, left_1, right_1")  # a bad order first
        page.find_element("id", "plan").click()
        assert "appears twice" in _text(page, "refusal")
        page.find_element("id", "compose").clear()
        page.find_element("id", "compose").send_keys("right_1, left_1, left_2, right_2")
        page.find_element("id", "plan").click()
        shown = set()  # the progress bar's labels while it plans
        while _stage(page) in ("choose", "planning"):
            shown.add(page.find_element("id", "progress-label").text)
            time.sleep(0.05)
        assert any(re.fullmatch(r"(planned \w+ \(IK, timing\)|verified \w+) \([1-8]/8\)", label) for label in shown), shown
        assert _wait(page, "verified", "refused") == "verified"
        assert "PASSED" in page.find_element("id", "verdict").text
        preview = page.find_element("id", "preview")  # shown in the 3-D pane in place of the live cell
        assert preview.is_displayed() and "/plan/preview.html?" in preview.get_attribute("src")
        assert "mm (" in page.find_element("id", "verdicts").text  # clearance with the pair named
        # Each subtask's clearance in transit apart from the approaches, the margin beside each.
        header = page.find_element("css selector", "#verdict-section thead").text
        assert "clearance in transit" in header and "at the grasp" in header and "at the release" in header
        # (read at once: the page renders the table afresh at every poll)
        rows = page.execute_script("return [...document.querySelectorAll('#verdicts tr')].map(r => r.innerText)")
        assert len(rows) == 4 and all(re.search(r"mm \(required > 0 mm\) to the \w+", r) for r in rows), rows
        assert all(r.count("(required > 0 mm)") == 3 for r in rows), rows
        page.find_element("id", "execute").click()
        for _ in range(3):
            _wait(page, "waiting")
            assert "give the go-ahead" in page.find_element("id", "waiting").text
            _go_ahead(page)
        _wait(page, "rate")
        assert len(page.find_elements("css selector", "#executed li")) == 4
        page.find_element("id", "negative").click()
        page.find_element("id", "comment").send_keys("two\nlines")  # refused: the page says why, nothing stored
        page.find_element("id", "rate").click()
        assert "printable characters" in _text(page, "feedback-refusal") and _stage(page) == "rate"
        page.find_element("id", "comment").clear()
        page.find_element("id", "comment").send_keys("the black part first hides the top part")
        page.find_element("id", "rate").click()
        _wait(page, "done")
        offered = [o["order"] for o in watcher.state()["orders"]]
        assert offered == [["left_1", "right_1", "left_2", "right_2"]]  # the rated-negative order is gone
    finally:
        station.stop()
    with _database(trained) as db:
        run = db.execute("SELECT * FROM runs ORDER BY id DESC").fetchone()
        assert run["stage"] == "executed"
        assert json.loads(run["executed"]) == ["right_1", "left_1", "left_2", "right_2"]
        order = db.execute("SELECT * FROM sequences WHERE id = ?", (run["sequence_id"],)).fetchone()
        assert order["source"] == "suggested" and json.loads(order["subtask_order"])[0] == "right_1"
        rating = db.execute("SELECT positive, comment FROM feedback WHERE sequence_id = ?", (order["id"],)).fetchall()
        assert [tuple(r) for r in rating] == [(0, "the black part first hides the top part")]
    placement = json.loads((trained / "out" / "run.json").read_text())["execution"]["placement"]
    assert all(p["fastened"] and p["at_goal"] for p in placement.values())


@pytest.mark.long
def test_a_closed_tab_and_a_killed_server_stop_the_run_and_the_next_session_says_how_far(trained, browser):
    station = Station(trained)
    page = browser()
    page.get(station.url)
    _wait(page, "choose")
    _take_control(page)
    page.find_element("id", "plan").click()  # the order on offer: the learned one
    _wait(page, "verified")
    page.find_element("id", "execute").click()
    _wait(page, "executing")
    page.quit()  # the tab closes while the first subtask runs
    watcher = Client(station.url)
    state = watcher.wait("done", timeout=60)
    assert state["execution"]["reason"] == "the driving browser went away"
    with _database(trained) as db:
        run = db.execute("SELECT * FROM runs ORDER BY id DESC").fetchone()
        assert run["stage"] == "interrupted" and json.loads(run["executed"]) == ["left_1"]
        assert json.loads(run["summary"])["execution"]["placement"]["top_part"]["fastened"]
    # Another browser takes over, runs again, and the server is killed while it executes.
    assert watcher.post("api/control")[0] == 200
    assert watcher.post("api/command/new-run")[0] == 200
    watcher.wait("choose")
    learned = next(o["id"] for o in watcher.state()["orders"] if o["learned"])
    watcher.post("api/command/order", {"sequence_id": learned})
    watcher.wait("verified")
    watcher.post("api/command/execute")
    watcher.wait("waiting")
    watcher.post("api/command/continue")
    watcher.wait("executing")
    station.stop(signal.SIGKILL)
    restarted = Station(trained)
    try:
        driver = Client(restarted.url)
        earlier = driver.wait("choose")["earlier"]
        assert len(earlier) == 1 and "did not finish: it stopped while executing (executed: left_1)" in earlier[0]
        # Stop while the first subtask moves: a protective stop where the arm is.
        assert driver.post("api/control")[0] == 200
        driver.post("api/command/order", {"sequence_id": learned})
        driver.wait("verified")
        driver.post("api/command/execute")
        driver.wait("executing")
        assert driver.post("api/command/stop")[0] == 200
        execution = driver.wait("stopped", timeout=60)["execution"]
        assert execution["reason"] == "Stop pressed" and execution["halted_during"] == "left_1"
        assert execution["done"] == [] and execution["stop"]["subtask"] == "left_1"
        driver.post("api/command/new-run")
        driver.wait("choose")
    finally:
        restarted.stop(signal.SIGTERM)  # a service manager stops it as Ctrl-C does
    with _database(trained) as db:
        runs = db.execute("SELECT stage, executed, summary FROM runs ORDER BY id").fetchall()[-4:]
        # The last run was perceived, never executed: the shutdown records it declined, not interrupted.
        assert [r["stage"] for r in runs] == ["interrupted"] * 3 + ["declined"]
        assert [json.loads(r["executed"]) for r in runs] == [["left_1"], ["left_1"], [], []]
        assert json.loads(runs[2]["summary"])["interrupted_by"] == "Stop pressed"
        assert json.loads(runs[3]["summary"])["ended_by"] == "the station was shut down"


@pytest.mark.long
def test_the_station_from_a_bag_places_the_parts_as_lfd_run_does(first_run, trained):
    """The same seeded scene recorded as a camera bag (32FC1 depth, raw colour: the live
    picture bit for bit) and given to ``lfd station --bag``; the learned order: the same
    placements as ``lfd run --yes`` from the live camera, and the plan records the bag."""
    bag = trained / "scene"
    recorded = subprocess.run(LFD + ["scene", "record-bag", "--scenario", str(CHANGED_SCENARIO), "--out", str(bag)],
                              cwd=trained, capture_output=True, text=True, timeout=300)
    assert recorded.returncode == 0, recorded.stderr
    station = Station(trained, "--bag", bag)
    try:
        client = Client(station.url)
        client.wait("choose")
        assert client.post("api/control")[0] == 200
        learned = next(o["id"] for o in client.state()["orders"] if o["learned"])
        client.post("api/command/order", {"sequence_id": learned})
        client.wait("verified")
        client.post("api/command/execute")
        for _ in range(3):
            client.wait("waiting")
            client.go_ahead()
        client.wait("rate")
        assert client.post("api/command/feedback", {"positive": True, "comment": "as lfd run"})[0] == 200
        client.wait("done")
    finally:
        station.stop()
    assert json.loads((trained / "out" / "plan" / "verification.json").read_text())["scene_bag"]["path"] == str(bag.resolve())
    here = json.loads((trained / "out" / "run.json").read_text())["execution"]["placement"]
    there = json.loads((first_run[0] / "out" / "run.json").read_text())["execution"]["placement"]
    assert set(here) == set(there)
    for part in here:
        assert here[part]["demonstrated_mm"] == pytest.approx(there[part]["demonstrated_mm"], abs=1e-3)
        assert here[part]["demonstrated_deg"] == pytest.approx(there[part]["demonstrated_deg"], abs=1e-3)


def test_a_plan_behind_a_tool_is_executed_only_once_the_person_says_the_space_is_clear(trained, browser, tmp_path):
    """behind_a_tool.yaml: right_1 passes behind a 30 cm toolbox, where the camera cannot
    see. The verified plan says so beside the verdict; Execute stays disabled until the
    person ticks that they looked, and the API refuses it without that answer too; once
    ticked, it executes (the execution itself is the whole session's test)."""
    station = Station(trained, "--scenario", CHANGED_SCENARIO.parent / "behind_a_tool.yaml")
    try:
        page = browser()
        page.get(station.url)
        _wait(page, "choose")
        _take_control(page)
        page.find_element("id", "plan").click()
        assert _wait(page, "verified", "refused") == "verified"
        question = page.find_element("id", "hidden-space-question")
        assert question.is_displayed()
        assert "the camera cannot see (right_1 behind obstacle_0)" in question.text, question.text
        execute, tick = page.find_element("id", "execute"), page.find_element("id", "hidden-space-clear")
        assert not execute.is_enabled() and not tick.is_selected()
        page.save_screenshot(str(tmp_path / "behind_a_tool.png"))
        # The page's own session, without the answer: refused, and the plan still waits.
        refused = page.execute_script(
            "return fetch('/api/command/execute', {method: 'POST', headers: {'Content-Type': 'application/json'},"
            " body: '{}'}).then(r => r.status)")
        assert refused == 200
        until(lambda: "Look, tick that the space is clear" in page.find_element("id", "refusal").text,
              "the refusal on the page")
        assert _stage(page) == "verified"
        tick.click()
        until(lambda: execute.is_enabled(), "Execute enabled once ticked", timeout=10)
        execute.click()
        assert _wait(page, "executing", "waiting", "rate") in ("executing", "waiting", "rate")
    finally:
        station.stop()
