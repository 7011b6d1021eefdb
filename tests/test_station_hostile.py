"""The station against hostile and careless requests: a real ``lfd station`` process on
loopback, its real database, requests as another site, a forged cookie or a careless
script would send them. The station answers only the person at its own page, refuses
with a reason a person reads, and stays usable."""

from __future__ import annotations

import http.client
import json
import os
import re
import shutil
import signal
import socket
import sqlite3
import subprocess
import threading
import time

import pytest

from tests.bad_inputs import assert_clean_refusal, run_lfd, source_database
from tests.conftest import LFD
from tests.test_station import Client
from tests.waiting import until

pytestmark = pytest.mark.slow

_COOKIE = "lfd_station"


class Station:
    """``lfd station`` in its own process on a free port (``extra``: more options)."""

    def __init__(self, folder, *extra, ignoring_ctrl_c: bool = False):
        self.folder = folder
        # ignoring_ctrl_c: started as a script's background job is, with SIGINT ignored.
        ignore = (lambda: signal.signal(signal.SIGINT, signal.SIG_IGN)) if ignoring_ctrl_c else None
        self.process = subprocess.Popen(LFD + ["station", "--realtime-rate", "0", *extra], cwd=folder,
                                        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                        preexec_fn=ignore)
        line = self.process.stdout.readline()
        found = re.search(r"station at http://127\.0\.0\.1:(\d+)/", line)
        assert found, line + self.process.stderr.read()
        self.port = int(found.group(1))
        self.url = f"http://127.0.0.1:{self.port}/"

    def stop(self, sig=signal.SIGINT) -> tuple[int, str]:
        """(exit status, stderr) once it ended."""
        self.process.send_signal(sig)
        _, err = self.process.communicate(timeout=60)
        return self.process.returncode, err


def ask(station, method, path, body=None, headers=None, cookie=None):
    """(status, JSON answer, response headers) of one raw request; ``headers`` may name
    another Host (None as a value: the header left out)."""
    connection = http.client.HTTPConnection("127.0.0.1", station.port, timeout=30)
    headers = dict(headers or {})
    if cookie is not None:
        headers["Cookie"] = f"{_COOKIE}={cookie}"
    if isinstance(body, (dict, list)):
        body = json.dumps(body).encode()
    try:
        connection.putrequest(method, path, skip_host=True, skip_accept_encoding=True)
        headers.setdefault("Host", f"127.0.0.1:{station.port}")
        if body is not None:
            headers.setdefault("Content-Type", "application/json")
            headers.setdefault("Content-Length", str(len(body)))
        for name, value in headers.items():
            if value is not None:
                connection.putheader(name, value)
        connection.endheaders(body)
        response = connection.getresponse()
        raw = response.read()
        try:
            answer = json.loads(raw) if raw else {}
        except ValueError:
            answer = {"raw": raw.decode("latin-1")}
        return response.status, answer, {k.lower(): v for k, v in response.getheaders()}
    finally:
        connection.close()


def _jar_cookie(client: Client) -> str:
    for handler in client.opener.handlers:
        jar = getattr(handler, "cookiejar", None)
        if jar is not None:
            return next(c.value for c in jar if c.name == _COOKIE)
    raise AssertionError("no station cookie")


def _database(folder):
    connection = sqlite3.connect(folder / "lfd.db")
    connection.row_factory = sqlite3.Row
    return connection


@pytest.fixture(scope="module")
def station(request, tmp_path_factory):
    """One station for the module's request cases, on a copy of the demos' database."""
    folder = tmp_path_factory.mktemp("hostile")
    shutil.copy(source_database(request), folder / "lfd.db")
    running = Station(folder)
    try:
        driver = Client(running.url)
        driver.wait("choose", timeout=400)
        assert driver.post("api/control")[0] == 200
        running.driver = driver
        running.driver_cookie = _jar_cookie(driver)
        yield running
    finally:
        running.stop()


