"""Planning and verification: Drake IK and verification per subtask and for a scene,
beside the closed-form UR10 inverse kinematics of ``ur-analytic-ik`` on the same poses.

    python bench/bench_planning.py --db DB     # a database with demos (lfd demo record)

The default scene; every subtask adapted, then its waypoints solved by Drake's
InverseKinematics (what ``verify.trajectory`` does, with Toppra timing) and, as a speed
anchor, by ``ur_analytic_ik.ur10.inverse_kinematics_closest`` on the same tool0 poses
(pip install ur-analytic-ik; the package's UR10 equals our base_link-to-tool0 chain to
1e-11). Then verification per subtask, and the whole scene (checker, IK, timing and
verification of four subtasks) as ``lfd plan`` runs it.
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
    adapted = [adapt_subtask(model[s.key], s, parts, []) for s in subtasks]
    for s, a in zip(subtasks, adapted):
        kin = kinematics[s.arm]
        start = time.perf_counter()
        trajectory = plan_arm_trajectory(a.path, a.ee_on, a.ee_off, kin, REST[s.arm])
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
        print(f"{s.key:<8} {n} waypoints: Drake IK + Toppra {1000 * drake:7.1f} ms "
              f"({1000 * drake / n:.2f} ms a waypoint); ur-analytic-ik {1000 * analytic:6.2f} ms "
              f"({1e6 * analytic / n:.1f} us a waypoint); ratio {drake / analytic:.0f}x")
    start = time.perf_counter()
    plan = plan_scene(scenario, subtask_motions(model, adapted), parts, [], kinematics)
    total = time.perf_counter() - start
    for s in plan.subtasks:
        print(f"{s.key:<8} verification {s.seconds['verification']:.2f} s ({s.verdict.samples} configurations), "
              f"IK and timing {s.seconds['ik_and_timing']:.2f} s, passed {s.passed}")
    print(f"scene of {len(subtasks)} subtasks planned and verified in {total:.2f} s (aim: under 1 s)")


if __name__ == "__main__":
    main()
