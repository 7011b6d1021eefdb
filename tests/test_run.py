"""`lfd run`: the collaborative assembly end to end, the collaborator's answers through the
prompt, and a run killed during execution found by the next one."""

import json
import os
import shutil
import signal
import sqlite3
import subprocess
import time

import pytest

from tests.conftest import LFD

PARTS = {"top_part", "black_part", "left_side_part", "right_side_part"}
pytestmark = pytest.mark.slow


def _database(folder):
    connection = sqlite3.connect(folder / "lfd.db")
    connection.row_factory = sqlite3.Row
    return connection


def test_lfd_run_yes_from_an_empty_folder_assembles_the_parts(first_run):
    folder, run = first_run
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    if not os.environ.get("LFD_TEST_DEMOS"):  # (a developer's shortcut puts the demos there first)
        assert "0 demos of 9: the teachers demonstrate 9 more" in run.stdout
    # Drake's own messages, of the recording processes too, are in the log, not the console.
    assert "drake" not in run.stderr.lower() and "Meshcat listening" not in run.stdout, run.stderr[-2000:]
    assert "half spaces are not currently supported" in (folder / "lfd.log").read_text()
    summary = json.loads((folder / "out" / "run.json").read_text())
    placement = summary["execution"]["placement"]
    assert set(placement) == PARTS
    # In the simulator, every part at its goal: where the demos placed it on the base part.
    for part, p in placement.items():
        assert p["demonstrated_mm"] < 3.0 and p["demonstrated_deg"] < 2.0, (part, p)
        assert p["fastened"], (part, p)
    assert summary["execution"]["collisions"] == [] and summary["execution"]["disturbed"] == []
    assert summary["stage"] == "executed" and summary["feedback"]["positive"]
    for name in ("plan/verification.json", "plan/report.html", "plan/preview.html", "plan/manifest.json",
                 "learning.html", "run.json"):
        assert (folder / "out" / name).stat().st_size > 400, name
    # The learning report, written beside the online phase, is whole: every demo's
    # segmentation and every subtask's paths.
    assert "learning report out/learning.html: written" in run.stdout
    assert (folder / "out" / "learning.html").read_text().count("<img") == 9 + 4
    # What the simulator did is in the plan's own evidence too, beside the checks.
    verification = json.loads((folder / "out" / "plan" / "verification.json").read_text())
    assert verification["execution"]["placement"] == placement
    report = (folder / "out" / "plan" / "report.html").read_text()
    assert 'id="summary"' in report and 'id="execution"' in report and "NOT a success" not in report
    with _database(folder) as db:
        assert db.execute("SELECT COUNT(*) FROM demos").fetchone()[0] == 9
        runs = db.execute("SELECT stage, executed FROM runs").fetchall()
        assert [r["stage"] for r in runs] == ["executed"]
        assert json.loads(runs[0]["executed"]) == summary["order"]
        assert db.execute("SELECT positive FROM feedback").fetchall()[0][0] == 1
    # The default changed scene has a tool case on the table: perceived as an obstacle.
    assert "1 obstacle(s)" in run.stdout


@pytest.fixture
def rated_folder(first_run, tmp_path):
    """A copy of the first run's database: demos, model, the learned order rated positive."""
    folder, _ = first_run
    shutil.copy(folder / "lfd.db", tmp_path / "lfd.db")
    return tmp_path


