"""Folders lfd writes, and plan folders it reads, against careless and hostile users.

lfd writes and replaces only what it owns: a folder it did not make is refused unless
it is empty, and in a folder it made it never overwrites or deletes a file whose bytes
are not the ones it wrote (the user's ``.git/``, ``.env``, ``.venv/``, a goal file of
their own, a symbolic link stay as they were, bit for bit and inode for inode). A plan
folder in use is locked. A plan folder read back is hostile input: pipes, names outside
the folder, huge files, zip bombs, NaN, arms the cell does not have. Every refusal is
exit 2 with the file and the fix named, no traceback, nothing changed.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import shutil
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from lfd.cli import main
from tests.bad_inputs import assert_clean_refusal, copy_database, run_lfd, source_database, state, tree_state
from tests.conftest import LFD
from workcell.files import LOCK, RECORD, write_owned
from workcell.scenario import CHANGED_SCENARIO, DEFAULT_SCENARIO

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("hostile_folders")]

LFD_FILES = (RECORD, LOCK)  # what lfd keeps in a folder it owns, beside the set
PLAN_SET = ("verification.json", "plan.npz", "report.html", "preview.html", "manifest.json") + LFD_FILES
MESH_SCENARIO = DEFAULT_SCENARIO.parent / "mesh_parts.yaml"


# -- fixtures: one database, two plans and one export per module ----------------------------

@pytest.fixture(scope="module")
def base(tmp_path_factory):
    return tmp_path_factory.mktemp("hostile_folders")


@pytest.fixture(scope="module")
def db(request, base):
    return copy_database(source_database(request), base / "robot.db")


@pytest.fixture(scope="module")
def plan(db, base):
    """A passed plan of the default scene."""
    folder = base / "plan"
    assert main(["plan", "--db", str(db), "--out", str(folder)]) == 0
    return folder


@pytest.fixture(scope="module")
def obstacle_plan(db, base):
    """A passed plan of the changed scene (a tool case lies on the table), into an empty
    folder of the user's: lfd adopts it."""
    folder = base / "obstacle_plan"
    folder.mkdir()
    assert main(["plan", "--db", str(db), "--scenario", str(CHANGED_SCENARIO), "--out", str(folder)]) == 0
    return folder


@pytest.fixture(scope="module")
def export(plan, base):
    folder = base / "export"
    assert main(["export", "--plan", str(plan), "--format", "ros2", "--out", str(folder)]) == 0
    return folder


def _copy(folder: Path, target: Path) -> Path:
    shutil.copytree(folder, target, symlinks=True)
    return target


def _reseal(folder: Path) -> None:
    """What a careful tamperer does: the manifest's digests made to match the files."""
    manifest = json.loads((folder / "manifest.json").read_text())
    manifest["files_sha256"] = {name: hashlib.sha256((folder / name).read_bytes()).hexdigest()
                                for name in manifest["files_sha256"]}
    (folder / "manifest.json").write_text(json.dumps(manifest))


def _lfds(*names) -> tuple:
    return tuple(names) + LFD_FILES


def _user_tree(root: Path, layout: str) -> Path:
    """A folder of the user's, as found in a project."""
    root.mkdir(parents=True, exist_ok=True)
    files = {
        "project": {".git/HEAD": "ref: refs/heads/main\n", ".venv/bin/python": "#!", "README.md": "# mine\n",
                    "src/main.py": "print()\n"},
        "repo with a goal of its own": {".git/HEAD": "ref\n", ".gitignore": "out/\n", "README.md": "# r\n",
                                        "src/a.py": "", "goals/my_own_goal.yaml": "goal: mine\n"},
        "hidden files only": {".env": "TOKEN=1\n", ".git/config": "[core]\n"},
        "a file with a name of lfd's": {"report.html": "<p>my report</p>", "steps.yaml": "mine: 1\n",
                                        "run.json": "{}"},
        "a plan copied without lfd's record": {"manifest.json": "{}", "plan.npz": "x"},
    }[layout]
    for name, text in files.items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text(text)
    return root


def _with_symlinked_folder(root: Path) -> Path:
    elsewhere = root.parent / f"{root.name}-elsewhere"
    elsewhere.mkdir()
    (elsewhere / "data.csv").write_text("1,2\n")
    (root / "data").symlink_to(elsewhere, target_is_directory=True)
    return root


# -- output folders: a folder lfd did not make is refused unless it is empty -----------------

USER_LAYOUTS = ["project", "repo with a goal of its own", "hidden files only", "a file with a name of lfd's",
                "a plan copied without lfd's record", "a symlinked folder only"]


def _command(kind: str, out, db: Path, plan: Path) -> list:
    return {"plan": ["plan", "--db", db, "--out", out],
            "export": ["export", "--plan", plan, "--format", "ros2", "--out", out],
            "run": ["run", "--db", db, "--out", out, "--yes"]}[kind]


