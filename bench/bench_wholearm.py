"""The whole-arm step's joint-space detour beside OMPL's RRT-Connect, on the same queries
and the same collision test.

    python bench/bench_wholearm.py --db DB     # a database with demos (lfd demo record)
    pip install -e '.[bench]'                  # OMPL's Python bindings (ompl 2.0.x)

The queries: the default scene's right_2 (the right side part onto the base) with a box
floating where the forearm passes on the way back from the release (at a quarter, a half
and three quarters of the way back); each stretch of the path where an arm link comes
within the margin of it (``verify.whole_arm.blocked_stretches``) gives a start and a goal
configuration, the last clear waypoint before it and the next after it. Both planners
test a configuration by the same ``ArmSpace`` query (the checker's clearance, the margin)
and an edge by configurations no more than ``resolution`` rad apart: ours by
``verify.joint_detour.edge_free``, OMPL's by its discrete motion validator at
``setStateValidityCheckingResolution(resolution / maximum extent)``, in a
``RealVectorStateSpace(6)`` bounded by the arm's joint limits. Ours: RRT-Connect and 100
random shortcuts (``verify.joint_detour.detour``); OMPL's: ``og.RRTConnect`` (its range
set to our step) and its own simplifier (``SimpleSetup.simplifySolution``). For each query
the time (CPU seconds of this process, planning and smoothing, median over the runs: the
machine's load swings its wall time) and the joint-path length (rad), and their ratios.
"""

from __future__ import annotations

import argparse
import statistics
import time
from dataclasses import replace

import numpy as np

from lfd.adaptation import adapt_subtask
from lfd.database import RobotDatabase
from lfd.learning import learn_paths
from lfd.online import subtask_motions
from lfd.task import learn_task
from verify.arm_space import ArmSpace
from verify.collision import CellChecker
from verify.joint_detour import DetourParameters, detour, path_length
from verify.plan import carry_acceleration
from verify.trajectory import TrajectoryParameters, plan_arm_trajectory
from verify.whole_arm import WholeArmParameters, blocked_stretches
from workcell import arm_kinematics, build_station, load_scenario
from workcell.arm_poses import REST
from workcell.objects import SceneObject, scene_objects, upright_pose


def floating_box_queries(db_path: str, fractions=(0.25, 0.5, 0.75), side: float = 0.08) -> list:
    """[(label, ArmSpace, start (6,), goal (6,), phase, kinematics)] of the scenes above."""
    with RobotDatabase(db_path) as db:
        model = learn_paths(learn_task({d.id: db.demo(d.id) for d in db.demos()}))
    scenario = load_scenario()
    station = build_station(scenario, cameras=False)
    parts = {o.name: o for o in scene_objects(station, station.create_context()) if o.name in scenario.parts}
    adapted = [adapt_subtask(model["right_2"], model.task.subtask("right_2"), parts, obstacles=[])]
    motion = subtask_motions(model, adapted)[0]
    kinematics = arm_kinematics(scenario.models)[motion.arm]
    parameters = replace(TrajectoryParameters(), cup_spins=scenario.gripper.spins,
                         carry_acceleration=carry_acceleration(scenario.assembly.parts[motion.pick], scenario.time_step,
                                                               params=scenario.gripper.suction_params()))
    trajectory = plan_arm_trajectory(motion.path, motion.ee_on, motion.ee_off, kinematics=kinematics,
                                     q_start=REST[motion.arm], parameters=parameters)
    steps = trajectory.waypoint_steps
    i_off = int(np.searchsorted(steps, motion.ee_off))
    poses = {name: upright_pose(obj) for name, obj in parts.items()}
    X_grasp = kinematics.tcp_pose(trajectory.trajectory.value(trajectory.grasp_time).ravel())
    X_release = kinematics.tcp_pose(trajectory.trajectory.value(trajectory.release_time).ravel())
    X_TP = X_grasp.inverse() @ poses[motion.pick]
    queries = []
    for fraction in fractions:
        q = trajectory.waypoint_q[i_off + int(fraction * (len(steps) - 1 - i_off))]
        kinematics.plant.SetPositions(kinematics.context, q)
        elbow = kinematics.plant.GetBodyByName("forearm_link").EvalPoseInWorld(kinematics.context).translation()
        wrist = kinematics.plant.GetBodyByName("wrist_1_link").EvalPoseInWorld(kinematics.context).translation()
        box = SceneObject("floating_box", tuple(0.5 * (elbow + wrist)), 0.0, (side, side, side))
        cell = CellChecker.build(scenario, parts, [box])
        space = ArmSpace(cell, motion.arm, other_q={"left": REST["left"]}, part_poses=poses, pick=motion.pick,
                         X_TP=X_TP, held_size=parts[motion.pick].size, placed=X_release @ X_TP,
                         margin=WholeArmParameters().margin)
        stretches = blocked_stretches(trajectory, motion.path, motion.ee_on, motion.ee_off, space=space,
                                      resolution=WholeArmParameters().resolution,
                                      contact_zone=parameters.contact_zone)
        for k, (start, goal, phase) in enumerate(stretches):
            queries.append((f"box at {fraction:.2f} of the way back, stretch {k + 1} ({phase})", space, start, goal,
                            phase, kinematics))
    return queries


