"""Low-level learning: our selection beside DTW, our GMR beside the gmr package, EM time.

    python bench/bench_learning.py --db DB     # a database with demos (lfd demo record)

On the same sub-paths of every group (arm subtask x sub-path a, b, c) of the demos:

- selection: ours (landmark phases, RDP variant to the group's shortest length,
  normalisation, eq. 1 distances, reference and nearest) against the DTW-based selection
  a user would otherwise write, with the C-backed ``dtaidistance`` (pairwise 7-D DTW
  distances of the normalised sub-paths, then the same reference and nearest).
- GMR: ``GaussianMixtureModel.regress`` against ``gmr.GMM.predict`` from the same GMM,
  at the learned path's time steps and at 200 steps; the two must agree to 1e-9.
- EM: scikit-learn's GaussianMixture as ``fit_gmm`` runs it, per subtask.

Needs ``pip install dtaidistance gmr`` (the ``bench`` extra).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _timing import best_of

from lfd.database import RobotDatabase
from lfd.learning import (
    SUB_PATHS,
    LearningParameters,
    _subtask_paths,
    aligned_phases,
    learn_paths,
)
from lfd.selection import distance_matrix, normalise_group, resample_group, select
from lfd.task import learn_task

IMPORTANT = {"a": [-1], "b": [0, -1], "c": [0]}



def ours(groups: list, n_selected: int, w1: float) -> list:
    picks = []
    for name, raw in groups:
        phases, _ = aligned_phases(raw, name)
        group = normalise_group([np.column_stack((p, rows[:, 1:])) for p, rows in zip(phases, raw)])
        n_points = min(len(p) for p in group)
        resampled = np.array([p[k] for p, k in zip(group, resample_group(group, n_points))])
        picks.append(select(distance_matrix(resampled, IMPORTANT[name], w1), n_selected))
    return picks


def dtw_selection(groups: list, n_selected: int) -> list:
    from dtaidistance import dtw_ndim

    picks = []
    for _, raw in groups:
        group = [np.ascontiguousarray(p[:, 1:], dtype=np.double) for p in normalise_group(raw)]
        distances = dtw_ndim.distance_matrix_fast(group)
        distances = np.where(np.isfinite(distances), distances, distances.T)
        np.fill_diagonal(distances, 0.0)
        picks.append(select(distances, n_selected))
    return picks


def main() -> None:
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):  # both sides single-threaded: a fair and steadier race
        run()


def run() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--db", required=True, help="robot database with demos")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    import gmr

    with RobotDatabase(args.db) as db:
        demos = {d.id: db.demo(d.id) for d in db.demos()}
    task = learn_task(demos)
    parameters = LearningParameters()
    groups = []
    for subtask in task.subtasks:
        paths = _subtask_paths(task, subtask.key)
        for name in SUB_PATHS:
            groups.append((name, [paths[d][name] for d in paths]))
    samples = sum(len(p) for _, g in groups for p in g)
    print(f"{len(demos)} demos, {len(task.subtasks)} subtasks: {len(groups)} groups, {samples} samples")

    t_ours = best_of(lambda: ours(groups, parameters.n_selected, parameters.w1), args.repeats)
    t_dtw = best_of(lambda: dtw_selection(groups, parameters.n_selected), 1)
    agree = sum(set(a) == set(b) for a, b in zip(ours(groups, parameters.n_selected, parameters.w1),
                                                   dtw_selection(groups, parameters.n_selected)))
    print(f"selection   ours {1000 * t_ours:8.1f} ms   dtaidistance DTW {1000 * t_dtw:8.1f} ms   "
          f"DTW / ours {t_dtw / t_ours:6.1f}x   (same demos selected in {agree}/{len(groups)} groups)")

    start = time.perf_counter()
    model = learn_paths(task, parameters)
    learn_seconds = time.perf_counter() - start
    fit_times = []
    for key, m in model.subtasks.items():
        from lfd.gmm import fit_gmm
        from lfd.learning import _pose_scale

        data = np.vstack(m.diagnostics["training"])
        fit_times.append(best_of(lambda: fit_gmm(data, m.gmm.n_components, random_state=0, scale=_pose_scale(data)), 2))
        reference = gmr.GMM(m.gmm.n_components, priors=m.gmm.priors, means=m.gmm.means,
                            covariances=m.gmm.covariances)
        for steps in (m.path[:, 0], np.linspace(0, m.path[-1, 0], 200)):
            t_ours = best_of(lambda: m.gmm.regress(steps), 20)
            t_gmr = best_of(lambda: reference.predict(np.array([0]), steps[:, None]), args.repeats)
            error = np.max(np.abs(m.gmm.regress(steps) - reference.predict(np.array([0]), steps[:, None])))
            print(f"GMR {key:<8} {len(steps):5d} steps   ours {1e3 * t_ours:7.3f} ms   gmr {1e3 * t_gmr:8.2f} ms   "
                  f"gmr / ours {t_gmr / t_ours:6.1f}x   max difference {error:.1e}")
    print(f"EM (scikit-learn, {parameters.n_components} Gaussians, {len(data)} samples of 8-D): "
          f"{1000 * np.mean(fit_times):.0f} ms per subtask; whole learning step {learn_seconds:.2f} s")


if __name__ == "__main__":
    main()
