"""Real-time factor of executing a verified plan in the simulated cell, as ``lfd run`` does.

    python bench/bench_execution.py --db DB [--repeat N] [--scenario FILE]

Learns the task from the database's demos (not timed), perceives the working scene
(default: ``lfd run``'s, ``models/scenarios/changed.yaml``), adapts, plans and verifies
the learned order (not timed), then executes the verified plan subtask by subtask with the
human's fastening in between (:meth:`lfd.online.OnlinePhase.execute`, building the
executor's cell included) ``--repeat`` times, and prints simulated time, CPU time
(``time.process_time``) and their ratio, the real-time factor (> 1: faster than the real
cell would move), for the fastest run, and each part's placement against its goal. Run
from another checkout's tree (``PYTHONPATH=/path/to/tree``) it times that tree's
execution with the same bench. The simulator is single-threaded: this is one core's figure.
"""

from __future__ import annotations

import argparse
import time

from lfd.database import RobotDatabase
from lfd.identification import originals_from_demos
from lfd.learning import learn_paths
from lfd.online import OnlinePhase, verification_refusal
from lfd.task import learn_task
from workcell import load_scenario
from workcell.scenario import CHANGED_SCENARIO


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--db", required=True, help="a database with demos (lfd demo record)")
    parser.add_argument("--repeat", type=int, default=2, help="executions; the fastest is shown")
    parser.add_argument("--scenario", default=str(CHANGED_SCENARIO), help="the working scene")
    args = parser.parse_args()
    with RobotDatabase(args.db) as db:
        demos = {d.id: db.demo(d.id) for d in db.demos()}
    model = learn_paths(learn_task(demos))
    phase = OnlinePhase(load_scenario(args.scenario), originals_from_demos(demos.values()), model)
    plan = phase.plan(phase.perceive(), list(model.task.order))
    refusal = verification_refusal(plan)
    if refusal is not None:
        raise SystemExit(f"verification refused the plan: {refusal.reason}")
    runs = []
    for _ in range(args.repeat):
        start = time.process_time()
        outcome = phase.execute(plan)
        runs.append((time.process_time() - start, outcome))
    cpu, outcome = min(runs, key=lambda run: run[0])
    print(f"execution of {len(plan.subtasks)} subtasks ({args.scenario.rsplit('/', 1)[-1]}): "
          f"{outcome.simulated_s:.2f} s simulated, {cpu:.2f} s CPU (best of {args.repeat}: "
          f"{', '.join(f'{run[0]:.2f}' for run in runs)} s), real-time factor {outcome.simulated_s / cpu:.2f}x")
    for done in outcome.subtasks:
        print(f"  {done.key:<8} {done.part:<16} {done.goal_mm:8.4f} mm {done.goal_deg:7.4f} deg from its goal, "
              f"fastened {done.fastened}")
    print(f"  collisions: {len(outcome.collisions)}")


if __name__ == "__main__":
    main()
