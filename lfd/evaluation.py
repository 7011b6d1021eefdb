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
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lfd.online import OUTCOMES
from workcell.errors import UserError

__all__ = ["EvaluationError", "SceneJob", "scene_jobs", "evaluate_scene", "evaluate", "summarise", "write_evaluation",
           "OUTCOMES"]

_OBSTACLE_CLEARANCE = 0.04  # m: obstacles keep this far from the parts and their goal spots
_SCENES_PER_WORKER = 8


class EvaluationError(UserError):
    """An evaluation that cannot run as asked (workers, the Ray cluster); the message says why."""


@dataclass(frozen=True)
class SceneJob:
    index: int
    scenario: object  # workcell.scenario.Scenario
    order: tuple
    learned_order: bool


def _allowed_orders(task) -> list:
    from lfd.sequences import SequenceError, check_order

    orders = []
    for order in itertools.permutations(task.order):
        try:
            orders.append(tuple(check_order(task, list(order))))
        except SequenceError:
            continue
    return orders


def scene_jobs(base_scenario, task, n_scenes: int, seed: int) -> list:
    """``n_scenes`` randomised scenes with their orders, each from its own seed (seed, i)."""
    from workcell import build_station
    from workcell.scenes import random_scene

    station = build_station(base_scenario, cameras=False)
    camera_xyz = station.plant.GetFrameByName("camera_optical").CalcPoseInWorld(
        station.plant.CreateDefaultContext()).translation()
    others = [o for o in _allowed_orders(task) if list(o) != list(task.order)]
    jobs = []
    for i in range(n_scenes):
        rng = np.random.default_rng([seed, i])
        scenario = random_scene(base_scenario, rng, camera_xyz=camera_xyz, obstacle_clearance=_OBSTACLE_CLEARANCE)
        scenario = scenario.with_seed(int(rng.integers(2**31)))
        learned = not others or rng.random() < 0.5
        order = tuple(task.order) if learned else others[int(rng.integers(len(others)))]
        jobs.append(SceneJob(i, scenario, order, learned))
    return jobs


def evaluate_scene(model_record: dict, originals: list, job: SceneJob) -> dict:
    """The online phase on one scene; a JSON-able record of what happened (see OUTCOMES).

    ``model_record`` is :func:`lfd.learning.model_to_record`, ``originals`` the demos'
    objects as :meth:`SceneObject.to_dict` records: plain data, so that the job can run in
    another process or on another machine.
    """
    from lfd.learning import model_from_record
    from lfd.online import OnlinePhase, RefusedError, StageClock, classify, verification_refusal
    from workcell.objects import SceneObject

    clock = StageClock()
    phase = OnlinePhase(job.scenario, [SceneObject.from_dict(o) for o in originals], model_from_record(model_record),
                        clock=clock)
    record = {"index": job.index, "seed": job.scenario.seed, "order": list(job.order),
              "learned_order": job.learned_order, "obstacles": len(job.scenario.obstacles),
              "scene": {"parts": {n: {"xy": list(p.xy), "yaw_deg": p.yaw_deg} for n, p in job.scenario.parts.items()},
                        "obstacles": [{"xy": list(o.pose.xy), "yaw_deg": o.pose.yaw_deg, "size": list(o.size)}
                                      for o in job.scenario.obstacles]},
              "seconds": clock.seconds}
    try:
        scene = phase.perceive()
        record["obstacles_perceived"] = len(scene.obstacles)
        plan = phase.plan(scene, list(job.order))
    except RefusedError as err:
        return _done(record, classify(err.refusal), clock, err.refusal.kind)
    verdicts = [s.verdict for s in plan.subtasks if s.verdict is not None]
    record["min_clearance_m"] = min((v.min_clearance_m for v in verdicts), default=None)
    refusal = verification_refusal(plan)
    if refusal is not None:
        return _done(record, classify(refusal), clock, refusal.kind)
    outcome = phase.execute(plan)
    record["execution"] = outcome.to_dict()
    return _done(record, classify(outcome=outcome), clock)


def _done(record: dict, outcome: tuple, clock, refused_kind: str | None = None) -> dict:
    record["outcome"], record["reason"] = outcome
    if refused_kind is not None:
        record["refused_kind"] = refused_kind
    record["seconds"] = dict(clock.seconds, total=time.perf_counter() - clock.start)
    return record


def _pool_results(model_record, originals, jobs, workers: int):
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from multiprocessing import get_context

    from lfd.logs import configure_from_environment

    if workers == 1 and len(jobs) <= _SCENES_PER_WORKER:
        for job in jobs:
            yield evaluate_scene(model_record, originals, job)
        return
    # pydrake keeps every diagram that holds a Python system alive (about 80 MB a
    # scene), so even one worker runs in its own process, and each pool serves a few scenes per
    # worker and is then replaced. (Python 3.11's max_tasks_per_child would do this
    # but can deadlock once a worker retires: CPython gh-115634.)
    batch = workers * _SCENES_PER_WORKER
    for start in range(0, len(jobs), batch):
        with ProcessPoolExecutor(workers, mp_context=get_context("spawn"),
                                 initializer=configure_from_environment) as pool:
            futures = [pool.submit(evaluate_scene, model_record, originals, job) for job in jobs[start:start + batch]]
            try:
                for future in as_completed(futures):
                    yield future.result()
            except BaseException:
                for future in futures:
                    future.cancel()
                raise