@pytest.mark.long
def test_interactive_run_suggested_order_stopped_and_rated_negative(rated_folder):
    """The collaborator types another order (after a wrong number), lets the plan run, stops
    the robot after the first subtask and rates the order negative with a comment."""
    answers = "7\nright_1, left_1, left_2, right_2\ny\nn\nn\nthe black part first hides the top part\n"
    run = subprocess.run(LFD + ["run"], cwd=rated_folder, input=answers, capture_output=True, text=True,
                         timeout=900)
    assert run.returncode == 1, run.stdout[-3000:] + run.stderr[-3000:]
    out = run.stdout
    assert "model 1 was learned from these 9 demos: using it" in out
    assert "1. left_1 (top_part), right_1 (black_part)" in out and "[rated positive]" in out
    assert "7: choose 1 to 1" in out
    assert "stopped by the collaborator after right_1" in out
    summary = json.loads((rated_folder / "out" / "run.json").read_text())
    assert summary["order"] == ["right_1", "left_1", "left_2", "right_2"]
    assert summary["stage"] == "stopped"
    assert list(summary["execution"]["placement"]) == ["black_part"]  # one subtask ran, then it stopped
    with _database(rated_folder) as db:
        suggested = db.execute("SELECT id, source FROM sequences WHERE source = 'suggested'").fetchall()
        assert len(suggested) == 1
        rating = db.execute("SELECT positive, comment FROM feedback WHERE sequence_id = ?",
                            (suggested[0]["id"],)).fetchall()
        assert [tuple(r) for r in rating] == [(0, "the black part first hides the top part")]
        assert db.execute("SELECT stage FROM runs ORDER BY id DESC").fetchone()[0] == "stopped"
    # Only positively rated orders are offered next time: the suggested one is not.
    listed = subprocess.run(LFD + ["sequence", "list", "--json"], cwd=rated_folder, capture_output=True,
                            text=True, timeout=300)
    offered = [s["order"] for s in json.loads(listed.stdout)]
    assert offered == [["left_1", "right_1", "left_2", "right_2"]]


@pytest.mark.long
def test_a_run_killed_while_executing_is_found_by_the_next(rated_folder):
    """SIGKILL in the middle of execution (nothing can clean up): the files are whole, the
    run's record says how far it got; the next run reports it and goes on; the collaborator
    then declines to execute, which stores nothing but the run."""
    process = subprocess.Popen(LFD + ["run", "--yes"], cwd=rated_folder, stdout=subprocess.PIPE,
                               stderr=subprocess.DEVNULL, text=True)
    seen = []
    for line in process.stdout:
        seen.append(line)
        if "may the robot go on with" in line:  # the first subtask is done
            time.sleep(1.0)
            process.send_signal(signal.SIGKILL)
            break
    process.wait(timeout=60)
    assert process.returncode == -signal.SIGKILL, "".join(seen)
    json.loads((rated_folder / "out" / "plan" / "verification.json").read_text())  # whole
    with _database(rated_folder) as db:
        stage, executed = db.execute("SELECT stage, executed FROM runs ORDER BY id DESC").fetchone()
        assert stage == "executing" and json.loads(executed) == ["left_1"]
        ratings = db.execute("SELECT COUNT(*) FROM feedback").fetchone()[0]
    run = subprocess.run(LFD + ["run"], cwd=rated_folder, input="\nn\n\n", capture_output=True, text=True,
                         timeout=900)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    assert "did not finish: it stopped while executing (executed: left_1)" in run.stdout
    assert "not executed" in run.stdout
    with _database(rated_folder) as db:
        stages = [r[0] for r in db.execute("SELECT stage FROM runs ORDER BY id")]
        assert stages[-2:] == ["interrupted", "declined"]
        assert db.execute("SELECT COUNT(*) FROM feedback").fetchone()[0] == ratings
        assert db.execute("SELECT COUNT(*) FROM models").fetchone()[0] == 1  # nothing learned again


def test_ctrl_c_marks_the_run_interrupted(rated_folder):
    process = subprocess.Popen(LFD + ["run", "--yes"], cwd=rated_folder, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    for line in process.stdout:
        if "adapting, planning and verifying" in line:
            process.send_signal(signal.SIGINT)
            break
    rest, _ = process.communicate(timeout=120)
    assert process.returncode == 130
    assert "interrupted while planning" in rest
    with _database(rated_folder) as db:
        assert db.execute("SELECT stage FROM runs ORDER BY id DESC").fetchone()[0] == "interrupted"


def test_a_report_that_fails_beside_the_run_is_reported_not_lost():
    """What the background writer could not write comes back with the error, in order."""
    import os

    from lfd.background import BackgroundWriter

    with BackgroundWriter() as background:
        background.submit("a file that is not there", os.path.getsize, "/nonexistent/learning.html")
        background.submit("this test's file", os.path.getsize, __file__)
        (what, error), (other, size) = background.wait()
    assert what == "a file that is not there" and isinstance(error, FileNotFoundError)
    assert other == "this test's file" and size == os.path.getsize(__file__)
