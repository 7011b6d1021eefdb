"""Our lift over obstacles against the paper's rule, on the same *hard* scenes.

    python bench/bench_lift.py --db DB [--scenes 20] [--seed 0]

For each of the first ``--scenes`` scenes of ``lfd evaluate --difficulty hard`` (tools up
to 30 cm high, some across the carry paths) and each subtask whose path either rule had
to lift: the adapted TCP path's length and highest point, and the duration of the joint
trajectory that Drake IK and Toppra make of it, with ``lift="clearance"`` (ours: over the
obstacle by the safety distance) and ``lift="paper"`` (by the obstacle's height). Both
paths keep the safety distance from every obstacle (checked and printed). The scene
objects are the scenario's own (no camera), the other parts are in the way as in the
online phase.
"""

from __future__ import annotations

import argparse

import numpy as np

from lfd.adaptation import AdaptationError, AdaptationParameters, adapt_subtask, path_clearance
from lfd.database import RobotDatabase
from lfd.evaluation import scene_jobs
from lfd.learning import newest_or_learned_model
from verify.trajectory import PlanningError, plan_arm_trajectory
from workcell import build_station, load_scenario
from workcell.arm_poses import REST
from workcell.kinematics import arm_kinematics
from workcell.objects import scene_objects


def _length(path: np.ndarray) -> float:
    return float(np.sum(np.linalg.norm(np.diff(path[:, 1:4], axis=0), axis=1)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--db", required=True)
    parser.add_argument("--scenes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    with RobotDatabase(args.db) as db:
        model = newest_or_learned_model(db)
    base = load_scenario()
    kinematics = arm_kinematics(base.models)
    jobs = scene_jobs(base, model.task, n_scenes=args.scenes, seed=args.seed, difficulty="hard")
    print(f"{'scene':>5} {'subtask':>8} {'rule':>9} {'length m':>9} {'top z m':>8} {'clearance mm':>13} "
          f"{'motion s':>9}")
    totals = {"clearance": [], "paper": []}
    for job in jobs:
        station = build_station(job.scenario, cameras=False)
        objects = {o.name: o for o in scene_objects(station, station.create_context())}
        parts = {n: o for n, o in objects.items() if n in job.scenario.parts}
        obstacles = [o for n, o in objects.items() if n not in job.scenario.parts]
        for key in job.order:
            subtask = model.task.subtask(key)
            others = [o for n, o in parts.items() if n not in (subtask.pick, subtask.place)]
            rows = {}
            for rule in totals:
                try:
                    adapted = adapt_subtask(model[key], subtask, parts, obstacles=obstacles,
                                            parameters=AdaptationParameters(lift=rule),
                                            shoulder=kinematics[subtask.arm].shoulder_position(),
                                            parts_in_the_way=others)
                    trajectory = plan_arm_trajectory(adapted.path, adapted.ee_on, adapted.ee_off,
                                                     kinematics=kinematics[subtask.arm], q_start=REST[subtask.arm])
                except (AdaptationError, PlanningError) as err:
                    rows[rule] = str(err)
                    continue
                clearance = path_clearance(adapted.path, adapted.ee_on, adapted.ee_off,
                                           held_size=parts[subtask.pick].size, obstacles=obstacles).min()
                rows[rule] = (adapted, _length(adapted.path), float(adapted.path[:, 3].max()), clearance,
                              trajectory.end_time)
            if not any(isinstance(r, tuple) and r[0].lifted for r in rows.values()):
                continue
            for rule, row in rows.items():
                if isinstance(row, str):
                    print(f"{job.index:5d} {key:>8} {rule:>9} refused: {row[:90]}")
                    continue
                _, length, top, clearance, duration = row
                print(f"{job.index:5d} {key:>8} {rule:>9} {length:9.3f} {top:8.3f} {1000 * clearance:13.0f} "
                      f"{duration:9.2f}")
            if all(isinstance(r, tuple) for r in rows.values()):
                for rule, row in rows.items():
                    totals[rule].append(row[1:])
    if totals["clearance"]:
        ours, paper = (np.array(totals[rule]) for rule in ("clearance", "paper"))
        print(f"{len(ours)} lifted subtasks: path length {ours[:, 0].mean():.3f} m (ours) against "
              f"{paper[:, 0].mean():.3f} m (paper's rule), ratio {ours[:, 0].sum() / paper[:, 0].sum():.2f}; "
              f"highest point {ours[:, 1].mean():.3f} against {paper[:, 1].mean():.3f} m; motion "
              f"{ours[:, 3].mean():.2f} s against {paper[:, 3].mean():.2f} s, ratio "
              f"{ours[:, 3].sum() / paper[:, 3].sum():.2f}; smallest clearance {1000 * ours[:, 2].min():.0f} mm "
              f"against {1000 * paper[:, 2].min():.0f} mm")


if __name__ == "__main__":
    main()
