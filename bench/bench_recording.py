"""Time to record one simulated demonstration, against its real (demonstrated) duration.

    python bench/bench_recording.py [--count N] [--seed S]

For each demo: the CPU time of scripting, differential IK and simulation together, the
duration of the demo, and their ratio (> 1: recording is faster than a person teaching),
with every body simulated at every step (Drake's plain way) and with resting bodies held
still (ours, the default), our speed-up, and the largest difference between the two
recordings' TCP paths.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from lfd.demo import COLUMNS
from lfd.recording import demo_seed, record_demo, teacher_for
from workcell import arm_kinematics, load_scenario
from workcell.assembly import ARMS


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--count", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    scenario = load_scenario()
    kinematics = arm_kinematics(scenario.models)
    print(f"{'demo':>4} {'teacher':<8} {'demo s':>8} {'all cpu s':>10} {'resting cpu s':>14} "
          f"{'faster than real time':>22} {'speed-up':>9} {'TCP diff mm':>12}")
    for i in range(args.count):
        cpu, demos = {}, {}
        for rest in (False, True):
            start = time.process_time()
            demos[rest] = record_demo(scenario, teacher_for(i), demo_seed(args.seed, i), kinematics,
                                      rest_bodies=rest)
            cpu[rest] = time.process_time() - start
        demo = demos[True]
        n = min(len(demos[False].samples), len(demo.samples))
        tcp = [COLUMNS.index(f"{arm}_{axis}") for arm in ARMS for axis in "xyz"]
        difference = np.abs(demos[False].samples[:n, tcp] - demo.samples[:n, tcp]).max() * 1000
        print(f"{i:>4} {demo.teacher:<8} {demo.duration:8.1f} {cpu[False]:10.1f} {cpu[True]:14.1f} "
              f"{demo.duration / cpu[True]:21.2f}x {cpu[False] / cpu[True]:8.2f}x {difference:12.4f}")

if __name__ == "__main__":
    main()
