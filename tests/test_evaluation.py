"""`lfd evaluate`: randomised scenes planned, verified and executed, in a process pool and
on a Ray instance the test starts; the two give the same results."""

import json
import os
import secrets
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

from lfd.evaluation import OUTCOMES, scene_jobs
from tests.conftest import LFD

# The pooled evaluation takes half a minute: the module's tests stay on one worker.
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("evaluation")]


@pytest.fixture(scope="module")
def trained(first_run, tmp_path_factory):
    """A database with the demos and the model of the first run."""
    folder = tmp_path_factory.mktemp("evaluation")
    shutil.copy(first_run[0] / "lfd.db", folder / "lfd.db")
    return folder


@pytest.fixture(scope="module")
def pooled(trained):
    run = subprocess.run(LFD + ["evaluate", "--scenes", "2", "--seed", "3", "--workers", "2", "--out", "pool"],
                         cwd=trained, capture_output=True, text=True, timeout=1200)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    return json.loads((trained / "pool" / "evaluation.json").read_text()), run


@pytest.mark.long
def test_evaluation_json_reports_success_collisions_and_stage_times(pooled, trained):
    report, run = pooled
    assert report["scenes"] == 2 and 0.0 <= report["success_rate"] <= 1.0
    assert report["collisions_executed"] == 0  # verified motions never collide
    assert sum(report["outcomes"].values()) == 2 and set(report["outcomes"]) == set(OUTCOMES)
    assert report["command"].startswith("lfd evaluate --difficulty paper --scenes 2 --seed 3 --workers 2")
    for scene in report["scenes_detail"]:
        assert scene["outcome"] in OUTCOMES
        assert scene["seconds"]["total"] > 0 and "perception" in scene["seconds"]
        if scene["outcome"] == "success":
            placement = scene["execution"]["placement"]
            assert len(placement) == 4
            assert all(p["demonstrated_mm"] < 3 and p["demonstrated_deg"] < 2 and p["fastened"]
                       for p in placement.values())
        else:
            assert scene["reason"]
    assert report["success_rate"] == report["outcomes"]["success"] / 2
    assert report["success_rate"] >= 0.5
    assert {"perception", "adaptation", "planning_and_verification"} <= set(report["stage_seconds"])
    page = (trained / "pool" / "evaluation.html").read_text()
    assert "success rate" in page and page.count("<img") >= 1
    successes = report["outcomes"].get("success", 0)
    assert f"<h1>Evaluation: {successes} of 2 scenes succeeded ({100 * report['success_rate']:.1f}%), " \
           f"{report['collisions_executed']} collisions</h1>" in page
    assert 'id="headline"' in page and 'href="#clearance"' in page
    planned = [s for s in report["scenes_detail"] if s.get("min_clearance_m") is not None]
    assert all(s["transit_clearance_m"] >= s["min_clearance_m"] and s["required_clearance_m"] == 0.0 for s in planned)
    assert "success rate" in run.stdout


def test_the_clearance_plot_has_scene_ticks_an_axis_from_zero_and_the_required_margin():
    from lfd.evaluation import _clearance_figure

    records = [{"index": k, "outcome": "success", "min_clearance_m": 0.004, "transit_clearance_m": 0.05 + 0.01 * k,
                "required_clearance_m": 0.0} for k in range(3)]
    fig = _clearance_figure(records)
    ax = fig.axes[0]
    fig.canvas.draw()
    assert ax.get_ylim()[0] == 0.0 and ax.get_ylim()[1] >= 150
    ticks = [t for t in ax.get_xticks() if ax.get_xlim()[0] <= t <= ax.get_xlim()[1]]
    assert ticks and all(float(t).is_integer() for t in ticks)
    assert any(line.get_ydata()[0] == 0.0 and "required" in line.get_label() for line in ax.get_lines())
    assert ax.get_xlabel() and ax.get_ylabel()


def test_the_strata_labels_stay_at_least_11_px_on_the_page(monkeypatch):
    import workcell.report
    from lfd.evaluation import _strata_section

    bins = {f"{k}-{k + 2} cm": {"scenes": 3, "success": 3, "refused": 0, "collided": 0} for k in range(0, 10, 2)}
    summary = {"strata": {key: {"title": key, "bins": bins} for key in ("a", "b", "c", "d", "e")}}
    shown, real = [], workcell.report.figure_png
    monkeypatch.setattr(workcell.report, "figure_png", lambda fig: shown.append(fig) or real(fig))
    _strata_section(workcell.report.HtmlReport("strata"), summary)
    (fig,) = shown
    page_width_px, dpi = 1100, 90  # the page's widest figure, report.html's 90 dpi
    scale = min(1.0, page_width_px / (fig.get_figwidth() * dpi))
    for ax in fig.axes:
        if ax.get_visible():
            sizes = [label.get_fontsize() for label in ax.get_xticklabels()]
            assert sizes and min(sizes) * dpi / 72 * scale >= 11, sizes


