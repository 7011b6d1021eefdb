"""``lfd evaluate``: how well a learned task holds up over many randomised scenes.

Each scene (:func:`scene_jobs`) is the demonstration scene with every part moved up to
10 cm and turned up to 45 degrees, zero to two tools dropped on the table (never on a
target, the paper's premise) and an order of the subtasks: the learned one or, half of
the time, another one the task's dependencies allow (a collaborator's suggestion).
:func:`evaluate_scene` runs the whole online phase on it (:mod:`lfd.online`): perceive,
identify, adapt, plan, verify and, when verification passes, execute in the simulator.

A scene is a success when the plan was verified and executed, every part lies within
3 mm and 2 degrees of where the demos placed it and was fastened, and nothing touched
anything the plan did not intend. ``collisions_executed`` counts the executed motions
that did touch something: verification passed them, so it must be zero.

Scenes run in a process pool (``workers``) or on a Ray cluster (``ray_address``); the
work and the results are the same. ``evaluation.json`` is documented in
``docs/evaluation_format.md``.
"""

from __future__ import annotations

import itertools
import math
import os
import re
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial import Delaunay

from lfd.adaptation import AdaptationParameters
from lfd.learning import model_from_record
from lfd.online import (
    OUTCOMES,
    OnlinePhase,
    Refusal,
    RefusalKind,
    RefusedError,
    StageClock,
    classify,
    verification_refusal,
)
from lfd.sequences import SequenceError, check_order
from lfd.worker_process import start_worker
from verify.plan_files import now
from verify.preview import write_preview
from verify.report import write_json
from workcell import build_station
from workcell.errors import UserError
from workcell.hazards import HAZARDS, extreme_scene
from workcell.kinematics import arm_kinematics
from workcell.objects import SceneObject, part_yaw_symmetry, symmetric_yaw_difference
from workcell.perception.box_pixels import inside_box
from workcell.report import HtmlReport, new_figure
from workcell.scenes import DIFFICULTIES

if TYPE_CHECKING:
    from workcell.scenario import Scenario

__all__ = ["EvaluationError", "SceneJob", "scene_jobs", "scene_strata", "evaluate_scene", "evaluate", "summarise",
           "write_evaluation", "hazard_named", "crashed_record", "STRATA", "OUTCOMES"]

_SCENES_PER_WORKER = 8

# What the evaluation is broken down by: a scene record's ``strata`` key -> (title, bins);
# a bin is (label, low, high) of the value, low included; text values are their own bins.
# Stratum -> (title, bins (label, low, high) or None: by the value itself).
STRATA: dict[str, tuple[str, list[tuple[str, float, float]] | None]] = {
    "shift_cm": ("largest part shift (cm)", [("0-5", 0, 5), ("5-10", 5, 10), ("10-15", 10, 15.001),
                                             ("over 15", 15.001, float("inf"))]),
    "turn_deg": ("largest part turn (deg)", [("0-30", 0, 30), ("30-60", 30, 60), ("60-90", 60, 90.001),
                                             ("over 90", 90.001, float("inf"))]),
    "obstacles": ("obstacles", [("0", 0, 1), ("1", 1, 2), ("2", 2, 3), ("3", 3, 4), ("4+", 4, float("inf"))]),
    "obstacle_height_cm": ("tallest obstacle (cm)", [("none", 0, 1e-9), ("up to 10", 1e-9, 10),
                                                    ("10-20", 10, 20), ("20-30", 20, 30.001)]),
    "order": ("order", None),
}


class EvaluationError(UserError):
    """An evaluation that cannot run as asked (workers, the Ray cluster); the message says why."""


@dataclass(frozen=True)
class SceneJob:
    """One scene to evaluate: the scenario, the order to run, and what sets it apart.

    ``strata`` holds what the evaluation is broken down by (:data:`STRATA`); ``hazard``
    (an *extreme* scene) what makes it impossible (:meth:`workcell.hazards.Hazard.to_dict`).
    """

    index: int
    scenario: Scenario
    order: tuple
    learned_order: bool
    difficulty: str = "paper"
    strata: dict = field(default_factory=dict)
    hazard: dict | None = None
    preview_dir: str | None = None  # where a scene that did not succeed writes its preview
    lift: str = "clearance"  # the adaptation's lift rule (lfd.adaptation.LIFT_RULES)


def _allowed_orders(task) -> list:
    orders = []
    for order in itertools.permutations(task.order):
        try:
            orders.append(tuple(check_order(task, list(order))))
        except SequenceError:
            continue
    return orders


