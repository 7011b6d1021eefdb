"""The cup's orientation along a path: held still where the cup meets the part and the
part its support (:func:`contact_steps`, :func:`steady_cup`), and spun about the cup's
own axis while it holds the part (:func:`spun_cup`), which carries the part exactly as
before."""

from __future__ import annotations

import numpy as np

from workcell.poses import quaternion_about_z, quaternion_product

__all__ = ["contact_steps", "steady_cup", "spun_cup"]


def contact_steps(path: np.ndarray, ee_on: int, ee_off: int, zone: float) -> np.ndarray:
    """Boolean mask, shape (n_steps,): the path steps within ``zone`` (m) of TCP travel
    along ``path`` (n_steps, 8) before or after the grasp step ``ee_on`` or the release
    step ``ee_off``."""
    travel = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(path[:, 1:4], axis=0), axis=1))]
    return (np.abs(travel - travel[ee_on]) <= zone) | (np.abs(travel - travel[ee_off]) <= zone)


def steady_cup(path: np.ndarray, ee_on: int, ee_off: int, contact: np.ndarray) -> np.ndarray:
    """``path`` (n, 8) with the cup's orientation in the ``contact`` steps (mask, shape
    (n,)) held at the grasp's (the steps nearer the grasp) or the release's: the cup comes
    down onto the part, and sets it down, without turning. The learned orientation wobbles
    by tenths of a degree there, which IK within the contact zone's tolerance would follow
    with the wrist, and the timing would slow down for."""
    out = path.copy()
    steps = np.flatnonzero(contact)
    nearer_grasp = steps < (ee_on + ee_off) / 2
    out[steps[nearer_grasp], 4:] = path[ee_on, 4:]
    out[steps[~nearer_grasp], 4:] = path[ee_off, 4:]
    return out


def spun_cup(path: np.ndarray, ee_on: int, ee_off: int, spin: float, blend: float = 0.8) -> np.ndarray:
    """``path`` (n, 8) with the cup spun by ``spin`` (rad) about its own z axis from the
    grasp step ``ee_on`` to the release step ``ee_off``, blended in smoothly over the
    first ``blend`` of the steps before the grasp and out over the last ``blend`` of
    those after the release (the ends, the arm at rest, keep their orientation).

    A turn about the TCP's own axis (the quaternion multiplied on the right) leaves the
    held part's motion exactly as it was: X_WT(t) Rz X_WT(grasp)^-1 Rz^-1 is X_WT(t)
    X_WT(grasp)^-1 for any path orientation, not only for a cup pointing straight down.
    """
    if spin == 0.0:
        return path
    n = len(path)
    steps = np.arange(n, dtype=float)
    rise = np.clip(steps / max(blend * ee_on, 1.0), 0.0, 1.0)
    fall = np.clip((n - 1 - steps) / max(blend * (n - 1 - ee_off), 1.0), 0.0, 1.0)
    share = np.where(steps <= ee_on, rise, np.where(steps >= ee_off, fall, 1.0))
    share = share * share * (3 - 2 * share)  # smoothstep: no jolt where the spin starts
    out = path.copy()
    for k in np.flatnonzero(share > 0):
        out[k, 4:] = quaternion_product(path[k, 4:], quaternion_about_z(spin * share[k]))
    return out
