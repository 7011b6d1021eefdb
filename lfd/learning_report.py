"""The learning report: what was learned from the demos, as a self-contained HTML page.

Per demo a plot like the paper's Fig. 3: z of each arm's TCP over time, the subtasks
shaded, the actions (start arm moving, object grasp, object release, stop arm moving)
as vertical lines and the sub-paths a, b, c named.
"""

from __future__ import annotations

from pathlib import Path

from lfd.task import DemoSegments, Task
from workcell.assembly import ARMS
from workcell.report import HtmlReport, new_figure

__all__ = ["segmentation_figure", "learning_report"]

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
        handles, names = ax.get_legend_handles_labels()
        unique = dict(zip(names, handles))
        ax.legend(unique.values(), unique.keys(), loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7)
        ax.set_ylabel(f"{arm} z (m)")
        ax.set_ylim(low - 0.02, high + 0.08)
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(f"demo {segments.demo_id} ({segments.teacher}): segmentation into subtasks and actions")
    return fig


def learning_report(task: Task, demos: dict, path: str | Path) -> Path:
    """Write the learning report of ``task`` (learned from ``demos``, id -> Demo) to ``path``."""
    report = HtmlReport("Learning report")
    report.heading("Learned sequence of subtasks")
    report.table(["order", "subtask", "arm", "pick object (ID)", "place object (ID)", "relation", "after"],
                 [[k + 1, s.key, s.arm, f"{s.pick} ({s.pick_id})", f"{s.place} ({s.place_id})", s.relation,
                   ", ".join(s.depends_on) or "-"] for k, s in enumerate(task.subtasks)])
    report.text("Object IDs: " + "; ".join(f"{name}: {', '.join(ids)}" for name, ids in task.object_ids().items()))
    report.text(f"{len(task.demos)} demos agree on this sequence.")
    if task.disagreeing:
        report.heading("Demos left out")
        report.table(["demo", "reason"], [[k, v] for k, v in task.disagreeing.items()])
    report.heading("Segmentation of each demo (paper Fig. 3)")
    for segments in task.demos:
        demo = demos[segments.demo_id]
        rows = [[label.subtask.key, label.pick, label.place]
                + [f"{demo.times[getattr(label.subtask, a)]:.2f}" for a in _ACTION_STYLE]
                for label in segments.labels]
        report.table(["subtask", "pick", "place", "start (s)", "grasp (s)", "release (s)", "stop (s)"], rows)
        for note in segments.notes:
            report.text(f"note: {note}")
        report.figure(segmentation_figure(demo, segments),
                      f"demo {segments.demo_id}: z of each arm's TCP with the subtask and action boundaries")
    return report.write(path)
