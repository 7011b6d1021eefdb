"""A joint-space detour between two clear configurations: bidirectional RRT-Connect over a
validity test, then shortcut smoothing (:func:`detour`).

The planner knows nothing of the cell: it is given a test of one configuration
(``free``) and checks a straight joint-space edge by testing configurations along it no
more than ``resolution`` rad apart (:func:`edge_free`), as OMPL's discrete motion
validator does (``bench/bench_wholearm.py`` races it against OMPL's RRT-Connect on the
same test).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["DetourParameters", "detour", "edge_free", "path_length"]

# free(q): whether the configuration q, shape (6,), is clear.
Free = Callable[[NDArray[np.float64]], bool]


@dataclass(frozen=True)
class DetourParameters:
    """The planner's parameters.

    resolution : rad, the most two configurations tested along an edge are apart (L2).
    step : rad, the longest edge the trees grow by (RRT-Connect's range).
    max_samples : random samples before the planner gives up.
    goal_bias : the share of samples that are the other tree's root.
    shortcut_rounds : random shortcuts tried on the path found.
    """

    resolution: float = 0.02
    step: float = 0.3
    max_samples: int = 3000
    goal_bias: float = 0.05
    shortcut_rounds: int = 100


def edge_free(q0: NDArray[np.float64], q1: NDArray[np.float64], free: Free, resolution: float) -> bool:
    """Whether every configuration on the straight joint-space line from ``q0`` to ``q1``
    (each shape (6,)) tested ``resolution`` rad apart is free (the ends included),
    tested in bisection order so that a blocked edge is found early."""
    n = max(1, int(np.ceil(np.linalg.norm(q1 - q0) / resolution)))
    order = _bisection_order(n)
    return all(free(q0 + (q1 - q0) * (k / n)) for k in order)


def _bisection_order(n: int) -> list[int]:
    """0..n, the ends first, then the midpoints of ever finer halvings."""
    seen, order, queue = {0, n}, [0, n], [(0, n)]
    while queue:
        lo, hi = queue.pop(0)
        if hi - lo < 2:
            continue
        mid = (lo + hi) // 2
        if mid not in seen:
            seen.add(mid)
            order.append(mid)
        queue += [(lo, mid), (mid, hi)]
    return order


def path_length(path: NDArray[np.float64]) -> float:
    """rad: the joint-space length (sum of the L2 steps) of ``path``, shape (n, 6)."""
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())


def detour(q_start: NDArray[np.float64], q_goal: NDArray[np.float64], *, free: Free, lower: np.ndarray,
           upper: np.ndarray, rng: np.random.Generator,
           parameters: DetourParameters | None = None) -> NDArray[np.float64] | None:
    """A collision-free joint path, shape (n, 6), from ``q_start`` to ``q_goal`` within
    the joint limits ``lower``, ``upper`` (each (6,)), or None when RRT-Connect finds none
    within ``max_samples``; shortcut-smoothed."""
    parameters = parameters or DetourParameters()
    found = _rrt_connect(np.asarray(q_start, float), np.asarray(q_goal, float), free=free, lower=lower,
                         upper=upper, rng=rng, parameters=parameters)
    if found is None:
        return None
    return _shortcut(found, free=free, rng=rng, parameters=parameters)


class _Tree:
    def __init__(self, root: NDArray[np.float64]):
        self.nodes = [root]
        self.parents = [-1]

    def nearest(self, q: NDArray[np.float64]) -> int:
        return int(np.argmin(np.linalg.norm(np.array(self.nodes) - q, axis=1)))

    def add(self, q: NDArray[np.float64], parent: int) -> int:
        self.nodes.append(q)
        self.parents.append(parent)
        return len(self.nodes) - 1

    def branch(self, index: int) -> list[NDArray[np.float64]]:
        """The nodes from the root to ``index``."""
        out = []
        while index >= 0:
            out.append(self.nodes[index])
            index = self.parents[index]
        return out[::-1]


def _extend(tree: _Tree, target: NDArray[np.float64], *, free: Free, parameters: DetourParameters) -> tuple[str, int]:
    """One step of at most ``step`` from the tree's nearest node towards ``target``:
    ("reached" | "advanced" | "trapped", the new node's index)."""
    near = tree.nearest(target)
    q_near = tree.nodes[near]
    gap = target - q_near
    distance = float(np.linalg.norm(gap))
    reached = distance <= parameters.step
    q_new = target if reached else q_near + gap * (parameters.step / distance)
    if not edge_free(q_near, q_new, free, parameters.resolution):
        return "trapped", near
    return ("reached" if reached else "advanced"), tree.add(q_new, near)


def _connect(tree: _Tree, target: NDArray[np.float64], *, free: Free, parameters: DetourParameters) -> tuple[str, int]:
    while True:
        status, index = _extend(tree, target, free=free, parameters=parameters)
        if status != "advanced":
            return status, index


def _rrt_connect(q_start, q_goal, *, free: Free, lower, upper, rng: np.random.Generator,
                 parameters: DetourParameters) -> NDArray[np.float64] | None:
    if edge_free(q_start, q_goal, free, parameters.resolution):
        return np.array([q_start, q_goal])
    a, b = _Tree(q_start), _Tree(q_goal)
    for _ in range(parameters.max_samples):
        target = b.nodes[0] if rng.random() < parameters.goal_bias else rng.uniform(lower, upper)
        status, new = _extend(a, target, free=free, parameters=parameters)
        if status != "trapped":
            reached, other = _connect(b, a.nodes[new], free=free, parameters=parameters)
            if reached == "reached":
                start_side, goal_side = (a, b) if a.nodes[0] is q_start else (b, a)
                i, j = (new, other) if start_side is a else (other, new)
                return np.array(start_side.branch(i) + goal_side.branch(j)[::-1])
        a, b = b, a
    return None


def _shortcut(path: NDArray[np.float64], *, free: Free, rng: np.random.Generator,
              parameters: DetourParameters) -> NDArray[np.float64]:
    """``path`` shortened, in passes until one shortens it by less than 1 %: its edges cut
    into pieces no longer than a third of ``step`` (so that a shortcut can leave an edge
    part way along it), random pairs of nodes joined straight where the edge between
    them is free, then, from the start, each node joined to the farthest node after it
    that it sees."""
    for _ in range(4):
        before = path_length(path)
        nodes = list(_pieces(path, parameters.step / 3))
        for _ in range(parameters.shortcut_rounds):
            if len(nodes) < 3:
                break
            i, j = sorted(rng.choice(len(nodes), size=2, replace=False))
            if j - i < 2:
                continue
            if edge_free(nodes[i], nodes[j], free, parameters.resolution):
                nodes = nodes[: i + 1] + nodes[j:]
        kept, i = [nodes[0]], 0
        while i < len(nodes) - 1:
            j = next(j for j in range(len(nodes) - 1, i, -1)
                     if j == i + 1 or edge_free(nodes[i], nodes[j], free, parameters.resolution))
            kept.append(nodes[j])
            i = j
        path = np.array(kept)
        if path_length(path) > 0.99 * before:
            break
    return path


def _pieces(path: NDArray[np.float64], longest: float) -> NDArray[np.float64]:
    """``path`` (n, 6) with nodes added along each edge so that none is longer than ``longest`` (L2)."""
    out = [path[0]]
    for a, b in zip(path[:-1], path[1:]):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / longest)))
        out += [a + (b - a) * (k / n) for k in range(1, n + 1)]
    return np.array(out)
