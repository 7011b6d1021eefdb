"""Evaluation throughput: scenes per minute with one worker, two workers, and on Ray.

    python bench/bench_evaluation.py --db DB [--scenes 4] [--ray]

The same randomised scenes (``lfd.evaluation.scene_jobs``, seed 0) run through the whole
online phase (perception, adaptation, planning, verification, execution in the
simulator) first in one process, then in a pool of two, and with ``--ray`` on a local
Ray instance of two CPUs (``ray.init(num_cpus=2)``: what a user would reach for to
spread the work over machines). Each prints its wall time and scenes per minute; the
ratios against one worker say what the parallelism buys on this machine. The outcomes
must agree: the work is the same wherever it runs.
"""

from __future__ import annotations

import argparse
import time

from lfd.database import RobotDatabase
from lfd.evaluation import evaluate, scene_jobs
from lfd.identification import originals_from_demos
from lfd.learning import load_model, model_to_record
from workcell import load_scenario


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--db", required=True, help="a database with demos and a learned model (lfd run / lfd learn)")
    parser.add_argument("--scenes", type=int, default=4)
    parser.add_argument("--ray", action="store_true", help="also on a local Ray instance (pip install ray)")
    args = parser.parse_args()
    with RobotDatabase(args.db) as db:
        model = load_model(db)
        originals = [o.to_dict() for o in originals_from_demos(db.demo(d.id) for d in db.demos())]
    jobs = scene_jobs(load_scenario(), model.task, n_scenes=args.scenes, seed=0)
    record = model_to_record(model)
    runs = {}
    for name, kwargs in [("1 worker", {"workers": 1}), ("2 workers", {"workers": 2})] + \
            ([("Ray, 2 CPUs", {"ray_address": "local"})] if args.ray else []):
        if kwargs.get("ray_address"):
            import ray

            ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
        start = time.perf_counter()
        records = evaluate(record, originals, jobs, **{"workers": 1, **kwargs})
        seconds = time.perf_counter() - start
        if kwargs.get("ray_address"):
            ray.shutdown()
        runs[name] = (seconds, [r["outcome"] for r in records])
        print(f"{name:<12} {args.scenes} scenes in {seconds:6.1f} s: {60 * args.scenes / seconds:5.2f} scenes/min "
              f"({sum(o == 'success' for o in runs[name][1])} succeeded)", flush=True)
    one = runs["1 worker"][0]
    for name, (seconds, outcomes) in runs.items():
        print(f"{name:<12} speed-up over 1 worker: {one / seconds:4.2f}x; same outcomes: "
              f"{outcomes == runs['1 worker'][1]}")


if __name__ == "__main__":
    main()