@pytest.mark.parametrize("kind", ["plan", "export", "run"])
@pytest.mark.parametrize("layout", USER_LAYOUTS)
def test_a_folder_lfd_did_not_make_is_refused_unless_empty(kind, layout, db, plan, tmp_path, capsys):
    if layout == "a symlinked folder only":
        folder = tmp_path / "mine"
        folder.mkdir()
        _with_symlinked_folder(folder)
    else:
        folder = _with_symlinked_folder(_user_tree(tmp_path / "mine", layout))
    before, database = tree_state(tmp_path), state(db, exact=True)
    status, _, err = run_lfd(_command(kind, folder, db, plan), capsys)
    assert_clean_refusal(status, err, str(folder), "not empty", "lfd did not make it", "give a new folder")
    assert tree_state(tmp_path) == before
    assert state(db, exact=True) == database


@pytest.mark.parametrize("kind", ["plan", "export", "run"])
def test_dot_in_a_project_is_refused(kind, db, plan, tmp_path, capsys, monkeypatch):
    project = _user_tree(tmp_path / "project", "project")
    monkeypatch.chdir(project)
    before = tree_state(tmp_path)
    status, _, err = run_lfd(_command(kind, ".", db, plan), capsys)
    assert_clean_refusal(status, err, "not empty", "lfd did not make it")
    assert tree_state(tmp_path) == before


def test_a_re_plan_keeps_the_users_files(plan, db, tmp_path, capsys):
    """A re-plan in lfd's plan folder replaces lfd's files only: the .git/, .env, .venv/,
    a goal file of the user's, a symlinked folder and a named pipe added since stay."""
    folder = _copy(plan, tmp_path / "plan")
    _user_tree(folder, "project")
    (folder / ".env").write_text("KEY=1\n")
    (folder / "goals").mkdir()
    (folder / "goals" / "my_own_goal.yaml").write_text("goal: mine\n")
    _with_symlinked_folder(folder)
    os.mkfifo(folder / "a_pipe")  # never opened: lfd reads none of the user's files
    ours = [f"plan/{n}" for n in PLAN_SET]
    before = tree_state(tmp_path, ignore=ours)
    inode = (folder / "verification.json").stat().st_ino
    status, _, err = run_lfd(["plan", "--db", db, "--out", folder], capsys)
    assert status == 0, err
    assert tree_state(tmp_path, ignore=ours) == before
    assert (folder / "verification.json").stat().st_ino != inode  # lfd's own file is replaced
    from verify.plan_files import read_plan_folder
    assert len(read_plan_folder(folder).motions) == 4


def test_an_empty_folder_is_adopted(obstacle_plan):
    from verify.plan_files import read_plan_folder

    assert (obstacle_plan / RECORD).is_file() and read_plan_folder(obstacle_plan).obstacles


def _edit(kind: str):
    """What a user may have done to one of lfd's names in a folder lfd made:
    (name, how) for the plan folder."""
    def edited(path):
        path.write_bytes(path.read_bytes() + b"<!-- my notes -->")

    def linked(path):
        path.unlink()
        path.symlink_to("/etc/hostname")

    def piped(path):
        path.unlink()
        os.mkfifo(path)

    def folder(path):
        path.unlink()
        path.mkdir()
        (path / "mine.txt").write_text("mine")

    return {"edited": edited, "a symbolic link": linked, "a named pipe": piped, "a folder": folder}[kind]


PLAN_EDITS = {  # case -> (name, how, what the refusal says)
    "report.html edited": ("report.html", "edited", "changed since lfd wrote it"),
    "report.html a symbolic link": ("report.html", "a symbolic link", "is a symbolic link"),
    "preview.html a named pipe": ("preview.html", "a named pipe", "is a named pipe"),
    "verification.json a folder": ("verification.json", "a folder", "is a folder"),
    "manifest.json edited": ("manifest.json", "edited", "changed since lfd wrote it"),
}


@pytest.mark.parametrize("case", list(PLAN_EDITS))
def test_a_re_plan_never_replaces_a_file_that_is_no_longer_lfds(case, plan, db, tmp_path, capsys):
    name, how, words = PLAN_EDITS[case]
    folder = _copy(plan, tmp_path / "plan")
    _edit(how)(folder / name)
    before = tree_state(tmp_path)
    status, _, err = run_lfd(["plan", "--db", db, "--out", folder], capsys)
    assert_clean_refusal(status, err, str(folder / name), words, "never overwrites or deletes", "move it away")
    assert tree_state(tmp_path) == before


def test_a_users_file_under_a_name_lfd_had_not_written_is_refused(plan, db, tmp_path, capsys):
    """A plan folder whose preview lfd removed (here: never written), and a preview.html
    of the user's put there since."""
    folder = _copy(plan, tmp_path / "plan")
    record = json.loads((folder / RECORD).read_text())
    del record["entries"]["preview.html"]
    (folder / RECORD).write_text(json.dumps(record))
    before = tree_state(tmp_path)
    status, _, err = run_lfd(["plan", "--db", db, "--out", folder], capsys)
    assert_clean_refusal(status, err, "preview.html", "lfd did not write", "move it away")
    assert tree_state(tmp_path) == before