def scene_jobs(base_scenario, task, *, n_scenes: int, seed: int, difficulty: str = "paper",
               only: list | None = None) -> list:
    """``n_scenes`` randomised scenes with their orders, each from its own seed (seed, i),
    at ``difficulty`` (``paper``, ``hard`` or ``extreme``: see :mod:`workcell.scenes`
    and :mod:`workcell.hazards`); with ``only``, just those scene indices."""
    if difficulty not in (*DIFFICULTIES, "extreme"):
        raise EvaluationError(f"--difficulty {difficulty}: use one of {', '.join([*DIFFICULTIES, 'extreme'])}")
    if only is not None and any(not 0 <= i < n_scenes for i in only):
        raise EvaluationError(f"--only {','.join(map(str, only))}: scene indices run from 0 to {n_scenes - 1}")
    station = build_station(base_scenario, cameras=False)
    camera_xyz = station.plant.GetFrameByName("camera_optical").CalcPoseInWorld(
        station.plant.CreateDefaultContext()).translation()
    allowed = _allowed_orders(task)
    others = [o for o in allowed if list(o) != list(task.order)]
    shoulders = ({arm: k.shoulder_position() for arm, k in arm_kinematics(base_scenario.models).items()}
                 if difficulty == "extreme" else None)
    jobs = []
    for i in range(n_scenes) if only is None else sorted(set(only)):
        rng = np.random.default_rng([seed, i])
        hazard = None
        if difficulty == "extreme":
            assert shoulders is not None  # measured for extreme scenes
            # The hazards in turn, so that any three scenes in a row hold each.
            scenario, found = extreme_scene(base_scenario, rng, shoulders=shoulders, camera_xyz=camera_xyz,
                                            kind=HAZARDS[i % len(HAZARDS)])
            hazard = found.to_dict()
        else:
            scenario = DIFFICULTIES[difficulty].scene(base_scenario, rng, camera_xyz=camera_xyz)
        scenario = scenario.with_seed(int(rng.integers(2**31)))
        if difficulty != "extreme" and DIFFICULTIES[difficulty].every_order:
            order = allowed[i % len(allowed)]
        else:
            learned = not others or rng.random() < 0.5
            order = tuple(task.order) if learned else others[int(rng.integers(len(others)))]
        learned = list(order) == list(task.order)
        jobs.append(SceneJob(i, scenario, tuple(order), learned, difficulty,
                             scene_strata(base_scenario, scenario, learned), hazard))
    return jobs


def scene_strata(base_scenario, scenario, learned_order: bool) -> dict:
    """What sets a scene apart from the demonstrations' (:data:`STRATA`): the largest
    part shift (cm) and turn (degrees, the smallest the part's symmetry allows), the
    obstacles' count and largest height (cm), and whether the order is the learned one."""
    assembly = scenario.assembly
    shift, turn = 0.0, 0.0
    for name, pose in scenario.parts.items():
        before = base_scenario.parts[name]
        shift = max(shift, math.dist(pose.xy, before.xy))
        spec = assembly.parts[name]
        turn = max(turn, abs(math.degrees(symmetric_yaw_difference(
            math.radians(pose.yaw_deg), math.radians(before.yaw_deg), spec.size, part_yaw_symmetry(spec)))))
    return {"shift_cm": 100 * shift, "turn_deg": turn, "obstacles": len(scenario.obstacles),
            "obstacle_height_cm": 100 * max((o.size[2] for o in scenario.obstacles), default=0.0),
            "order": "learned" if learned_order else "other"}


def evaluate_scene(model_record: dict, originals: list, job: SceneJob) -> dict:
    """The online phase on one scene; a JSON-able record of what happened (see OUTCOMES).

    ``model_record`` is :func:`lfd.learning.model_to_record`, ``originals`` the demos'
    objects as :meth:`SceneObject.to_dict` records: plain data, so that the job can run in
    another process or on another machine.
    """
    clock = StageClock()
    phase = OnlinePhase(job.scenario, [SceneObject.from_dict(o) for o in originals],
                        model=model_from_record(model_record),
                        clock=clock, adaptation=AdaptationParameters(lift=job.lift))
    record = _scene_record(job, clock.seconds)
    try:
        return _evaluated(phase, record, clock=clock, job=job)
    except (Exception, SystemExit) as err:  # pydrake reports a failed Drake check as SystemExit
        record.update(crashed_record(job, _error_words(err), stage=clock.current))
        record["seconds"] = dict(clock.seconds, total=time.perf_counter() - clock.start)
        return record


