"""Real-time factor of the simulated cell on the scripted black-part pick-and-place.

    python bench/bench_simulation.py [--repeat N]

Runs the same plan at the default step (2 ms) and at 1 ms, and prints simulated time,
wall time and their ratio (the real-time factor; > 1 is faster than real time). The
simulator is single-threaded: this is one core's figure. Wall times on a shared machine
are noisy; the ratio between runs holds better than any one number.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

from workcell import (
    ArmKinematics,
    Executor,
    build_station,
    load_scenario,
    pick_and_place_plan,
)
from workcell.scripted import goal_pick_place


def black_part_plan(scenario):
    station = build_station(scenario)
    task = goal_pick_place(station, station.create_context(), "black_part", "right")
    return pick_and_place_plan(ArmKinematics(scenario.models, "right"), task)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=2)
    args = parser.parse_args()
    scenario = load_scenario()
    plan = black_part_plan(scenario)
    print(f"black-part pick-and-place: {plan.end_time:.1f} s of motion, +0.5 s settling")
    print(f"{'step':>8} {'simulated s':>12} {'wall s':>8} {'real-time factor':>17} {'error mm':>9}")
    for step in (scenario.time_step, 0.001):
        best = None
        for _ in range(args.repeat):
            executor = Executor(replace(scenario, time_step=step), plan)
            start = time.perf_counter()
            result = executor.run()
            wall = time.perf_counter() - start
            best = wall if best is None else min(best, wall)
        simulated = float(result.times[-1])
        error = result.placement["black_part"].position_m * 1000
        print(f"{step * 1000:6.1f}ms {simulated:12.2f} {best:8.2f} {simulated / best:16.2f}x {error:9.2f}")


if __name__ == "__main__":
    main()
