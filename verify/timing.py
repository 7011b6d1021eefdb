"""Timing with Toppra: joint waypoints to a joint trajectory within the UR10's limits.

:func:`timed` times a subtask's sub-paths a, b, c (each a cubic spline through its joint
waypoints, parameterised by Drake's Toppra rest to rest; when Toppra fails, by
:func:`_fallback_timing`), with the dwells at the grasp and the release, between the
joint moves from and back to where the arm stands (timed in closed form), and slows the
whole down uniformly where the spline through them passes the limits.
:func:`joint_samples` samples a trajectory as verification does.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydrake.multibody.optimization import CalcGridPointsOptions, Toppra
from pydrake.trajectories import PathParameterizedTrajectory, PiecewisePolynomial, Trajectory

__all__ = ["SEAM_MARGIN", "NEAR_TWIN_RAD", "TOPPRA_GRID_ERRORS", "Timing", "timed", "joint_samples"]

# How a subtask's motion was timed: by Toppra (its joint moves and still moments in closed
# form), or, where Toppra failed on a segment, by the fallback there.
Timing = Literal["toppra", "fallback"]
# How one segment was timed.
SegmentTiming = Literal["toppra", "still", "trapezoid", "fallback"]

_LONGEST_SEGMENT_S = 120.0  # s: a Toppra timing longer than this is taken as failed
SEAM_MARGIN = 0.9  # of the UR10's joint limits: the most a whole subtask's motion may use
NEAR_TWIN_RAD = 1e-3  # rad: joint waypoints closer than this are one knot of the timing spline
TOPPRA_GRID_ERRORS = (1e-3, 1e-4)  # Toppra's grids tried in turn: Drake's default, then a denser one


def timed(qs: np.ndarray, steps: np.ndarray, *, ee_on: int, ee_off: int, kinematics, parameters,
          q_rest: np.ndarray) -> tuple[PiecewisePolynomial, list[float], Timing, tuple[tuple[float, float], ...]]:
    """(trajectory, (grasp time, release time), "toppra" or "fallback", joint moves):
    sub-paths a, b, c timed rest to rest, with ``dwell`` seconds still at the grasp and
    the release; a joint move from ``q_rest`` to the first waypoint before them and one
    from the last back to it after, each rest to rest (their time windows, s, are the
    joint moves; a move of no length is a still moment of 1 ms)."""
    # The UR10's limits, as its model states them (drake:acceleration in the URDF).
    v_limit, a_limit = kinematics.plant.GetVelocityUpperLimits(), kinematics.plant.GetAccelerationUpperLimits()
    velocity, acceleration = v_limit * parameters.velocity_scale, a_limit * parameters.acceleration_scale
    i_on, i_off = int(np.searchsorted(steps, ee_on)), int(np.searchsorted(steps, ee_off))
    segments = [(np.array([q_rest, qs[0]]), False), (qs[0: i_on + 1], False), (qs[i_on: i_off + 1], True),
                (qs[i_off:], False), (np.array([qs[-1], q_rest]), False)]
    dwell_after = {1, 2}  # a dwell after sub-paths a and b
    pieces: list = []  # of Trajectory, sampled below (pydrake's stub: vector_values takes no array)
    timings: list[SegmentTiming] = []
    for k, (q, carrying) in enumerate(segments):
        if k in (0, len(segments) - 1):  # the joint moves
            trajectory, timing = _straight_move(q[0], q[1], velocity, acceleration)
        else:
            trajectory, timing = _time_segment(q, kinematics, velocity, acceleration,
                                               parameters.carry_acceleration if carrying else None)
        pieces.append(trajectory)
        timings.append(timing)
    # One trajectory: move in, a, dwell, b, dwell, c, move out, as dense samples
    # through a shape-preserving cubic.
    time_pieces: list[np.ndarray] = []  # each shape (n_k,)
    value_pieces: list[np.ndarray] = []  # each shape (n_k, 6)
    offset, marks = 0.0, []
    for k, piece in enumerate(pieces):
        local = np.linspace(0.0, piece.end_time(), max(2, int(piece.end_time() / 0.01) + 1))
        time_pieces.append(offset + local)
        value_pieces.append(piece.vector_values(local).T)
        offset += piece.end_time()
        if k in dwell_after:
            marks.append(offset + parameters.dwell / 2)
            time_pieces.append(np.array([offset + parameters.dwell]))
            value_pieces.append(value_pieces[-1][-1:])
            offset += parameters.dwell
    times, values = np.concatenate(time_pieces), np.vstack(value_pieces)
    keep = np.r_[True, np.diff(times) > 1e-6]
    times, values = times[keep], values[keep]
    trajectory = PiecewisePolynomial.CubicShapePreserving(times, values.T, zero_end_point_derivatives=True)
    # The spline through the pieces' samples can overshoot where a piece starts from
    # rest (past the UR10's joint acceleration limit just after a release, though the
    # pieces themselves keep within 0.75 x of it): then the whole is slowed, uniformly,
    # to keep within SEAM_MARGIN of the UR10's limits.
    # Sampled anew once stretched, a sharp bend can read higher than before (from just
    # under the limit to just over it): checked again until it holds.
    stretch = 1.0
    for _ in range(4):
        factor = _stretch_factor(trajectory, v_limit, a_limit, slack=SEAM_MARGIN)
        if factor <= 1.0:
            break
        stretch *= factor
        times, offset, marks = factor * times, factor * offset, [factor * m for m in marks]
        trajectory = PiecewisePolynomial.CubicShapePreserving(times, values.T, zero_end_point_derivatives=True)
    timing = "toppra" if all(t in ("toppra", "still", "trapezoid") for t in timings) else "fallback"
    moves = ((0.0, stretch * pieces[0].end_time()), (offset - stretch * pieces[-1].end_time(), offset))
    return trajectory, marks, timing, moves


def _time_segment(q: np.ndarray, kinematics, v_max: np.ndarray, a_max: np.ndarray,
                  tcp_acceleration: float | None = None) -> tuple[Trajectory, SegmentTiming]:
    """A rest-to-rest timed spline through joint waypoints (n, 6): (trajectory, timing);
    with ``tcp_acceleration`` (m/s^2), the TCP's translational acceleration bounded too."""
    q = _without_near_twins(q)
    distance = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(q, axis=0), axis=1))]
    if distance[-1] < 1e-9:
        return _still(q[0])
    s = distance / distance[-1]
    s = s + 1e-9 * np.arange(len(s))  # strictly increasing knots
    path = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(s, q.T, np.zeros(6), np.zeros(6))  # type: ignore[call-overload]  # pydrake's stub lacks the (vector, matrix) overload
    # Toppra on its default grid can find a speed of zero inside the path where the
    # spline bends hard between grid points; a grid of about three times the points
    # then times it, a motion several times faster than the fallback's.
    for max_err in TOPPRA_GRID_ERRORS:
        s_of_t = _toppra(path, kinematics, v_max=v_max, a_max=a_max, tcp_acceleration=tcp_acceleration, max_err=max_err)
        if s_of_t is not None:
            return _within_limits(PathParameterizedTrajectory(path, s_of_t), s_of_t, path, v_max=v_max,
                                  a_max=a_max), "toppra"
    return _fallback_timing(q, v_max, a_max), "fallback"


