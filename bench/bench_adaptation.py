"""Adaptation of the learned Gaussians plus GMR: time per subtask.

    python bench/bench_adaptation.py --db DB     # a database with demos (lfd demo record)

For every subtask of the learned task: the pick object moved 5 cm and turned 20 degrees,
the adaptation (steps 1-6 of the modification of Gaussian means, then GMR with the
modified means, eq. 6) at 200 time steps; then the same at the learned path's full
resolution with an obstacle between pick and place (steps 7-8 and the clearance check).
The aim: under 1 ms for 200 steps. Beside it, GMR alone (what any adaptation costs at
least) and the same GMR by the gmr package.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import replace

import numpy as np
from _timing import best_of

from lfd.adaptation import adapt_subtask
from lfd.database import RobotDatabase
from lfd.learning import learn_paths
from lfd.task import learn_task
from workcell.objects import SceneObject


def main() -> None:
    from threadpoolctl import threadpool_limits

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--db", required=True)
    parser.add_argument("--repeats", type=int, default=50)
    args = parser.parse_args()
    import gmr

    with RobotDatabase(args.db) as db:
        demos = {d.id: db.demo(d.id) for d in db.demos()}
    model = learn_paths(learn_task(demos))
    with threadpool_limits(limits=1):
        for subtask in model.task.subtasks:
            m = model[subtask.key]
            pick = m.pick_object
            moved = replace(pick, position=(pick.position[0] + 0.05, *pick.position[1:]), yaw=pick.yaw + math.radians(20))
            current = {subtask.pick: moved, subtask.place: m.place_object}
            steps = np.union1d(np.linspace(0, m.path[-1, 0], 200), [m.ee_on, m.ee_off])
            fast = best_of(lambda: adapt_subtask(m, subtask, current, obstacles=[], steps=steps), args.repeats)
            gmr_only = best_of(lambda: m.gmm.regress(steps, holds=m.holds), args.repeats)
            reference = gmr.GMM(m.gmm.n_components, priors=m.gmm.priors, means=m.gmm.means, covariances=m.gmm.covariances)
            theirs = best_of(lambda: reference.predict(np.array([0]), steps[:, None]), 5)
            middle = 0.5 * (np.asarray(moved.position) + np.asarray(m.place_object.position))
            box = SceneObject("box", (middle[0], middle[1], 0.8 + 0.125), 0.3, (0.12, 0.10, 0.25))
            slow = best_of(lambda: adapt_subtask(m, subtask, current, obstacles=[box]), 5)
            adapted = adapt_subtask(m, subtask, current, obstacles=[box])
            print(f"{subtask.key:<8} {len(steps)} steps: adaptation + GMR {1000 * fast:6.3f} ms "
                  f"(GMR alone {1000 * gmr_only:5.3f} ms, gmr package {1000 * theirs:6.2f} ms); "
                  f"{len(m.path)} steps with an obstacle: {1000 * slow:6.1f} ms, {len(adapted.lifted)} lifted, "
                  f"clearance {1000 * adapted.clearance:.0f} mm")


if __name__ == "__main__":
    main()