@pytest.mark.parametrize("record", ["garbage", "a symbolic link", "a name outside the folder"])
def test_a_forged_ownership_record_is_refused(record, plan, db, tmp_path, capsys):
    folder = _copy(plan, tmp_path / "plan")
    if record == "garbage":
        (folder / RECORD).write_text("{not json")
    elif record == "a symbolic link":
        (tmp_path / "elsewhere.json").write_text((folder / RECORD).read_text())
        (folder / RECORD).unlink()
        (folder / RECORD).symlink_to(tmp_path / "elsewhere.json")
    else:
        data = json.loads((folder / RECORD).read_text())
        data["entries"]["../victim.txt"] = {"kind": "file", "states": [[1, "0" * 64]]}
        (folder / RECORD).write_text(json.dumps(data))
    (tmp_path / "victim.txt").write_text("mine")
    before = tree_state(tmp_path)
    status, _, err = run_lfd(["plan", "--db", db, "--out", folder], capsys)
    assert_clean_refusal(status, err, RECORD)
    assert tree_state(tmp_path) == before


EXPORT_EDITS = {
    "steps.yaml edited": ("steps.yaml", "edited", "changed since lfd wrote it"),
    "steps.yaml a symbolic link": ("steps.yaml", "a symbolic link", "is a symbolic link"),
    "a goal edited": ("goals/01_left_1.yaml", "edited", "changed since lfd wrote it"),
    "the bag's metadata a named pipe": ("bag/metadata.yaml", "a named pipe", "is a named pipe"),
}


@pytest.mark.parametrize("case", list(EXPORT_EDITS))
def test_a_re_export_never_replaces_a_file_that_is_no_longer_lfds(case, export, plan, tmp_path, capsys):
    name, how, words = EXPORT_EDITS[case]
    folder = _copy(export, tmp_path / "export")
    _edit(how)(folder / name)
    before = tree_state(tmp_path)
    status, _, err = run_lfd(["export", "--plan", plan, "--format", "ros2", "--out", folder], capsys)
    assert_clean_refusal(status, err, name, words, "move it away")
    assert tree_state(tmp_path) == before


def test_a_re_export_keeps_the_users_goal_and_git(export, plan, tmp_path, capsys):
    folder = _copy(export, tmp_path / "export")
    (folder / "goals" / "my_own_goal.yaml").write_text("goal: mine\n")
    (folder / ".git").mkdir()
    (folder / ".git" / "HEAD").write_text("ref\n")
    _with_symlinked_folder(folder)
    os.mkfifo(folder / "a_pipe")  # never opened: lfd reads none of the user's files
    ours = [f"export/{n}" for n in ("steps.yaml", "io", "bag", RECORD, LOCK)] + \
        [f"export/goals/{p.name}" for p in (export / "goals").iterdir()]
    before = tree_state(tmp_path, ignore=ours)
    status, out, err = run_lfd(["export", "--plan", plan, "--format", "ros2", "--out", folder], capsys)
    assert status == 0, err
    assert tree_state(tmp_path, ignore=ours) == before
    assert "wrote" in out and (folder / "goals" / "my_own_goal.yaml").read_text() == "goal: mine\n"


def test_an_export_into_the_plan_folder_leaves_the_plan_whole(plan, tmp_path, capsys):
    """Two sets in one folder lfd owns: writing one never removes the other's files."""
    from verify.plan_files import read_plan_folder

    folder = _copy(plan, tmp_path / "plan")
    before = tree_state(tmp_path, ignore=["plan/" + RECORD, "plan/" + LOCK])
    status, _, err = run_lfd(["export", "--plan", folder, "--format", "ros2", "--out", folder], capsys)
    assert status == 0, err
    after = tree_state(tmp_path, ignore=["plan/" + RECORD, "plan/" + LOCK])
    assert {k: v for k, v in after.items() if k in before} == before
    assert (folder / "steps.yaml").is_file() and len(read_plan_folder(folder).motions) == 4


RUN_EDITS = {
    "run.json edited": ("run.json", "changed since lfd wrote it"),
    "learning.html of the user's": ("learning.html", "lfd did not write"),
    "plan/ of the user's": ("plan", "not empty"),
    "plan/report.html edited": ("plan/report.html", "changed since lfd wrote it"),
}


@pytest.mark.parametrize("case", list(RUN_EDITS))
def test_a_run_never_replaces_a_file_of_the_users_in_its_folder(case, plan, db, tmp_path, capsys):
    """The run's folder is lfd's (it wrote run.json there); what the user changed in it
    is refused before the run starts: the robot database is not even opened."""
    name, words = RUN_EDITS[case]
    out = tmp_path / "out"
    write_owned(out, "run.json", "{}\n", what="run folder")
    if case == "run.json edited":
        (out / "run.json").write_text('{"mine": 1}\n')
    elif case == "learning.html of the user's":
        (out / "learning.html").write_text("<p>mine</p>")
    elif case == "plan/ of the user's":
        _user_tree(out / "plan", "project")
    else:
        _copy(plan, out / "plan")
        _edit("edited")(out / "plan" / "report.html")
    before, database = tree_state(tmp_path), state(db, exact=True)
    status, _, err = run_lfd(["run", "--db", db, "--out", out, "--yes"], capsys)
    assert_clean_refusal(status, err, str(out / name), words)
    assert tree_state(tmp_path) == before
    assert state(db, exact=True) == database


