"""One kinesthetic demonstration, and its file format (see docs/demo_format.md).

A :class:`Demo` holds what the robot recorded at a fixed rate: time, the joint angles of
both arms, the world-frame TCP pose of both arms (x, y, z, qx, qy, qz, qw) and both
suction states, plus the objects on the table at the demo's start, the teacher and the
seed. :func:`write_demo_file` and :func:`read_demo_file` move a demo in and out of the
project; the reader checks everything a real recording can get wrong and names it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from workcell.assembly import ARMS
from workcell.errors import UserError
from workcell.objects import SceneObject
from workcell.poses import POSE_FIELDS

__all__ = ["Demo", "DemoFileError", "COLUMNS", "FORMAT_LINE", "read_demo_file", "write_demo_file",
           "demo_columns", "check_tcp_matches_joints"]

FORMAT_LINE = "# lfd-demo 1"


def demo_columns(arms=ARMS) -> list[str]:
    columns = ["t"]
    columns += [f"{arm}_q{j}" for arm in arms for j in range(1, 7)]
    columns += [f"{arm}_{f}" for arm in arms for f in POSE_FIELDS]
    columns += [f"{arm}_suction" for arm in arms]
    return columns


COLUMNS = demo_columns()


class DemoFileError(UserError):
    """A demo file that cannot be imported; the message names the problem."""


@dataclass
class Demo:
    """A recorded demonstration.

    Attributes
    ----------
    samples : array, shape (n_samples, 29)
        Columns :data:`COLUMNS`: t, left_q1..6, right_q1..6, left TCP (x, y, z, qx, qy,
        qz, qw), right TCP, left_suction, right_suction (0 Off, 1 On).
    objects : list of SceneObject
        The objects on the table at the start.
    """

    teacher: str
    seed: int | None
    rate_hz: float
    samples: np.ndarray
    objects: list
    meta: dict = field(default_factory=dict)

    @property
    def times(self) -> np.ndarray:
        return self.samples[:, 0]

    @property
    def duration(self) -> float:
        return float(self.samples[-1, 0] - self.samples[0, 0])

    def joints(self, arm: str) -> np.ndarray:
        """Joint angles of one arm, shape (n_samples, 6)."""
        i = COLUMNS.index(f"{arm}_q1")
        return self.samples[:, i: i + 6]

    def tcp(self, arm: str) -> np.ndarray:
        """TCP poses of one arm (x, y, z, qx, qy, qz, qw), shape (n_samples, 7)."""
        i = COLUMNS.index(f"{arm}_x")
        return self.samples[:, i: i + 7]

    def suction(self, arm: str) -> np.ndarray:
        """Suction state of one arm, shape (n_samples,), True when On."""
        return self.samples[:, COLUMNS.index(f"{arm}_suction")] > 0.5

    def suction_events(self, arm: str) -> list:
        """(time, on) at every switch of the arm's suction."""
        on = self.suction(arm)
        switches = np.flatnonzero(on[1:] != on[:-1]) + 1
        return [(float(self.times[i]), bool(on[i])) for i in switches]


def _format(value: float) -> str:
    return repr(float(value))  # shortest text that reads back to the same double


def write_demo_file(demo: Demo, path: str | Path) -> Path:
    """Write ``demo`` in the documented text format; reading it back gives the same bits."""
    path = Path(path)
    header = {
        "teacher": demo.teacher,
        "seed": demo.seed,
        "rate_hz": demo.rate_hz,
        "arms": list(ARMS),
        "objects": [o.to_dict() for o in demo.objects],
        "meta": demo.meta,
    }
    suction_columns = {COLUMNS.index(f"{arm}_suction") for arm in ARMS}
    lines = [FORMAT_LINE]
    lines += [f"# {key}: {json.dumps(value, sort_keys=True)}" for key, value in header.items()]
    lines.append(",".join(COLUMNS))
    for row in demo.samples:
        lines.append(",".join(str(int(v)) if i in suction_columns else _format(v)
                              for i, v in enumerate(row)))
    lines.append(f"# end: {len(demo.samples)} samples")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    return path


