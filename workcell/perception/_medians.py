"""Medians by group, and the spread about them, without numpy's per-call overhead."""

from __future__ import annotations

import numpy as np

__all__ = ["group_medians", "median", "spread_about_medians"]


def group_medians(values: np.ndarray, groups: np.ndarray, n_groups: int) -> tuple:
    """The median of ``values`` (n,) in each group, shape (n_groups,) (NaN for an empty
    one); the values sorted by group then value, and their groups, shapes (n,); and
    each group's count, shape (n_groups,).

    ``groups`` (n,): each value's group, 0..n_groups - 1. One sort for all the groups
    (as np.median per group gives them: the mean of the two middle values when even).
    """
    order = np.lexsort((values, groups))
    ordered = values[order]
    counts = np.bincount(groups, minlength=n_groups)
    # Where each group's middle values lie, in Python's ints: a few groups, many calls.
    low, high, seen, start = [], [], [], 0
    for group, count in enumerate(counts.tolist()):
        if count:
            low.append(start + (count - 1) // 2)
            high.append(start + count // 2)
            seen.append(group)
        start += count
    medians = np.full(n_groups, np.nan)
    medians[seen] = 0.5 * (ordered[low] + ordered[high])
    return medians, ordered, groups[order], counts


def median(values: np.ndarray) -> float:
    """``np.median(values)`` of ``values`` (n,), n > 0 (the mean of the two middle
    values when n is even), by one partition without its generality's overhead."""
    middle = len(values) // 2
    if len(values) % 2:
        return float(np.partition(values, middle)[middle])
    low, high = np.partition(values, (middle - 1, middle))[middle - 1:middle + 1]
    return float((low + high) / 2)


def spread_about_medians(values: np.ndarray, groups: np.ndarray, n_groups: int) -> float:
    """Sum of squared deviations of ``values`` (n,) from their group's median, over the
    groups of two values or more (``groups`` (n,): 0..n_groups - 1)."""
    medians, ordered, ordered_groups, counts = group_medians(values, groups, n_groups)
    if counts.min() > 1:
        deviation = ordered - medians[ordered_groups]
    else:
        counted = counts[ordered_groups] > 1
        deviation = ordered[counted] - medians[ordered_groups[counted]]
    return float(np.add.reduce(deviation * deviation))
