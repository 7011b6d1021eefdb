"""Planning and verification: Drake IK and verification per subtask and for a scene,
beside the closed-form UR10 inverse kinematics of ``ur-analytic-ik`` on the same poses.

    python bench/bench_planning.py --db DB     # a database with demos (lfd demo record)

The default scene; every subtask adapted, then its waypoints solved as
``verify.trajectory`` does (Drake's IK program, solved by the UR10's closed form where it
applies, else SNOPT; then Toppra timing) and, as a speed anchor, by
``ur_analytic_ik.ur10.inverse_kinematics_closest`` on the same tool0 poses
(pip install ur-analytic-ik; the package's UR10 equals our base_link-to-tool0 chain to
1e-11). Then the whole scene (checker, IK, timing and verification of four subtasks) as
``lfd plan`` runs it, ``--repeats`` times: the fastest run's wall and CPU time, its stages
and each subtask's verdict and clearance. (Learning the task from the demos comes first
and is not timed.) Run from another checkout's tree (``PYTHONPATH=/tmp/plan-orig``) it
times that tree's planning with the same bench.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from lfd.adaptation import adapt_subtask
from lfd.database import RobotDatabase
from lfd.learning import learn_paths
from lfd.online import subtask_motions
from lfd.task import learn_task
from verify.plan import plan_scene
from verify.trajectory import plan_arm_trajectory
from workcell import arm_kinematics, build_station, load_scenario
from workcell.arm_poses import REST
from workcell.objects import scene_objects
from workcell.poses import pose_from_row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--db", required=True)
    parser.add_argument("--repeats", type=int, default=3, help="scene runs; the fastest is shown")
    args = parser.parse_args()
    import ur_analytic_ik

    with RobotDatabase(args.db) as db:
        demos = {d.id: db.demo(d.id) for d in db.demos()}
    model = learn_paths(learn_task(demos))
    scenario = load_scenario()
    station = build_station(scenario)
    parts = {o.name: o for o in scene_objects(station, station.create_context())}
    kinematics = arm_kinematics(scenario.models)
    subtasks = model.task.subtasks
    adapted = [adapt_subtask(model[s.key], s, parts, obstacles=[]) for s in subtasks]
    for s, a in zip(subtasks, adapted):
        kin = kinematics[s.arm]
        start = time.perf_counter()
        trajectory = plan_arm_trajectory(a.path, a.ee_on, a.ee_off, kinematics=kin, q_start=REST[s.arm])
        drake = time.perf_counter() - start
        X_base = kin.base.CalcPoseInWorld(kin.context)
        kin.plant.SetPositions(kin.context, REST[s.arm])
        X_tcp_tool0 = kin.tcp.CalcPoseInWorld(kin.context).inverse() @ kin.tool0.CalcPoseInWorld(kin.context)
        poses = [(X_base.inverse() @ pose_from_row(a.path[step, 1:]) @ X_tcp_tool0).GetAsMatrix4()
                 for step in trajectory.waypoint_steps]
        start = time.perf_counter()
        seed = np.asarray(REST[s.arm], dtype=float)
        for T in poses:
            solutions = ur_analytic_ik.ur10.inverse_kinematics_closest(np.ascontiguousarray(T), *seed)
            seed = solutions[0] if solutions else seed
        analytic = time.perf_counter() - start
        n = len(poses)
        ik = trajectory.seconds.get("ik", drake)
        solves = getattr(trajectory, "ik_solves", {}) or {"numerical": "all"}
        print(f"{s.key:<8} {n} waypoints: IK {1000 * ik:6.1f} ms ({1000 * ik / n:.2f} ms a waypoint; "
              f"solves {', '.join(f'{k} {v}' for k, v in solves.items())}), with timing {1000 * drake:6.1f} ms; "
              f"ur-analytic-ik {1000 * analytic:5.2f} ms ({1e6 * analytic / n:.1f} us a waypoint); "
              f"IK / ur-analytic-ik {ik / analytic:.0f}x")
    motions = subtask_motions(model, adapted)
    runs = [_timed_scene(scenario, motions, parts, kinematics) for _ in range(args.repeats)]
    wall, cpu, plan = min(runs, key=lambda run: run[0])
    for s in plan.subtasks:
        if s.verdict is None:
            print(f"{s.key:<8} not planned: {s.error}")
            continue
        print(f"{s.key:<8} verification {s.seconds['verification']:.2f} s ({s.verdict.samples} configurations), "
              f"IK and timing {s.seconds['ik_and_timing']:.2f} s, passed {s.passed}, min clearance "
              f"{1000 * s.verdict.min_clearance_m:.4f} mm ({s.verdict.closest.robot_body} / "
              f"{s.verdict.closest.other_body})")
    print(f"scene of {len(subtasks)} subtasks planned and verified in {wall:.2f} s wall, {cpu:.2f} s CPU "
          f"(best of {args.repeats}: {', '.join(f'{run[0]:.2f}' for run in runs)} s; aim: under 1 s)")
    print("  stages: " + ", ".join(f"{name} {seconds:.2f} s" for name, seconds in _stages(plan).items()))


def _timed_scene(scenario, motions: list, parts: dict, kinematics: dict) -> tuple:
    """(wall s, process CPU s, ScenePlan) of one plan_scene of ``motions``."""
    wall, cpu = time.perf_counter(), time.process_time()
    plan = plan_scene(scenario, motions, parts=parts, obstacles=[], kinematics=kinematics)
    return time.perf_counter() - wall, time.process_time() - cpu, plan


def _stages(plan) -> dict:
    """Seconds of the scene's stages, summed over its subtasks: IK (waypoints and their
    joints), timing (Toppra), checker (building the collision checker), verification.
    A tree without the IK/timing split (the original commit) gives "IK and timing"."""
    subtasks = plan.subtasks
    if all("ik" in s.seconds for s in subtasks):
        stages = {"IK": sum(s.seconds["ik"] for s in subtasks), "timing": sum(s.seconds["timing"] for s in subtasks)}
    else:
        stages = {"IK and timing": sum(s.seconds["ik_and_timing"] for s in subtasks)}
    stages["checker"] = plan.seconds["build_checker"]
    stages["verification"] = sum(s.seconds["verification"] for s in subtasks)
    return stages

if __name__ == "__main__":
    main()
