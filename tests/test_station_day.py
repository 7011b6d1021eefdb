"""The station as a collaborator sees it through a day's runs: two whole runs driven in
Chromium at 1600 x 1000, and at each step what is on the screen, not only in the state.

With ``LFD_STATION_PICTURES=FOLDER`` the pictures of every step are written there as
small PNGs (docs/images/station_*.png are these)."""

import json
import os
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from tests.test_station import Station, _stage, _take_control, _wait, browser, trained  # noqa: F401 (fixtures)
from tests.waiting import until

pytestmark = pytest.mark.slow

RATE = 1.5  # the chosen real-time rate: the whole first run takes some 42 s of wall time
WIDTH, HEIGHT = 1600, 1000
_PICTURE_WIDTH = 1000  # px: the pictures in the docs


def _screen(driver) -> None:
    """The page's viewport exactly 1600 x 1000 (the window's own size includes no toolbar)."""
    driver.execute_cdp_cmd("Emulation.setDeviceMetricsOverride",
                           {"width": WIDTH, "height": HEIGHT, "deviceScaleFactor": 1, "mobile": False})


def _seen(driver, element_id: str) -> str:
    """The element's text, asserted shown whole inside the viewport without scrolling."""
    box = driver.execute_script(
        "const e = document.getElementById(arguments[0]), r = e.getBoundingClientRect();"
        "return [r.left, r.top, r.right, r.bottom, innerWidth, innerHeight, scrollY, e.innerText];", element_id)
    left, top, right, bottom, width, height, scrolled, words = box
    assert right > left and bottom > top, f"#{element_id} is not shown"
    assert left >= 0 and top >= 0 and right <= width and bottom <= height and scrolled == 0, \
        f"#{element_id} is not inside the {width} x {height} viewport: {box}"
    return words


def _snapshot(driver, *element_ids: str) -> dict:
    """At one instant: the page's stage and, for each element, its text if it is shown whole
    inside the viewport (else None). One question to the page: a browser drawing 3-D on
    the CPU of a busy machine answers each one late."""
    return driver.execute_script(
        "const out = {stage: state && state.stage, simulated_s: state && state.execution && state.execution.simulated_s};"
        "for (const id of arguments) { const e = document.getElementById(id); if (!e) { out[id] = null; continue; }"
        "  const r = e.getBoundingClientRect();"
        "  const inside = r.width > 0 && r.height > 0 && r.left >= 0 && r.top >= 0 && r.right <= innerWidth"
        "    && r.bottom <= innerHeight && scrollY === 0;"
        "  out[id] = inside ? e.innerText : null; }"
        "return out;", *element_ids)


def _answer(driver, element_id: str) -> str:
    """The answer the server gives once it has (the element is empty until then), seen."""
    until(lambda: driver.find_element("id", element_id).text, f"an answer in #{element_id}")
    return _seen(driver, element_id)


def _state(driver, expression: str):
    return driver.execute_script(f"return state && {expression}")


def _picture(driver, name: str, folder: Path) -> None:
    path = folder / f"station_{name}.png"
    driver.save_screenshot(str(path))
    wanted = os.environ.get("LFD_STATION_PICTURES")
    if wanted:
        from PIL import Image

        with Image.open(path) as picture:
            small = picture.convert("RGB").resize((_PICTURE_WIDTH, round(picture.height * _PICTURE_WIDTH / picture.width)),
                                                  Image.LANCZOS)
            small.save(Path(wanted) / path.name, optimize=True)


def _shown_position(driver, part: str) -> list:
    """Where the live 3-D view draws ``part`` now (world frame, m), read in its own page."""
    driver.switch_to.frame(driver.find_element("id", "cell"))
    try:
        return driver.execute_script(
            "const node = viewer.scene_tree.find(['drake', 'visualizer', arguments[0], arguments[0]]);"
            "node.object.updateMatrixWorld(true); const m = node.object.matrixWorld.elements;"
            "return [m[12], -m[14], m[13]];", part)  # three.js's world is y up: (x, z, -y) of Drake's
    finally:
        driver.switch_to.default_content()


LAGS: list = []  # s from "fastened" on the page to the part in its place in the browser's view