def _evaluated(phase: OnlinePhase, record: dict, *, clock: StageClock, job: SceneJob) -> dict:
    try:
        scene = phase.perceive()
        record["obstacles_perceived"] = len(scene.obstacles)
        plan = phase.plan(scene, list(job.order))
    except RefusedError as err:
        return _done(record, classify(err.refusal), clock=clock, job=job, refused_kind=err.refusal.kind)
    verdicts = [s.verdict for s in plan.subtasks if s.verdict is not None]
    record["min_clearance_m"] = min((v.min_clearance_m for v in verdicts), default=None)
    record.update(_transit_clearance(verdicts))
    record["planning_notes"] = {s.key: list(s.trajectory.notes) for s in plan.subtasks
                                if s.trajectory is not None and s.trajectory.notes}
    refusal = verification_refusal(plan)
    if refusal is not None:
        return _done(record, classify(refusal), clock=clock, job=job, refused_kind=refusal.kind, plan=plan)
    record["hidden_space"] = plan.hidden_space()
    refusal = looked_behind(plan, scene, job.scenario)
    if refusal is not None:
        return _done(record, classify(refusal), clock=clock, job=job, refused_kind=refusal.kind, plan=plan)
    outcome = phase.execute(plan, bodies=scene.bodies)
    record["execution"] = outcome.to_dict()
    return _done(record, classify(outcome=outcome), clock=clock, job=job, plan=plan)


def looked_behind(plan, scene, scenario) -> Refusal | None:
    """The collaborator's answer where ``plan`` goes behind perceived tools, where the
    camera cannot see (:meth:`verify.plan.ScenePlan.hidden_space`): as a person looking
    at the cell would, from the scenario's truth. Some of a tool of ``scenario`` standing
    inside what a tool the plan goes behind hides, and outside every tool perception
    reported (grown by 5 mm: it was measured short there, or not seen at all), is a
    refusal that names it; None when there is none."""
    hidden = plan.hidden_space()
    for tool, (obj, corners) in plan.hidden_solids().items():
        solid = Delaunay(corners)
        table_z = float(obj.position[2] - obj.size[2] / 2)
        for true in scenario.obstacles:
            points = _box_points(true, table_z)
            known = np.zeros(len(points), dtype=bool)
            for seen in scene.obstacles:
                known |= _inside(points, seen, _REPORTED_GROWTH)
            if np.any((solid.find_simplex(points) >= 0) & ~known):
                unreported = "beyond what perception measured of it" if known.any() else "that perception did not report"
                return Refusal("perception", "tool hidden",
                               f"{', '.join(hidden[tool])} would go behind the tool perceived as {tool} (x "
                               f"{obj.position[0]:.3f}, y {obj.position[1]:.3f}), where the camera cannot see, and the "
                               f"collaborator sees a tool standing there {unreported} (the scenario's {true.name}, x "
                               f"{true.pose.xy[0]:.3f}, y {true.pose.xy[1]:.3f}): move it into view")
    return None


_REPORTED_GROWTH = 0.005  # m: as verification grows a perceived tool (verify.collision.OBSTACLE_PADDING)


def _inside(points: np.ndarray, obj, grow: float) -> np.ndarray:
    """Which of ``points`` (n, 3) lie in the upright box ``obj`` (position, yaw, size)
    grown by ``grow`` (m) on every side, shape (n,)."""
    position, size = np.asarray(obj.position, dtype=float), np.asarray(obj.size, dtype=float)
    return inside_box(points[:, :2], position[:2], float(obj.yaw), size[:2], grow) & \
        (np.abs(points[:, 2] - position[2]) <= size[2] / 2 + grow)


def _box_points(obstacle, table_z: float, n: int = 5) -> np.ndarray:
    """An n x n x n grid of points over an obstacle's bounding box standing on the table
    at ``table_z``, shape (n**3, 3), world frame."""
    u = np.linspace(-0.5, 0.5, n)
    local = np.stack(np.meshgrid(u, u, u + 0.5, indexing="ij"), axis=-1).reshape(-1, 3) * np.asarray(obstacle.size)
    yaw = math.radians(obstacle.pose.yaw_deg)
    c, s = math.cos(yaw), math.sin(yaw)
    xy = local[:, :2] @ np.array([[c, s], [-s, c]]) + np.asarray(obstacle.pose.xy)
    return np.column_stack([xy, table_z + np.clip(local[:, 2], 0.001, None)])


