"""Pictures of the cell: a self-contained meshcat page and PNG renderings."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from workcell.camera import project
from workcell.files import write_atomically

__all__ = ["frame_cell", "write_html", "write_png", "render_overview", "draw_boxes"]

# Where the overview looks from and at (world frame, m): front left of the cell.
OVERVIEW_EYE = (2.1, 1.35, 1.8)
OVERVIEW_TARGET = (0.55, 0.0, 0.95)


def frame_cell(meshcat) -> None:
    """Point meshcat's camera at the whole cell (both arms over the table)."""
    meshcat.SetCameraPose(np.array(OVERVIEW_EYE), np.array(OVERVIEW_TARGET))


def write_html(meshcat, path: str | Path) -> Path:
    """Write meshcat's current scene (and recorded animation) as one offline HTML page."""
    return write_atomically(path, meshcat.StaticHtml())


def render_overview(station, context) -> tuple[np.ndarray, np.ndarray]:
    """RGB images, each array shape (h, w, 3): the overview camera and the head camera."""
    overview = station.diagram.GetOutputPort("overview_image").Eval(context)
    head = station.diagram.GetOutputPort("color_image").Eval(context)
    return np.array(overview.data)[:, :, :3].copy(), np.array(head.data)[:, :, :3].copy()


def write_png(images: list, titles: list, path: str | Path) -> Path:
    import matplotlib  # heavy: pyplot costs 0.4 s that lfd --help must not pay

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # heavy: pyplot costs 0.4 s that lfd --help must not pay

    fig, axes = plt.subplots(1, len(images), figsize=(6 * len(images), 4.5))
    for ax, image, title in zip(np.atleast_1d(axes), images, titles):
        ax.imshow(image)
        ax.set_title(title)
        ax.axis("off")
    return _save(fig, path)


def _save(fig, path: str | Path) -> Path:
    """Write a matplotlib figure as PNG (making its folder) and close it."""
    import matplotlib.pyplot as plt  # heavy: pyplot costs 0.4 s that lfd --help must not pay

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def draw_boxes(color: np.ndarray, camera, boxes: list, path: str | Path, title: str = "") -> Path:
    """The camera image with box outlines drawn on it.

    ``boxes``: (text, position (3,), yaw, size (3,), colour) per box.
    """
    import matplotlib  # heavy: pyplot costs 0.4 s that lfd --help must not pay

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # heavy: pyplot costs 0.4 s that lfd --help must not pay

    fig, ax = plt.subplots(figsize=(10.24, 8.48))
    ax.imshow(color)
    for text, position, yaw, size, edge in boxes:
        c, s = np.cos(yaw), np.sin(yaw)
        corners = np.array([[sx * size[0] / 2, sy * size[1] / 2, sz * size[2] / 2]
                            for sz in (1, -1) for sx, sy in ((1, 1), (1, -1), (-1, -1), (-1, 1))])
        R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        uv = project(camera, np.asarray(position) + corners @ R.T)
        top, bottom = uv[:4], uv[4:]
        ax.plot(*np.vstack([top, top[:1]]).T, "-", color=edge, lw=1.5)
        ax.plot(*np.vstack([bottom, bottom[:1]]).T, ":", color=edge, lw=1.0)
        for a, b in zip(top, bottom):
            ax.plot([a[0], b[0]], [a[1], b[1]], ":", color=edge, lw=1.0)
        ax.text(top[:, 0].mean(), top[:, 1].min() - 4, text, color=edge, fontsize=8,
                ha="center", va="bottom", bbox=dict(facecolor="white", alpha=0.6, lw=0, pad=1))
    ax.set_title(title)
    ax.axis("off")
    return _save(fig, path)
