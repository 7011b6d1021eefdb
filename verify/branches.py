"""Branch changes: where an arm's TCP stands, the arm's joints on its other wrist or
shoulder branch (:func:`other_branch`), which :func:`verify.trajectory.plan_arm_trajectory`
follows a path on when the usual branch's links meet something."""

from __future__ import annotations

import math

import numpy as np

from verify.path_ik import PoseSolver
from verify.trajectory_parameters import PlanningError

__all__ = ["other_branch", "branch_words"]

_UR10_D4 = 0.163941  # m: the sideways offset of the UR10's wrist from its pan axis (DH d4)
_UR10_D6 = 0.0922  # m: from the wrist centre to the flange (DH d6)


def branch_words(flip_wrist: bool, flip_shoulder: bool) -> str:
    wrist, shoulder = "wrist branch (wrist 2 turned the other way)", "shoulder branch (the pan turned, the arm's " \
        "links on the other side)"
    return " and ".join(words for flip, words in ((flip_shoulder, shoulder), (flip_wrist, wrist)) if flip)


def other_branch(solver: PoseSolver, q: np.ndarray, flip_wrist: bool, flip_shoulder: bool,
                 rank: int = 0) -> np.ndarray:
    """The joints, shape (6,), that put the TCP where ``q`` (6,) puts it on another
    branch, the nearest such to ``q``: with ``flip_wrist``, the sign of sin(wrist 2)
    changed; with ``flip_shoulder``, the pan on its other solution (the links from the
    shoulder to the wrist, offset sideways from the pan axis, on the other side);
    either or both.

    Seeds: for the wrist, ``q`` with wrist 2 and wrist 3 turned half a turn and wrist 1
    by none or half a turn; for the shoulder, the pan turned by either way by the angle
    between its two solutions, 2 acos(d4 / r) (r the wrist centre's distance from the
    pan axis, d4 the UR10's sideways offset), and the lift, elbow and wrist 1 mirrored.

    ``rank``: the nearest such (0), or (1) the nearest with wrist 2 turned the other way
    round than to that one (for the wrist, as far from ``q``: which of the two joint
    moves clears the arm only verification can tell).

    Raises PlanningError when no seed converges within the joint limits."""
    kinematics = solver.kinematics
    X = kinematics.tcp_pose(q)
    seeds = []
    if flip_shoulder:
        X0 = kinematics.tool0.CalcPoseInWorld(kinematics.context)  # at q, which tcp_pose set
        wrist = X0.translation() - _UR10_D6 * X0.rotation().col(2)  # the wrist centre, above the flange
        axis = kinematics.shoulder_position()
        reach = max(float(np.hypot(*(wrist - axis)[:2])), _UR10_D4 + 1e-3)
        turn = 2.0 * math.acos(_UR10_D4 / reach)
        for pan in (q[0] + turn, q[0] - turn, q[0] + turn - 2 * math.pi, q[0] - turn + 2 * math.pi):
            for d4 in (0.0, math.pi, -math.pi):
                seeds.append([pan, -math.pi - q[1], -q[2], -math.pi - q[3] + d4, q[4], q[5]])
    else:
        for d4 in (0.0, math.pi, -math.pi):
            for d5 in (math.pi, -math.pi):
                for d6 in (math.pi, -math.pi):
                    seeds.append(q + [0.0, 0.0, 0.0, d4, d5, d6])
    found = []
    for seed in np.array(seeds):
        if np.any(seed < kinematics.lower) or np.any(seed > kinematics.upper):
            continue
        solution = solver.solve(X, seed)
        if solution is None:
            continue
        wrist_flipped = math.sin(solution[4]) * math.sin(q[4]) < 0
        shoulder_flipped = abs(math.remainder(solution[0] - q[0], 2 * math.pi)) > 0.5
        if wrist_flipped == flip_wrist and shoulder_flipped == flip_shoulder:
            found.append(solution)
    if not found:
        raise PlanningError(f"{kinematics.arm_name} arm: no configuration on the other "
                            f"{branch_words(flip_wrist, flip_shoulder)} at rest within the joint limits")
    found.sort(key=lambda s: float(np.abs(s - q).sum()))
    if rank == 0:
        return found[0]
    # Wrist 2 turned the other way round than to the nearest.
    other_way = [s for s in found if (s[4] - q[4]) * (found[0][4] - q[4]) < 0]
    if not other_way:
        raise PlanningError(f"{kinematics.arm_name} arm: no configuration on the other "
                            f"{branch_words(flip_wrist, flip_shoulder)} with wrist 2 turned the other way "
                            f"within the joint limits")
    return other_way[0]