def _transit_clearance(verdicts: list) -> dict:
    """The plan's smallest clearance in transit (to obstacles, the other arm, the torso,
    the table, the parts away from the grasp and the release) and the margin verification
    required, as a scene record keeps them (empty without verdicts that group their clearance)."""
    groups = [v.clearance_groups for v in verdicts if v.clearance_groups is not None]
    if not groups:
        return {}
    nearest = [(g.smallest_transit(), g.influence_m) for g in groups]
    distances = [g.closest.distance if g.closest is not None else influence for g, influence in nearest]
    return {"transit_clearance_m": min(distances), "required_clearance_m": max(g.required_m for g, _ in nearest)}


def _scene_record(job: SceneJob, seconds: dict) -> dict:
    """What a scene's record says before it runs: the scene, its order, its strata."""
    return {"index": job.index, "seed": job.scenario.seed, "order": list(job.order),
            "learned_order": job.learned_order, "obstacles": len(job.scenario.obstacles),
            "difficulty": job.difficulty, "strata": job.strata, "hazard": job.hazard,
            "scene": {"parts": {n: {"xy": list(p.xy), "yaw_deg": p.yaw_deg} for n, p in job.scenario.parts.items()},
                      "obstacles": [{"xy": list(o.pose.xy), "yaw_deg": o.pose.yaw_deg, **o.shape.entry()}
                                    for o in job.scenario.obstacles]},
            "seconds": seconds}


def crashed_record(job: SceneJob, how: str, *, stage: str | None = None) -> dict:
    """The record of a scene that stopped with an error, or whose process died, before
    it ended (outcome ``crashed``); ``how`` says what happened, ``stage`` (``crashed_in``)
    the stage it stopped in, when known."""
    record = _scene_record(job, {})
    record["outcome"] = "crashed"
    where = f" in {stage}" if stage else ""
    record["reason"] = f"the scene stopped{where} before it ended: {how}"
    record["crashed_in"] = stage
    if job.hazard is not None:
        record["hazard_named"] = False
    return record


def _done(record: dict, outcome: tuple, *, clock, job: SceneJob, refused_kind: RefusalKind | None = None,
          plan=None) -> dict:
    record["outcome"], record["reason"] = outcome
    if refused_kind is not None:
        record["refused_kind"] = refused_kind
    if job.hazard is not None:
        record["hazard_named"] = hazard_named(job.hazard, record)
    if plan is not None and job.preview_dir is not None and record["outcome"] != "success":
        path = Path(job.preview_dir) / f"scene_{job.index:04d}.html"
        path.parent.mkdir(parents=True, exist_ok=True)
        write_preview(job.scenario, plan, path, refused=True)
        record["preview"] = str(path.relative_to(Path(job.preview_dir).parent))
    record["seconds"] = dict(clock.seconds, total=time.perf_counter() - clock.start)
    return record


def hazard_named(hazard: dict, record: dict) -> bool:
    """Whether an *extreme* scene got the right answer: refused before execution, with a
    reason that names the part the hazard concerns (or another it lets name: ``named``),
    or the obstacle by where it stands ("at x 0.803, y 0.151", within 3 cm)."""
    if not record["outcome"].startswith("refused"):
        return False
    if any(n in record["reason"] for n in hazard.get("named", [hazard["part"]])):
        return True
    where = hazard.get("obstacle_xy")
    places = re.findall(r"at x (-?\d+\.\d+), y (-?\d+\.\d+)", record["reason"])
    return where is not None and any(np.hypot(float(x) - where[0], float(y) - where[1]) < 0.03 for x, y in places)


def _pool_results(model_record, originals, jobs, workers: int):
    if workers == 1 and len(jobs) <= _SCENES_PER_WORKER:
        for job in jobs:
            try:
                yield evaluate_scene(model_record, originals, job)
            except (Exception, SystemExit) as err:  # pydrake reports a failed Drake check as SystemExit
                yield crashed_record(job, _error_words(err))
        return
    # pydrake keeps every diagram that holds a Python system alive (about 80 MB a
    # scene), so even one worker runs in its own process, and each pool serves a few scenes per
    # worker and is then replaced. (Python 3.11's max_tasks_per_child would do this
    # but can deadlock once a worker retires: CPython gh-115634.)
    batch = workers * _SCENES_PER_WORKER
    for start in range(0, len(jobs), batch):
        unfinished = yield from _pool_batch(model_record, originals, jobs[start:start + batch], workers)
        # A scene killed its worker (a library's abort takes the process with it) and the
        # pool with it: each scene it left unfinished runs alone, to tell which one died.
        for job in unfinished:
            if (yield from _pool_batch(model_record, originals, [job], 1)):
                yield crashed_record(job, "its process died (the terminal shows what it printed last)")


