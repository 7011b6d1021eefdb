"""One kinesthetic demonstration, and its file format (see docs/demo_format.md).

A :class:`Demo` holds what the robot recorded at a fixed rate: time, the joint angles of
both arms, the world-frame TCP pose of both arms (x, y, z, qx, qy, qz, qw) and both
suction states, plus the objects on the table at the demo's start, the teacher and the
seed. :func:`write_demo_file` and :func:`read_demo_file` move a demo in and out of the
project; the reader checks everything a real recording can get wrong and names it.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lfd.demo_checks import (
    HEADER_KEYS,
    TCP_TOLERANCE_M,
    DemoFileError,
    check_collisions,
    check_kinematics,
    check_samples,
    checked_header,
    parse_header_value,
)
from workcell.assembly import ARMS
from workcell.errors import cut
from workcell.files import write_atomically
from workcell.poses import POSE_FIELDS
from workcell.reading import read_bounded

__all__ = ["Demo", "DemoFileError", "COLUMNS", "FORMAT_LINE", "MAX_DEMO_BYTES", "read_demo_file", "check_demo",
           "write_demo_file", "demo_columns", "demo_digest", "content_digest"]

FORMAT_LINE = "# lfd-demo 1"
MAX_DEMO_BYTES = 256 << 20


def demo_columns(arms=ARMS) -> list[str]:
    columns = ["t"]
    columns += [f"{arm}_q{j}" for arm in arms for j in range(1, 7)]
    columns += [f"{arm}_{f}" for arm in arms for f in POSE_FIELDS]
    columns += [f"{arm}_suction" for arm in arms]
    return columns


COLUMNS = demo_columns()


@dataclass(kw_only=True)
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
    return write_atomically(path, "\n".join(lines) + "\n")


def demo_digest(demo: Demo) -> str:
    """SHA-256 of what was recorded (the samples, the rate, the objects at the start):
    the same demo imported twice has the same digest, whoever is named its teacher."""
    return content_digest(np.ascontiguousarray(demo.samples, dtype="<f8").tobytes(), demo.rate_hz,
                          [o.to_dict() for o in demo.objects])


def content_digest(samples: bytes, rate_hz: float, objects: list) -> str:
    """:func:`demo_digest` of a demo's parts as the database stores them (the samples as
    little-endian doubles, the objects as the records of ``SceneObject.to_dict``)."""
    digest = hashlib.sha256(samples)
    digest.update(json.dumps({"rate_hz": float(rate_hz), "objects": objects}, sort_keys=True).encode())
    return digest.hexdigest()


def _text(path: Path, where: str) -> str:
    """The file's text: a regular file (a named pipe or a device is named as such and
    never read), at most :data:`MAX_DEMO_BYTES`, UTF-8."""
    if not path.exists() and not path.is_symlink():
        raise DemoFileError(f"{where}: cannot read: no such file; give a demo file (docs/demo_format.md)")
    raw = read_bounded(path, what="demo file (docs/demo_format.md)", limit=MAX_DEMO_BYTES, error=DemoFileError,
                       too_large="not a demo this lfd reads (an hour at 125 Hz is about 250 MiB); split the "
                                 "recording")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise DemoFileError(f"{where}: not an lfd demo file (not UTF-8 text: byte {err.start} is "
                            f"{raw[err.start]:#04x})") from err


def _header(lines: list[str], where: str) -> tuple[dict, int]:
    """The header's values by key, and the index of the first line after the header."""
    header, i = {}, 1
    while i < len(lines) and lines[i].startswith("# "):
        at = f"{where}: line {i + 1}"
        key, sep, value = lines[i][2:].partition(": ")
        if not sep:
            raise DemoFileError(f"{at}: expected '# key: value', got {cut(lines[i])}")
        if key not in HEADER_KEYS:
            raise DemoFileError(f"{at}: unknown header key {cut(key)} (a demo's header has "
                                f"{', '.join(HEADER_KEYS)})")
        if key in header:
            raise DemoFileError(f"{at}: a second '{key}' line; keep one")
        header[key] = parse_header_value(value, key, at)
        i += 1
    return header, i


def read_demo_file(path: str | Path, kinematics: dict | None = None,
                   tcp_tolerance: float = TCP_TOLERANCE_M, assembly=None, cell: str | None = None) -> Demo:
    """Read and check a demo file (docs/demo_format.md says what is checked).

    Parameters
    ----------
    kinematics : dict of arm -> workcell.ArmKinematics, optional
        When given, every sample's joints must lie within the joint limits of the
        kinematics' plant, and its TCP pose must equal forward kinematics of its joints
        within ``tcp_tolerance`` (m) and :data:`~lfd.demo_checks.TCP_TOLERANCE_DEG`: a
        demo recorded with another tool, mount or robot is refused.
    assembly : workcell.Assembly, optional
        When given, the objects at the start must include its base part and every part
        of its demonstrated sequence.
    cell : str, optional
        The cell's directives (``scenario.models.directives``): when given, the joint
        path must not pass into the cell's collision geometry
        (:func:`~lfd.demo_checks.check_collisions`).

    Raises
    ------
    DemoFileError
        Naming the file, the line or field, the problem and the fix.
    """
    path = Path(path)
    where = str(path)
    lines = _text(path, where).splitlines()
    if not lines or lines[0].strip() != FORMAT_LINE:
        raise DemoFileError(f"{where}: not an lfd demo file: the first line must be {FORMAT_LINE!r}")
    header, i = _header(lines, where)
    values = checked_header(header, where, assembly)
    samples = _samples(lines, i, where)
    check_samples(samples, COLUMNS, values["rate_hz"], where, first_line=i + 2)
    demo = Demo(samples=samples, **values)
    if kinematics is not None:
        check_kinematics(demo, kinematics, where=where, first_line=i + 2, tolerance_m=tcp_tolerance)
    if cell is not None:
        check_collisions(demo, cell, where, first_line=i + 2)
    return demo