@pytest.fixture
def usable(station):
    """After the case: the station still answers, is in no error, and its driver drives."""
    yield station
    state = station.driver.state()
    assert state["stage"] != "error", state["error"]
    assert state["control"]["you_drive"]


def _stage(station) -> str:
    return station.driver.state()["stage"]


# -- Host: DNS rebinding --------------------------------------------------------------------------

_ROUTES = [("GET", "/", None), ("GET", "/api/state", None), ("POST", "/api/control", None),
           ("POST", "/api/command/execute", {}), ("GET", "/learning.html", None)]
_FOREIGN_HOSTS = ["evil.example:{port}", "evil.example", "127.0.0.1:1", "localhost.evil.example:{port}",
                  "127.0.0.1.evil.example:{port}", None]


@pytest.mark.parametrize("host", _FOREIGN_HOSTS, ids=lambda h: str(h))
@pytest.mark.parametrize("method, path, body", _ROUTES, ids=[f"{m} {p}" for m, p, _ in _ROUTES])
def test_a_request_naming_another_host_is_refused(usable, method, path, body, host):
    station = usable
    before = _stage(station)
    headers = {"Host": None if host is None else host.format(port=station.port)}
    status, answer, response = ask(station, method, path, body, headers, cookie=station.driver_cookie)
    assert status == 400, answer
    if host is not None:  # without a Host, HTTP/1.1's server refuses the request before lfd sees it
        assert "answers only as http://127.0.0.1" in answer["reason"]
    assert "set-cookie" not in response  # no cookie for a page served under another name
    assert _stage(station) == before


@pytest.mark.parametrize("host", ["127.0.0.1:{port}", "localhost:{port}", "LOCALHOST:{port}"])
def test_the_station_answers_its_own_names(usable, host):
    status, answer, _ = ask(usable, "GET", "/api/state", headers={"Host": host.format(port=usable.port)})
    assert status == 200 and "stage" in answer


# -- Origin on what changes something ------------------------------------------------------------

_CHANGING = [("POST", "/api/control", None), ("DELETE", "/api/control", None),
             ("POST", "/api/command/order", {"sequence_id": 1}), ("POST", "/api/command/execute", {}),
             ("POST", "/api/command/continue", {}), ("POST", "/api/command/stop", {}),
             ("POST", "/api/command/feedback", {"positive": True}), ("POST", "/api/command/new-run", {}),
             ("POST", "/api/gone", None)]


@pytest.mark.parametrize("origin", ["http://evil.example", "null", "http://127.0.0.1:1", "https://127.0.0.1:{port}"])
@pytest.mark.parametrize("method, path, body", _CHANGING, ids=[f"{m} {p}" for m, p, _ in _CHANGING])
def test_a_foreign_origin_changes_nothing(usable, method, path, body, origin):
    """With the driver's own cookie: only the Origin says another page sent it."""
    station = usable
    before = _stage(station)
    headers = {"Origin": origin.format(port=station.port)}
    status, answer, _ = ask(station, method, path, body, headers, cookie=station.driver_cookie)
    assert status == 403, answer
    assert "may not command the station" in answer["reason"]
    assert _stage(station) == before


@pytest.mark.parametrize("site", ["cross-site", "same-site"])
def test_a_cross_site_fetch_without_origin_is_refused(usable, site):
    status, answer, _ = ask(usable, "POST", "/api/control", headers={"Sec-Fetch-Site": site},
                            cookie=usable.driver_cookie)
    assert status == 403 and "may not command the station" in answer["reason"]


@pytest.mark.parametrize("origin", ["http://127.0.0.1:{port}", "http://localhost:{port}"])
def test_the_station_s_own_origin_is_taken(usable, origin):
    headers = {"Origin": origin.format(port=usable.port), "Sec-Fetch-Site": "same-origin"}
    status, answer, _ = ask(usable, "POST", "/api/control", headers=headers, cookie=usable.driver_cookie)
    assert (status, answer) == (200, {"you_drive": True})