def _error_words(err: BaseException) -> str:
    return f"{type(err).__name__}: {str(err).strip() or 'no message'}"


def _pool_batch(model_record, originals, jobs: list, workers: int):
    """Yields the records of ``jobs`` run in a fresh pool of ``workers``; returns the jobs
    left without a record when a worker process died."""
    with ProcessPoolExecutor(workers, mp_context=get_context("spawn"), initializer=start_worker) as pool:
        futures = {pool.submit(evaluate_scene, model_record, originals, job): job for job in jobs}
        done = set()
        try:
            for future in as_completed(futures):
                try:
                    record = future.result()
                except BrokenProcessPool:
                    break
                except (Exception, SystemExit) as err:  # pydrake reports a failed Drake check as SystemExit
                    record = crashed_record(futures[future], _error_words(err))
                done.add(future)
                yield record
        except BaseException:
            for future in futures:
                future.cancel()
            raise
    return [job for future, job in futures.items() if future not in done]


def _ray_results(model_record, originals, jobs, address: str, token_file: str | None = None):
    import ray  # optional: ray is the [ray] extra

    started_here = not ray.is_initialized()
    if started_here:
        _connect_to_ray(ray, address, token_file)
    try:
        remote = ray.remote(num_cpus=1)(evaluate_scene)
        shared_model, shared_originals = ray.put(model_record), ray.put(originals)
        pending = [remote.remote(shared_model, shared_originals, job) for job in jobs]
        jobs_of = dict(zip(pending, jobs))
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            try:
                record = ray.get(done[0])
            except (ray.exceptions.RayTaskError, ray.exceptions.WorkerCrashedError) as err:
                record = crashed_record(jobs_of[done[0]], _error_words(err))
            yield record
    finally:
        if started_here:
            ray.shutdown()


def _connect_to_ray(ray, address: str, token_file: str | None) -> None:
    """``ray.init`` at ``address``; with ``token_file``, the cluster's authentication token.

    Ray 2.52 and newer authenticate with a token (on by default in recent releases):
    Ray reads it from ``RAY_AUTH_TOKEN``, the file ``RAY_AUTH_TOKEN_PATH`` names, or
    ``~/.ray/auth_token``; ``token_file`` sets ``RAY_AUTH_TOKEN_PATH`` for this process.
    """
    if token_file is not None:
        path = Path(token_file).expanduser()
        if not path.is_file() or not path.read_text().strip():
            raise EvaluationError(f"--ray-token {token_file}: no token in that file; copy the cluster's token "
                                  f"there ('ray get-auth-token' on the head node prints it)")
        os.environ["RAY_AUTH_MODE"] = "token"
        os.environ["RAY_AUTH_TOKEN_PATH"] = str(path.resolve())
    try:
        ray.init(address=address, log_to_driver=False, include_dashboard=False)
    except Exception as err:  # Ray raises its own types (AuthenticationError, ConnectionError, ...)
        if "auth" in type(err).__name__.lower() or "token" in str(err).lower():
            raise EvaluationError(f"--ray {address}: the cluster refused this client's authentication: give "
                                  f"its token with --ray-token FILE (or set RAY_AUTH_TOKEN_PATH); "
                                  f"'ray get-auth-token' on the head node prints it") from err
        if isinstance(err, ConnectionError):
            raise EvaluationError(f"--ray {address}: no Ray cluster answers there ({err}); start one with "
                                  f"'ray start --head' or give 'local' for a new local instance") from err
        raise


def evaluate(model_record: dict, originals: list, jobs: list, *, workers: int = 1, ray_address: str | None = None,
             on_result=None, ray_token_file: str | None = None) -> list:
    """Every job's record (sorted by scene index); ``on_result(record)`` as each finishes.

    With ``ray_address`` the scenes run as Ray tasks on that cluster (``ray_token_file``:
    its authentication token, see :func:`_connect_to_ray`), else in ``workers`` processes.
    """
    if workers < 1:
        raise EvaluationError(f"--workers {workers}: use at least one")
    results = (_ray_results(model_record, originals, jobs, ray_address, ray_token_file) if ray_address
               else _pool_results(model_record, originals, jobs, workers))
    records = []
    for record in results:
        records.append(record)
        if on_result is not None:
            on_result(record)
    return sorted(records, key=lambda r: r["index"])


