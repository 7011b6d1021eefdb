"""The learning report: what was learned from the demos, as a self-contained HTML page.

Per demo a plot like the paper's Fig. 3: z of each arm's TCP over time, the subtasks
shaded, the actions (start arm moving, object grasp, object release, stop arm moving)
as vertical lines and the sub-paths a, b, c named. With the learned paths, per subtask
plots like the paper's Fig. 4a-d for x, y and z: the demos, their RDP sub-paths, the
selected demos with the Gaussians as ellipses (two standard deviations), and the GMR
path. A contents list on top; the paper's terms (the object IDs, the sub-paths a, b, c,
Ds, w1, ee.on and ee.off) said in words where they first appear.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lfd.clearance import UprightBox, _corners
from lfd.learning import SUB_PATHS
from lfd.task import DemoSegments, Task
from workcell.assembly import ARMS
from workcell.errors import escaped
from workcell.report import HtmlReport, new_figure

__all__ = ["segmentation_figure", "paths_figure", "learning_report", "adaptation_figure", "adaptation_report"]

_ACTION_STYLE = {"start": ("tab:green", "start arm moving"), "grasp": ("tab:red", "object grasp"),
                 "release": ("tab:purple", "object release"), "stop": ("tab:gray", "stop arm moving")}


def segmentation_figure(demo, segments: DemoSegments):
    """Fig. 3 for one demo: a panel per arm, z of the TCP (m) against time (s)."""
    fig, axes = new_figure(len(ARMS), 1, size=(12.5, 5.5), sharex=True)
    t = demo.times
    for ax, arm in zip(axes, ARMS):
        z = demo.tcp(arm)[:, 2]
        ax.plot(t, z, color="tab:blue", lw=1.2, label="TCP z")
        low, high = z.min(), z.max()
        for label in segments.labels:
            s = label.subtask
            if s.arm != arm:
                continue
            ax.axvspan(t[s.start], t[s.stop], color="tab:orange", alpha=0.08)
            for action, (color, name) in _ACTION_STYLE.items():
                ax.axvline(t[getattr(s, action)], color=color, lw=1, ls="--", label=name)
            for sub, (a, b) in (("a", (s.start, s.grasp)), ("b", (s.grasp, s.release)),
                                ("c", (s.release, s.stop))):
                ax.text(0.5 * (t[a] + t[b]), low + 0.04 * (high - low), sub, ha="center", fontsize=9)
            ax.text(0.5 * (t[s.start] + t[s.stop]), high, f"{arm.title()} subtask {s.index}\n{label.pick}",
                    ha="center", va="top", fontsize=8)
        ax.plot([], [], ls="none", label="a, b, c: the sub-paths")
        handles, names = ax.get_legend_handles_labels()
        unique = dict(zip(names, handles))
        ax.legend(unique.values(), unique.keys(), loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7)
        ax.set_ylabel(f"{arm} arm: TCP z (m)")
        ax.set_ylim(low - 0.02, high + 0.08)
    axes[-1].set_xlabel("time (s)")
    teacher = escaped(segments.teacher).replace("$", r"\$")  # a name is text, not matplotlib's mathtext
    fig.suptitle(f"demo {segments.demo_id} ({teacher}): segmentation into subtasks and actions")
    return fig


def _ellipse(ax, mean, covariance, color):
    """A 2-sigma ellipse of a 2-D Gaussian."""
    from matplotlib.patches import Ellipse  # heavy: matplotlib costs 0.13 s that lfd --help must not pay

    values, vectors = np.linalg.eigh(covariance)
    values = np.maximum(values, 0.0)
    angle = np.degrees(np.arctan2(vectors[1, 1], vectors[0, 1]))
    ax.add_patch(Ellipse(mean, 4 * np.sqrt(values[1]), 4 * np.sqrt(values[0]), angle=angle,
                         facecolor=color, alpha=0.25, edgecolor=color, lw=0.8))


def paths_figure(model):
    """Fig. 4a-d of one subtask: rows a-d, columns x, y, z (m) against time."""
    fig, axes = new_figure(4, 3, size=(13, 11))
    diagnostics = model.diagnostics
    pick, place = (h[2] for h in model.holds)
    # The paper's panels 4a-d: not the sub-paths a, b, c.
    titles = ["Fig. 4a: the demos", "Fig. 4b: their sub-paths resampled by RDP",
              "Fig. 4c: the selected demos and the Gaussians", "Fig. 4d: the GMR path"]
    xlabels = ["time from the subtask's start in the demo (s)"] + ["path step (resampled point)"] * 3
    for column, (dim, name) in enumerate(zip((1, 2, 3), "xyz")):
        ax = axes[0, column]
        for demo_id, sub_paths in diagnostics["demos"].items():
            rows = np.vstack([sub_paths[s] for s in SUB_PATHS])
            ax.plot(rows[:, 0] - rows[0, 0], rows[:, dim], lw=0.8, label=f"demo {demo_id}")
        ax = axes[1, column]
        for demo_id, rows in diagnostics["resampled"].items():
            ax.plot(rows[:, 0], rows[:, dim], ".", ms=1.2)
        ax = axes[2, column]
        for rows in diagnostics["training"]:
            ax.plot(rows[:, 0], rows[:, dim], color="0.6", lw=0.6)
        for k in range(model.gmm.n_components):
            color = "tab:red" if k == pick else "tab:purple" if k == place else "tab:blue"
            index = [0, dim]
            _ellipse(ax, model.gmm.means[k, index], model.gmm.covariances[k][np.ix_(index, index)], color)
        ax = axes[3, column]
        for rows in diagnostics["training"]:
            ax.plot(rows[:, 0], rows[:, dim], color="0.75", lw=0.6)
        ax.plot(model.path[:, 0], model.path[:, dim], color="k", lw=1.4, label="GMR")
        for row in range(1, 4):
            for t, color in ((model.ee_on, "tab:red"), (model.ee_off, "tab:purple")):
                axes[row, column].axvline(t, color=color, lw=0.8, ls="--")
        for row in range(4):
            axes[row, column].set_ylabel(f"TCP {name} (m)")
            axes[row, column].set_xlabel(xlabels[row], fontsize=8)
            axes[row, column].set_title(titles[row], fontsize=9)
    axes[0, 0].legend(fontsize=6, ncol=2)
    fig.suptitle(f"{model.key} ({model.arm} arm): {model.gmm.n_components} Gaussians; "
                 f"dashed: ee.on, the grasp (red), ee.off, the release (purple)")
    return fig


_ID_WORDS = ("An object's ID names the subtask it takes part in: left_pick_1 is the object the left arm picked "
             "in its first subtask, left_place_1 the object it placed it on or next to; one object may carry "
             "several IDs (the base part is the place object of all).")
_SEGMENT_WORDS = ("Each demo is split per arm into subtasks, one pick-and-place each, and every subtask into four "
                  "actions: start arm moving, object grasp (suction On), object release (suction Off) and stop arm "
                  "moving (from the TCP's speed). The sub-paths between them: a, from the start to the grasp; b, "
                  "from the grasp to the release (the carry); c, from the release to the stop.")
_PATH_WORDS = ("Each sub-path is learned over the demos apart. Every demo's sub-path is resampled by RDP "
               "(Ramer-Douglas-Peucker: the points that keep its shape) to the shortest demo's number of points "
               "(points a/b/c below). Ds demos are selected per sub-path: the reference, the one with the smallest "
               "summed distance to the others, and the Ds - 1 nearest to it, by eq. (1): w1 * distPath + "
               "(1 - w1) * distIP, distPath summed point by point along the sub-paths, distIP at the important "
               "points (the grasp, the release). A Gaussian mixture (GMM) is fitted to the selected sub-paths, "
               "joined a, b, c, and Gaussian mixture regression (GMR) gives the path. ee.on is the path step of "
               "the grasp (where the suction switches On: the length of a), ee.off that of the release (a + b). "
               "In the figures Fig. 4a-d are the paper's panels, not the sub-paths.")


def learning_report(task: Task, demos: dict, path: str | Path, model=None) -> Path:
    """Write the learning report of ``task`` (learned from ``demos``, id -> Demo) to
    ``path``; with ``model`` (lfd.learning.LearnedModel) also the learned paths."""
    report = HtmlReport("Learning report")
    report.contents()
    report.heading("Learned sequence of subtasks", anchor="sequence")
    report.table(["order", "subtask", "arm", "pick object (ID)", "place object (ID)", "relation", "after"],
                 [[k + 1, s.key, s.arm, f"{s.pick} ({s.pick_id})", f"{s.place} ({s.place_id})", s.relation,
                   ", ".join(s.depends_on) or "-"] for k, s in enumerate(task.subtasks)])
    report.text(_ID_WORDS)
    report.text("Object IDs: " + "; ".join(f"{name}: {', '.join(ids)}" for name, ids in task.object_ids().items()))
    report.text(f"{len(task.demos)} demos agree on this sequence.")
    if task.disagreeing:
        report.heading("Demos left out", anchor="left-out")
        report.table(["demo", "reason"], [[k, v] for k, v in task.disagreeing.items()])
    report.heading("Segmentation of each demo (paper Fig. 3)", anchor="segmentation")
    report.text(_SEGMENT_WORDS)
    for segments in task.demos:
        demo = demos[segments.demo_id]
        report.heading(f"demo {segments.demo_id} ({segments.teacher})", anchor=f"demo-{segments.demo_id}", level=3)
        rows = [[label.subtask.key, label.pick, label.place]
                + [f"{demo.times[getattr(label.subtask, a)]:.2f}" for a in _ACTION_STYLE]
                for label in segments.labels]
        report.table(["subtask", "pick", "place", "start (s)", "grasp (s)", "release (s)", "stop (s)"], rows)
        for note in segments.notes:
            report.text(f"note: {note}")
        report.figure(segmentation_figure(demo, segments),
                      f"demo {segments.demo_id}: z of each arm's TCP with the subtask and action boundaries; "
                      f"a, b, c: the sub-paths")
    if model is not None:
        parameters = model.parameters
        report.heading("Learned end-effector paths (paper Fig. 4a-d)", anchor="paths")
        report.text(_PATH_WORDS)
        report.text(f"Gaussians: {parameters.n_components}; demos selected per sub-path (Ds): "
                    f"{parameters.n_selected}; w1 = {parameters.w1} (the path's weight against the important "
                    f"points'); seed {parameters.random_state}.")
        report.table(["subtask", "selected for a (demo ids)", "selected for b", "selected for c",
                      "points a/b/c", "ee.on (step of the grasp)", "ee.off (step of the release)", "Gaussians"],
                     [[m.key, *(", ".join(map(str, m.selected[s])) for s in SUB_PATHS),
                       "/".join(str(m.lengths[s]) for s in SUB_PATHS), m.ee_on, m.ee_off, m.gmm.n_components]
                      for m in model.subtasks.values()])
        for subtask_model in model.subtasks.values():
            report.heading(f"{subtask_model.key}: the learned path", anchor=f"path-{subtask_model.key}", level=3)
            report.figure(paths_figure(subtask_model),
                          f"{subtask_model.key}: demos, RDP sub-paths, selected demos with the Gaussians "
                          f"(red: pick, purple: place), GMR path")
    return report.write(path)


def adaptation_figure(model, adapted, current: dict, obstacles: list):
    """Fig. 4e-h / 6a-d for one subtask: x, y, z against time with the learned and the
    adapted means (dots, arrows where moved) and paths, and a top view of the scene."""
    fig, axes = new_figure(2, 2, size=(13, 8.5))
    learned, moved = model.gmm.means, adapted.means
    lifted = set(adapted.lifted)
    for ax, dim, name in ((axes[0, 0], 1, "x"), (axes[0, 1], 2, "y"), (axes[1, 0], 3, "z")):
        ax.plot(model.path[:, 0], model.path[:, dim], color="0.6", lw=1.2, label="learned GMR path")
        ax.plot(adapted.path[:, 0], adapted.path[:, dim], color="k", lw=1.4, label="adapted path")
        for k in range(len(learned)):
            _ellipse(ax, learned[k, [0, dim]], model.gmm.covariances[k][np.ix_([0, dim], [0, dim])], "tab:blue")
            color = "tab:orange" if k in lifted else "tab:green"
            if np.abs(moved[k, dim] - learned[k, dim]) > 1e-6:
                ax.annotate("", moved[k, [0, dim]], learned[k, [0, dim]],
                            arrowprops=dict(arrowstyle="->", color=color, lw=1))
            ax.plot(*moved[k, [0, dim]], "o", ms=3, color=color)
        for t, color in ((model.ee_on, "tab:red"), (model.ee_off, "tab:purple")):
            ax.axvline(t, color=color, lw=0.8, ls="--")
        ax.set_ylabel(f"{name} (m)")
        ax.set_xlabel("time (points)")
    axes[0, 0].legend(fontsize=7)
    ax = axes[1, 1]
    from matplotlib.patches import Polygon  # heavy: matplotlib costs 0.13 s that lfd --help must not pay


    for obj, color in [(o, "tab:green") for o in current.values()] + [(o, "tab:red") for o in obstacles]:
        corners = _corners(UprightBox.of(obj))[0]
        ax.add_patch(Polygon(corners, closed=True, facecolor=color, alpha=0.3, edgecolor=color))
    ax.plot(model.path[:, 1], model.path[:, 2], color="0.6", lw=1.0, label="learned")
    ax.plot(adapted.path[:, 1], adapted.path[:, 2], color="k", lw=1.2, label="adapted")
    ax.plot(*adapted.grasp[:2], "x", color="tab:red", label="grasp")
    ax.plot(*adapted.release[:2], "x", color="tab:purple", label="release")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(fontsize=7)
    ax.set_title("top view: parts (green), obstacles (red)", fontsize=9)
    fig.suptitle(f"{adapted.key}: means moved (green) and lifted (orange); clearance "
                 f"{'%.0f mm' % (1000 * adapted.clearance) if np.isfinite(adapted.clearance) else 'no obstacles'}")
    return fig


def adaptation_report(model, adapted: list, current: dict, obstacles: list, path) -> Path:
    """Write the adaptation report: per subtask its errors and Fig. 4e-h / 6a-d."""
    report = HtmlReport("Adaptation report")
    report.table(["subtask", "moved", "lifted (mm)", "grasp error (mm / deg)", "release error (mm / deg)",
                  "clearance (mm)"],
                 [[a.key, sum(len(v) for v in a.moved.values()),
                   ", ".join(f"{k}: {1000 * v:.0f}" for k, v in a.lifted.items()) or "-",
                   "%.2f / %.2f" % (a.errors()["grasp_error_mm"], a.errors()["grasp_error_deg"]),
                   "%.2f / %.2f" % (a.errors()["release_error_mm"], a.errors()["release_error_deg"]),
                   "%.0f" % (1000 * a.clearance) if np.isfinite(a.clearance) else "-"] for a in adapted])
    for a in adapted:
        report.figure(adaptation_figure(model[a.key], a, current, obstacles),
                      f"{a.key}: learned (blue ellipses, grey path) and adapted (dots, black path)")
    return report.write(path)
