"""Time to record one simulated demonstration, against its real (demonstrated) duration.

    python bench/bench_recording.py [--count N] [--seed S]

For each demo: the wall time of scripting, differential IK and simulation together, the
duration of the demo, and their ratio (> 1: recording is faster than a person teaching).
"""

from __future__ import annotations

import argparse
import time

from lfd.recording import demo_seed, record_demo, teacher_for
from workcell import arm_kinematics, load_scenario


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--count", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    scenario = load_scenario()
    kinematics = arm_kinematics(scenario.models)
    print(f"{'demo':>4} {'teacher':<8} {'demo s':>8} {'wall s':>8} {'faster than real time':>22}")
    for i in range(args.count):
        start = time.perf_counter()
        demo = record_demo(scenario, teacher_for(i), demo_seed(args.seed, i), kinematics)
        wall = time.perf_counter() - start
        print(f"{i:>4} {demo.teacher:<8} {demo.duration:8.1f} {wall:8.1f} {demo.duration / wall:21.2f}x")


if __name__ == "__main__":
    main()