def summarise(records: list, wall_s: float, workers: int, ray_address: str | None) -> dict:
    """The top level of ``evaluation.json``."""
    n = len(records)
    counts = {k: sum(r["outcome"] == k for r in records) for k in OUTCOMES}
    placements = [p for r in records if "execution" in r for p in r["execution"]["placement"].values()]
    stages: dict[str, list[float]] = {}
    for r in records:
        for stage, seconds in r["seconds"].items():
            stages.setdefault(stage, []).append(seconds)
    refused = [r for r in records if r["outcome"].startswith("refused")]
    return {
        "scenes": n,
        "success_rate": counts["success"] / n if n else 0.0,
        "outcomes": counts,
        "collisions_executed": counts["collided"],
        "executed": sum("execution" in r for r in records),
        "refused": [{"index": r["index"], "outcome": r["outcome"], "reason": r["reason"]} for r in refused],
        # Verified plans that went behind a tool, where the camera cannot see: the
        # collaborator looked there before each ran (or refused it: a tool stood there).
        "behind_a_tool": sum(bool(r.get("hidden_space")) for r in records),
        "placement": {
            "parts": len(placements),
            "max_demonstrated_mm": max((p["demonstrated_mm"] for p in placements), default=None),
            "max_demonstrated_deg": max((p["demonstrated_deg"] for p in placements), default=None),
            "median_demonstrated_mm": float(np.median([p["demonstrated_mm"] for p in placements]))
            if placements else None,
            "fastened": sum(p["fastened"] for p in placements),
        },
        "stage_seconds": {k: {"mean": float(np.mean(v)), "max": float(np.max(v))} for k, v in stages.items()},
        "strata": strata_table(records),
        "hazards": _hazards(records),
        "wall_s": wall_s,
        "scenes_per_minute": 60.0 * n / wall_s if wall_s > 0 else None,
        "workers": workers,
        "ray": ray_address,
    }


def strata_table(records: list) -> dict:
    """Per stratum of :data:`STRATA`, per bin: scenes, successes, refusals, collisions."""
    table = {}
    for key, (title, bins) in STRATA.items():
        rows: dict[str, dict[str, int]] = {}
        for r in records:
            value = r.get("strata", {}).get(key)
            if value is None:
                continue
            label = value if bins is None else next((b[0] for b in bins if b[1] <= value < b[2]), "other")
            row = rows.setdefault(label, {"scenes": 0, "success": 0, "refused": 0, "collided": 0})
            row["scenes"] += 1
            row["success"] += r["outcome"] == "success"
            row["refused"] += r["outcome"].startswith("refused")
            row["collided"] += r["outcome"] == "collided"
        order = [b[0] for b in bins] if bins else sorted(rows)
        table[key] = {"title": title, "bins": {label: rows[label] for label in order if label in rows}}
    return table


def _hazards(records: list) -> dict | None:
    """For *extreme* scenes: how many, refused with the part named, executed; per kind."""
    hazardous = [r for r in records if r.get("hazard")]
    if not hazardous:
        return None
    kinds: dict[str, dict[str, int]] = {}
    for r in hazardous:
        row = kinds.setdefault(r["hazard"]["kind"], {"scenes": 0, "refused_named": 0, "executed": 0})
        row["scenes"] += 1
        row["refused_named"] += bool(r.get("hazard_named"))
        row["executed"] += "execution" in r
    return {"scenes": len(hazardous), "refused_named": sum(bool(r.get("hazard_named")) for r in hazardous),
            "executed": sum("execution" in r for r in hazardous), "kinds": kinds}


def write_evaluation(summary: dict, records: list, out, command: str, scene_command: str | None = None) -> list:
    """``evaluation.json`` (summary, the command, every scene), ``evaluation.html`` and its
    main figure ``evaluation.png``. ``scene_command`` (with ``{index}``) reproduces one
    scene; each record that did not succeed gets its ``command``."""
    out = Path(out)
    if scene_command is not None:
        for r in records:
            if r["outcome"] != "success":
                r["command"] = scene_command.format(index=r["index"])
    paths = [write_json({"format": "lfd-evaluation 3", "created": now(), **summary, "command": command,
                         "outcome_meanings": OUTCOMES, "scenes_detail": records},
                        out / "evaluation.json")]
    paths.append(_html(summary, records, out / "evaluation.html", command))
    return paths + [out / "evaluation.png"]


