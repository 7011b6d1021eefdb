"""Task segmentation into subtasks and actions (paper section 4.1.1).

A demo is split, per arm, into subtasks (one pick-and-place each) and every subtask into
the actions *start arm moving*, *object grasp*, *object release* and *stop arm moving*,
with the sub-paths a (start to grasp), b (grasp to release) and c (release to stop).

How the boundaries are found:

- Grasp and release are where the arm's suction switches On and Off, after the signal is
  cleaned of chatter: switches closer together than ``min_switch_interval`` are one
  burst, which is one switch at its first sample, or none if the signal returns to where
  it was (:func:`clean_switches`).
- Start and stop come from the TCP speed (Savitzky-Golay derivative of position and
  orientation, so sensor noise does not read as motion). Between two subtasks of one
  arm, and before its first and after its last, the arm rests; the rest is the still
  period (speed below ``still_speed`` for at least ``min_still``) farthest from the
  neighbouring grasp and release, so a teacher who hesitates near a part, or pauses
  over the assembly, does not end a subtask. The stop is where motion dies out entering
  that rest, the start where it rises leaving it (followed down to ``onset_speed``).
  If an arm never comes to rest between two of its subtasks, the two are split at the
  slowest sample farthest from both targets (noted in the result).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np
from scipy.signal import savgol_filter

from lfd.demo import Demo
from workcell.assembly import ARMS
from workcell.errors import UserError

__all__ = ["SegmentationParameters", "Subtask", "Segmentation", "SegmentationError",
           "segment", "clean_switches", "tcp_speed"]


class SegmentationError(UserError):
    """A demo that cannot be segmented; the message names the demo time and the cause."""


@dataclass(frozen=True)
class SegmentationParameters:
    """Thresholds of the segmentation, with their defaults.

    Attributes
    ----------
    min_switch_interval : float
        s; switches closer together than this are chatter (default 0.1 s, 12 samples at
        125 Hz).
    still_speed : float
        m/s; below this the arm is still (TCP speed + ``lever`` x angular speed).
    onset_speed : float
        m/s; a start or stop is followed down to this speed.
    min_still : float
        s; the shortest still period that counts as a rest.
    smoothing : float
        s; window of the Savitzky-Golay derivative.
    lever : float
        m; weight of the angular speed in the speed (a point this far from the TCP).
    min_carry : float
        m; an On period in which the TCP travels less than this is a re-grasp in place,
        not a subtask (it is absorbed into the next grasp and noted).
    """

    min_switch_interval: float = 0.1
    still_speed: float = 0.005
    onset_speed: float = 0.001
    min_still: float = 0.2
    smoothing: float = 0.12
    lever: float = 0.1
    min_carry: float = 0.02


@dataclass(frozen=True, kw_only=True)
class Subtask:
    """One pick-and-place of one demo; boundaries are sample indices into the demo.

    ``start`` is the first moving sample, ``grasp`` the first with suction On, ``release``
    the first with suction Off again, ``stop`` the last moving sample. Sub-path a is
    samples ``start..grasp``, b ``grasp..release``, c ``release..stop`` (inclusive).
    """

    arm: str
    index: int  # 1-based count of this arm's subtasks (n_L, n_R in the paper)
    order: int  # 1-based position in the demo's sequence of subtasks
    start: int
    grasp: int
    release: int
    stop: int

    @property
    def key(self) -> str:
        """``left_1``, ``right_2``, ...: the arm and its subtask number."""
        return f"{self.arm}_{self.index}"

    def sub_path(self, name: str) -> slice:
        """Sample slice of sub-path ``'a'``, ``'b'`` or ``'c'`` (ends included)."""
        bounds = {"a": (self.start, self.grasp), "b": (self.grasp, self.release),
                  "c": (self.release, self.stop)}[name]
        return slice(bounds[0], bounds[1] + 1)

    def to_dict(self, times: np.ndarray | None = None) -> dict:
        out = asdict(self)
        out["key"] = self.key
        if times is not None:
            for action in ("start", "grasp", "release", "stop"):
                out[f"t_{action}"] = round(float(times[getattr(self, action)]), 4)
        return out


@dataclass
class Segmentation:
    """The subtasks of one demo in the order they were done, and what was noted."""

    subtasks: list
    notes: list = field(default_factory=list)

    def for_arm(self, arm: str) -> list:
        return [s for s in self.subtasks if s.arm == arm]


def clean_switches(on: np.ndarray, min_samples: int) -> np.ndarray:
    """A two-state signal with its chatter removed.

    Switches closer together than ``min_samples`` form one burst. A burst that ends in
    the other state is one switch, at the burst's first sample (when the valve first
    moved); a burst that ends in the state it began in is a glitch and is removed.

    Parameters
    ----------
    on : array of bool, shape (n,)
    min_samples : int

    Returns
    -------
    array of bool, shape (n,)
    """
    on = np.asarray(on, dtype=bool).copy()
    edges = np.flatnonzero(on[1:] != on[:-1]) + 1
    if len(edges) == 0:
        return on
    bursts = np.split(edges, np.flatnonzero(np.diff(edges) >= min_samples) + 1)
    for burst in bursts:
        before, after = on[burst[0] - 1], on[burst[-1]]
        on[burst[0]: burst[-1]] = after if before != after else before
    return on


def tcp_speed(tcp: np.ndarray, rate_hz: float, parameters: SegmentationParameters) -> np.ndarray:
    """Smoothed TCP speed, shape (n,): linear speed + ``lever`` x angular speed (m/s).

    Parameters
    ----------
    tcp : array, shape (n, 7)
        x, y, z, qx, qy, qz, qw per sample (quaternions in one hemisphere).
    """
    window = max(5, int(round(parameters.smoothing * rate_hz)) | 1)
    if len(tcp) < window:
        return np.zeros(len(tcp))
    derivative = savgol_filter(tcp, window, 2, deriv=1, delta=1.0 / rate_hz, axis=0, mode="interp")
    linear = np.linalg.norm(derivative[:, :3], axis=1)
    angular = 2.0 * np.linalg.norm(derivative[:, 3:], axis=1)  # |omega| = 2 |dq/dt|
    return linear + parameters.lever * angular


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) index of every run of True in ``mask``."""
    padded = np.r_[False, mask, False]
    edges = np.flatnonzero(padded[1:] != padded[:-1])
    return [(int(a), int(b) - 1) for a, b in zip(edges[::2], edges[1::2])]