def test_scene_jobs_are_seeded_and_keep_obstacles_off_the_targets(default_scenario, learned_model):
    jobs = scene_jobs(default_scenario, learned_model.task, n_scenes=6, seed=11)
    again = scene_jobs(default_scenario, learned_model.task, n_scenes=6, seed=11)
    assert [(j.scenario.parts, j.scenario.obstacles, j.order) for j in jobs] == \
        [(j.scenario.parts, j.scenario.obstacles, j.order) for j in again]
    base = default_scenario.parts
    for job in jobs:
        for name, pose in job.scenario.parts.items():
            assert np.hypot(*np.subtract(pose.xy, base[name].xy)) <= 0.10 + 1e-9
            assert abs(pose.yaw_deg - base[name].yaw_deg) <= 45 + 1e-9
        assert sorted(job.order) == sorted(learned_model.task.order)
    assert any(not j.learned_order for j in jobs) and any(j.scenario.obstacles for j in jobs)
    # No obstacle on a target: 4 cm from every part and every goal spot around the base.
    from workcell.scenes import _obstacle_gap

    assert all(_obstacle_gap(j.scenario, default_scenario.assembly) >= 0.04 for j in jobs if j.scenario.obstacles)


_POOL_THAT_IS_KILLED = """
import sys, time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from lfd.worker_process import start_worker
if __name__ == "__main__":
    pool = ProcessPoolExecutor(2, mp_context=get_context("spawn"), initializer=start_worker)
    busy = [pool.submit(time.sleep, 60) for _ in range(2)]  # two workers, each busy a minute
    time.sleep(8)  # the workers started (spawned, pydrake not imported)
    print("ready", flush=True)
    time.sleep(120)
"""


def _children(pid: int) -> set:
    children = set()
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            children.add(int(stat.parent.name))
    return children


