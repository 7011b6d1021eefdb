"""Real-time factor of the simulated cell on the scripted black-part pick-and-place.

    python bench/bench_simulation.py [--repeat N]

Runs the same plan at the scenario's step (3 ms), at 2 ms (the cell's step before) and at
1 ms, each with every body simulated at every step (Drake's plain way) and with resting
bodies held still (ours, the default; :mod:`workcell.resting`), and prints simulated time, CPU time, their ratio (the real-time
factor; > 1 is faster than real time), our speed-up over the plain way and the placement
error. The simulator is single-threaded: this is one core's figure. Times on a shared
machine are noisy (CPU time less so than wall time); the ratio between runs in one
process holds better than any one number.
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
    print(f"{'step':>8} {'bodies':>8} {'simulated s':>12} {'cpu s':>8} {'real-time factor':>17} "
          f"{'speed-up':>9} {'error mm':>9}")
    for step in (scenario.time_step, 0.002, 0.001):
        best = {}
        for _ in range(args.repeat):
            for rest in (False, True):
                executor = Executor(replace(scenario, time_step=step), plan, rest_bodies=rest)
                start = time.process_time()
                result = executor.run()
                cpu = time.process_time() - start
                best[rest] = (min(cpu, best[rest][0]) if rest in best else cpu, result)
        for rest in (False, True):
            cpu, result = best[rest]
            simulated = float(result.times[-1])
            error = result.placement["black_part"].position_m * 1000
            print(f"{step * 1000:6.1f}ms {'resting' if rest else 'all':>8} {simulated:12.2f} {cpu:8.2f} "
                  f"{simulated / cpu:16.2f}x {best[False][0] / cpu:8.2f}x {error:9.4f}")


if __name__ == "__main__":
    main()