# -- cookies ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("cookie", [None, "0" * 32, "forged-token", "x" * 5000])
def test_a_cookie_the_station_never_issued_gets_no_control(usable, cookie):
    station = usable
    status, answer, _ = ask(station, "POST", "/api/control", cookie=cookie)
    assert status == 400 and "reload the page" in answer["reason"]
    status, answer, _ = ask(station, "POST", "/api/command/new-run", {}, cookie=cookie)
    assert status == 409 and "take control first" in answer["reason"]
    status, answer, _ = ask(station, "GET", "/api/state", cookie=cookie)
    assert status == 200 and answer["control"] == {"you_drive": False, "held": True}


def test_a_page_with_a_stale_cookie_gets_a_fresh_one(usable):
    status, _, response = ask(usable, "GET", "/", cookie="from-an-earlier-station")
    assert status == 200 and f"{_COOKIE}=" in response["set-cookie"]
    fresh = response["set-cookie"].split(f"{_COOKIE}=", 1)[1].split(";", 1)[0]
    assert fresh != "from-an-earlier-station" and "samesite=strict" in response["set-cookie"].lower()
    _, _, again = ask(usable, "GET", "/", cookie=fresh)
    assert "set-cookie" not in again  # an issued cookie is kept


def test_a_watcher_cannot_release_the_driver_s_control(usable):
    watcher = Client(usable.url)
    code, answer = watcher.post("api/control", method="DELETE")
    assert code == 409 and "you do not drive the cell" in answer["reason"]
    assert watcher.post("api/control")[0] == 409  # the driver still holds it
    assert usable.driver.state()["control"]["you_drive"]


# -- bodies and arguments -------------------------------------------------------------------------

_BAD = [
    ("order", b'{"sequence_id": true}', 400, "whole number"),
    ("order", b'{"sequence_id": false}', 400, "whole number"),
    ("order", b'{"sequence_id": [1]}', 400, "whole number"),
    ("order", b'{"sequence_id": 1e400}', 400, "whole number"),
    ("order", b'{"sequence_id": 1.0}', 400, "whole number"),
    ("order", b'{"sequence_id": "1"}', 400, "whole number"),
    ("order", b'{"sequence_id": {"id": 1}}', 400, "whole number"),
    ("order", b'{"sequence_id": 0}', 400, "an order's number"),
    ("order", b'{"sequence_id": -3}', 400, "an order's number"),
    ("order", b'{"sequence_id": 100000000000000000000000000000}', 400, "an order's number"),
    ("order", b'{"sequence_id": ' + b"9" * 5000 + b"}", 400, "not JSON"),  # past Python's digit limit
    ("order", b'{"name": "x"}', 400, "unknown argument 'name'"),
    ("order", b'{"self": 1}', 400, "unknown argument 'self'"),
    ("order", b'{"sequence_id": 1, "arguments": {}}', 400, "unknown argument"),
    ("order", b'{"order": 5}', 400, "must be text"),
    ("order", json.dumps({"order": "right_1, " * 600}).encode(), 400, "characters long"),
    ("order", b'{"sequence_id": NaN}', 400, "not JSON"),
    ("order", b'{"sequence_id": Infinity}', 400, "not JSON"),
    ("execute", b'{"now": true}', 400, "unknown argument 'now'"),
    ("execute", b'{"hidden_space_clear": "yes"}', 400, "true or false"),
    ("execute", b'{"hidden_space_clear": 1}', 400, "true or false"),
    ("continue", b'{"name": "continue"}', 400, "unknown argument"),
    ("new-run", b'{"scenario": "/etc/passwd"}', 400, "unknown argument"),
    ("feedback", b'{"positive": 1}', 400, "true or false"),
    ("feedback", b'{"positive": "yes"}', 400, "true or false"),
    ("feedback", b'{"comment": "fine"}', 400, "give positive"),
    ("feedback", b'{"positive": true, "comment": 7}', 400, "must be text"),
    ("feedback", json.dumps({"positive": True, "comment": "a" * 3000}).encode(), 400, "characters long"),
    ("order", b"[" * 3000, 400, "nests deeper"),
    ("order", b'{"a": {"b": {"c": {"d": {"e": 1}}}}}', 400, "nests deeper"),
    ("order", b"[" * 100_000 + b"]" * 100_000, 413, "larger than the station takes"),
    ("order", b"not json", 400, "not JSON"),
    ("order", b"\xff\xfe{}", 400, "not UTF-8"),
    ("order", b"[1, 2]", 400, "must be a JSON object"),
    ("order", b'"sequence_id"', 400, "must be a JSON object"),
    ("order", json.dumps({"order": "x" * 20_000}).encode(), 413, "larger than the station takes"),
    ("launch", b"{}", 404, "not a command of the station"),
    ("__init__", b"{}", 404, "not a command of the station"),
]