def ours(space, start, goal, phase, kinematics, seed: int, parameters: DetourParameters):
    free = space.free(phase, everything=True)
    t0 = time.process_time()
    path = detour(start, goal, free=free, lower=kinematics.lower, upper=kinematics.upper,
                  rng=np.random.default_rng(seed), parameters=parameters)
    return time.process_time() - t0, None if path is None else path_length(path)


def ompl_rrt_connect(space, start, goal, phase, kinematics, seed: int, parameters: DetourParameters,
                     timeout: float = 30.0):
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_WARN)
    state_space = ob.RealVectorStateSpace(6)
    bounds = ob.RealVectorBounds(6)
    for j in range(6):
        bounds.setLow(j, float(kinematics.lower[j]))
        bounds.setHigh(j, float(kinematics.upper[j]))
    state_space.setBounds(bounds)
    setup = og.SimpleSetup(state_space)
    free = space.free(phase, everything=True)
    setup.setStateValidityChecker(lambda state: free(np.array([state[j] for j in range(6)])))
    setup.getSpaceInformation().setStateValidityCheckingResolution(
        parameters.resolution / state_space.getMaximumExtent())
    a, b = state_space.allocState(), state_space.allocState()
    for j in range(6):
        a[j], b[j] = float(start[j]), float(goal[j])
    setup.setStartAndGoalStates(a, b)
    planner = og.RRTConnect(setup.getSpaceInformation())
    planner.setRange(parameters.step)
    setup.setPlanner(planner)
    t0 = time.process_time()
    solved = setup.solve(timeout)
    if not solved or not setup.haveExactSolutionPath():
        return time.process_time() - t0, None
    setup.simplifySolution()
    seconds = time.process_time() - t0
    path = setup.getSolutionPath()
    states = np.array([[path.getState(i)[j] for j in range(6)] for i in range(path.getStateCount())])
    return seconds, path_length(states)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--db", required=True)
    parser.add_argument("--seeds", type=int, default=5)
    args = parser.parse_args()
    parameters = replace(DetourParameters(), resolution=WholeArmParameters().resolution)
    try:
        from ompl import util as ou
    except ImportError:
        raise SystemExit("OMPL's Python bindings are not installed: pip install -e '.[bench]'") from None
    # OMPL seeds its generator once, before its first sample: its runs differ by the
    # generator's state, ours by their seeds.
    ou.RNG.setSeed(1)
    rows = []
    for label, space, start, goal, phase, kinematics in floating_box_queries(args.db):
        straight = float(np.linalg.norm(goal - start))
        results = {}
        for name, planner in (("ours", ours), ("ompl", ompl_rrt_connect)):
            runs = [planner(space, start, goal, phase, kinematics, seed, parameters) for seed in range(args.seeds)]
            found = [r for r in runs if r[1] is not None]
            results[name] = (statistics.median(r[0] for r in runs),
                             statistics.median(r[1] for r in found) if found else float("nan"), len(found))
        (t_ours, l_ours, n_ours), (t_ompl, l_ompl, n_ompl) = results["ours"], results["ompl"]
        rows.append((label, straight, t_ours, l_ours, n_ours, t_ompl, l_ompl, n_ompl))
        print(f"{label}: start to goal {straight:.2f} rad straight\n"
              f"  ours          {t_ours:7.3f} s  {l_ours:5.2f} rad  ({n_ours}/{args.seeds} found)\n"
              f"  OMPL RRTConnect {t_ompl:5.3f} s  {l_ompl:5.2f} rad  ({n_ompl}/{args.seeds} found, simplified)\n"
              f"  ratio ours/OMPL: time {t_ours / t_ompl:.2f}x, length {l_ours / l_ompl:.2f}x", flush=True)
    if rows:
        print(f"median over {len(rows)} queries, {args.seeds} seeds each: time ours/OMPL "
              f"{statistics.median(r[2] / r[5] for r in rows):.2f}x, length ours/OMPL "
              f"{statistics.median(r[3] / r[6] for r in rows):.2f}x")


if __name__ == "__main__":
    main()