def check_demo(demo: Demo, where: str, *, kinematics: dict | None = None, tcp_tolerance: float = TCP_TOLERANCE_M,
               assembly=None, cell: str | None = None) -> Demo:
    """The checks of :func:`read_demo_file` on a demo made in memory (from a recording in
    another format): its header values, its samples and, with ``kinematics`` and
    ``assembly``, the cell's, and with ``cell`` (its directives) the path against the cell's
    collision geometry; refusals name samples by index. The demo as the file reader
    would give it (its header values as checked).

    Raises
    ------
    DemoFileError
        Naming ``where``, the field or sample, the problem and the fix.
    """
    header = {"teacher": demo.teacher, "seed": demo.seed, "rate_hz": demo.rate_hz, "arms": list(ARMS),
              "objects": [o.to_dict() for o in demo.objects], "meta": demo.meta}
    # Through JSON, as a file's header: the same values, the same refusals.
    header = {key: parse_header_value(json.dumps(value, sort_keys=True), key, where)
              for key, value in header.items()}
    values = checked_header(header, where, assembly)
    samples = np.array(demo.samples, dtype=float)
    if samples.ndim != 2 or samples.shape[1] != len(COLUMNS) or len(samples) < 2:
        raise DemoFileError(f"{where}: a demo needs at least two samples of {len(COLUMNS)} values, got an array of "
                            f"shape {samples.shape}")
    check_samples(samples, COLUMNS, values["rate_hz"], where)
    checked = Demo(samples=samples, **values)
    if kinematics is not None:
        check_kinematics(checked, kinematics, where=where, first_line=None, tolerance_m=tcp_tolerance)
    if cell is not None:
        check_collisions(checked, cell, where, first_line=None)
    return checked


def _columns(line: str, where: str) -> list:
    """The order of :data:`COLUMNS` in the column line ``line``."""
    columns = line.split(",")
    missing = [c for c in COLUMNS if c not in columns]
    if missing:
        raise DemoFileError(f"{where}: missing column {missing[0]!r} (a demo has {', '.join(COLUMNS)})")
    unknown = [c for c in columns if c not in COLUMNS]
    if unknown:
        raise DemoFileError(f"{where}: unknown column {cut(unknown[0])}")
    twice = next((c for c in columns if columns.count(c) > 1), None)
    if twice is not None:
        raise DemoFileError(f"{where}: column {twice!r} is given twice")
    return [columns.index(c) for c in COLUMNS]


def _row(line: str, order: list, width: int, where: str) -> list:
    values = line.split(",")
    if len(values) != width:
        raise DemoFileError(f"{where}: {len(values)} values for {width} columns")
    try:
        return [float(values[j]) for j in order]
    except ValueError:
        bad = next(j for j in order if not _is_number(values[j]))
        raise DemoFileError(f"{where}: {COLUMNS[order.index(bad)]} is not a number: {cut(values[bad])}") from None


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _end_count(lines: list, end: int, where: str) -> int:
    """The N of the ``# end: N samples`` line ``lines[end - 1]``; nothing may follow it."""
    try:
        count = int(lines[end - 1].split(":")[1].split()[0])
    except (IndexError, ValueError) as err:
        raise DemoFileError(f"{where}: line {end}: expected '# end: N samples'") from err
    extra = next((k for k in range(end, len(lines)) if lines[k].strip()), None)
    if extra is not None:
        raise DemoFileError(f"{where}: line {extra + 1}: text after the '# end' line; a file holds one demo")
    return count


def _samples(lines: list, i: int, where: str) -> np.ndarray:
    """The sample rows after the column line ``lines[i]``, in :data:`COLUMNS` order,
    shape (n, 29), up to the ``# end: N samples`` line (which must count them)."""
    if i >= len(lines):
        raise DemoFileError(f"{where}: the file ends after the header: truncated (no column line, no samples)")
    order = _columns(lines[i], f"{where}: line {i + 1}")
    width = len(lines[i].split(","))
    # A file cut anywhere (mid-line too) lacks its end line: say so before its last row is read.
    end = next((k for k, line in enumerate(lines[i + 1:], start=i + 2) if line.startswith("# end:")), None)
    if end is None:
        raise DemoFileError(f"{where}: the file ends at line {len(lines)} without its '# end' line: truncated")
    rows = [_row(line, order, width, f"{where}: line {k}")
            for k, line in enumerate(lines[i + 1:end - 1], start=i + 2)]
    expected = _end_count(lines, end, where)
    if expected != len(rows):
        raise DemoFileError(f"{where}: the '# end' line says {cut(expected)} samples, the file holds {len(rows)}: "
                            f"truncated")
    if len(rows) < 2:
        raise DemoFileError(f"{where}: a demo needs at least two samples, got {len(rows)}")
    return np.array(rows)