@pytest.mark.parametrize("command, body, status, words", _BAD,
                         ids=[f"{c}-{i}" for i, (c, *_) in enumerate(_BAD)])
def test_a_bad_command_body_is_refused_with_a_reason(usable, command, body, status, words):
    before = _stage(usable)
    code, answer, _ = ask(usable, "POST", f"/api/command/{command}", body, cookie=usable.driver_cookie)
    assert code == status, answer
    assert words in answer["reason"], answer
    assert _stage(usable) == before


def _answer_until_closed(sock) -> str:
    """What the station answered, read until it closes the connection (its refusals say
    ``Connection: close``): a head and its body may come in separate packets."""
    received = b""
    while len(received) < 65536:
        data = sock.recv(4096)
        if not data:
            break
        received += data
    return received.decode("latin-1")


def test_a_content_length_over_the_limit_is_refused_before_the_body(usable):
    """50 MB announced, nothing sent: the answer comes at once."""
    with socket.create_connection(("127.0.0.1", usable.port), timeout=10) as sock:
        sock.sendall((f"POST /api/command/order HTTP/1.1\r\nHost: 127.0.0.1:{usable.port}\r\n"
                      f"Cookie: {_COOKIE}={usable.driver_cookie}\r\nContent-Type: application/json\r\n"
                      f"Content-Length: 50000000\r\n\r\n").encode())
        started = time.monotonic()
        head = _answer_until_closed(sock)
    assert head.startswith("HTTP/1.1 413") and "larger than the station takes" in head
    assert time.monotonic() - started < 5


def test_a_streamed_body_is_cut_off_past_the_limit(usable):
    """A chunked body of up to 50 MB: the station stops reading past its limit and answers 413."""
    sent = 0
    with socket.create_connection(("127.0.0.1", usable.port), timeout=10) as sock:
        sock.sendall((f"POST /api/command/order HTTP/1.1\r\nHost: 127.0.0.1:{usable.port}\r\n"
                      f"Cookie: {_COOKIE}={usable.driver_cookie}\r\nContent-Type: application/json\r\n"
                      f"Transfer-Encoding: chunked\r\n\r\n").encode())
        chunk = b"%x\r\n%s\r\n" % (65536, b" " * 65536)
        try:
            while sent < 50_000_000:
                sock.sendall(chunk)
                sent += 65536
        except OSError:  # the station closed the connection: it read no further
            pass
        sock.settimeout(10)
        head = _answer_until_closed(sock)
    assert head.startswith("HTTP/1.1 413"), head[:200]
    assert sent < 50_000_000


# -- one command at a time ---------------------------------------------------------------------------

def _at_once(station, path, body, count=2):
    """``count`` requests sent together (a double click); their (status, answer)."""
    barrier = threading.Barrier(count)
    answers = []

    def send():
        barrier.wait()
        answers.append(ask(station, "POST", path, body, cookie=station.driver_cookie)[:2])

    threads = [threading.Thread(target=send) for _ in range(count)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=60)
    return sorted(answers, key=lambda a: a[0])


