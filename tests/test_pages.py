"""The pages a person reads, in a real browser: headless Chromium (Debian's package)
driven by Selenium through Debian's chromedriver."""

import json
import time
from pathlib import Path

import pytest

from tests.waiting import until

pytestmark = pytest.mark.slow

CHROMIUM, CHROMEDRIVER = Path("/usr/bin/chromium"), Path("/usr/bin/chromedriver")


@pytest.fixture(scope="module")
def browser():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    assert CHROMIUM.exists() and CHROMEDRIVER.exists(), "apt-get install chromium chromium-driver (.ci/run does)"
    options = webdriver.ChromeOptions()
    options.binary_location = str(CHROMIUM)
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--use-gl=swiftshader",
                 "--enable-unsafe-swiftshader", "--disable-quic", "--no-first-run", "--disable-sync",
                 "--disable-background-networking", "--disable-component-update", "--window-size=1400,1000"):
        options.add_argument(flag)
    driver = webdriver.Chrome(service=Service(str(CHROMEDRIVER)), options=options)
    yield driver
    driver.quit()


@pytest.fixture(scope="module")
def plan_folder(first_run):
    """The plan ``lfd run --yes`` verified and executed."""
    folder, run = first_run
    assert run.returncode == 0, run.stderr[-2000:]
    return folder / "out" / "plan"


@pytest.mark.long
def test_the_preview_plays_the_plan_with_its_controls_open(browser, plan_folder, tmp_path):
    browser.get((plan_folder / "preview.html").as_uri())
    assert browser.title.startswith("Preview of the verified plan: changed.yaml")
    played = "Math.max(0, ...viewer.animator.actions.map(a => a.time))"  # seconds into the motion
    started = f"return typeof viewer !== 'undefined' && viewer.animator && {played}"
    first = until(lambda: browser.execute_script(started), "the animation started", timeout=120)
    banner = browser.find_element("id", "lfd-timeline").text
    time.sleep(2.0)  # the animation plays on meanwhile
    later = browser.execute_script(f"return {played}")
    assert later > first + 1.0  # the animation plays
    assert browser.find_element("id", "lfd-timeline").text != banner
    # Where the animation is when first seen depends on how fast the page loaded: the banner
    # names what plays then, a subtask of the plan (its arm, part and action) or the rest.
    subtasks = ("left_1: left arm, top_part", "right_1: right arm, black_part", "left_2: left arm, left_side_part",
                "right_2: right arm, right_side_part")
    assert banner.startswith("t = ") and (any(s in banner for s in subtasks) or "at rest" in banner), banner
    closers = [e.text for e in browser.find_elements("css selector", ".dg.main .close-button")]
    assert "Close Controls" in closers  # the controls are open
    assert browser.find_element("xpath", "//li[contains(., 'Animations')]").is_displayed()
    legend = browser.find_element("id", "lfd-legend").text
    assert "tool_case (obstacle)" in legend and "black_part" in legend
    browser.save_screenshot(str(tmp_path / "preview.png"))
    assert (tmp_path / "preview.png").stat().st_size > 50_000


def test_the_report_opens_with_the_summary_and_what_was_executed(browser, plan_folder, tmp_path):
    browser.get((plan_folder / "report.html").as_uri())
    summary = browser.find_element("id", "summary-facts").text
    assert "PASSED" in summary and "changed.yaml" in summary and "model" in summary
    assert "gripper suction_cup: one round 40 mm vacuum cup, 88 N" in summary
    assert "success: 4 of 4 parts at their goal, 4 fastened, 0 unintended contacts" in summary
    execution = browser.find_element("id", "execution")
    assert execution.is_displayed() and execution.text == "Executed in the simulator"
    placement = json.loads((plan_folder / "verification.json").read_text())["execution"]["placement"]
    page = browser.find_element("tag name", "body").text
    for part, p in placement.items():
        assert f"{part} {p['demonstrated_mm']:.2f} {p['demonstrated_deg']:.2f}" in page
    links = {a.text: a.get_attribute("href") for a in browser.find_elements("css selector", "p.links a")}
    assert set(links) == {"the motion (preview)", "learning report", "the run's record"}
    assert links["learning report"].endswith("/out/learning.html")
    assert len(browser.find_elements("tag name", "img")) == 4  # a figure per subtask
    browser.save_screenshot(str(tmp_path / "report.png"))
