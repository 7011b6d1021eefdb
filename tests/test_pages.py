"""The pages a person reads, in a real browser: headless Chromium (Debian's package)
driven by Selenium through Debian's chromedriver."""

import json
import re
import time
from pathlib import Path

import pytest
from selenium.webdriver.common.action_chains import ActionChains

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
                 "--disable-background-networking", "--disable-component-update", "--window-size=1600,1000"):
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
    clearance = browser.find_element("id", "lfd-clearance").text
    assert re.search(r"Clearance in transit, to the \w+: \d+\.\d mm \(required > 0 mm\)", clearance), clearance
    assert "At the release (intended approach): " in clearance
    report = browser.find_element("id", "lfd-report")
    assert report.get_attribute("target") == "_blank"  # not inside the station's 3-D pane
    # The page's own controls: a timeline as wide as the page, each subtask a segment of it.
    bar, width = browser.execute_script("return [document.getElementById('lfd-bar').getBoundingClientRect().width,"
                                        " innerWidth]")
    assert bar > 0.95 * width
    segments = [e.get_attribute("title") for e in browser.find_elements("css selector", ".lfd-segment")]
    assert [t for t in segments if "at rest" not in t] == [
        "left_1: top_part (left arm)", "right_1: black_part (right arm)", "left_2: left_side_part (left arm)",
        "right_2: right_side_part (right arm)"]
    browser.find_element("id", "lfd-play").click()  # pause
    until(lambda: browser.find_element("id", "lfd-play").text == "play", "paused")
    jump = browser.find_element("xpath", "//button[@class='lfd-jump' and text()='right_1']")
    jump.click()
    start = float(jump.get_attribute("data-start"))
    assert browser.execute_script(f"return {played}") == pytest.approx(start, abs=0.05)
    until(lambda: "right_1: right arm, black_part" in browser.find_element("id", "lfd-timeline").text, "right_1")
    browser.find_element("id", "lfd-forward").click()
    assert browser.execute_script(f"return {played}") == pytest.approx(start + 0.5, abs=0.05)
    # Loop ticked (as it starts): played from near its end, the motion starts over and plays on.
    end = float(browser.execute_script("return viewer.animator.duration"))
    near_end = "return [viewer.animator.actions.map(a => a.time).reduce((t, u) => Math.max(t, u), 0)," \
               " document.getElementById('lfd-play').textContent]"
    bar_element = browser.find_element("id", "lfd-bar")
    ActionChains(browser).move_to_element_with_offset(bar_element, int(bar / 2) - 3, 0).click().perform()
    browser.find_element("id", "lfd-play").click()  # play
    # Started over: back before where it was played from (a slow software-drawn frame may
    # step well past the start).
    until(lambda: browser.execute_script(near_end)[0] < end - 5.0, "started over", timeout=30)
    assert browser.execute_script(near_end)[1] == "pause"
    browser.find_element("id", "lfd-loop").click()  # loop off: each action plays once
    assert browser.execute_script("return viewer.animator.actions.every(a => a.loop === 2200)")
    ActionChains(browser).move_to_element_with_offset(bar_element, int(bar / 2) - 3, 0).click().perform()
    # Played out, meshcat goes back to the start and stops; play plays it again.
    until(lambda: browser.execute_script(near_end) == [0, "play"], "played out", timeout=30)
    browser.find_element("id", "lfd-play").click()
    until(lambda: 0 < browser.execute_script(near_end)[0] < end - 1.0, "played again", timeout=30)
    assert browser.execute_script(near_end)[1] == "pause"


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
    # The scene from above, and per subtask its checks and its joints against their own limits.
    assert len(browser.find_elements("tag name", "img")) == 1 + 2 * 4
    browser.save_screenshot(str(tmp_path / "report.png"))


def test_the_reports_clearances_carry_their_unit_and_required_margin(browser, plan_folder):
    browser.get((plan_folder / "report.html").as_uri())
    labels = {row.find_element("tag name", "th").text: row.find_element("tag name", "td").text
              for row in browser.find_elements("css selector", "#summary-facts tr")}
    for group in ("obstacles", "torso", "table"):
        assert re.match(r"\d+\.\d mm \(required > 0 mm\): ", labels[f"in transit, to the {group}"]), labels
    # The tool case on the table, perceived as an obstacle: the arms' nearest pass by it.
    assert "(obstacle) at " in labels["in transit, to the obstacles"]
    assert labels["in transit, to the other arm"].startswith("> 150 mm (required > 0 mm)")
    for name in ("approach at the grasp", "approach at the release"):
        assert re.match(r"\d+\.\d mm \(required > 0 mm\): ", labels[name]), labels
    assert re.match(r"\d+\.\d mm \(", labels["smallest clearance, any pair"])
    checks = browser.find_element("id", "checks").find_element("xpath", "following-sibling::table[1]").text
    assert "each obstacle's box grown on every side" in checks and "5 mm" in checks and "0.02 m/rad" in checks
    verdicts = browser.find_element("id", "verdicts").find_element("xpath", "following-sibling::table[1]").text
    assert re.search(r"mm \(required > 0 mm\), to the (obstacles|other arm|torso|table|parts)", verdicts)
    assert "m/rad (required > 0.02)" in verdicts


def _contents_jump_to_their_sections(browser) -> None:
    """Every link of the page's contents list scrolls its section to the top (or the page to its end)."""
    links = browser.find_elements("css selector", "nav.contents a")
    for href in [a.get_attribute("href") for a in links]:
        anchor = href.rsplit("#", 1)[1]
        browser.execute_script("window.scrollTo(0, 0)")
        browser.find_element("css selector", f'nav.contents a[href="#{anchor}"]').click()
        top = browser.execute_script("return document.getElementById(arguments[0]).getBoundingClientRect().top",
                                     anchor)
        assert abs(top) < 2 or browser.execute_script(
            "return innerHeight + scrollY >= document.body.scrollHeight - 1"), (anchor, top)


def test_the_reports_contents_jump_to_their_sections(browser, plan_folder):
    browser.get((plan_folder / "report.html").as_uri())
    links = [a.text for a in browser.find_elements("css selector", "nav.contents a")]
    assert links[:5] == ["Summary", "The scene from above", "Verdict per subtask", "The checks and their parameters",
                         "Executed in the simulator"]
    assert len(links) == 6 + 4  # the sections, and each subtask under the last
    _contents_jump_to_their_sections(browser)


def test_the_learning_report_has_contents_and_says_the_papers_terms(browser, first_run):
    folder, _ = first_run
    browser.get((folder / "out" / "learning.html").as_uri())
    links = [a.text for a in browser.find_elements("css selector", "nav.contents a")]
    assert links[0] == "Learned sequence of subtasks" and "Learned end-effector paths (paper Fig. 4a-d)" in links
    assert sum(t.startswith("demo ") for t in links) == 9 and sum(t.endswith(": the learned path") for t in links) == 4
    _contents_jump_to_their_sections(browser)
    page = browser.find_element("tag name", "body").text
    for words in ("left_pick_1 is the object the left arm picked in its first subtask",
                  "a, from the start to the grasp; b, from the grasp to the release (the carry); c, from the release",
                  "Ds demos are selected per sub-path", "w1 * distPath + (1 - w1) * distIP",
                  "ee.on is the path step of the grasp", "Fig. 4a-d are the paper's panels, not the sub-paths"):
        assert words in page, words