def _header(lines: list[str], where: str) -> tuple[dict, int]:
    header, i = {}, 1
    while i < len(lines) and lines[i].startswith("# "):
        key, sep, value = lines[i][2:].partition(": ")
        if not sep:
            raise DemoFileError(f"{where}: line {i + 1}: expected '# key: value', got {lines[i][:60]!r}")
        try:
            header[key] = json.loads(value)
        except json.JSONDecodeError as err:
            raise DemoFileError(f"{where}: line {i + 1}: the value of {key!r} is not valid JSON ({err.msg})") from err
        i += 1
    return header, i


def read_demo_file(path: str | Path, kinematics: dict | None = None,
                   tcp_tolerance: float = 0.005) -> Demo:
    """Read and check a demo file.

    Parameters
    ----------
    kinematics : dict of arm -> workcell.ArmKinematics, optional
        When given, the recorded TCP poses must equal forward kinematics of the recorded
        joints within ``tcp_tolerance`` (m): a demo recorded with another tool, mount or
        robot is refused.

    Raises
    ------
    DemoFileError
        Naming the problem: not a demo, truncated, a missing column, a NaN, a non-unit
        quaternion, time going backwards, suction that never switches, the wrong arms.
    """
    path = Path(path)
    where = str(path)
    try:
        text = path.read_text()
    except UnicodeDecodeError as err:
        raise DemoFileError(f"{where}: not an lfd demo file (not text)") from err
    except OSError as err:
        raise DemoFileError(f"{where}: cannot read: {err.strerror}") from err
    lines = text.splitlines()
    if not lines or lines[0].strip() != FORMAT_LINE:
        raise DemoFileError(f"{where}: not an lfd demo file: the first line must be {FORMAT_LINE!r}")
    header, i = _header(lines, where)
    rate, objects = _checked_header(header, where)
    samples = _samples(lines, i, where)
    _check_samples(samples, where, first_line=i + 2)
    demo = Demo(teacher=str(header["teacher"]), seed=header["seed"], rate_hz=float(rate),
                samples=samples, objects=objects, meta=header.get("meta") or {})
    if kinematics is not None:
        check_tcp_matches_joints(demo, kinematics, tcp_tolerance, where)
    return demo


def _checked_header(header: dict, where: str) -> tuple:
    """(rate in Hz, objects at the start) of a header that has every key a demo needs."""
    for key in ("teacher", "seed", "rate_hz", "arms", "objects"):
        if key not in header:
            raise DemoFileError(f"{where}: the header has no '{key}' line")
    arms = header["arms"]
    if not isinstance(arms, list) or sorted(arms) != sorted(ARMS):
        raise DemoFileError(
            f"{where}: this cell has two arms ({', '.join(ARMS)}); the file records "
            f"{len(arms) if isinstance(arms, list) else arms!r}: {arms}")
    rate = header["rate_hz"]
    if not isinstance(rate, (int, float)) or not rate > 0:
        raise DemoFileError(f"{where}: rate_hz must be a positive number, got {rate!r}")
    try:
        objects = [SceneObject.from_dict(o) for o in header["objects"]]
    except (KeyError, TypeError, ValueError) as err:
        raise DemoFileError(f"{where}: objects: each needs name, position [x, y, z], yaw, size [l, w, h] ({err})") from err
    return rate, objects