def test_a_double_click_runs_each_command_once(usable):
    """Two Executes at once: one accepted, the other 409; the run's record lists each
    subtask once. The same for the order, each go-ahead, the feedback and New run."""
    station, driver = usable, usable.driver
    if _stage(station) != "choose":
        driver.post("api/command/new-run")
        driver.wait("choose")
    learned = next(o["id"] for o in driver.state()["orders"] if o["learned"])
    first, second = _at_once(station, "/api/command/order", {"sequence_id": learned})
    assert first[0] == 200 and second[0] == 409 and "already planning" in second[1]["reason"]
    driver.wait("verified")
    first, second = _at_once(station, "/api/command/execute", {})
    assert first == (200, {"accepted": "execute"})
    assert second[0] == 409 and "already executing" in second[1]["reason"]
    for _ in range(3):
        driver.wait("waiting")
        first, second = _at_once(station, "/api/command/continue", {})
        assert first[0] == 200 and second[0] == 409, (first, second)
    driver.wait("rate")
    first, second = _at_once(station, "/api/command/feedback", {"positive": True, "comment": "once"})
    assert first[0] == 200 and second[0] == 409, (first, second)
    state = driver.wait("done")
    run_id = state["run"]["id"]
    with _database(station.folder) as db:
        run = db.execute("SELECT * FROM runs WHERE id = ?", (run_id,)).fetchone()
        executed = json.loads(run["executed"])
        ratings = db.execute("SELECT COUNT(*) FROM feedback WHERE sequence_id = ? AND comment = 'once'",
                             (run["sequence_id"],)).fetchone()[0]
    assert run["stage"] == "executed" and sorted(executed) == sorted(set(executed)) and len(executed) == 4
    assert ratings == 1
    first, second = _at_once(station, "/api/command/new-run", {})
    assert first[0] == 200 and second[0] == 409, (first, second)
    driver.wait("choose")


def test_a_fault_in_a_command_leaves_the_station_usable(usable):
    """The reports' folder is a file (the user's, kept): planning cannot write the plan,
    the page says why, and New run works."""
    station, driver = usable, usable.driver
    if _stage(station) != "choose":
        driver.post("api/command/new-run")
        driver.wait("choose")
    out, aside = station.folder / "out", station.folder / "out-aside"
    out.rename(aside)
    out.write_text("the user's own notes\n")
    try:
        learned = next(o["id"] for o in driver.state()["orders"] if o["learned"])
        assert driver.post("api/command/order", {"sequence_id": learned})[0] == 200
        assert _wait_stage(station, "error", "verified", "refused") == "error"
        state = driver.state()
        assert state["error"] and "Traceback" not in state["error"]
        assert out.read_text() == "the user's own notes\n"
        code, answer = driver.post("api/command/execute")
        assert code == 409 and "not now" in answer["reason"]
    finally:
        out.unlink()
        aside.rename(out)
    assert driver.post("api/command/new-run")[0] == 200
    state = driver.wait("choose")
    assert state["error"] is None


def _wait_stage(station, *stages, timeout=120) -> str:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        stage = _stage(station)
        if stage in stages:
            return stage
        time.sleep(0.2)
    raise AssertionError(f"never reached {stages}: {_stage(station)}")


# -- the listening sockets ------------------------------------------------------------------------------

