"""Record simulated kinesthetic demonstrations in the cell.

For each demo: the parts are put down near (not exactly at) the scenario's poses, as a
person would; the teacher scripts the TCP paths (:mod:`lfd.teachers`); the arm follows the
guided TCP by differential IK on the real plant; the simulator runs the resulting joint
trajectories with the suction schedule, the parts really picked and placed; and what the
robot did is recorded at 125 Hz: joints from the simulated plant, TCP poses by forward
kinematics of those joints, suction states, and the objects at the start.
"""

from __future__ import annotations

import math
from concurrent.futures import ProcessPoolExecutor, wait
from dataclasses import replace
from multiprocessing import get_context

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from lfd.demo import Demo
from lfd.teachers import RATE_HZ, TEACHERS, TeacherStyle, script_demo
from lfd.worker_process import start_worker
from workcell.arm_poses import REST
from workcell.assembly import ARMS
from workcell.execution import Executor, JointPlan, SuctionEvent
from workcell.kinematics import ArmKinematics, arm_kinematics
from workcell.objects import scene_objects
from workcell.poses import rows_from_poses
from workcell.scenario import ObjectPose, Scenario, ScenarioError, check_placement
from workcell.station import build_station

__all__ = ["perturbed_scenario", "record_demo", "record_demos", "demo_seed", "teacher_for", "RecordingCancelled"]

CANCEL_POLL_S = 0.2  # how often a cancellable recording looks at its cancel event

PLACEMENT_SIGMA = 0.01  # m: how far from the scenario's poses a person puts a part down
PLACEMENT_YAW_SIGMA = math.radians(3.0)


class RecordingCancelled(Exception):
    """A recording stopped by its cancel event; ``ids`` are the demos it stored before."""

    def __init__(self, ids: list):
        super().__init__(f"recording cancelled after {len(ids)} demo(s)")
        self.ids = ids


def demo_seed(seed: int, index: int) -> int:
    """The seed of demo ``index`` of a recording session seeded with ``seed``."""
    return int(np.random.SeedSequence([seed, index]).generate_state(1)[0])


def next_indices(stored_seeds, seed: int, count: int, search: int = 10_000) -> range:
    """The next ``count`` demo indices of the session ``seed``: those after the last one
    whose demo is stored (its seed among ``stored_seeds``), so a demo deleted or disabled
    is not recorded again, nor a stored one twice."""
    stored = set(stored_seeds)
    last = max((i for i in range(search) if demo_seed(seed, i) in stored), default=-1) if stored else -1
    return range(last + 1, last + 1 + count)


def teacher_for(index: int, teachers=tuple(sorted(TEACHERS))) -> TeacherStyle:
    """Teachers take turns: demo 0 by the first, 1 by the second, ..."""
    return TEACHERS[teachers[index % len(teachers)]]


def perturbed_scenario(scenario: Scenario, rng, attempts: int = 50) -> Scenario:
    """The scenario with every part moved a little, as a person puts parts down."""
    assembly = scenario.assembly
    for _ in range(attempts):
        parts = {}
        for name, pose in scenario.parts.items():
            dx, dy = np.clip(rng.normal(0.0, PLACEMENT_SIGMA, 2), -2.5 * PLACEMENT_SIGMA, 2.5 * PLACEMENT_SIGMA)
            dyaw = np.clip(rng.normal(0.0, PLACEMENT_YAW_SIGMA), -2.5 * PLACEMENT_YAW_SIGMA, 2.5 * PLACEMENT_YAW_SIGMA)
            parts[name] = ObjectPose(xy=(pose.xy[0] + dx, pose.xy[1] + dy),
                                     yaw_deg=pose.yaw_deg + math.degrees(dyaw), z=pose.z)
        candidate = replace(scenario, parts=parts)
        try:
            check_placement(candidate, assembly)
            return candidate
        except ScenarioError:
            continue
    raise ScenarioError(f"{scenario.source}: could not put the parts down near their poses "
                        f"without overlaps in {attempts} tries; space them further apart")


def _joint_trajectory(times: np.ndarray, q: np.ndarray) -> PiecewisePolynomial:
    """Shape-preserving cubic through 125 Hz joint samples (no overshoot)."""
    return PiecewisePolynomial.CubicShapePreserving(times, q.T, zero_end_point_derivatives=True)  # type: ignore[call-overload]  # pydrake's stub lacks the (vector, matrix) overload


def _follow(script, arm: str, kinematics: ArmKinematics) -> np.ndarray:
    """Joint positions, shape (n, 6), of an arm guided along the script's TCP path.

    Differential IK follows the TCP from rest; the way back to rest is guided in joint
    space (minimum jerk), so that the arm ends in its rest configuration, not merely
    with its TCP at the rest pose on another branch.
    """
    q = np.tile(REST[arm], (len(script.times), 1))
    moving = script.moving[arm]
    starts = np.flatnonzero(moving & ~np.r_[False, moving[:-1]])
    ends = np.flatnonzero(moving & ~np.r_[moving[1:], False])
    returns = [s.t_return for s in script.subtasks if s.arm == arm]
    for (i0, i1), t_return in zip(zip(starts, ends), returns):
        i_return = int(np.searchsorted(script.times, t_return))
        q[i0: i_return + 1] = kinematics.track(script.tcp[arm][i0: i_return + 1], REST[arm])
        s = (script.times[i_return: i1 + 1] - script.times[i_return]) / (
            script.times[i1] - script.times[i_return])
        blend = (10 * s**3 - 15 * s**4 + 6 * s**5)[:, None]
        q[i_return: i1 + 1] = q[i_return] + blend * (REST[arm] - q[i_return])
    return q


