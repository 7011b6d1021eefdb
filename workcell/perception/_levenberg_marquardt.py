"""The solver the image fits share: Levenberg-Marquardt on an object's pose.

A pose is (x, y, yaw, length, width) of a box standing on the table, or (x, y, yaw) of a
part of known outline; a fit moves some of them (``free``, indices into the pose). Its
Jacobians are forward differences: the fit renders the pose and, in the same batch, the
pose with each free value moved by its step (:func:`probes`).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack

__all__ = ["FINITE_DIFFERENCE_STEPS", "probes", "levenberg_marquardt", "levenberg_marquardt_iterates",
           "cauchy_cost", "solve_small"]

FINITE_DIFFERENCE_STEPS = np.array([2e-4, 2e-4, 2e-3, 2e-4, 2e-4])  # of (x, y, yaw, l, w)
_ROBUST_SCALE = 3.0  # Cauchy scale of the residuals, in sigmas


def probes(free, n: int = 5) -> np.ndarray:
    """Pose offsets, shape (1 + len(free), n): none, then each free one's step (a pose of
    an outline of known shape is the first three, (x, y, yaw))."""
    probe = np.zeros((len(free) + 1, n))
    probe[np.arange(1, len(free) + 1), free] = FINITE_DIFFERENCE_STEPS[free]
    return probe


def solve_small(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x with ``A`` x = ``b``, ``A`` (n, n), ``b`` (n,) or (n, k), as ``numpy.linalg.solve``
    gives it (LAPACK's gesv, the same arithmetic) without its wrapping, which takes five
    times the solve's own time for the few unknowns of a pose or a box's face colours.

    Raises
    ------
    numpy.linalg.LinAlgError
        Where ``A`` is singular.
    """
    _, _, x, info = lapack.dgesv(A, b)
    if info != 0:
        raise np.linalg.LinAlgError("Singular matrix" if info > 0 else f"dgesv: argument {-info} is illegal")
    return x


def cauchy_cost(residuals: np.ndarray) -> float:
    """The robust cost that :func:`levenberg_marquardt` minimises, of residuals (n,)."""
    return _cost_of_squares(_scaled_squares(residuals))


def _scaled_squares(residuals: np.ndarray) -> np.ndarray:
    """(residuals / the Cauchy scale) squared, shape (n,): the cost's and the weights' term."""
    return (residuals / _ROBUST_SCALE) ** 2


def _cost_of_squares(squares: np.ndarray) -> float:
    """The Cauchy cost of residuals whose :func:`_scaled_squares` are ``squares`` (n,)."""
    return float(np.sum(np.log1p(squares)))


def levenberg_marquardt(evaluate, pose, *, free, steps, iterations, residuals=None):
    """Minimise the Cauchy cost of ``evaluate(pose)`` -> (residuals (n,), the Jacobian's
    transpose (len(free), n): row k the residuals' change per unit of ``pose[free[k]]``)
    over ``pose[free]``; stops when a step is below a fifth of ``steps`` (the
    finite-difference steps) or the damping runs away. The transpose is what forward
    differences give, one rendered pose a row, without a copy.

    ``residuals(pose)``, the residuals alone, cheaper: what a step that will be the last
    if it is taken (the last iteration's, or one that small) is judged by; a step not
    taken keeps the Jacobian it started from, so its own is never needed.
    """
    for pose in levenberg_marquardt_iterates(evaluate, pose, free=free, steps=steps, iterations=iterations,
                                             residuals=residuals):
        pass
    return pose


def levenberg_marquardt_iterates(evaluate, pose, *, free, steps, iterations, residuals=None):
    """:func:`levenberg_marquardt` one iteration at a time: yields the pose (a copy)
    before the first iteration and after each, until it stops; the last is its result."""
    pose = pose.copy()
    yield pose.copy()
    r, Jt = evaluate(pose)
    squares = _scaled_squares(r)
    current = _cost_of_squares(squares)
    small_step = steps * 0.2
    damping = 1e-3
    for iteration in range(iterations):
        weighted = Jt * (1.0 / (1.0 + squares))  # the Cauchy weights
        A = weighted @ Jt.T
        g = weighted @ r
        diagonal = A.reshape(-1)[::len(A) + 1]  # a view: damped in place, A is new each iteration
        diagonal += damping * (diagonal + 1e-9)
        step = solve_small(A, -g)
        candidate = pose.copy()
        candidate[free] += step
        small = bool(np.all(np.abs(step) < small_step))
        if residuals is not None and (small or iteration == iterations - 1):
            r_new, Jt_new = residuals(candidate), None
        else:
            r_new, Jt_new = evaluate(candidate)
        squares_new = _scaled_squares(r_new)
        new = _cost_of_squares(squares_new)
        if new < current:
            pose, r, Jt, squares, current = candidate, r_new, Jt_new, squares_new, new
            damping = max(damping / 4, 1e-6)
            if small:
                yield pose.copy()
                return
        else:
            damping *= 8
            if damping > 1e4:
                yield pose.copy()
                return
        yield pose.copy()