def _listening(pid: int) -> list[str]:
    """The local addresses (hex, as /proc shows them) the process's sockets listen on."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    found = []
    for table in ("tcp", "tcp6"):
        with open(f"/proc/{pid}/net/{table}") as lines:
            for line in list(lines)[1:]:
                fields = line.split()
                if fields[3] == "0A" and fields[9] in inodes:  # 0A: LISTEN
                    found.append(fields[1])
    return found


_LOOPBACK = re.compile(r"^(0100007F|00000000000000000000000001000000):[0-9A-F]{4}$")


def test_the_station_and_its_meshcat_listen_on_loopback_only(usable):
    addresses = _listening(usable.process.pid)
    assert len(addresses) >= 2, addresses  # the page and meshcat
    assert all(_LOOPBACK.match(a) for a in addresses), addresses
    assert usable.driver.state()["meshcat_url"].startswith("http://127.0.0.1:")


def test_a_meshcat_lfd_makes_listens_on_loopback_only():
    from workcell.local_meshcat import local_meshcat

    meshcat = local_meshcat()
    port = meshcat.port()
    mine = [a for a in _listening(os.getpid()) if int(a.split(":")[1], 16) == port]
    assert mine and all(_LOOPBACK.match(a) for a in mine), mine
    assert meshcat.web_url() == f"http://127.0.0.1:{port}"


# -- a stale model -------------------------------------------------------------------------------------

def test_a_new_run_after_a_demo_is_disabled_learns_anew_and_says_so(usable, capsys):
    station, driver = usable, usable.driver
    before = driver.state()["run"]["model"]
    with _database(station.folder) as db:
        demo_id = db.execute("SELECT id FROM demos WHERE disabled = 0 ORDER BY id DESC").fetchone()[0]
    status, _, err = run_lfd(["demo", "disable", "--db", station.folder / "lfd.db", demo_id], capsys)
    assert status == 0, err
    if _stage(station) not in ("done", "rate", "refused", "verified", "choose", "error"):
        driver.wait("choose", "done")
    assert driver.post("api/command/new-run")[0] == 200
    state = driver.wait("choose")
    assert "stale" in state["notice"] and state["run"]["model"] != before
    assert any("learning anew" in line for line in state["log"])


# -- Ctrl-C while recording ---------------------------------------------------------------------------

def test_ctrl_c_while_recording_ends_at_once_and_keeps_the_finished_demos(request, tmp_path):
    shutil.copy(source_database(request), tmp_path / "lfd.db")
    with _database(tmp_path) as db:
        have = db.execute("SELECT COUNT(*) FROM demos WHERE disabled = 0").fetchone()[0]
    station = Station(tmp_path, "--demos", str(have + 3), "--workers", "1")
    try:
        watcher = Client(station.url)
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline:
            progress = watcher.state()["progress"]
            if progress and progress["label"] == "recording demos" and progress["done"] >= 1:
                break
            time.sleep(0.3)
        else:
            raise AssertionError(f"no demo recorded: {watcher.state()}")
        workers = _children(station.process.pid)
        assert workers, "the demo is recorded in a worker process"
        started = time.monotonic()
        status, err = station.stop()
        took = time.monotonic() - started
    finally:
        if station.process.poll() is None:
            station.process.kill()
    until(lambda: not any(os.path.exists(f"/proc/{pid}") for pid in workers), "the workers to end", timeout=5)
    assert status == 130, err[-2000:]
    assert took < 8, took
    assert "Traceback" not in err, err[-2000:]
    with _database(tmp_path) as db:
        kept = db.execute("SELECT COUNT(*) FROM demos WHERE disabled = 0").fetchone()[0]
    assert have + 1 <= kept < have + 3
    assert f"holds {kept} of the {have + 3} demos" in err and "kept" in err


@pytest.mark.parametrize("ignoring_ctrl_c", [False, True])
def test_ctrl_c_while_learning_ends_at_once(request, tmp_path, ignoring_ctrl_c):
    """Also when the station was started with Ctrl-C ignored (a script's background job):
    the signal still stops it, and it still ends as interrupted."""
    from tests.conftest import _only_demos

    shutil.copy(source_database(request), tmp_path / "lfd.db")
    _only_demos(tmp_path / "lfd.db")  # no model: the station learns one first
    station = Station(tmp_path, ignoring_ctrl_c=ignoring_ctrl_c)
    try:
        watcher = Client(station.url)
        until(lambda: watcher.state()["stage"] == "learning", "the station learning", timeout=120, every=0.05)
        started = time.monotonic()
        status, err = station.stop()
        took = time.monotonic() - started
    finally:
        if station.process.poll() is None:
            station.process.kill()
    assert status == 130 and "Traceback" not in err, err[-2000:]
    assert took < 10, took
    assert "stopped while learning" in err
    with _database(tmp_path) as db:
        assert db.execute("SELECT COUNT(*) FROM models").fetchone()[0] == 0


def _children(pid: int) -> list[int]:
    """The processes whose parent is ``pid``."""
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as stat:
                    parent = int(stat.read().rsplit(")", 1)[1].split()[1])
            except (OSError, ValueError, IndexError):
                continue
            if parent == pid:
                found.append(int(entry))
    return found


# -- the command line -----------------------------------------------------------------------------------

@pytest.mark.parametrize("option, value, words", [
    ("--demos", "100000", "at most 1000"), ("--demos", "0", "at least 1"),
    ("--realtime-rate", "nan", "give 0"), ("--realtime-rate", "inf", "give 0"),
    ("--realtime-rate", "-5", "give 0"), ("--realtime-rate", "1e-9", "give 0"),
    ("--realtime-rate", "1000", "give 0"), ("--realtime-rate", "fast", "not a number"),
    ("--port", "70000", "at most 65535"), ("--port", "-1", "at least 0"), ("--port", "80.5", "whole number"),
    ("--workers", "1000", "at most 64"), ("--seed", "99999999999", "at most"),
])
def test_lfd_station_refuses_an_option_out_of_range(option, value, words, capsys, tmp_path):
    status, out, err = run_lfd(["station", "--db", tmp_path / "lfd.db", option, value], capsys)
    assert_clean_refusal(status, err, option, words)
    assert not (tmp_path / "lfd.db").exists()


def test_lfd_station_refuses_a_file_for_its_reports_folder(capsys, tmp_path):
    (tmp_path / "notes").write_text("the user's\n")
    status, out, err = run_lfd(["station", "--db", tmp_path / "lfd.db", "--out", tmp_path / "notes"], capsys)
    assert_clean_refusal(status, err, "--out", "is a file; give a folder")
    assert (tmp_path / "notes").read_text() == "the user's\n" and not (tmp_path / "lfd.db").exists()


def test_lfd_station_on_a_port_in_use_says_so(capsys, tmp_path):
    taken = socket.socket()
    taken.bind(("127.0.0.1", 0))
    taken.listen(1)
    try:
        port = taken.getsockname()[1]
        status, out, err = run_lfd(["station", "--db", tmp_path / "lfd.db", "--port", port], capsys)
    finally:
        taken.close()
    assert_clean_refusal(status, err, f"port {port} is in use", "give another --port or 0 for a free one")


@pytest.mark.parametrize("layout", ["a project folder", "a user's run.json", "a user's plan folder"])
def test_lfd_station_refuses_a_reports_folder_it_did_not_make(layout, capsys, tmp_path):
    """The station writes run.json, learning.html and plan/ only into a folder of its own:
    a folder of the user's is refused before the cell starts, and nothing in it changes."""
    from tests.bad_inputs import tree_state

    out = tmp_path / "out"
    if layout == "a project folder":
        (out / ".git").mkdir(parents=True)
        (out / "README.md").write_text("mine\n")
    elif layout == "a user's run.json":
        out.mkdir()
        (out / "run.json").write_text('{"mine": true}\n')
    else:
        (out / "plan").mkdir(parents=True)
        (out / "plan" / "notes.txt").write_text("mine\n")
    before = tree_state(tmp_path)
    status, _, err = run_lfd(["station", "--db", tmp_path / "lfd.db", "--out", out], capsys)
    assert_clean_refusal(status, err, "lfd did not make it", "give a new folder")
    assert tree_state(tmp_path) == before
