"""The way back after a protective stop: the verified motion an arm was making when it
stopped, retraced, so that the arm comes back to rest without a move nobody checked.

Where the arm stopped along its subtask decides the way (:func:`way_back`):

- before the grasp (nothing held): back along the approach to rest;
- holding the part: back along the carry to the grasp, where the cup lets go of the part
  (it is back where it was taken), then back along the approach to rest;
- after the release (the part is placed): on along the planned retreat to rest.

Each stretch passes through the very joint configurations verification checked, in the
other direction or from where the arm stopped; only its timing is new. A stretch that
begins where the arm stopped starts from rest and is eased in and out (a smoothstep in
the trajectory's own time, slowed until the UR10's velocity and acceleration limits hold
within :data:`verify.timing.SEAM_MARGIN`); one that runs between two still moments is the
planned motion reversed, within the same limits as planned.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from pydrake.trajectories import PiecewisePolynomial, Trajectory

from verify.timing import SEAM_MARGIN
from verify.trajectory import ArmTrajectory

__all__ = ["WayBack", "WayBackKind", "way_back"]

# How the arm comes back: the part it holds put back where it was taken, back from the
# approach with nothing held, or on along the retreat after the part was placed.
WayBackKind = Literal["put back", "back from the approach", "retreat"]

_SAMPLE_S = 0.01  # s between the way back's samples (as the executor's plans are sampled)
_DWELL_S = 0.5  # s still at the grasp: the cup lets go halfway through


@dataclass(frozen=True)
class WayBack:
    """An arm's way back to rest from where it stopped.

    Attributes
    ----------
    kind : WayBackKind
    trajectory : PiecewisePolynomial
        q(t), 6 rows, from 0 (where the arm stopped) to ``end_time`` (at rest).
    release_time : float or None
        s from the start: when the cup lets go of the part it holds (None: it holds none).
    retraced_s : tuple of (float, float)
        The stretch of the subtask's own trajectory the way back passes through (s, in the
        subtask's time, from where it stopped to where it ends).
    """

    kind: WayBackKind
    trajectory: PiecewisePolynomial
    release_time: float | None
    retraced_s: tuple[float, float]

    @property
    def end_time(self) -> float:
        return float(self.trajectory.end_time())

    def starting_at(self, start: float) -> PiecewisePolynomial:
        """The trajectory in another clock: from ``start`` (s) rather than 0."""
        times = np.asarray(self.trajectory.get_segment_times(), float)
        return PiecewisePolynomial.FirstOrderHold(times + start, self.trajectory.vector_values(list(times)))


def way_back(planned: ArmTrajectory, stopped_at: float, *, v_limit: NDArray[np.float64],
             a_limit: NDArray[np.float64]) -> WayBack:
    """The way back to rest of an arm that stopped ``stopped_at`` s into its subtask's
    ``planned`` trajectory (the module's three cases). ``v_limit``, ``a_limit``, shape
    (6,): the arm's joint velocity and acceleration limits (rad/s, rad/s^2)."""
    q = planned.trajectory
    end = planned.end_time
    t = float(np.clip(stopped_at, 0.0, end))
    if t >= planned.release_time:
        eased = _eased(q, t, end, v_limit=v_limit, a_limit=a_limit)
        return WayBack("retreat", _sampled([eased]), None, (t, end))
    if t <= planned.grasp_time:
        eased = _eased(q, t, 0.0, v_limit=v_limit, a_limit=a_limit)
        return WayBack("back from the approach", _sampled([eased]), None, (t, 0.0))
    to_grasp = _eased(q, t, planned.grasp_time, v_limit=v_limit, a_limit=a_limit)
    at_grasp = q.value(planned.grasp_time).ravel()
    still = _Piece(lambda _: at_grasp, _DWELL_S)
    g = planned.grasp_time
    approach = _Piece(lambda s: q.value(g - s).ravel(), g)  # between two still moments: the plan reversed
    return WayBack("put back", _sampled([to_grasp, still, approach]), to_grasp.duration + _DWELL_S / 2, (t, 0.0))


@dataclass(frozen=True)
class _Piece:
    """q(s), shape (6,), for s in [0, duration]."""

    at: object  # Callable[[float], ndarray]
    duration: float


def _eased(q: Trajectory, t_from: float, t_to: float, *, v_limit: NDArray[np.float64],
           a_limit: NDArray[np.float64]) -> _Piece:
    """``q`` from its time ``t_from`` to ``t_to`` (either way), starting and ending at
    rest: q(t_from + (t_to - t_from) x smoothstep(s / T)), with T the shortest (from twice
    the stretch's own duration, at most three quarters of its planned speed) for which the
    limits hold within SEAM_MARGIN."""
    span = t_to - t_from
    if abs(span) < 1e-9:
        at = q.value(t_from).ravel()
        return _Piece(lambda _: at, 0.0)
    duration = 2.0 * abs(span)
    for _ in range(20):
        piece = _Piece(_smoothstep_along(q, t_from, span, duration), duration)
        factor = _over_limits(piece, v_limit=v_limit, a_limit=a_limit)
        if factor <= 1.0:
            return piece
        duration *= max(1.05, factor)
    return piece


def _smoothstep_along(q: Trajectory, t_from: float, span: float, duration: float):
    def at(s: float) -> np.ndarray:
        u = min(max(s / duration, 0.0), 1.0)
        return q.value(t_from + span * u * u * (3.0 - 2.0 * u)).ravel()
    return at


def _over_limits(piece: _Piece, *, v_limit: NDArray[np.float64], a_limit: NDArray[np.float64]) -> float:
    """How much longer ``piece`` must take to keep within SEAM_MARGIN of the limits
    (1 or less: it does), from finite differences of its samples."""
    times = np.linspace(0.0, piece.duration, max(3, int(piece.duration / 0.002) + 1))
    values = np.array([piece.at(s) for s in times])  # type: ignore[operator]
    h = times[1] - times[0]
    velocity = np.abs(np.diff(values, axis=0)) / h
    acceleration = np.abs(np.diff(values, 2, axis=0)) / h**2
    by_velocity = float((velocity / (SEAM_MARGIN * v_limit)).max())
    by_acceleration = float(np.sqrt((acceleration / (SEAM_MARGIN * a_limit)).max()))
    return max(by_velocity, by_acceleration)


def _sampled(pieces: list[_Piece]) -> PiecewisePolynomial:
    """The pieces one after another, sampled every ``_SAMPLE_S`` as a first-order hold."""
    times: list[float] = []
    values: list[np.ndarray] = []
    offset = 0.0
    for piece in pieces:
        if piece.duration <= 0.0:
            continue
        local = np.linspace(0.0, piece.duration, max(2, int(np.ceil(piece.duration / _SAMPLE_S)) + 1))
        for s in local:
            if times and offset + s <= times[-1] + 1e-9:
                continue
            times.append(offset + float(s))
            values.append(piece.at(float(s)))  # type: ignore[operator]
        offset += piece.duration
    if len(times) < 2:  # stopped where its way back ends: it stays
        still = pieces[0].at(0.0)  # type: ignore[operator]
        times, values = [0.0, 1e-3], [still, still]
    return PiecewisePolynomial.FirstOrderHold(np.array(times), np.array(values).T)
