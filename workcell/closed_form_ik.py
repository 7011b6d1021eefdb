"""Closed-form inverse kinematics of the UR10, from Universal Robots' DH parameters.

The UR's wrist axes 4-6 do not meet in a point, but axes 2-4 are parallel, which gives
all eight solutions of a flange pose in closed form (Hawkins 2013: two of the shoulder
pan, two of wrist 2, two of the elbow). Frames are the controller's: ``base_link`` (the
DH base) to ``tool0`` (the flange), as in ``models/ur10/ur10.urdf``.

A solution is exact to rounding (1e-12 m), and costs microseconds: planning uses it to
put each waypoint on its branch (:mod:`verify.trajectory`), and Drake's IK program to
certify it.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["D", "A", "ALPHA", "flange_pose", "flange_solutions", "branch_solutions", "nearest_solution"]

# UR10 DH parameters (m, rad): d along z, a along x, alpha about x of each joint.
D = np.array([0.1273, 0.0, 0.0, 0.163941, 0.1157, 0.0922])
A = np.array([0.0, -0.612, -0.5723, 0.0, 0.0, 0.0])
ALPHA = np.array([np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0])


def _dh(theta: float, k: int) -> np.ndarray:
    """The DH transform of joint ``k`` (0-5) at angle ``theta``, shape (4, 4)."""
    c, s = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(ALPHA[k]), np.sin(ALPHA[k])
    return np.array([[c, -s * ca, s * sa, A[k] * c],
                     [s, c * ca, -c * sa, A[k] * s],
                     [0.0, sa, ca, D[k]],
                     [0.0, 0.0, 0.0, 1.0]])


def flange_pose(q) -> np.ndarray:
    """The flange (``tool0``) in ``base_link`` at joints ``q`` (6,), shape (4, 4)."""
    T = np.eye(4)
    for k in range(6):
        T = T @ _dh(float(q[k]), k)
    return T


def branch_solutions(T: np.ndarray, singular: float = 1e-9) -> np.ndarray:
    """The joint solution of the flange pose ``T`` (4, 4) in ``base_link`` on each of
    the eight branches, shape (8, 6), angles in (-pi, pi]: row 4 i + 2 j + k on the
    pan's solution i, wrist 2's j and the elbow's k; a row of NaN where that branch
    does not reach the pose. At a wrist singularity (wrist 2 at 0 or pi, ``|sin| <
    singular``) wrist 3 is not determined by the pose: such solutions are NaN too.

    In scalars (a 4 x 4 product per step costs 15 times as much): with z1 the axis of
    joints 2-4, (sin q1, -cos q1, 0), the flange lies ``d4 + d6 cos q5`` along it; the
    axis of wrist 2 is z1 x z6 / sin q5; the elbow is the planar two-link problem of the
    wrist-1 origin in frame 1."""
    (x0, y0, z0, px), (x1, y1, z1, py), (x2, y2, z2, pz) = T[:3].tolist()
    d1, d4, d5, d6, a2, a3 = D[0], D[3], D[4], D[5], A[1], A[2]
    wx, wy, wz = px - d6 * z0, py - d6 * z1, pz - d6 * z2  # the origin of frame 5, on wrist 2's axis
    r = math.hypot(wx, wy)
    solutions = np.full((8, 6), np.nan)
    if r < abs(d4):
        return solutions
    psi, phi = math.atan2(wy, wx), math.acos(d4 / r)
    for i, q1 in enumerate((psi + phi + math.pi / 2, psi - phi + math.pi / 2)):
        s1, c1 = math.sin(q1), math.cos(q1)
        cos5 = (px * s1 - py * c1 - d4) / d6
        if abs(cos5) > 1.0 + 1e-12:
            continue
        for j, q5 in enumerate((math.acos(max(-1.0, min(1.0, cos5))), -math.acos(max(-1.0, min(1.0, cos5))))):
            s5 = math.sin(q5)
            if abs(s5) < singular:
                continue
            q6 = math.atan2((-y0 * s1 + y1 * c1) / s5, (x0 * s1 - x1 * c1) / s5)
            # Wrist 2's axis z4 = z1 x z6 / sin q5, with z1 = (s1, -c1, 0).
            u0, u1, u2 = -c1 * z2 / s5, -s1 * z2 / s5, (s1 * z1 + c1 * z0) / s5
            # The origin of frame 4 in frame 1 (x1 = (c1, s1, 0), y1 = (0, 0, 1)).
            ox, oy, oz = wx - d5 * u0, wy - d5 * u1, wz - d5 * u2
            bx, by = ox * c1 + oy * s1, oz - d1
            cos3 = (bx * bx + by * by - a2 * a2 - a3 * a3) / (2 * a2 * a3)
            if abs(cos3) > 1.0 + 1e-12:
                continue
            # x4 = z1 x z4 in frame 1: its angle there is q2 + q3 + q4.
            v0, v1, v2 = -c1 * u2, -s1 * u2, s1 * u1 + c1 * u0
            q234 = math.atan2(v2, v0 * c1 + v1 * s1)
            for k, q3 in enumerate((math.acos(max(-1.0, min(1.0, cos3))), -math.acos(max(-1.0, min(1.0, cos3))))):
                q2 = math.atan2(by, bx) - math.atan2(a3 * math.sin(q3), a2 + a3 * math.cos(q3))
                solutions[4 * i + 2 * j + k] = [q1, q2, q3, q234 - q2 - q3, q5, q6]
    return np.remainder(solutions + np.pi, 2 * np.pi) - np.pi


def flange_solutions(T: np.ndarray, singular: float = 1e-9) -> np.ndarray:
    """Every joint solution of the flange pose ``T`` (4, 4) in ``base_link``, shape
    (n, 6), n <= 8, angles in (-pi, pi]; none where the pose is out of reach (the
    reachable rows of :func:`branch_solutions`)."""
    solutions = branch_solutions(T, singular)
    return solutions[~np.isnan(solutions[:, 0])]


def nearest_solution(T: np.ndarray, seed, lower, upper) -> np.ndarray | None:
    """The joint solution (6,) of the flange pose ``T`` (4, 4) nearest to ``seed`` (6,)
    (each angle shifted by whole turns towards the seed, then the largest joint change
    smallest): the seed's branch. None when there is none, or when that one lies
    outside the joint limits ``lower``, ``upper`` (6,) (a joint past its limit on the
    seed's branch; the solutions of other branches are not the seed's to take)."""
    seed = np.asarray(seed, dtype=float)
    solutions = flange_solutions(T)
    if not len(solutions):
        return None
    shifted = solutions + 2 * np.pi * np.round((seed - solutions) / (2 * np.pi))
    nearest = shifted[int(np.argmin(np.abs(shifted - seed).max(axis=1)))]
    if np.any(nearest < lower) or np.any(nearest > upper):
        return None
    return nearest