def _still(q: np.ndarray) -> tuple[Trajectory, SegmentTiming]:
    """A segment that does not move: the arm held at ``q`` (6,) for a millisecond.
    Returns (trajectory, "still")."""
    return PiecewisePolynomial.ZeroOrderHold([0.0, 1e-3], np.c_[q, q]), "still"


def _straight_move(q0: np.ndarray, q1: np.ndarray, v_max: np.ndarray,
                   a_max: np.ndarray) -> tuple[Trajectory, SegmentTiming]:
    """The time-optimal rest-to-rest motion along the straight joint-space line from
    ``q0`` to ``q1`` (6,) within the joint limits: the trapezoidal (or triangular) speed
    profile, exactly what Toppra finds on that path, in closed form (without Toppra's
    solve over its grid points). Returns (trajectory, "trapezoid")."""
    delta = np.asarray(q1, dtype=float) - np.asarray(q0, dtype=float)
    moving = np.abs(delta) > 0
    if not moving.any():
        return _still(q0)
    speed = float(np.min(v_max[moving] / np.abs(delta[moving])))  # of the line's parameter u in [0, 1]
    acceleration = float(np.min(a_max[moving] / np.abs(delta[moving])))
    t_ramp = speed / acceleration
    if speed * t_ramp >= 1.0:  # triangular: the top speed is never reached
        t_ramp = math.sqrt(1.0 / acceleration)
        speed, t_cruise = acceleration * t_ramp, 0.0
    else:
        t_cruise = (1.0 - speed * t_ramp) / speed
    breaks = [0.0, t_ramp, t_ramp + t_cruise, 2 * t_ramp + t_cruise]
    u = [0.0, 0.5 * speed * t_ramp, 1.0 - 0.5 * speed * t_ramp, 1.0]
    du = [0.0, speed, speed, 0.0]
    keep = np.r_[True, np.diff(breaks) > 1e-12]  # no cruise: the two middle breaks are one
    breaks, u, du = np.array(breaks)[keep], np.array(u)[keep], np.array(du)[keep]
    # Each piece is a quadratic in t, which a cubic Hermite through its ends reproduces.
    return PiecewisePolynomial.CubicHermite(breaks, np.outer(delta, u) + q0[:, None], np.outer(delta, du)), "trapezoid"