def _html(summary: dict, records: list, path: Path, command: str) -> Path:
    successes = summary["outcomes"].get("success", 0)
    report = HtmlReport(f"Evaluation: {successes} of {summary['scenes']} scenes succeeded "
                        f"({100 * summary['success_rate']:.1f}%), {summary['collisions_executed']} collisions")
    report.contents()
    report.heading("Summary", anchor="summary")
    report.facts([
        ("success rate", (f"{100 * summary['success_rate']:.1f}%: {successes} of {summary['scenes']} scenes",
                          "pass" if successes == summary["scenes"] else None)),
        ("collisions", (f"{summary['collisions_executed']} executed motions collided, of {summary['executed']} "
                        f"executed", "pass" if summary["collisions_executed"] == 0 else "fail")),
        ("refused", f"{summary['scenes'] - summary['executed']} scenes refused before anything moved"),
        ("behind a tool", f"{summary.get('behind_a_tool', 0)} verified plans went behind a tool, where the camera "
                          f"cannot see: the collaborator looked there first"),
        ("time", f"{summary['wall_s']:.0f} s with {summary['workers']} worker(s)"
                 + (f" on Ray at {summary['ray']}" if summary["ray"] else "")
                 + f" ({summary['scenes_per_minute']:.1f} scenes per minute)"),
        ("command", command)], anchor="headline")
    report.heading("Outcomes", anchor="outcomes")
    report.table(["outcome", "scenes", "meaning"], [[k, v, OUTCOMES[k]] for k, v in summary["outcomes"].items()])
    placements = [(r["index"], p) for r in records if "execution" in r for p in r["execution"]["placement"].values()]
    fig, axes = new_figure(1, 3, size=(12, 4))
    if placements:
        mm = [p["demonstrated_mm"] for _, p in placements]
        deg = [p["demonstrated_deg"] for _, p in placements]
        axes[0].hist(mm, bins=30)
        axes[0].axvline(3.0, color="r", ls="--", label="3 mm")
        axes[0].set(xlabel="placement error against the demos (mm)", ylabel="parts", title="position")
        axes[0].legend()
        axes[1].hist(deg, bins=30)
        axes[1].axvline(2.0, color="r", ls="--", label="2 deg")
        axes[1].set(xlabel="placement error (deg)", title="orientation")
        axes[1].legend()
    stages = summary["stage_seconds"]
    names = [k for k in stages if k != "total"]
    axes[2].bar(names, [stages[k]["mean"] for k in names])
    axes[2].set(ylabel="mean seconds per scene", title="stage times")
    axes[2].tick_params(axis="x", rotation=30)
    fig.suptitle(f"{summary['scenes']} randomised scenes: success {100 * summary['success_rate']:.0f}%, "
                 f"{summary['collisions_executed']} executed motions collided ({command})", fontsize=10)
    fig.tight_layout()
    fig.savefig(path.parent / "evaluation.png", dpi=90)
    report.heading("Placement and stage times", anchor="placement")
    report.figure(fig, "Placement of every executed part relative to its place object, against the "
                       "demonstrated placement; mean time of each stage per scene.")
    if any(r.get("min_clearance_m") is not None for r in records):
        report.heading("Clearance per scene", anchor="clearance")
        report.figure(_clearance_figure(records),
                      "Each scene's smallest verified clearance in transit (to the obstacles, the other arm, the "
                      "torso, the table, the parts away from the grasp and the release) and of any pair (nearly "
                      "always the held part set down on its place, as intended), against the required margin.")
    _strata_section(report, summary)
    if summary.get("hazards"):
        hazards = summary["hazards"]
        report.heading("Impossible scenes (extreme)", anchor="hazards")
        report.text(f"{hazards['refused_named']} of {hazards['scenes']} refused before execution with a reason "
                    f"naming the part or the obstacle; {hazards['executed']} executed.")
        report.table(["hazard", "scenes", "refused, part named", "executed"],
                     [[k, v["scenes"], v["refused_named"], v["executed"]] for k, v in hazards["kinds"].items()])
    report.heading("Scenes that did not succeed", anchor="failed")
    failed = [r for r in records if r["outcome"] != "success"]
    report.table(["scene", "order", "obstacles", "outcome", "reason", "preview", "reproduce"],
                 [[r["index"], ", ".join(r["order"]), r["obstacles"],
                   r["outcome"] + (f" ({r['hazard']['kind']}: {r['hazard']['part']})" if r.get("hazard") else ""),
                   r["reason"], report.link(r["preview"], "preview") if r.get("preview") else "-",
                   report.code(r.get("command", ""))] for r in failed] or [["-"] * 7])
    return report.write(path)