def _assert_fastened_in_view(driver) -> None:
    """The page says the last part is fastened: the view has it where the simulator
    measured it, at its goal (the scene table's row after the subtask), not where it lay.

    The station says so only once meshcat has sent the browser every message
    (``Meshcat.Flush``); a browser drawing 3-D on a busy CPU may take a while longer to
    take them in, so the view is asked until it shows the part there (the wait kept in
    ``LAGS``)."""
    said = time.monotonic()
    done = _state(driver, "state.execution.done")[-1]
    assert done["fastened"]
    row = next(r for r in _state(driver, "state.scene.parts") if r["name"] == done["part"])

    def in_place():
        x, y, _ = _shown_position(driver, done["part"])
        return abs(x - row["x_m"]) < 0.002 and abs(y - row["y_m"]) < 0.002

    until(in_place, f"{done['part']} in its place in the 3-D view", timeout=60, every=0.2)
    LAGS.append(round(time.monotonic() - said, 2))


def _shown_time(driver) -> float:
    return float(_seen(driver, "sim-time").split()[2])


def _assert_paced(driver) -> None:
    """The simulated time on the screen advances at the chosen rate, within 10 %, over the
    first subtask (by the page's own clock at each time it showed one; the slope of a line
    fitted through them, from 1.5 s after the first was shown: as execution begins the
    browser loads the cell's every mesh again and its first polls come late, then all at
    once); or, on a machine too busy to keep that rate, the page said so all along
    ("cannot keep up") most of the time."""
    _wait(driver, "waiting")
    shown = [(t, sim, behind) for t, sim, behind in driver.execute_script("return shownTimes") if sim > 0.5]
    shown = [s for s in shown if s[0] >= shown[0][0] + 1.5]
    (wall0, _, _), (wall1, _, _) = shown[0], shown[-1]
    assert wall1 - wall0 >= 3.0 and len(shown) >= 3, f"the first subtask shown for {wall1 - wall0:.1f} s: {shown}"
    walls, sims = np.array([s[0] for s in shown]), np.array([s[1] for s in shown])
    rate = float(np.polyfit(walls, sims, 1)[0])
    if rate == pytest.approx(RATE, rel=0.1):
        return
    said = sum(behind for _, _, behind in shown)
    assert rate < RATE and said >= len(shown) / 2, f"the shown time advanced at {rate:.2f}x, not {RATE}x: {shown}"


def _stop_while_carrying(url: str, driver) -> None:
    """Stop pressed while the arm carries its part: watched and sent through the API with
    the page's own cookie (the page, drawing 3-D on a busy CPU, may take seconds to take a
    click, and the carry lasts about three)."""
    cookie = "; ".join(f"{c['name']}={c['value']}" for c in driver.get_cookies())

    def ask(path, method="GET"):
        request = urllib.request.Request(url + path, method=method, data=b"{}" if method == "POST" else None,
                                         headers={"Cookie": cookie, "Content-Type": "application/json"})
        return json.loads(urllib.request.urlopen(request).read())

    def carrying():
        execution = ask("api/state")["execution"]
        segment = None if not execution or execution.get("segment") is None else execution["timeline"][execution["segment"]]
        return segment is not None and segment["action"] == "carry"

    until(carrying, "the left arm carrying the top part", timeout=120, every=0.05)
    assert ask("api/command/stop", "POST") == {"accepted": "stop"}