def _rest_between(speed, positions, *, lo, hi, targets, parameters, rate_hz):
    """The rest (first, last sample of a still period) in samples ``lo..hi``.

    The still period farthest from the ``targets`` (grasp/release positions beside the
    window); ``None`` if the arm is never still long enough there.
    """
    still = speed[lo: hi + 1] < parameters.still_speed
    min_len = max(1, int(round(parameters.min_still * rate_hz)))
    # A still period at the very start or end of the demo counts however short it is.
    candidates = [(lo + a, lo + b) for a, b in _runs(still)
                  if b - a + 1 >= min_len or lo + a == 0 or lo + b == len(speed) - 1]
    if not candidates:
        return None

    def distance(run):
        middle = positions[(run[0] + run[1]) // 2]
        return min(np.linalg.norm(middle - t) for t in targets)

    return max(candidates, key=distance)


def _onset(speed, i, step, limit, parameters) -> int:
    """From sample ``i`` walk by ``step`` while the speed stays above ``onset_speed``."""
    while i + step != limit and 0 <= i + step < len(speed) and speed[i + step] > parameters.onset_speed:
        i += step
    return i


def segment(demo: Demo, parameters: SegmentationParameters | None = None,
            name: str = "demo") -> Segmentation:
    """Subtasks and action boundaries of ``demo``.

    Raises
    ------
    SegmentationError
        The suction is On at the end (a part still held), or an arm grasps and never moves.
    """
    parameters = parameters or SegmentationParameters()
    notes: list[str] = []
    found: list[tuple] = []  # (grasp, arm, start, release, stop) step indices of each carry
    for arm in ARMS:
        grasps = _carries(demo, arm, parameters, notes, name)
        if grasps:
            found += _bounds(demo, arm, grasps, parameters, notes)
    if not found:
        raise SegmentationError(f"{name}: neither arm's suction switches On and Off around a carry: "
                                f"no pick-and-place in the demo")
    found.sort()
    counts = {arm: 0 for arm in ARMS}
    subtasks = []
    for order, (grasp, arm, start, release, stop) in enumerate(found, start=1):
        counts[arm] += 1
        subtasks.append(Subtask(arm=arm, index=counts[arm], order=order, start=start,
                                grasp=grasp, release=release, stop=stop))
    return Segmentation(subtasks=subtasks, notes=notes)


def _carries(demo: Demo, arm: str, parameters: SegmentationParameters, notes: list, name: str) -> list:
    """(grasp, release) sample indices of every carry of ``arm``: suction On (chatter
    cleaned) while the TCP travels at least ``min_carry``; re-grasps in place are noted."""
    min_samples = max(1, int(round(parameters.min_switch_interval * demo.rate_hz)))
    positions = demo.tcp(arm)[:, :3]
    raw = demo.suction(arm)
    on = clean_switches(raw, min_samples)
    if np.count_nonzero(on != raw):
        notes.append(f"{arm} suction: {np.count_nonzero(on != raw)} chattering samples ignored")
    if on[-1]:
        first = _runs(on)[-1][0]
        raise SegmentationError(
            f"{name}: the {arm} suction switches On at {demo.times[first]:.2f} s and is still "
            f"On at the end ({demo.times[-1]:.2f} s): the demo ends holding a part; record "
            f"it to the release and back to rest")
    grasps = []
    for first, last in _runs(on):
        travel = float(np.sum(np.linalg.norm(np.diff(positions[first: last + 2], axis=0), axis=1)))
        if travel < parameters.min_carry:
            notes.append(f"{arm} suction On {demo.times[first]:.2f}-{demo.times[last + 1]:.2f} s "
                         f"without carrying ({1000 * travel:.0f} mm): a re-grasp, not a subtask")
            continue
        grasps.append((first, last + 1))
    return grasps


def _bounds(demo: Demo, arm: str, grasps: list, parameters: SegmentationParameters, notes: list) -> list:
    """(grasp, arm, start, release, stop) of each carry: start and stop where the TCP's
    speed leaves and enters the rests before and after it."""
    rate, n = demo.rate_hz, len(demo.times)
    tcp = demo.tcp(arm)
    positions = tcp[:, :3]
    speed = tcp_speed(tcp, rate, parameters)
    # Rests: before the first grasp, between subtasks, after the last release.
    rests = []
    edges = [(None, grasps[0][0])] + [(grasps[k][1], grasps[k + 1][0]) for k in range(len(grasps) - 1)] \
        + [(grasps[-1][1], None)]
    for release, grasp in edges:
        lo = 0 if release is None else release
        hi = n - 1 if grasp is None else grasp
        targets = [positions[i] for i in (release, grasp) if i is not None]
        rest = _rest_between(speed, positions, lo=lo, hi=hi, targets=targets, parameters=parameters, rate_hz=rate)
        if rest is None:
            if release is None or grasp is None:
                rest = (lo, lo) if release is None else (hi, hi)
            else:
                far = [np.min([np.linalg.norm(positions[i] - t) for t in targets]) for i in range(lo, hi + 1)]
                split = lo + int(np.argmax(np.asarray(far) - 10.0 * speed[lo: hi + 1]))
                rest = (split, split)
                notes.append(f"{arm}: no rest between the subtasks at {demo.times[release]:.2f} s "
                             f"and {demo.times[grasp]:.2f} s; split at {demo.times[split]:.2f} s")
        rests.append(rest)
    found = []
    for k, (grasp, release) in enumerate(grasps):
        before, after = rests[k], rests[k + 1]
        start = before[1] + 1 if before[1] + 1 <= grasp else grasp
        start = _onset(speed, start, -1, before[0] - 1, parameters) if start < grasp else start
        stop = after[0] - 1 if after[0] - 1 >= release else release
        stop = _onset(speed, stop, +1, after[1] + 1, parameters) if stop > release else stop
        found.append((grasp, arm, start, release, stop))
    return found