def record_demo(scenario: Scenario, teacher: TeacherStyle, seed: int,
                kinematics: dict | None = None, rest_bodies: bool = True) -> Demo:
    """One demonstration of the scenario's task by ``teacher``, reproducible from ``seed``
    (``rest_bodies``: as :class:`workcell.execution.Executor` takes it)."""
    rng = np.random.default_rng(seed)
    scene = perturbed_scenario(scenario, rng)
    kinematics = kinematics or arm_kinematics(scenario.models)
    rest_tcp = {arm: kinematics[arm].tcp_pose(REST[arm]) for arm in ARMS}

    # Scripted from the parts' poses at the start, which the plant reports.
    station = build_station(scene, cameras=False)
    context = station.create_context()
    objects_start = scene_objects(station, context)
    poses = {name: station.part_pose(context, name) for name in station.part_bodies}
    script = script_demo(teacher, scene.assembly, poses, rest_tcp=rest_tcp, rng=rng, table_top_z=station.table_top_z)

    trajectories = {arm: _joint_trajectory(script.times, _follow(script, arm, kinematics[arm]))
                    for arm in ARMS}
    suction = [SuctionEvent(t, arm, on) for t, arm, on in script.suction]
    executor = Executor(scene, JointPlan(trajectories=trajectories, suction=suction), rest_bodies=rest_bodies)
    result = executor.run(settle=0.0)

    n = len(result.times)
    samples = np.empty((n, 29))
    samples[:, 0] = result.times
    for k, arm in enumerate(ARMS):
        samples[:, 1 + 6 * k: 7 + 6 * k] = result.q[arm]
        samples[:, 13 + 7 * k: 20 + 7 * k] = rows_from_poses(
            [kinematics[arm].tcp_pose(q) for q in result.q[arm]])
    command = np.zeros((n, 2))
    for event in sorted(suction, key=lambda e: e.time):
        command[result.times >= event.time - 1e-9, ARMS.index(event.arm)] = 1.0 if event.on else 0.0
    samples[:, 27:29] = command

    held = {arm: [(p, round(t0, 3), round(t1, 3)) for p, t0, t1 in result.attach_intervals(arm)]
            for arm in ARMS}
    meta = {
        "scenario": scenario.source,
        "script": script.summary(),
        "held": held,
        "placement_error_mm": {p: 1000 * e.position_m for p, e in result.placement.items()},
        "placement_error_deg": {p: e.angle_deg for p, e in result.placement.items()},
    }
    return Demo(teacher=teacher.name, seed=int(seed), rate_hz=RATE_HZ, samples=samples,
                objects=objects_start, meta=meta)


def _record_job(job) -> Demo:
    """Worker: demo ``index`` of a session seeded with ``seed`` (runs in its own process)."""
    scenario, seed, index = job
    return record_demo(scenario, teacher_for(index), demo_seed(seed, index))


def record_demos(database, scenario: Scenario, *, seed: int, indices, workers: int = 1, on_stored=None,
                 cancel=None) -> list:
    """Record the demos ``indices`` of the session ``seed`` into ``database``; their ids.

    ``workers`` processes record at once; each demo is stored (in one transaction) as
    soon as it and every one before it are done, so an interrupted session keeps whole
    demos only and can go on with :func:`next_indices`. ``on_stored(id, demo)`` is
    called after each. Given ``cancel`` (a :class:`threading.Event`), every demo is
    recorded in a worker process, and once the event is set the workers are ended, the
    demos not yet stored are dropped and :class:`RecordingCancelled` is raised.
    """
    if workers < 1:
        raise ValueError(f"workers={workers}: use at least one")
    jobs = [(scenario, seed, i) for i in indices]
    if cancel is not None:
        return _record_cancellable(database, scenario, jobs, workers=workers, on_stored=on_stored, cancel=cancel)


    pool = None if workers == 1 or len(jobs) == 1 else ProcessPoolExecutor(
        workers, mp_context=get_context("spawn"), initializer=start_worker)
    ids: list[int] = []
    try:
        for demo in (map(_record_job, jobs) if pool is None else pool.map(_record_job, jobs)):
            ids.append(database.add_demo(demo, source=scenario.source))
            if on_stored is not None:
                on_stored(ids[-1], demo)
    except BaseException:  # Ctrl-C: the demos under way are dropped at once, not waited for
        if pool is not None:
            _end_workers(pool)
            pool = None
        raise
    finally:
        if pool is not None:
            pool.shutdown(cancel_futures=True)
    return ids


def _record_cancellable(database, scenario: Scenario, jobs: list, *, workers: int, on_stored, cancel) -> list:
    """:func:`record_demos` in worker processes that ``cancel`` ends at once."""
    if not jobs:
        return []
    pool = ProcessPoolExecutor(min(workers, len(jobs)), mp_context=get_context("spawn"), initializer=start_worker)
    ids: list[int] = []
    try:
        futures = [pool.submit(_record_job, job) for job in jobs]
        for future in futures:
            while not wait([future], timeout=CANCEL_POLL_S).done:
                if cancel.is_set():
                    raise RecordingCancelled(ids)
            if cancel.is_set():
                raise RecordingCancelled(ids)
            demo = future.result()
            ids.append(database.add_demo(demo, source=scenario.source))
            if on_stored is not None:
                on_stored(ids[-1], demo)
    except BaseException:
        _end_workers(pool)
        raise
    finally:
        pool.shutdown(wait=False, cancel_futures=True)
    return ids


def _end_workers(pool) -> None:
    """End a pool's worker processes now, a demo half recorded or not. The executor has
    no public way to do it (Python 3.14 adds ``terminate_workers``)."""
    for process in list((getattr(pool, "_processes", None) or {}).values()):
        if process.is_alive():
            process.terminate()
    for process in list((getattr(pool, "_processes", None) or {}).values()):
        process.join(timeout=5)
