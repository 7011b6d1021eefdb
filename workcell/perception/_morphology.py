"""Binary morphology of the few shapes perception uses, as shifted logical operations.

Each gives exactly what ``scipy.ndimage`` gives for the same structure and border
(tests/test_perception.py compares them), without its per-call set-up and its general
structuring-element loop, which on a whole depth image cost several times more.
"""

from __future__ import annotations

import numpy as np

__all__ = ["dilate_square3", "open_square2", "dilate_cross", "erode_cross"]


def dilate_square3(mask: np.ndarray) -> np.ndarray:
    """Dilation of ``mask`` (h, w), bool, by a 3 x 3 square, nothing beyond the border
    (``ndimage.maximum_filter(mask, size=3, mode="constant", cval=False)``)."""
    rows = mask.copy()
    rows[1:] |= mask[:-1]
    rows[:-1] |= mask[1:]
    out = rows.copy()
    out[:, 1:] |= rows[:, :-1]
    out[:, :-1] |= rows[:, 1:]
    return out


def open_square2(mask: np.ndarray) -> np.ndarray:
    """Opening of ``mask`` (h, w), bool, by a 2 x 2 square: the pixels of some 2 x 2
    square of ``mask`` (``ndimage.binary_opening(mask, structure=np.ones((2, 2)))``)."""
    squares = mask[:-1, :-1] & mask[1:, :-1] & mask[:-1, 1:] & mask[1:, 1:]  # by top-left pixel
    out = np.zeros_like(mask)
    out[:-1, :-1] |= squares
    out[1:, :-1] |= squares
    out[:-1, 1:] |= squares
    out[1:, 1:] |= squares
    return out


def dilate_cross(mask: np.ndarray, iterations: int) -> np.ndarray:
    """Dilation of ``mask`` (h, w), bool, by a 3 x 3 cross ``iterations`` times: the
    pixels within that many steps (city-block) of one of ``mask``
    (``ndimage.binary_dilation(mask, iterations=iterations)``)."""
    out = mask.copy()
    for _ in range(iterations):
        step = out.copy()
        step[1:] |= out[:-1]
        step[:-1] |= out[1:]
        step[:, 1:] |= out[:, :-1]
        step[:, :-1] |= out[:, 1:]
        out = step
    return out


def erode_cross(mask: np.ndarray, iterations: int) -> np.ndarray:
    """Erosion of ``mask`` (h, w), bool, by a 3 x 3 cross ``iterations`` times, nothing
    beyond the border (``ndimage.binary_erosion(mask, iterations=iterations)``)."""
    return ~dilate_cross(~np.pad(mask, 1), iterations)[1:-1, 1:-1] if iterations else mask.copy()
