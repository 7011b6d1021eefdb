"""The scene a plan was verified in, seen from above: the parts and obstacles as the
checker had them, each subtask's TCP path with its grasp and release, for report.html."""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull

from verify.collision import OBSTACLE_PADDING
from verify.unseen import hidden_volume

__all__ = ["scene_figure"]

# A subtask's path colour, by its place in the order (no red: red is a limit on this page).
PATH_COLOURS = ("tab:blue", "tab:orange", "tab:olive", "tab:pink", "tab:brown", "tab:cyan", "tab:gray")


def _outline(position, yaw: float, size, grow: float = 0.0) -> np.ndarray:
    """The corners, shape (5, 2), closed, of an upright box's footprint grown by ``grow`` (m)."""
    half = (np.asarray(size[:2], dtype=float) + 2 * grow) / 2
    corners = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1], [1, 1]]) * half
    c, s = np.cos(yaw), np.sin(yaw)
    return corners @ np.array([[c, s], [-s, c]]) + np.asarray(position[:2], dtype=float)


def scene_figure(scene, new_figure):
    """A matplotlib figure of ``scene`` (:class:`verify.plan.PlanScene`) from above.

    ``new_figure`` is :func:`workcell.report.new_figure` (matplotlib loaded on first use)."""
    fig, ax = new_figure(1, 1, size=(11, 6.5))
    for name, part in scene.parts.items():
        corners = _outline(part.position, part.yaw, part.size)
        ax.fill(corners[:, 0], corners[:, 1], color="0.85", ec="0.3", lw=1)
        ax.annotate(name, np.asarray(part.position[:2]), fontsize=9, ha="center", va="center")
    hidden = [hidden_volume(o, o.seen_from) for o in scene.obstacles if getattr(o, "seen_from", None) is not None]
    for k, corners in enumerate(hidden):
        outline = corners[ConvexHull(corners[:, :2]).vertices, :2]
        ax.fill(outline[:, 0], outline[:, 1], color=(1.0, 0.55, 0.0, 0.18), ec=(1.0, 0.55, 0.0, 0.6), lw=0.8,
                label="what an obstacle hides from the camera (a motion there needs the collaborator's word)"
                if k == 0 else None)
    for k, obstacle in enumerate(scene.obstacles):
        corners = _outline(obstacle.position, obstacle.yaw, obstacle.size)
        ax.fill(corners[:, 0], corners[:, 1], color="0.55", ec="k", lw=1,
                label="obstacle (as perceived)" if k == 0 else None)
        grown = _outline(obstacle.position, obstacle.yaw, obstacle.size, OBSTACLE_PADDING)
        ax.plot(grown[:, 0], grown[:, 1], color="k", lw=0.8, ls="--",
                label=f"obstacle grown by {1000 * OBSTACLE_PADDING:g} mm (what the check keeps clear)"
                if k == 0 else None)
        ax.annotate(getattr(obstacle, "name", f"obstacle {k}"), np.asarray(obstacle.position[:2]), fontsize=9,
                    ha="center", va="center", color="w")
    for k, motion in enumerate(scene.motions):
        colour = PATH_COLOURS[k % len(PATH_COLOURS)]
        xy = motion.path[:, 1:3]
        ax.plot(xy[:, 0], xy[:, 1], color=colour, lw=1.6, label=f"{motion.key}: {motion.pick} onto {motion.place} "
                                                                 f"({motion.arm} arm)")
        ax.plot(*xy[motion.ee_on], marker="o", ms=8, mfc="none", mec=colour, mew=2)
        ax.plot(*xy[motion.ee_off], marker="X", ms=9, color=colour)
    ax.plot([], [], marker="o", ms=8, mfc="none", mec="k", ls="none", label="grasp (TCP)")
    ax.plot([], [], marker="X", ms=9, color="k", ls="none", label="release: where the part goes (TCP)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m, world frame: away from the torso)")
    ax.set_ylabel("y (m, world frame: to the left arm)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=9, loc="center left", bbox_to_anchor=(1.01, 0.5), framealpha=0.9)
    ax.set_title("The scene as verified, from above: parts, obstacles, each subtask's TCP path", fontsize=11)
    return fig
