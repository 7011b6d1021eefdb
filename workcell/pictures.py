"""Pictures of the cell: a self-contained meshcat page and PNG renderings."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["frame_cell", "write_html", "write_png", "render_overview"]

# Where the overview looks from and at (world frame, m): front left of the cell.
OVERVIEW_EYE = (2.1, 1.35, 1.8)
OVERVIEW_TARGET = (0.55, 0.0, 0.95)


def frame_cell(meshcat) -> None:
    """Point meshcat's camera at the whole cell (both arms over the table)."""
    meshcat.SetCameraPose(np.array(OVERVIEW_EYE), np.array(OVERVIEW_TARGET))


def write_html(meshcat, path: str | Path) -> Path:
    """Write meshcat's current scene (and recorded animation) as one offline HTML page."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(meshcat.StaticHtml())
    return path


def render_overview(station, context) -> tuple[np.ndarray, np.ndarray]:
    """RGB images, each array shape (h, w, 3): the overview camera and the head camera."""
    overview = station.diagram.GetOutputPort("overview_image").Eval(context)
    head = station.diagram.GetOutputPort("color_image").Eval(context)
    return np.array(overview.data)[:, :, :3].copy(), np.array(head.data)[:, :, :3].copy()


def write_png(images: list, titles: list, path: str | Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(1, len(images), figsize=(6 * len(images), 4.5))
    for ax, image, title in zip(np.atleast_1d(axes), images, titles):
        ax.imshow(image)
        ax.set_title(title)
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