def _toppra(path, kinematics, *, v_max: np.ndarray, a_max: np.ndarray, tcp_acceleration: float | None,
            max_err: float):
    """Toppra's time scaling s(t) of the joint ``path`` within the limits, on a grid of
    ``max_err`` (CalcGridPointsOptions), or None where it fails."""
    options = CalcGridPointsOptions()
    options.max_err = max_err
    try:
        toppra = Toppra(path, kinematics.plant, Toppra.CalcGridPoints(path, options))
        toppra.AddJointVelocityLimit(-v_max, v_max)  # type: ignore[arg-type]  # pydrake's stub: ndarray[float64[m, 1]] fits no array
        toppra.AddJointAccelerationLimit(-a_max, a_max)  # type: ignore[arg-type]  # pydrake's stub: ndarray[float64[m, 1]] fits no array
        if tcp_acceleration is not None:
            limit = np.r_[np.full(3, 1e3), np.full(3, tcp_acceleration)]  # [angular, translational]
            toppra.AddFrameAccelerationLimit(kinematics.tcp, -limit, limit)
        s_of_t = toppra.SolvePathParameterization()
    except RuntimeError:
        return None
    if s_of_t is None or not 0.0 < s_of_t.end_time() < _LONGEST_SEGMENT_S:
        return None  # failed, or a degenerate solution (a speed of zero inside the path)
    return s_of_t


def _without_near_twins(q: np.ndarray, within: float = NEAR_TWIN_RAD) -> np.ndarray:
    """The joint waypoints (n, 6) without those ``within`` rad (joint-space norm) of the
    one kept before them; the last waypoint is kept, in place of its near twin before it.

    Where the arm stands almost still on the path (the demos paused before the grasp:
    0.05 mm of TCP travel over 27 path steps), two waypoints lie 1e-4 rad apart. The C2
    spline through them must turn within that hair of an interval, and swings the curve
    off the path over the waypoints before it (by as much as a centimetre in the 3 cm
    descent to a part)."""
    keep = [0]
    for k in range(1, len(q)):
        if np.linalg.norm(q[k] - q[keep[-1]]) >= within:
            keep.append(k)
        elif k == len(q) - 1 and keep[-1] != 0:
            keep[-1] = k
    if keep[-1] != len(q) - 1:
        keep.append(len(q) - 1)
    return q[keep]


