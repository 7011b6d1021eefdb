"""What stands on the table, split into objects, and each object's top face.

Reliable pixels higher above the table than ``min_height`` (and lower than
``max_height``) are objects; connected components (scipy) split them into objects. A
component's top face is its highest height level with real support. Objects that touch
in the image (one in front of another) share a component: the highest is measured
first, and what it does not explain is peeled off (:func:`peel`) and measured again.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from workcell.perception._morphology import open_square2

__all__ = ["Component", "label_objects_above", "component_window", "top_face_height", "top_face",
           "side_faces", "peel"]


@dataclass(frozen=True)
class Component:
    """One connected component of what stands on the table, in a window of the image.

    Attributes
    ----------
    label : int
        Its label in the image's labels.
    window : tuple of slice
        (rows, cols) of the window: the component's bounding box grown by a margin.
    mask : array, shape (h, w), bool
        The component's pixels in the window.
    touches_border : bool
        Whether the window reaches the image's border (the object may be partly out of view).
    """

    label: int
    window: tuple[slice, slice]
    mask: NDArray[np.bool_]
    touches_border: bool

    @property
    def offset(self) -> tuple[int, int]:
        """(row, col) in the image of the window's top-left pixel."""
        return self.window[0].start, self.window[1].start


def label_objects_above(height: NDArray[np.float64], unreliable: NDArray[np.bool_], min_height: float,
                        max_height: float) -> tuple[NDArray[np.int32], int]:
    """Connected components of the reliable pixels standing above the table.

    Parameters
    ----------
    height : array, shape (h, w)
        Every pixel's height above the table plane (m).
    unreliable : array, shape (h, w), bool

    Returns
    -------
    labels : array, shape (h, w), int
        0 off the objects, 1..n on them.
    n : int
    """
    above = ~unreliable & (height > min_height) & (height < max_height)
    above = open_square2(above)
    return ndimage.label(above, structure=np.ones((3, 3)))


def component_window(labels: NDArray[np.int32], label: int, bounds: tuple[slice, slice], margin: int = 6) -> Component:
    """The :class:`Component` of ``label`` in ``labels`` (h, w), whose bounding box is
    ``bounds`` (row slice, column slice), in a window grown by ``margin`` pixels."""
    h_img, w_img = labels.shape
    r0, r1 = max(bounds[0].start - margin, 0), min(bounds[0].stop + margin, h_img)
    c0, c1 = max(bounds[1].start - margin, 0), min(bounds[1].stop + margin, w_img)
    window = (slice(r0, r1), slice(c0, c1))
    touches_border = r0 == 0 or c0 == 0 or r1 == h_img or c1 == w_img
    return Component(label, window, labels[window] == label, touches_border)


def top_face_height(heights: NDArray[np.float64], depths: NDArray[np.float64], min_height: float,
                    noise_at_1m: float) -> tuple[float, float] | None:
    """Height (m) of a component's top face above the table, and the band (m) about it
    that the depth noise spreads the face over; None when no height level holds enough
    pixels to be a face (a sliver spread over many heights: the edge of something the
    robot mask missed by a few pixels, say).

    Parameters
    ----------
    heights, depths : array, shape (n,)
        Height above the table and camera depth (m) of the component's pixels.
    noise_at_1m : float
        Depth noise, sigma = noise_at_1m * z**2.
    """
    # The top face: the highest height level with real support.
    bins = np.arange(min_height, heights.max() + 0.003, 0.003)
    counts, edges = np.histogram(heights, bins=bins)
    strong = np.flatnonzero(counts >= max(8, 0.08 * counts.max()))
    if strong.size == 0:
        return None
    top_level = edges[strong[-1]] + 0.0015
    sigma = noise_at_1m * np.median(depths) ** 2
    band = max(0.004, 3 * sigma)
    near_top = np.abs(heights - top_level) < band + 0.003
    return float(np.median(heights[near_top])), band


def top_face(component: NDArray[np.bool_], height: NDArray[np.float64], unreliable: NDArray[np.bool_],
             top_height: float, band: float) -> NDArray[np.bool_]:
    """The top-face pixels of a component, all arrays shape (h, w) of its window: reliable,
    within ``band`` of ``top_height`` (see :func:`top_face_height`), not a side face's top."""
    # A side face's top rows lie within noise of the top: a 3 x 3 median of the
    # height (a third of the noise) tells them apart from the top face itself.
    candidates = component & (np.abs(height - top_height) < band) & ~unreliable
    rows, cols = np.nonzero(candidates)
    smooth = _nan_median3_at(np.where(component & ~unreliable, height, np.nan), rows, cols)
    top = np.zeros_like(candidates)
    top[rows, cols] = smooth > top_height - max(0.0015, band / 3)
    return open_square2(top)


def side_faces(component: NDArray[np.bool_], top: NDArray[np.bool_], unreliable: NDArray[np.bool_],
               height: NDArray[np.float64], top_height: float) -> NDArray[np.bool_]:
    """The reliable pixels of a component, all arrays shape (h, w) of its window, that lie
    on its side faces: between 20% and 85% of its height, off the top face."""
    return component & ~top & ~unreliable & (height > 0.2 * top_height) & (height < 0.85 * top_height)


def peel(labels: NDArray[np.int32], component: Component, explained: NDArray[np.bool_], min_pixels: int,
         next_label: int) -> list[tuple[int, tuple[slice, slice]]]:
    """Take what a measured object explains out of its component, and label what is left.

    ``explained``, shape (h, w) of the component's window: the pixels of the component
    that the object explains. Where at least ``2 min_pixels`` are not explained, they are
    taken out of ``labels`` (in place) and each remaining piece of ``min_pixels`` or more
    gets a new label, from ``next_label`` on. Returns (label, bounds in the image) of each
    new piece, in order.
    """
    rest = component.mask & ~explained
    if np.count_nonzero(rest) < 2 * min_pixels:
        return []
    r0, c0 = component.offset
    win = component.window
    parts, _ = ndimage.label(rest, structure=np.ones((3, 3)))
    labels[win][explained] = 0
    pieces = []
    for j, sub in enumerate(ndimage.find_objects(parts), start=1):
        if np.count_nonzero(parts[sub] == j) < min_pixels:
            continue
        labels[win][parts == j] = next_label
        pieces.append((next_label, (slice(sub[0].start + r0, sub[0].stop + r0),
                                    slice(sub[1].start + c0, sub[1].stop + c0))))
        next_label += 1
    return pieces


def _nan_median3_at(values: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """3 x 3 median of the reliable neighbours (NaN: not reliable) in ``values`` (h, w)
    of the pixels (``rows``, ``cols``), each (n,), shape (n,): only those are asked
    about (NaN where none is reliable)."""
    padded = np.pad(values, 1, constant_values=np.nan)
    stack = np.sort(np.stack([padded[rows + i, cols + j] for i in range(3) for j in range(3)]), axis=0)
    n = np.count_nonzero(~np.isnan(stack), axis=0)  # NaNs sort last
    low = np.take_along_axis(stack, np.maximum(n - 1, 0)[None] // 2, axis=0)[0]
    high = np.take_along_axis(stack, (n // 2)[None], axis=0)[0]
    return np.where(n > 0, 0.5 * (low + high), np.nan)