# -- the lock: a plan folder in use ----------------------------------------------------------

def _wait_for_lock(folder: Path, process, purpose: str, timeout: float = 90.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert process.poll() is None, process.communicate()[1][-3000:]
        text = (folder / LOCK).read_text() if (folder / LOCK).exists() else ""
        if text == f"{process.pid} {purpose}":
            return
        time.sleep(0.05)
    raise AssertionError(f"{folder}: not locked by process {process.pid} in {timeout} s")


@pytest.mark.long
def test_a_re_plan_while_the_plan_executes_is_refused_and_the_execution_recorded(plan, db, tmp_path, capsys):
    """A real second process executes the plan: a re-plan meanwhile is refused at once,
    naming it. The user's report.html put in the folder meanwhile is not replaced: what
    was executed goes into a new file beside the folder, and the refusal says where."""
    folder = _copy(plan, tmp_path / "plan")
    process = subprocess.Popen(LFD + ["execute", "--out", str(folder)], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    try:
        _wait_for_lock(folder, process, "executed")
        status, _, err = run_lfd(["plan", "--db", db, "--out", folder], capsys)
        assert_clean_refusal(status, err, f"{folder} is being executed (process {process.pid}): wait for it to "
                                          f"finish, or plan into another folder")
        (folder / "report.html").write_text("<p>my own report</p>")
        before = tree_state(tmp_path, ignore=["plan/.lfd-owned.json", "plan/.lfd-lock"])
        stdout, stderr = process.communicate(timeout=300)
    finally:
        process.kill()
    assert "placed" in stdout  # it ran
    assert_clean_refusal(process.returncode, stderr, "was executed (a success)", "report.html",
                         "could not take its record", "the record is in")
    records = list(tmp_path.glob("plan.execution-*.json"))
    assert len(records) == 1 and str(records[0]) in stderr
    assert json.loads(records[0].read_text())["execution"]["success"]
    after = tree_state(tmp_path, ignore=["plan/.lfd-owned.json", "plan/.lfd-lock"])
    assert after == {**before, records[0].name: after[records[0].name]}  # nothing else changed
    assert (folder / "report.html").read_text() == "<p>my own report</p>"


def _holder(folder: Path, what: str, purpose: str):
    """Another process that holds the folder's lock, as lfd takes it."""
    code = ("import sys, time; from workcell.files import folder_in_use\n"
            f"with folder_in_use({str(folder)!r}, what={what!r}, purpose={purpose!r}):\n"
            "    print('held', flush=True); time.sleep(120)\n")
    process = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
    assert process.stdout.readline().strip() == "held", process.stderr.read()
    return process


@pytest.mark.parametrize("kind", ["execute", "re-plan", "export"])
def test_a_folder_in_use_is_refused_at_once(kind, plan, export, db, tmp_path, capsys):
    folder = _copy(export if kind == "export" else plan, tmp_path / "folder")
    purpose = {"execute": "planned", "re-plan": "executed", "export": "exported into"}[kind]
    holder = _holder(folder, "folder", purpose)
    try:
        before = tree_state(tmp_path, ignore=[f"folder/{LOCK}"])
        argv = {"execute": ["execute", "--out", folder], "re-plan": ["plan", "--db", db, "--out", folder],
                "export": ["export", "--plan", plan, "--format", "ros2", "--out", folder]}[kind]
        started = time.monotonic()
        status, out, err = run_lfd(argv, capsys)
        assert_clean_refusal(status, err, f"is being {purpose} (process {holder.pid})", "wait for it")
        assert time.monotonic() - started < 20 and "placed" not in out
        assert tree_state(tmp_path, ignore=[f"folder/{LOCK}"]) == before
    finally:
        holder.kill()
        holder.wait()


# -- plan folders as hostile input -------------------------------------------------------------

def _arrays(folder: Path) -> tuple:
    with np.load(folder / "plan.npz") as data:
        arrays = {k: data[k] for k in data.files}
    return arrays, json.loads(str(arrays.pop("meta")))


def _save(folder: Path, arrays: dict, meta: dict) -> None:
    buffer = io.BytesIO()
    np.savez_compressed(buffer, meta=np.array(json.dumps(meta)), **arrays)
    (folder / "plan.npz").write_bytes(buffer.getvalue())


def _set(where: str, value):
    """Change the array or meta field ``where`` to ``value`` (a float: one element)."""
    def change(arrays, meta):
        if where in arrays:
            array = arrays[where].copy()
            array.flat[len(array.flat) // 2] = value
            arrays[where] = array
        else:
            target, *path = where.split(".")
            node = meta[target]
            for key in path[:-1]:
                node = node[int(key)] if isinstance(node, list) else node[key]
            last = path[-1]
            node[int(last) if isinstance(node, list) else last] = value
    return change


def _stored(change):
    def apply(folder):
        arrays, meta = _arrays(folder)
        change(arrays, meta)
        _save(folder, arrays, meta)
    return apply


def _drop_motions(arrays, meta):
    meta["motions"] = []
    for key in list(arrays):
        del arrays[key]


NAN, INF = float("nan"), float("inf")
STORED_VALUES = {  # case -> (change to plan.npz, what the refusal says)
    "joint samples NaN": (_set("s0_q", NAN), "s0_q holds NaN or infinite values"),
    "joint samples inf": (_set("s1_q", INF), "s1_q holds NaN or infinite values"),
    "sample times NaN": (_set("s0_t", NAN), "s0_t holds NaN or infinite values"),
    "TCP path inf": (_set("s2_path", -INF), "s2_path holds NaN or infinite values"),
    "suction events NaN": (_set("s0_events", NAN), "s0_events holds NaN or infinite values"),
    "joint moves inf": (lambda a, m: a.update(s0_joint_moves=np.array([[0.0, INF]])),
                        "s0_joint_moves holds NaN or infinite values"),
    "part position NaN": (_set("parts.top_part.position.0", NAN), "NaN"),
    "part yaw inf": (_set("parts.base_part.yaw", INF), "Infinity"),
    "part size NaN": (_set("parts.black_part.size.2", NAN), "NaN"),
    "part size negative": (_set("parts.black_part.size.2", -0.05), "is not positive"),
    "part position a string": (_set("parts.top_part.position.1", "0.3"), "not a finite number"),
    "placement inf": (_set("motions.0.placement.0", INF), "Infinity"),
    "ee_on past the path": (_set("motions.0.ee_on", 10 ** 6), "not a step of its path"),
    "ee_off a float": (_set("motions.1.ee_off", 3.5), "not a step of its path"),
    "arm middle": (_set("motions.0.arm", "middle"), "names the arm middle; the cell's arms are left and right"),
    "arm empty": (_set("motions.1.arm", ""), "motion 1's arm"),
    "arm LEFT": (_set("motions.2.arm", "LEFT"), "names the arm LEFT"),
    "pick not a part": (_set("motions.0.pick", "ghost"), "pick ghost is no part of the stored scene"),
    "joint samples of 5 joints": (lambda a, m: a.update(s0_q=a["s0_q"][:, :5]), "s0_q has shape"),
    "sample times not increasing": (lambda a, m: a.update(s0_t=a["s0_t"][::-1].copy()), "increasing times"),
    "a member of another name": (lambda a, m: a.update(payload=np.zeros(3)), "a member payload.npy that no plan holds"),
    "joint samples as objects": (lambda a, m: a.update(s0_q=np.array([{"x": 1}], dtype=object)), "holds object"),
    "no motions at all": (_drop_motions, "holds no motions"),
    "seen from NaN": (_set("parts.base_part.seen_from.2", NAN), "NaN"),
    "seen from below its top": (_set("parts.base_part.seen_from.2", 0.5),
                                "not above its top; a camera looks down on the table"),
    "seen from two numbers": (lambda a, m: m["parts"]["top_part"].update(seen_from=[0.0, 0.0]),
                              "seen_from is three numbers (the camera's place, m)"),
    "seen from a string": (_set("parts.black_part.seen_from.0", "x"), "black_part's seen_from is x, not a finite number"),
}


def _execute_refused(folder: Path, tmp_path: Path, capsys, *words, huge: str | None = None) -> str:
    """``lfd execute`` refuses, and nothing changes (a ``huge`` sparse file: its size,
    inode and time, not its 6 GiB of bytes, are compared)."""
    ignore = [] if huge is None else [f"{folder.name}/{huge}"]
    before = tree_state(tmp_path, ignore=ignore)
    sparse = None if huge is None else os.stat(folder / huge)
    status, out, err = run_lfd(["execute", "--out", folder], capsys)
    assert_clean_refusal(status, err, *words)
    assert "placed" not in out
    assert tree_state(tmp_path, ignore=ignore) == before
    if huge is not None:
        now = os.stat(folder / huge)
        assert (now.st_size, now.st_ino, now.st_mtime_ns) == (sparse.st_size, sparse.st_ino, sparse.st_mtime_ns)
    return err


@pytest.mark.parametrize("case", list(STORED_VALUES))
def test_a_stored_value_lfd_would_not_write_is_refused_before_drake_sees_it(case, plan, tmp_path, capsys):
    change, words = STORED_VALUES[case]
    folder = _copy(plan, tmp_path / "plan")
    _stored(change)(folder)
    _reseal(folder)
    _execute_refused(folder, tmp_path, capsys, str(folder / "plan.npz"), words, "plan again")


def _fifo_at(folder: Path, name: str) -> None:
    (folder / name).unlink()
    os.mkfifo(folder / name)


def _manifest_lists(name: str, digest: str = "0" * 64):
    def change(folder):
        manifest = json.loads((folder / "manifest.json").read_text())
        manifest["files_sha256"][name] = digest
        (folder / "manifest.json").write_text(json.dumps(manifest))
    return change


def _sparse(name: str, size: int = 6 << 30):
    def change(folder):
        (folder / name).unlink()
        with open(folder / name, "wb") as file:
            file.truncate(size)
        if name != "manifest.json":
            _reseal_without_reading(folder, name)
    return change


def _reseal_without_reading(folder: Path, huge: str) -> None:
    manifest = json.loads((folder / "manifest.json").read_text())
    manifest["files_sha256"][huge] = "0" * 64
    (folder / "manifest.json").write_text(json.dumps(manifest))


def _verification_field(key: str, value):
    def change(folder):
        report = json.loads((folder / "verification.json").read_text())
        report[key] = value(folder) if callable(value) else value
        (folder / "verification.json").write_text(json.dumps(report))
        _reseal(folder)
    return change


def _scenario_pipe(folder: Path) -> str:
    os.mkfifo(folder.parent / "scenario.yaml")
    return str(folder.parent / "scenario.yaml")


def _link_outside(name: str):
    def change(folder):
        (folder.parent / "outside.html").write_bytes((folder / name).read_bytes())
        (folder / name).unlink()
        (folder / name).symlink_to(folder.parent / "outside.html")
    return change


def _truncate(name: str, reseal: bool):
    def change(folder):
        data = (folder / name).read_bytes()
        (folder / name).write_bytes(data[: len(data) // 2])
        if reseal:
            _reseal(folder)
    return change


def _remove_manifest(folder: Path) -> None:
    (folder / "manifest.json").unlink()


PLAN_FOLDERS = {  # case -> (change to the folder, what the refusal says)
    "manifest.json a named pipe": (lambda f: _fifo_at(f, "manifest.json"), "manifest.json: is a named pipe"),
    "plan.npz a named pipe": (lambda f: _fifo_at(f, "plan.npz"), "plan.npz: is a named pipe"),
    "verification.json a named pipe": (lambda f: _fifo_at(f, "verification.json"), "is a named pipe"),
    "report.html a named pipe": (lambda f: _fifo_at(f, "report.html"), "report.html: is a named pipe"),
    "the scenario a named pipe": (_verification_field("scenario", _scenario_pipe), "scenario.yaml: is a named pipe"),
    "the scenario a folder": (_verification_field("scenario", "/tmp"), "is a folder"),
    "the scenario /dev/zero": (_verification_field("scenario", "/dev/zero"), "is a device"),
    "manifest lists ../../etc/passwd": (_manifest_lists("../../etc/passwd"), "lies outside the folder"),
    "manifest lists /etc/passwd": (_manifest_lists("/etc/passwd"), "not a relative name inside the folder"),
    "manifest lists a link outside": (_link_outside("report.html"), "lies outside the folder"),
    "manifest lists ~root/.bashrc": (_manifest_lists("~root/.bashrc"), "not a relative name"),
    "manifest lists a name of 5000 characters": (_manifest_lists("x" * 5000), "File name too long"),
    "a subtask without its key": (_verification_field("subtasks", [{"passed": False}]),
                                  "subtasks is not a list of records with their keys"),
    "plan.npz of 6 GiB": (_sparse("plan.npz"), "plan.npz: larger than 128 MiB"),
    "report.html of 6 GiB": (_sparse("report.html"), "report.html: larger than 512 MiB"),
    "manifest.json of 6 GiB": (_sparse("manifest.json"), "manifest.json: larger than 1 MiB"),
    "verification.json truncated, resealed": (_truncate("verification.json", True), "verification.json"),
    "plan.npz truncated, resealed": (_truncate("plan.npz", True), "plan.npz: not a plan lfd wrote"),
    "manifest.json truncated": (_truncate("manifest.json", False), "manifest.json: not a plan manifest"),
    "no manifest, the rest there": (_remove_manifest, "being written or incomplete", ),
    "verification.json with NaN": (_verification_field("passed", NAN), "NaN"),
    "verification.json's scenario a number": (_verification_field("scenario", 7), "scenario is not text"),
    "verification.json a list": (lambda f: ((f / "verification.json").write_text("[]"), _reseal(f)),
                                 "verification.json: not a verification report lfd wrote"),
}


@pytest.mark.parametrize("case", list(PLAN_FOLDERS))
def test_a_hostile_plan_folder_is_refused_without_blocking(case, plan, tmp_path, capsys):
    change, words = PLAN_FOLDERS[case]
    folder = _copy(plan, tmp_path / "plan")
    change(folder)
    started = time.monotonic()
    huge = case.split(" of 6 GiB")[0] if case.endswith(" of 6 GiB") else None
    _execute_refused(folder, tmp_path, capsys, words, huge=huge)
    assert time.monotonic() - started < 30


def _bomb(folder: Path) -> None:
    """plan.npz with s0_q.npy inflating to 2.4 GB (a few MB on disk)."""
    from numpy.lib import format as npy

    arrays, meta = _arrays(folder)
    header = io.BytesIO()
    npy.write_array_header_1_0(header, {"descr": "<f8", "fortran_order": False, "shape": (300_000_000,)})
    with zipfile.ZipFile(folder / "plan.npz", "w", zipfile.ZIP_DEFLATED, compresslevel=1) as archive:
        archive.writestr("meta.npy", _npy(np.array(json.dumps(meta))))
        for name, array in arrays.items():
            if name != "s0_q":
                archive.writestr(f"{name}.npy", _npy(array))
        with archive.open("s0_q.npy", "w", force_zip64=True) as member:
            member.write(header.getvalue())
            zeros = bytes(64 << 20)
            for _ in range(2_400_000_000 // len(zeros)):
                member.write(zeros)


def _lying_header(folder: Path) -> None:
    """s0_q.npy's header claims 2.4 GB of samples in a member of a few bytes."""
    from numpy.lib import format as npy

    arrays, meta = _arrays(folder)
    header = io.BytesIO()
    npy.write_array_header_1_0(header, {"descr": "<f8", "fortran_order": False, "shape": (300_000_000,)})
    with zipfile.ZipFile(folder / "plan.npz", "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("meta.npy", _npy(np.array(json.dumps(meta))))
        for name, array in arrays.items():
            archive.writestr(f"{name}.npy", header.getvalue() + b"\0" * 64 if name == "s0_q" else _npy(array))


def _npy(array) -> bytes:
    buffer = io.BytesIO()
    np.save(buffer, array)
    return buffer.getvalue()


@pytest.mark.parametrize("bomb", ["inflates to 2.4 GB", "a header that lies"])
def test_a_zip_bomb_is_refused_from_its_headers(bomb, plan, tmp_path, capsys):
    folder = _copy(plan, tmp_path / "plan")
    (_bomb if bomb == "inflates to 2.4 GB" else _lying_header)(folder)
    _reseal(folder)
    assert (folder / "plan.npz").stat().st_size < 16 << 20
    words = "s0_q.npy inflates to 2240 MiB" if bomb == "inflates to 2.4 GB" else "s0_q.npy: its header's shape"
    started = time.monotonic()
    _execute_refused(folder, tmp_path, capsys, words, "plan again")
    assert time.monotonic() - started < 10  # refused from the headers, nothing inflated


# -- the export gate: what it checks against -------------------------------------------------

def _export_refused(folder: Path, tmp_path: Path, capsys, *words) -> str:
    out = tmp_path / "exported"
    before = tree_state(tmp_path)
    status, _, err = run_lfd(["export", "--plan", folder, "--format", "ros2", "--out", out], capsys)
    assert_clean_refusal(status, err, *words)
    assert tree_state(tmp_path) == before and not out.exists()
    return err


def _drop_obstacle(folder: Path) -> None:
    arrays, meta = _arrays(folder)
    assert meta["obstacles"]
    meta["obstacles"] = []
    _save(folder, arrays, meta)
    _reseal(folder)


def _no_steps(folder: Path) -> None:
    _stored(_drop_motions)(folder)
    report = json.loads((folder / "verification.json").read_text())
    report["subtasks"], report["order"] = [], []
    (folder / "verification.json").write_text(json.dumps(report))
    _reseal(folder)


def _no_scene_digest(folder: Path) -> None:
    report = json.loads((folder / "verification.json").read_text())
    del report["scene_sha256"]
    (folder / "verification.json").write_text(json.dumps(report))
    _reseal(folder)


GATE = {  # case -> (the plan fixture, change, what the refusal says)
    "another product's scenario": ("plan", _verification_field("scenario", str(MESH_SCENARIO)),
                                   "is not the product the plan"),
    "no motions (steps: [])": ("plan", _no_steps, "holds no motions"),
    "the stored scene lost its obstacle": ("obstacle_plan", _drop_obstacle,
                                           "is not the scene the plan was verified in"),
    "no scene digest": ("plan", _no_scene_digest, "records no scene digest"),
    "a part moved in the stored scene": ("plan", lambda f: (_stored(_set("parts.top_part.position.0", 0.5))(f),
                                                            _reseal(f)), "is not the scene the plan was verified in"),
}


@pytest.mark.parametrize("case", list(GATE))
@pytest.mark.parametrize("command", ["export", "execute"])
def test_the_gate_refuses_what_it_cannot_vouch_for(case, command, request, tmp_path, capsys):
    fixture, change, words = GATE[case]
    folder = _copy(request.getfixturevalue(fixture), tmp_path / "plan")
    change(folder)
    if command == "export":
        _export_refused(folder, tmp_path, capsys, words, "plan again")
    else:
        _execute_refused(folder, tmp_path, capsys, words, "plan again")


def test_the_export_gate_names_the_scene_it_checks(plan, tmp_path, capsys):
    status, out, err = run_lfd(["export", "--plan", plan, "--format", "ros2", "--out", tmp_path / "x"], capsys)
    assert status == 0, err
    assert "in the scene it was verified in (5 parts, 0 obstacles, stored with the plan)" in err
    assert f"{DEFAULT_SCENARIO}'s cell and catalogue" in err or "default.yaml's cell and catalogue" in err


# -- the OS says no: read-only, full, a mount point, long names --------------------------------

@pytest.fixture
def mount(tmp_path):
    """mount(options) -> an empty tmpfs mounted at a new folder; unmounted after the test."""
    mounted = []

    def make(options: str) -> Path:
        point = tmp_path / f"mount{len(mounted)}"
        point.mkdir()
        done = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(point)], capture_output=True)
        if done.returncode != 0:
            pytest.skip(f"cannot mount a tmpfs here: {done.stderr.decode()[-200:]}")
        mounted.append(point)
        return point

    yield make
    for point in mounted:
        subprocess.run(["umount", "-l", str(point)], capture_output=True)


def test_export_to_a_read_only_file_system_is_refused(plan, mount, tmp_path, capsys):
    point = mount("ro,size=1m")
    status, _, err = run_lfd(["export", "--plan", plan, "--format", "ros2", "--out", point / "exported"], capsys)
    assert_clean_refusal(status, err, str(point / "exported"), "read-only file system", "give a folder you can write")
    assert os.listdir(point) == []


def test_plan_into_a_read_only_file_system_is_refused_before_planning(db, mount, capsys):
    point = mount("ro,size=1m")
    started = time.monotonic()
    status, out, err = run_lfd(["plan", "--db", db, "--out", point / "plan"], capsys)
    assert_clean_refusal(status, err, str(point / "plan"), "read-only file system")
    assert time.monotonic() - started < 5 and os.listdir(point) == []


def test_export_to_a_full_disk_is_refused_and_leaves_nothing(plan, mount, capsys):
    point = mount("size=192k")
    status, _, err = run_lfd(["export", "--plan", plan, "--format", "ros2", "--out", point / "exported"], capsys)
    assert_clean_refusal(status, err, str(point / "exported"), "the disk is full", "nothing of this set")
    assert os.listdir(point) == []  # the folder lfd made for it is gone again


def test_export_into_an_immutable_folder_is_refused(plan, tmp_path, capsys):
    folder = tmp_path / "immutable"
    folder.mkdir()
    if subprocess.run(["chattr", "+i", str(folder)], capture_output=True).returncode != 0:
        pytest.skip("chattr +i does not work here")
    try:
        status, _, err = run_lfd(["export", "--plan", plan, "--format", "ros2", "--out", folder], capsys)
        assert_clean_refusal(status, err, str(folder), "not permitted")
        assert os.listdir(folder) == []
    finally:
        subprocess.run(["chattr", "-i", str(folder)], capture_output=True)


def test_export_into_an_empty_mount_point_writes_into_it(plan, mount, capsys):
    """lfd never renames the folder it writes: a mount point is a folder like another."""
    point = mount("size=8m")
    status, _, err = run_lfd(["export", "--plan", plan, "--format", "ros2", "--out", point], capsys)
    assert status == 0, err
    assert (point / "steps.yaml").is_file() and os.path.ismount(point)


@pytest.mark.parametrize("length", [245, 300])
def test_a_long_folder_name(length, plan, tmp_path, capsys):
    """245 characters: a name the file system takes (the set is staged inside it); 300:
    one it does not, refused by name."""
    out = tmp_path / ("x" * length)
    status, _, err = run_lfd(["export", "--plan", plan, "--format", "ros2", "--out", out], capsys)
    if length == 245:
        assert status == 0, err
        assert (out / "steps.yaml").is_file()
    else:
        assert_clean_refusal(status, err, "File name too long", "give a shorter name")
        assert os.listdir(tmp_path) == []


def test_execute_of_a_plan_on_a_read_only_file_system_is_refused_before_it_runs(plan, mount, capsys):
    """The execution could not be recorded there: refused before anything moves."""
    point = mount("size=32m")
    folder = _copy(plan, point / "plan")
    if subprocess.run(["mount", "-o", "remount,ro", str(point)], capture_output=True).returncode != 0:
        pytest.skip("cannot remount the tmpfs read-only")
    before = tree_state(point)
    status, out, err = run_lfd(["execute", "--out", folder], capsys)
    assert_clean_refusal(status, err, str(folder), "read-only file system")
    assert "placed" not in out and tree_state(point) == before


def test_a_run_into_a_read_only_file_system_is_refused_before_the_database_is_opened(db, mount, capsys):
    point = mount("ro,size=1m")
    database = state(db, exact=True)
    status, _, err = run_lfd(["run", "--db", db, "--out", point / "out", "--yes"], capsys)
    assert_clean_refusal(status, err, str(point / "out"), "read-only file system")
    assert os.listdir(point) == [] and state(db, exact=True) == database