def _fallback_timing(q: np.ndarray, v_max: np.ndarray, a_max: np.ndarray, slack: float = 1.5):
    """When Toppra fails: a shape-preserving cubic through the joint waypoints (n, 6), each
    segment given the time a rest-to-rest cubic needs within the limits (peak speed
    1.5 dq / T, peak acceleration 6 dq / T^2), the whole stretched until it keeps
    ``slack`` x the limits. (Not a minimum-jerk timing of the path spline: between
    waypoints a hair apart the spline's derivatives explode, and with them the time
    such a timing takes to find, up to hours.)"""
    keep = np.r_[True, np.linalg.norm(np.diff(q, axis=0), axis=1) > 1e-9]
    q = q[keep]
    if len(q) < 2:
        return PiecewisePolynomial.ZeroOrderHold([0.0, 1e-3], np.c_[q[0], q[0]])
    step = np.abs(np.diff(q, axis=0))
    durations = np.maximum(0.02, np.maximum(np.max(1.5 * step / v_max, axis=1), np.sqrt(np.max(6 * step / a_max, axis=1))))
    times = np.r_[0.0, np.cumsum(durations)]
    for _ in range(5):
        trajectory = PiecewisePolynomial.CubicShapePreserving(times, q.T, zero_end_point_derivatives=True)
        k = _stretch_factor(trajectory, v_max, a_max, slack)
        if k <= 1.0 + 1e-6:
            break
        times = times * k
    return trajectory


def joint_samples(trajectory, dt: float = 0.005) -> tuple:
    """(times (n,), q, v, a (n, 6) each): ``trajectory`` sampled every ``dt`` from 0 to its
    end, velocity and acceleration by central differences; ``a`` lacks the two samples at
    either end, where the differences are one-sided (shape (n - 4, 6))."""
    times = np.arange(0.0, trajectory.end_time() + dt / 2, dt)
    q = trajectory.vector_values(times).T
    v = np.gradient(q, dt, axis=0)
    return times, q, v, np.gradient(v, dt, axis=0)[2:-2]


def _stretch_factor(trajectory, v_max: np.ndarray, a_max: np.ndarray, slack: float, dt: float = 0.005) -> float:
    """The time stretch ``k`` >= 1 (velocity / k, acceleration / k^2) that brings
    ``trajectory``, sampled every ``dt``, within ``slack`` x the limits."""
    _, _, v, a = joint_samples(trajectory, dt)
    return max(1.0, float(np.max(np.abs(v) / v_max)) / slack, float(np.sqrt(np.max(np.abs(a) / a_max) / slack)))


def _within_limits(trajectory, s_of_t, path, *, v_max: np.ndarray, a_max: np.ndarray, slack: float = 1.5,
                   dt: float = 0.005):
    """``trajectory`` slowed down uniformly where it overshoots ``slack`` x the limits.

    Toppra keeps the limits at its grid points; between them the spline's curvature can
    raise the joint acceleration above them (to more than twice them at a sharp bend).
    Verification checks every 5 ms, so the same check here decides a time stretch ``k``
    (velocity / k, acceleration / k^2) instead of a refusal.
    """
    if trajectory.end_time() < 3.5 * dt:  # fewer than five samples: no central differences
        return trajectory
    k = _stretch_factor(trajectory, v_max, a_max, slack, dt)
    if k <= 1.0:
        return trajectory
    knots = np.linspace(s_of_t.start_time(), s_of_t.end_time(), max(20, int(s_of_t.end_time() / 0.02)))
    values = np.array([s_of_t.value(t).ravel() for t in knots]).T
    rates = np.array([s_of_t.EvalDerivative(t, 1).ravel() for t in knots]).T / k
    stretched = PiecewisePolynomial.CubicHermite(k * knots, values, rates)
    return PathParameterizedTrajectory(path, stretched)