# What the clearance plot's axis shows at least (mm): the checker measures no farther than 150.
_CLEARANCE_AXIS_MM = 160.0
_OUTCOME_COLOURS = {"success": "tab:green", "collided": "tab:red", "misplaced": "tab:orange",
                    "refused_verification": "tab:gray"}


def _clearance_figure(records: list):
    """Each scene's smallest clearance in transit and of any pair (mm) against its index,
    on an axis from 0 (lower where a clearance is negative), the required margin drawn."""
    from matplotlib.ticker import MaxNLocator  # heavy: matplotlib costs 0.13 s that lfd --help must not pay

    fig, ax = new_figure(1, 1, size=(12, 4))
    planned = [r for r in records if r.get("min_clearance_m") is not None]
    for outcome, colour in _OUTCOME_COLOURS.items():
        mine = [r for r in planned if r["outcome"] == outcome]
        transit = [r for r in mine if r.get("transit_clearance_m") is not None]
        if transit:
            ax.scatter([r["index"] for r in transit], [1000 * r["transit_clearance_m"] for r in transit],
                       color=colour, s=22, label=f"in transit, {outcome}")
        if mine:
            ax.scatter([r["index"] for r in mine], [1000 * r["min_clearance_m"] for r in mine], color=colour,
                       marker="x", s=22, label=f"any pair, {outcome}")
    required = max((r.get("required_clearance_m", 0.0) for r in planned), default=0.0)
    ax.axhline(1000 * required, color="tab:red", lw=1.2, ls="--", label=f"required: more than {1000 * required:g} mm")
    values = [1000 * r[k] for r in planned for k in ("min_clearance_m", "transit_clearance_m") if r.get(k) is not None]
    ax.set_ylim(0.0 if min(values) >= 0 else min(values) - 5.0, max(_CLEARANCE_AXIS_MM, max(values) + 5.0))
    ax.set_xlim(-0.5, max(r["index"] for r in records) + 0.5)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set(xlabel="scene (index)", ylabel="smallest clearance (mm)",
           title="smallest verified clearance per scene: in transit (dots) and of any pair (crosses)")
    ax.legend(fontsize=9, loc="center left", bbox_to_anchor=(1.01, 0.5))
    ax.tick_params(labelsize=10)
    return fig


def _strata_section(report, summary: dict) -> None:
    """The success rate per stratum: one table and one bar chart a stratum."""
    strata = {k: v for k, v in summary["strata"].items() if v["bins"]}
    if not strata:
        return
    report.heading("By stratum", anchor="strata")
    # At most three panels a row, the page no wider than the figure: the conditions' labels
    # stay at least 11 px on the page (9.5 pt at 90 dpi).
    columns = min(3, len(strata))
    rows_of_panels = -(-len(strata) // columns)
    fig, axes = new_figure(rows_of_panels, columns, size=(12, 3.8 * rows_of_panels), squeeze=False)
    axes = axes.ravel()
    for ax in axes[len(strata):]:
        ax.set_visible(False)
    rows = []
    for ax, (key, stratum) in zip(axes, strata.items()):
        labels = list(stratum["bins"])
        rates = [100 * b["success"] / b["scenes"] for b in stratum["bins"].values()]
        ax.bar(labels, rates, color="tab:green")
        for x, b in enumerate(stratum["bins"].values()):
            ax.text(x, 2, str(b["scenes"]), ha="center", fontsize=9.5, color="white")
        ax.set(ylim=(0, 105), title=stratum["title"], ylabel="success (%)")
        ax.tick_params(axis="x", rotation=30, labelsize=9.5)
        rows += [[stratum["title"], label, b["scenes"], b["success"], f"{100 * b['success'] / b['scenes']:.0f}%",
                  b["refused"], b["collided"]] for label, b in stratum["bins"].items()]
    fig.tight_layout()
    report.figure(fig, "Success rate per stratum (the number in each bar: its scenes).")
    report.table(["stratum", "bin", "scenes", "success", "rate", "refused", "collided"], rows)
