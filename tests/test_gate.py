"""The execution gate checks what it runs: a plan's folder is one set of files, and
``lfd execute`` verifies the stored trajectories again in the scene it is about to run
in, whatever the files claim."""

import hashlib
import io
import json
import os
import shutil
import signal
import subprocess
import time

import numpy as np
import pytest

from lfd.cli import main
from tests.conftest import LFD

# The module's plan folders take a planning each: its tests stay on one worker.
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("gate")]


@pytest.fixture(scope="module")
def db(nine_demos, tmp_path_factory):
    path = tmp_path_factory.mktemp("gate") / "robot.db"
    shutil.copy(nine_demos, path)
    return path


@pytest.fixture(scope="module")
def passed(db, tmp_path_factory):
    folder = tmp_path_factory.mktemp("gate") / "passed"
    assert main(["plan", "--db", str(db), "--out", str(folder)]) == 0
    return folder


@pytest.fixture(scope="module")
def refused(db, tmp_path_factory):
    """The tall box beside the right arm's way, and a board beyond the right side part:
    the forearm would hit one on either wrist branch (planned with the demos' arms only,
    each subtask in one motion: the left arm would do right_2, or the right arm with a
    regrasp)."""
    from models import resolve
    from workcell.scenario import DEFAULT_SCENARIO

    base = tmp_path_factory.mktemp("gate")
    tall = base / "tall.yaml"
    tall.write_text(resolve(str(DEFAULT_SCENARIO)).read_text().replace(
        "obstacles: []", "obstacles:\n  - {name: toolbox, xy: [0.70, -0.20], yaw_deg: 30, size: [0.12, 0.10, 0.25]}"
                         "\n  - {name: board, xy: [1.08, -0.40], yaw_deg: 0, size: [0.06, 0.12, 0.28]}"))
    folder = base / "refused"
    assert main(["plan", "--db", str(db), "--scenario", str(tall), "--out", str(folder), "--demonstrated-arms",
                 "--one-motion"]) == 1
    return folder


def _copy(folder, tmp_path):
    target = tmp_path / folder.name
    shutil.copytree(folder, target)
    return target


def _reseal(folder):
    """What a careful tamperer does: the manifest's digests made to match the edited files."""
    manifest = json.loads((folder / "manifest.json").read_text())
    manifest["files_sha256"] = {name: hashlib.sha256((folder / name).read_bytes()).hexdigest()
                                for name in manifest["files_sha256"]}
    (folder / "manifest.json").write_text(json.dumps(manifest))


def _execute_refused(folder, capsys) -> str:
    before = (folder / "verification.json").read_text()
    assert main(["execute", "--out", str(folder)]) == 2
    out = capsys.readouterr()
    assert "Traceback" not in out.err and "placed" not in out.out  # nothing executed
    assert (folder / "verification.json").read_text() == before
    assert "execution" not in json.loads(before)
    return out.err


def test_a_refused_plan_flipped_to_passed_is_refused(refused, tmp_path, capsys):
    folder = _copy(refused, tmp_path)
    report = json.loads((folder / "verification.json").read_text())
    report["passed"] = True
    for s in report["subtasks"]:
        s["passed"], s["violations"] = True, []
    (folder / "verification.json").write_text(json.dumps(report))
    err = _execute_refused(folder, capsys)
    assert "verification.json is not the file that was verified" in err
    _reseal(folder)
    err = _execute_refused(folder, capsys)
    assert "does not pass verification in the scene now" in err and "collision" in err and "obstacle_" in err, err