def _ray_results(model_record, originals, jobs, address: str, token_file: str | None = None):
    import ray

    started_here = not ray.is_initialized()
    if started_here:
        _connect_to_ray(ray, address, token_file)
    try:
        remote = ray.remote(num_cpus=1)(evaluate_scene)
        shared_model, shared_originals = ray.put(model_record), ray.put(originals)
        pending = [remote.remote(shared_model, shared_originals, job) for job in jobs]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            yield ray.get(done[0])
    finally:
        if started_here:
            ray.shutdown()


def _connect_to_ray(ray, address: str, token_file: str | None) -> None:
    """``ray.init`` at ``address``; with ``token_file``, the cluster's authentication token.

    Ray 2.52 and newer authenticate with a token (on by default in recent releases):
    Ray reads it from ``RAY_AUTH_TOKEN``, the file ``RAY_AUTH_TOKEN_PATH`` names, or
    ``~/.ray/auth_token``; ``token_file`` sets ``RAY_AUTH_TOKEN_PATH`` for this process.
    """
    import os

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


def evaluate(model_record: dict, originals: list, jobs: list, workers: int = 1, ray_address: str | None = None,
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
    stages = {}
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
        "placement": {
            "parts": len(placements),
            "max_demonstrated_mm": max((p["demonstrated_mm"] for p in placements), default=None),
            "max_demonstrated_deg": max((p["demonstrated_deg"] for p in placements), default=None),
            "median_demonstrated_mm": float(np.median([p["demonstrated_mm"] for p in placements]))
            if placements else None,
            "fastened": sum(p["fastened"] for p in placements),
        },
        "stage_seconds": {k: {"mean": float(np.mean(v)), "max": float(np.max(v))} for k, v in stages.items()},
        "wall_s": wall_s,
        "scenes_per_minute": 60.0 * n / wall_s if wall_s > 0 else None,
        "workers": workers,
        "ray": ray_address,
    }


def write_evaluation(summary: dict, records: list, out, command: str) -> list:
    """``evaluation.json`` (summary, the command, every scene), ``evaluation.html`` and its
    main figure ``evaluation.png``."""
    from verify.plan_files import now
    from verify.report import write_json

    out = Path(out)
    paths = [write_json({"format": "lfd-evaluation 2", "created": now(), **summary, "command": command,
                         "outcome_meanings": OUTCOMES, "scenes_detail": records},
                        out / "evaluation.json")]
    paths.append(_html(summary, records, out / "evaluation.html", command))
    return paths + [out / "evaluation.png"]


def _html(summary: dict, records: list, path: Path, command: str) -> Path:
    from workcell.report import HtmlReport, new_figure

    report = HtmlReport("Evaluation over randomised scenes")
    report.text(f"<code>{command}</code>")
    report.text(f"{summary['scenes']} scenes: success rate {100 * summary['success_rate']:.1f}%, "
                f"{summary['collisions_executed']} executed motions collided, {summary['executed']} executed; "
                f"{summary['wall_s']:.0f} s with {summary['workers']} worker(s)"
                + (f" on Ray at {summary['ray']}" if summary["ray"] else "")
                + f" ({summary['scenes_per_minute']:.1f} scenes per minute)")
    report.table(["outcome", "scenes", "meaning"], [[k, v, OUTCOMES[k]] for k, v in summary["outcomes"].items()])
    placements = [(r["index"], p) for r in records if "execution" in r for p in r["execution"]["placement"].values()]
    fig, axes = new_figure(1, 3, size=(15, 4))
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
    report.figure(fig, "Placement of every executed part relative to its place object, against the "
                       "demonstrated placement; mean time of each stage per scene.")
    clearances = [(r["index"], r["min_clearance_m"]) for r in records if r.get("min_clearance_m") is not None]
    if clearances:
        fig, ax = new_figure(1, 1, size=(15, 3.5))
        colours = {"success": "tab:green", "collided": "tab:red", "misplaced": "tab:orange",
                   "refused_verification": "tab:gray"}
        for r in records:
            if r.get("min_clearance_m") is not None:
                ax.scatter(r["index"], 1000 * r["min_clearance_m"], color=colours.get(r["outcome"], "k"), s=12)
        ax.set(xlabel="scene", ylabel="smallest clearance (mm)",
               title="smallest verified clearance per scene (green success, orange misplaced, grey refused)")
        report.figure(fig)
    report.heading("Scenes that did not succeed")
    report.table(["scene", "order", "obstacles", "outcome", "reason"],
                 [[r["index"], ", ".join(r["order"]), r["obstacles"], r["outcome"], r["reason"]]
                  for r in records if r["outcome"] != "success"] or [["-", "-", "-", "-", "-"]])
    return report.write(path)