def _samples(lines: list, i: int, where: str) -> np.ndarray:
    """The sample rows after the column line ``lines[i]``, in :data:`COLUMNS` order,
    shape (n, 29), up to the ``# end: N samples`` line (which must count them)."""
    if i >= len(lines):
        raise DemoFileError(f"{where}: the file ends after the header: truncated (no column line, no samples)")
    columns = lines[i].split(",")
    missing = [c for c in COLUMNS if c not in columns]
    if missing:
        raise DemoFileError(f"{where}: line {i + 1}: missing column {missing[0]!r} (a demo has {', '.join(COLUMNS)})")
    unknown = [c for c in columns if c not in COLUMNS]
    if unknown:
        raise DemoFileError(f"{where}: line {i + 1}: unknown column {unknown[0]!r}")
    order = [columns.index(c) for c in COLUMNS]
    rows, end = [], None
    for k, line in enumerate(lines[i + 1:], start=i + 2):
        if line.startswith("# end:"):
            end = k
            break
        values = line.split(",")
        if len(values) != len(columns):
            raise DemoFileError(f"{where}: line {k}: {len(values)} values for {len(columns)} columns"
                                + (": truncated?" if k == len(lines) else ""))
        try:
            rows.append([float(values[j]) for j in order])
        except ValueError as err:
            raise DemoFileError(f"{where}: line {k}: not a number ({err})") from err
    if end is None:
        raise DemoFileError(f"{where}: the file ends at line {len(lines)} without its '# end' line: truncated")
    try:
        expected = int(lines[end - 1].split(":")[1].split()[0])
    except (IndexError, ValueError) as err:
        raise DemoFileError(f"{where}: line {end}: expected '# end: N samples'") from err
    if expected != len(rows):
        raise DemoFileError(f"{where}: the '# end' line says {expected} samples, the file holds {len(rows)}: truncated")
    if len(rows) < 2:
        raise DemoFileError(f"{where}: a demo needs at least two samples, got {len(rows)}")
    return np.array(rows)


def _check_samples(samples: np.ndarray, where: str, first_line: int) -> None:
    bad = ~np.isfinite(samples)
    if bad.any():
        row, col = np.argwhere(bad)[0]
        raise DemoFileError(f"{where}: line {first_line + row}: {COLUMNS[col]} is {samples[row, col]}")
    dt = np.diff(samples[:, 0])
    if np.any(dt <= 0):
        row = int(np.flatnonzero(dt <= 0)[0]) + 1
        raise DemoFileError(f"{where}: line {first_line + row}: time goes backwards or stands still "
                            f"({samples[row - 1, 0]:g} s, then {samples[row, 0]:g} s)")
    for arm in ARMS:
        i = COLUMNS.index(f"{arm}_qx")
        norms = np.linalg.norm(samples[:, i: i + 4], axis=1)
        if np.any(np.abs(norms - 1) > 1e-6):
            row = int(np.flatnonzero(np.abs(norms - 1) > 1e-6)[0])
            raise DemoFileError(f"{where}: line {first_line + row}: the {arm} TCP quaternion has norm "
                                f"{norms[row]:.6g}; it must be a unit quaternion (qx, qy, qz, qw)")
        suction = samples[:, COLUMNS.index(f"{arm}_suction")]
        if not np.all((suction == 0) | (suction == 1)):
            row = int(np.flatnonzero((suction != 0) & (suction != 1))[0])
            raise DemoFileError(f"{where}: line {first_line + row}: {arm}_suction must be 0 or 1")
    switches = sum(int(np.count_nonzero(np.diff(samples[:, COLUMNS.index(f"{arm}_suction")])))
                   for arm in ARMS)
    if switches == 0:
        raise DemoFileError(f"{where}: the suction never switches: a demo must grasp (On) and "
                            f"release (Off) at least one part")


def check_tcp_matches_joints(demo: Demo, kinematics: dict, tolerance: float, where: str) -> None:
    """Refuse a demo whose TCP poses disagree with forward kinematics of its joints."""
    for arm in ARMS:
        q, tcp = demo.joints(arm), demo.tcp(arm)
        step = max(1, len(q) // 200)
        for row in range(0, len(q), step):
            p = kinematics[arm].tcp_pose(q[row]).translation()
            error = float(np.linalg.norm(p - tcp[row, :3]))
            if error > tolerance:
                raise DemoFileError(
                    f"{where}: sample {row}: the {arm} TCP is {1000 * error:.1f} mm from forward "
                    f"kinematics of its joints through this cell's UR10 and gripper (tolerance "
                    f"{1000 * tolerance:g} mm): was it recorded with another tool or mount?")