def test_an_edited_trajectory_is_refused(passed, tmp_path, capsys):
    """The first subtask's arm pushed down half way to its part: the gripper into the part
    on the table and the table."""
    from workcell import arm_kinematics, load_scenario

    folder = _copy(passed, tmp_path)
    data = dict(np.load(folder / "plan.npz"))
    q = data["s0_q"].copy()
    meta = json.loads(str(data["meta"]))
    kinematics = arm_kinematics(load_scenario().models)[meta["motions"][0]["arm"]]
    middle = len(q) // 4
    lower = q[middle].copy()
    lower[1] += 0.35
    sign = 1.0 if kinematics.tcp_pose(lower).translation()[2] < kinematics.tcp_pose(q[middle]).translation()[2] else -1
    bump = np.sin(np.linspace(0, np.pi, len(q) // 3)) ** 2
    q[middle - len(bump) // 2: middle - len(bump) // 2 + len(bump), 1] += sign * 0.35 * bump
    assert kinematics.tcp_pose(q[middle]).translation()[2] < 0.8  # below the table's top
    data["s0_q"] = q
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **data)
    (folder / "plan.npz").write_bytes(buffer.getvalue())
    assert "plan.npz is not the file that was verified" in _execute_refused(folder, capsys)
    _reseal(folder)
    err = _execute_refused(folder, capsys)
    assert "does not pass verification in the scene now" in err and "collision" in err and "gripper_body" in err


def test_a_refused_subtask_under_a_passed_plan_is_refused(passed, tmp_path, capsys):
    folder = _copy(passed, tmp_path)
    report = json.loads((folder / "verification.json").read_text())
    report["subtasks"][1]["passed"] = False
    (folder / "verification.json").write_text(json.dumps(report))
    _reseal(folder)
    err = _execute_refused(folder, capsys)
    assert f"verification did not pass {report['subtasks'][1]['key']}" in err


BROKEN_FOLDERS = {  # what a disk, a copy or an editor can leave; (file, how, what the refusal says)
    "verification.json truncated": ("verification.json", lambda b: b[: len(b) // 2],
                                    "verification.json is not the file that was verified"),
    "verification.json not JSON, resealed": ("verification.json", lambda b: b"{oops", "verification.json"),
    "plan.npz truncated": ("plan.npz", lambda b: b[: len(b) // 3], "plan.npz is not the file that was verified"),
    "plan.npz garbage, resealed": ("plan.npz", lambda b: b"PK garbage", "plan.npz"),
    "manifest.json truncated": ("manifest.json", lambda b: b[: len(b) // 2], "manifest.json: not a plan manifest"),
    "manifest.json missing": ("manifest.json", None, "being written or incomplete (no manifest.json): plan again"),
    "plan.npz missing": ("plan.npz", None, "plan.npz"),
}


@pytest.mark.parametrize("case", list(BROKEN_FOLDERS))
def test_a_broken_plan_folder_is_refused_with_the_file_named(case, passed, tmp_path, capsys):
    name, how, fragment = BROKEN_FOLDERS[case]
    folder = _copy(passed, tmp_path)
    if how is None:
        (folder / name).unlink()
    else:
        (folder / name).write_bytes(how((folder / name).read_bytes()))
        if "resealed" in case:
            _reseal(folder)
    assert main(["execute", "--out", str(folder)]) == 2
    out = capsys.readouterr()
    assert "Traceback" not in out.err and "placed" not in out.out, out.err  # nothing executed
    assert fragment in out.err and str(folder) in out.err, out.err


@pytest.mark.long
def test_a_re_plan_killed_at_any_moment_never_leaves_a_mixed_folder(passed, db, tmp_path):
    """Killed while it plans, the old plan stays whole; killed while its files move into
    place, the folder is refused as being written or incomplete; never parts of two."""
    from verify.plan import NotVerifiedError
    from verify.plan_files import read_plan_folder
    from workcell.files import LOCK, RECORD

    folder = _copy(passed, tmp_path)
    rng = np.random.default_rng(7)
    for delay in rng.uniform(1.0, 9.0, 4):
        process = subprocess.Popen(LFD + ["plan", "--db", str(db), "--out", str(folder)],
                                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(delay)
        process.send_signal(signal.SIGKILL)
        process.wait(timeout=60)
        try:
            stored = read_plan_folder(folder)  # refuses a folder whose files disagree with their manifest
            assert stored.verification["passed"] and len(stored.motions) == 4
        except NotVerifiedError as err:
            assert "being written or incomplete" in str(err) or "is being written" in str(err), err
        names = {p.name for p in folder.iterdir()}
        assert {n for n in names if not n.startswith(".")} <= {"manifest.json", "plan.npz", "preview.html",
                                                                "report.html", "verification.json"}
        assert all(n in (RECORD, LOCK) or n.startswith(".lfd-staging-") for n in names if n.startswith("."))
    assert main(["plan", "--db", str(db), "--out", str(folder)]) == 0  # lfd's files, whatever state they were left in
    assert len(read_plan_folder(folder).motions) == 4
    assert sorted(p.name for p in folder.iterdir()) == sorted(
        [RECORD, LOCK, "manifest.json", "plan.npz", "preview.html", "report.html", "verification.json"])


def test_outputs_respect_the_umask(tmp_path):
    from workcell.files import RECORD, owned_set, write_atomically

    previous = os.umask(0o027)
    try:
        write_atomically(tmp_path / "a.json", "{}")
        with owned_set(tmp_path / "set", what="folder") as folder:
            write_atomically(folder / "b.json", "{}")
    finally:
        os.umask(previous)
    assert (tmp_path / "a.json").stat().st_mode & 0o777 == 0o640
    assert (tmp_path / "set" / "b.json").stat().st_mode & 0o777 == 0o640
    assert (tmp_path / "set" / RECORD).stat().st_mode & 0o777 == 0o640
    assert (tmp_path / "set").stat().st_mode & 0o777 == 0o750
