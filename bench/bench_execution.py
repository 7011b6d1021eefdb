"""Real-time factor of executing a verified plan in the simulated cell, as ``lfd run`` does,
at the scenario's step and at others, and how far the placements move between them.

    python bench/bench_execution.py --db DB [--repeat N] [--scenario FILE] [--steps 0.002,0.001]

Learns the task from the database's demos (not timed), perceives the working scene
(default: ``lfd run``'s, ``models/scenarios/changed.yaml``), adapts, plans and verifies
the learned order (not timed), then executes the verified plan subtask by subtask with the
human's fastening in between (:meth:`lfd.online.OnlinePhase.execute`, building the
executor's cell included) ``--repeat`` times at the scenario's plant step and at each of
``--steps`` (default: 2 ms, the step before 3 ms was the cell's, and 1 ms), in turn. It
prints, per step, simulated time, CPU time (``time.process_time``) and their ratio, the
real-time factor (> 1: faster than the real cell would move), for the fastest run; then
each part's placement against its goal and how far it lies from where the run at the
first of ``--steps`` left it (mm, deg). Run from another checkout's tree
(``PYTHONPATH=/path/to/tree``) it times that tree's execution with the same bench. The
simulator is single-threaded: this is one core's figure.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np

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
    parser.add_argument("--repeat", type=int, default=2, help="executions per step; the fastest is shown")
    parser.add_argument("--scenario", default=str(CHANGED_SCENARIO), help="the working scene")
    parser.add_argument("--steps", default="0.002,0.001",
                        help="plant steps (s) to run beside the scenario's; the first is the reference")
    args = parser.parse_args()
    with RobotDatabase(args.db) as db:
        demos = {d.id: db.demo(d.id) for d in db.demos()}
    model = learn_paths(learn_task(demos))
    scenario = load_scenario(args.scenario)
    originals = originals_from_demos(demos.values())
    phase = OnlinePhase(scenario, originals, model=model)
    plan = phase.plan(phase.perceive(), list(model.task.order))
    refusal = verification_refusal(plan)
    if refusal is not None:
        raise SystemExit(f"verification refused the plan: {refusal.reason}")
    steps = [float(s) for s in args.steps.split(",")]
    steps += [scenario.time_step] if scenario.time_step not in steps else []
    runs = {step: [] for step in steps}
    for _ in range(args.repeat):
        for step in steps:  # in turn, so that the machine's moods fall on each alike
            stepped = OnlinePhase(replace(scenario, time_step=step), originals, model=model)
            start = time.process_time()
            outcome = stepped.execute(plan)
            runs[step].append((time.process_time() - start, outcome))
    print(f"execution of {len(plan.subtasks)} subtasks ({args.scenario.rsplit('/', 1)[-1]}), "
          f"scenario step {1000 * scenario.time_step:g} ms; CPU time best of {args.repeat}")
    reference = min(runs[steps[0]], key=lambda run: run[0])
    for step in steps:
        cpu, outcome = min(runs[step], key=lambda run: run[0])
        print(f"  {1000 * step:4g} ms: {outcome.simulated_s:.2f} s simulated, {cpu:6.2f} s CPU "
              f"({', '.join(f'{run[0]:.2f}' for run in runs[step])}), real-time factor "
              f"{outcome.simulated_s / cpu:5.2f}x, {reference[0] / cpu:4.2f}x the {1000 * steps[0]:g} ms step's; "
              f"collisions {len(outcome.collisions)}")
        for done, ref in zip(outcome.subtasks, reference[1].subtasks):
            moved = done.pose.inverse() @ ref.pose
            print(f"     {done.key:<8} {done.part:<16} {done.goal_mm:7.4f} mm {done.goal_deg:7.4f} deg from its goal, "
                  f"fastened {done.fastened}; {1000 * np.linalg.norm(moved.translation()):7.4f} mm "
                  f"{np.degrees(moved.rotation().ToAngleAxis().angle()):6.4f} deg from the {1000 * steps[0]:g} ms run's")


if __name__ == "__main__":
    main()