@pytest.mark.long
def test_two_runs_as_a_collaborator_sees_them(trained, browser, tmp_path):  # noqa: F811 (fixtures)
    station = Station(trained, realtime_rate=RATE)
    try:
        page = browser()
        _screen(page)
        # The page as localhost, its 3-D view on 127.0.0.1: another site, so Chromium draws the
        # view in a process of its own and the page answers while the view draws on the CPU.
        page.get(station.url.replace("127.0.0.1", "localhost"))
        _wait(page, "choose")
        _take_control(page)
        assert "Which order" in _seen(page, "question") and _seen(page, "plan")
        scene = page.find_element("id", "scene").text
        assert "tool_case (obstacle)" in scene and "obstacle 1" not in scene  # the preview legend's name
        colours = {r["name"]: r["colour"] for r in _state(page, "state.scene.parts")}
        assert len(set(colours.values())) == len(colours), colours  # one colour per part
        _picture(page, "1_choose", tmp_path)

        # A typed order: refused first (the answer beside the button), then planned and shown as planned.
        page.find_element("id", "compose").send_keys("right_1, left_1, right_1")
        page.find_element("id", "plan").click()
        assert "appears twice" in _answer(page, "refusal")
        page.find_element("id", "compose").clear()
        page.find_element("id", "compose").send_keys("right_1, left_1, left_2, right_2")
        page.find_element("id", "plan").click()
        assert _wait(page, "verified", "refused") == "verified"
        assert "Execute" in _seen(page, "question") and _seen(page, "execute")
        assert page.find_elements("css selector", "input[name=order]:checked") == []  # the learned one is not it
        assert "(the order typed)" in page.find_element("id", "planned").text
        time.sleep(2)  # the preview drawn
        _picture(page, "2_verified", tmp_path)

        page.find_element("id", "execute").click()
        seen = until(lambda: (lambda at: at["stage"] == "executing" and (at["simulated_s"] or 0) > 1 and at)(
            _snapshot(page, "question", "stop", "doing", "sim-time")), "the first subtask under way", timeout=120)
        assert seen["question"].startswith("Executing right_1") and seen["stop"] == "Stop", seen
        assert seen["doing"].startswith("right_1: ") and seen["sim-time"].startswith("t = "), seen
        _picture(page, "3_executing", tmp_path)
        _assert_paced(page)
        for k, following in enumerate(["left_1", "left_2", "right_2"]):
            _wait(page, "waiting")
            words = _seen(page, "waiting")
            assert "is fastened" in words and f"Next: {following}" in words and "give the go-ahead" in words
            assert _seen(page, "continue") == f"Continue with {following}"
            _assert_fastened_in_view(page)
            assert page.find_element("css selector", f"#timeline .tl-subtask.next[data-subtask={following}]")
            if k == 0:
                time.sleep(1)  # the yellow marks drawn
                _picture(page, "4_go_ahead", tmp_path)
            waiting_for = _state(page, "state.execution.waiting_for")
            page.find_element("id", "continue").click()
            until(lambda: _state(page, "state.execution.waiting_for") != waiting_for, f"the go-ahead for {following}")
        _wait(page, "rate")
        _assert_fastened_in_view(page)
        assert "Every subtask done" in _seen(page, "question") and _seen(page, "rate") and "positive" in _seen(page, "feedback-section")
        rows = {r["name"]: r for r in _state(page, "state.scene.parts")}
        assert rows["black_part"]["x_m"] > 0.9  # the table follows the run: on the base, not where it lay
        page.find_element("id", "rate").click()
        assert "choose positive or negative first" in _answer(page, "feedback-refusal")
        _picture(page, "5_rate", tmp_path)
        page.find_element("id", "positive").click()
        page.find_element("id", "rate").click()
        _wait(page, "done")
        assert "stored positive feedback" in _answer(page, "answer") and _seen(page, "new-run")
        _picture(page, "6_done", tmp_path)

        # The second run: the learned order, Stop while the left arm carries the top part.
        page.find_element("id", "new-run").click()
        _wait(page, "choose")
        learned = next(o["id"] for o in _state(page, "state.orders") if o["learned"])
        page.find_element("css selector", f"input[name=order][value='{learned}']").click()
        page.find_element("id", "plan").click()
        _wait(page, "verified")
        page.find_element("id", "execute").click()
        _stop_while_carrying(station.url, page)
        _wait(page, "stopped")
        headline = _seen(page, "question")
        assert "Stop pressed during left_1" in headline and "cup holds top_part" in headline, headline
        summary = page.find_element("id", "stop-summary").text
        assert "the left arm stopped where it was" in summary and "New run" in summary and _seen(page, "new-run")
        assert _seen(page, "come-back") == "Put top_part back where it was taken, the left arm to rest"
        assert _seen(page, "end-run") and not page.find_element("id", "plan-rest").is_displayed()
        time.sleep(1)
        _picture(page, "7_stopped", tmp_path)
        # Back along the way it came: the part put back, then the rest planned from here.
        page.find_element("id", "come-back").click()
        until(lambda: "; then " in _state(page, "state.execution.stop.headline") and _stage(page) == "stopped",
              "the arm back at rest")
        headline = _seen(page, "question")
        assert "top_part is put back where the left arm took it" in headline, headline
        assert _seen(page, "plan-rest").startswith("Plan the rest from here: left_1, right_1")
        time.sleep(1)
        _picture(page, "8_put_back", tmp_path)
        page.find_element("id", "plan-rest").click()
        _wait(page, "verified")
        assert _seen(page, "execute") and _seen(page, "end-run")
        assert "the rest from here" in page.find_element("id", "planned").text
        page.find_element("id", "end-run").click()
        _wait(page, "done")
        assert "recorded as interrupted" in _seen(page, "question") or "stopped" in _seen(page, "question")
        print(f"the view showed each fastened part in its place {LAGS} s after the page said so")
    finally:
        station.stop()