def test_the_workers_of_a_killed_command_stop_with_it():
    """``kill`` the command (not Ctrl-C) in the middle of its scenes: its busy workers
    end within seconds, rather than go on computing what no one will collect."""
    parent = subprocess.Popen([sys.executable, "-c", _POOL_THAT_IS_KILLED], stdout=subprocess.PIPE, text=True)
    try:
        assert parent.stdout.readline().strip() == "ready"
        workers = {pid for pid in _children(parent.pid)
                   if "spawn_main" in Path(f"/proc/{pid}/cmdline").read_text(errors="replace")}
        assert len(workers) == 2
    finally:
        parent.kill()
        parent.wait()
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline and any(Path(f"/proc/{pid}").exists() for pid in workers):
        time.sleep(0.2)
    alive = [pid for pid in workers if Path(f"/proc/{pid}").exists()
             and Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"]
    assert not alive, f"workers {alive} outlived their command"


def test_a_scene_that_kills_its_worker_is_marked_crashed_and_the_others_go_on(trained, default_scenario):
    """Drake stops on a box of negative size (a wrong measurement once gave one, and the
    whole evaluation ended there): that scene is recorded as crashed, with Drake's words,
    the stage it reached and the time of every stage so far, and the other scenes still
    get theirs."""
    from dataclasses import replace

    from lfd.database import RobotDatabase
    from lfd.evaluation import evaluate
    from lfd.identification import originals_from_demos
    from lfd.learning import model_to_record, newest_or_learned_model
    from workcell.obstacle_shapes import BoxShape
    from workcell.scenario import ObjectPose, Obstacle

    with RobotDatabase(trained / "lfd.db") as db:
        model = newest_or_learned_model(db, say=lambda text: None)
        originals = [o.to_dict() for o in originals_from_demos(db.demo(d) for d in model.demo_ids)]
    # Extreme scenes: each is refused before execution, so the test stays short.
    jobs = scene_jobs(default_scenario, model.task, n_scenes=2, seed=0, difficulty="extreme")
    broken = Obstacle(name="obstacle_9", pose=ObjectPose(xy=(0.6, 0.0)), shape=BoxShape((0.1, -0.05, 0.1)))
    jobs[0] = replace(jobs[0], scenario=replace(jobs[0].scenario, obstacles=(*jobs[0].scenario.obstacles, broken)))
    records = evaluate(model_to_record(model), originals, jobs, workers=2)
    assert [r["index"] for r in records] == [0, 1]
    assert records[0]["outcome"] == "crashed" and "Box" in records[0]["reason"]
    # The stage it stopped in, named in its reason, and every stage's time so far.
    crashed_in = records[0]["crashed_in"]
    assert crashed_in in records[0]["seconds"] and records[0]["seconds"]["total"] >= records[0]["seconds"][crashed_in]
    assert f"stopped in {crashed_in} before it ended" in records[0]["reason"]
    assert records[1]["outcome"].startswith("refused")


def _free_ports(count: int) -> list:
    """``count`` different ports nothing listens on now."""
    sockets = [socket.socket() for _ in range(count)]
    try:
        for s in sockets:
            s.bind(("127.0.0.1", 0))
        return [s.getsockname()[1] for s in sockets]
    finally:
        for s in sockets:
            s.close()


@contextmanager
def _ray_head(temp: Path, env: dict):
    """A Ray head of this test's own: ``ray start --head --block``, on free ports. Yields
    its address; afterwards SIGTERM to that command stops what it started, and nothing
    else (``ray stop`` stops every Ray instance on the machine)."""
    ray = str(Path(sys.executable).parent / "ray")
    port, agent_port = _free_ports(2)
    log = temp / "ray_start.log"
    with log.open("w") as out:
        head = subprocess.Popen([ray, "start", "--head", "--block", "--port", str(port), "--num-cpus", "2",
                                 "--include-dashboard=false", "--dashboard-agent-listen-port", str(agent_port),
                                 "--temp-dir", str(temp / "t")], stdout=out, stderr=subprocess.STDOUT, env=env)
    try:
        deadline = time.monotonic() + 300
        while "Ray runtime started" not in log.read_text():
            assert head.poll() is None and time.monotonic() < deadline, log.read_text()
            time.sleep(0.5)
        yield f"127.0.0.1:{port}"
    finally:
        head.terminate()
        head.wait(timeout=120)


@pytest.mark.long
def test_the_same_scenes_on_a_local_ray_cluster_with_token_authentication(pooled, trained):
    """A secured cluster, as recent Ray releases start one: the head gets a token; lfd is
    given the token file (--ray-token) and nothing else, and without it is refused clearly."""
    import ray as _  # noqa: F401  (the test needs Ray; it is in the test extra)

    # Ray's socket paths must stay under 107 bytes: a short folder of its own.
    temp = Path(tempfile.mkdtemp(prefix="ray", dir="/tmp"))
    token = temp / "auth_token"
    token.write_text(secrets.token_hex(32))
    client = {k: v for k, v in os.environ.items() if not k.startswith("RAY_AUTH")}
    client.update(RAY_USAGE_STATS_ENABLED="0", HOME=str(temp))  # no ~/.ray/auth_token to fall back on
    # Ray starts its workers at niceness 15: beside the other test worker they would crawl.
    head = {**client, "RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN_PATH": str(token), "RAY_worker_niceness": "0"}
    try:
        with _ray_head(temp, head) as address:
            refused = subprocess.run(LFD + ["evaluate", "--scenes", "1", "--seed", "3", "--ray", address,
                                            "--out", "refused"], cwd=trained, capture_output=True, text=True,
                                     timeout=600, env=client)
            assert refused.returncode == 2, refused.stdout[-3000:] + refused.stderr[-3000:]
            assert "--ray-token" in refused.stderr and "Traceback" not in refused.stderr
            run = subprocess.run(LFD + ["evaluate", "--scenes", "1", "--seed", "3", "--ray", address,
                                        "--ray-token", str(token), "--out", "ray"], cwd=trained,
                                 capture_output=True, text=True, timeout=1200, env=client)
            assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    finally:
        shutil.rmtree(temp, ignore_errors=True)
    on_ray = json.loads((trained / "ray" / "evaluation.json").read_text())
    in_pool = pooled[0]
    assert on_ray["ray"] == address and on_ray["scenes"] == 1
    for a, b in zip(on_ray["scenes_detail"], in_pool["scenes_detail"]):
        assert a["outcome"] == b["outcome"] and a["order"] == b["order"]
        if "execution" in a:
            for part, p in a["execution"]["placement"].items():
                assert p["demonstrated_mm"] == pytest.approx(b["execution"]["placement"][part]["demonstrated_mm"],
                                                             abs=1e-6)
