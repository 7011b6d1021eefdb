"""What the demo reader checks, value by value (docs/demo_format.md, "What import refuses").

A demo that reaches the robot database is learned from by every later command, so the
reader checks it completely at the door: the header's values (finite, in range, the
objects named once each and the parts the catalogue demonstrates among them), every
sample (finite, time increasing, unit quaternions, suction 0 or 1) and, with the cell's
kinematics, every sample's joints against the joint limits and its TCP against forward
kinematics in position and orientation, and with the cell's directives the path against
the cell's collision geometry (the robot against itself, the torso, the table and the
other arm: :mod:`workcell.penetration`). Each refusal is a :class:`DemoFileError` naming
the file, the line or field, the problem and the fix; values are cut in messages.
"""

from __future__ import annotations

import json
import math

import numpy as np

from workcell.assembly import ARMS
from workcell.errors import UserError, cut
from workcell.objects import SceneObject
from workcell.penetration import PENETRATION_TOLERANCE_M, deepest_penetration

__all__ = ["DemoFileError", "HEADER_KEYS", "parse_header_value", "checked_header", "check_samples",
           "check_kinematics", "check_collisions", "check_stored_demo", "stored_objects", "TCP_TOLERANCE_M",
           "TCP_TOLERANCE_DEG"]

HEADER_KEYS = ("teacher", "seed", "rate_hz", "arms", "objects", "meta")
_REQUIRED_KEYS = HEADER_KEYS[:-1]
TCP_TOLERANCE_M = 0.005  # recorded TCP position against forward kinematics
TCP_TOLERANCE_DEG = 1.0  # and its orientation
_JOINT_LIMIT_SLACK = 1e-9  # rad: what a round trip through decimal text may add
_MAX_RATE_HZ = 10_000.0  # a UR10 controller records at 125 Hz, e-series at 500
_MAX_COORDINATE_M = 10.0  # the cell is a few metres across
_MAX_SIZE_M = 5.0
_MAX_OBJECTS = 64
_MAX_SYMMETRY = 12  # the highest order of yaw symmetry a mesh part is given (workcell.meshes)
_OBJECT_KEYS = {"name", "position", "yaw", "size"}
_MAX_NAME = 64
_MAX_SEED = 2**63 - 1  # SQLite's largest integer
_MAX_INT_DIGITS = 40


class DemoFileError(UserError):
    """A demo file that cannot be imported; the message names the problem."""


def parse_header_value(text: str, key: str, where: str):
    """The JSON value of one header line: no NaN or Infinity, no number beyond a double,
    no key twice in an object, nesting within Python's limits."""
    def constant(name):
        raise DemoFileError(f"{where}: {key}: {name} is not a finite number; give a number")

    def real(literal):
        value = float(literal)
        if not math.isfinite(value):
            raise DemoFileError(f"{where}: {key}: {cut(literal)} is beyond the range of a number")
        return value

    def whole(literal):
        if len(literal) > _MAX_INT_DIGITS:
            raise DemoFileError(f"{where}: {key}: a whole number of {len(literal)} digits is too large")
        return int(literal)

    def mapping(pairs):
        keys = [k for k, _ in pairs]
        twice = next((k for k in keys if keys.count(k) > 1), None)
        if twice is not None:
            raise DemoFileError(f"{where}: {key}: the key {cut(twice)} is given twice; keep one")
        return dict(pairs)

    try:
        return json.loads(text, parse_constant=constant, parse_float=real, parse_int=whole,
                          object_pairs_hook=mapping)
    except json.JSONDecodeError as err:
        raise DemoFileError(f"{where}: the value of {cut(key)} is not valid JSON ({err.msg} at "
                            f"character {err.pos})") from err
    except RecursionError as err:
        raise DemoFileError(f"{where}: the value of {cut(key)} is nested too deeply") from err


def _number(where: str, value, *, positive: bool = False, bound: float | None = None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise DemoFileError(f"{where}: expected a number, got {cut(value)}")
    value = float(value)
    if not math.isfinite(value) or (positive and value <= 0) or (bound is not None and abs(value) > bound):
        need = "a positive number" if positive else "a finite number"
        within = f" of at most {bound:g}" if bound is not None else ""
        raise DemoFileError(f"{where}: must be {need}{within}, got {cut(value)}")
    return value


def _triple(where: str, value, **limits) -> tuple:
    if not isinstance(value, list) or len(value) != 3:
        raise DemoFileError(f"{where}: expected a list of 3 numbers, got {cut(value)}")
    return tuple(_number(f"{where}[{i}]", v, **limits) for i, v in enumerate(value))


def _name(where: str, value) -> str:
    if not isinstance(value, str) or not value.strip() or len(value) > _MAX_NAME or not value.isprintable():
        raise DemoFileError(f"{where}: expected a name of 1 to {_MAX_NAME} printable characters, "
                            f"got {cut(value)}")
    return value


def _scene_object(where: str, data, strict: bool) -> SceneObject:
    """One object of the header: name, position (m), canonical yaw (rad), size (m), and
    a mesh part's ``yaw_symmetry`` when given. Not ``strict`` (a stored demo): any
    non-empty name, any finite yaw, any order of length and width."""
    if not isinstance(data, dict) or not _OBJECT_KEYS <= set(data) <= _OBJECT_KEYS | {"yaw_symmetry"}:
        raise DemoFileError(f"{where}: each object is {{\"name\", \"position\": [x, y, z], \"yaw\", "
                            f"\"size\": [l, w, h]}} (and a mesh part's \"yaw_symmetry\") and nothing else, "
                            f"got {cut(data)}")
    name = _name(f"{where}.name", data["name"]) if strict or not isinstance(data["name"], str) or \
        not data["name"] else data["name"]
    position = _triple(f"{where}.position", data["position"], bound=_MAX_COORDINATE_M)
    yaw = _number(f"{where}.yaw", data["yaw"])
    size = _triple(f"{where}.size", data["size"], positive=True, bound=_MAX_SIZE_M)
    symmetry = data.get("yaw_symmetry")
    if symmetry is not None and (not isinstance(symmetry, int) or isinstance(symmetry, bool)
                                 or not 0 <= symmetry <= _MAX_SYMMETRY):
        raise DemoFileError(f"{where}.yaw_symmetry: expected the order of the part's yaw symmetry, a whole "
                            f"number from 0 (continuous) to {_MAX_SYMMETRY}, got {cut(symmetry)}")
    if strict and symmetry is not None:
        _check_canonical_symmetric(where, yaw, symmetry)
    elif strict:
        _check_canonical(where, yaw, size)
    return SceneObject(name=name, position=position, yaw=yaw, size=size, yaw_symmetry=symmetry)


def _check_canonical_symmetric(where: str, yaw: float, symmetry: int) -> None:
    if symmetry == 0 and abs(yaw) > 1e-9:
        raise DemoFileError(f"{where}.yaw: {yaw:g} rad for a part of continuous yaw symmetry; give 0 "
                            f"(docs/demo_format.md)")
    if symmetry > 0 and not -math.pi / symmetry - 1e-9 < yaw <= math.pi / symmetry + 1e-9:
        raise DemoFileError(f"{where}.yaw: {yaw:g} rad is outside (-pi/{symmetry}, pi/{symmetry}]; give the "
                            f"part's yaw modulo its symmetry (docs/demo_format.md)")


def _check_canonical(where: str, yaw: float, size: tuple) -> None:
    if not -math.pi / 2 - 1e-9 < yaw <= math.pi / 2 + 1e-9:
        raise DemoFileError(f"{where}.yaw: {yaw:g} rad is outside (-pi/2, pi/2]; give the canonical yaw "
                            f"of the box's length axis (docs/demo_format.md)")
    if size[1] > size[0] + 1e-9:
        raise DemoFileError(f"{where}.size: length {size[0]:g} < width {size[1]:g}; give length >= width "
                            f"and turn the yaw by pi/2")


def _objects(where: str, data, assembly, strict: bool = True) -> list:
    """The objects at the start: named once each, among them every part ``assembly``
    (when given) demonstrates and its base part."""
    if not isinstance(data, list) or not data or len(data) > _MAX_OBJECTS:
        raise DemoFileError(f"{where}: objects: expected a list of 1 to {_MAX_OBJECTS} objects on the table "
                            f"at the start, got {cut(data)}")
    objects = [_scene_object(f"{where}: objects[{i}]", item, strict) for i, item in enumerate(data)]
    names = [o.name for o in objects]
    twice = next((n for n in names if names.count(n) > 1), None)
    if twice is not None:
        raise DemoFileError(f"{where}: objects: {twice!r} is named twice; every object needs its own name")
    if assembly is not None:
        needed = [assembly.base] + [step.part for step in assembly.demonstrated_sequence]
        missing = [part for part in needed if part not in names]
        if missing:
            raise DemoFileError(f"{where}: objects: no {', '.join(missing)}; the assembly's demonstrated "
                                f"sequence needs {', '.join(needed)} on the table")
    return objects


def checked_header(header: dict, where: str, assembly=None) -> dict:
    """The header's values, checked: teacher, seed, rate_hz, objects (SceneObject), meta."""
    for key in _REQUIRED_KEYS:
        if key not in header:
            raise DemoFileError(f"{where}: the header has no '{key}' line (a demo has {', '.join(HEADER_KEYS)})")
    arms = header["arms"]
    if not isinstance(arms, list) or sorted(map(str, arms)) != sorted(ARMS) or len(set(map(str, arms))) != 2:
        raise DemoFileError(f"{where}: this cell has two arms ({', '.join(ARMS)}); the file records "
                            f"{cut(arms)}")
    seed = header["seed"]
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= _MAX_SEED):
        raise DemoFileError(f"{where}: seed: expected null (a real demo) or a whole number in [0, 2^63), "
                            f"got {cut(seed)}")
    meta = header.get("meta")
    if meta is not None and not isinstance(meta, dict):
        raise DemoFileError(f"{where}: meta: expected a JSON object, got {cut(meta)}")
    return {"teacher": _name(f"{where}: teacher", header["teacher"]), "seed": seed,
            "rate_hz": _number(f"{where}: rate_hz", header["rate_hz"], positive=True, bound=_MAX_RATE_HZ),
            "objects": _objects(where, header["objects"], assembly), "meta": meta or {}}


def _first(mask: np.ndarray) -> int:
    return int(np.flatnonzero(mask)[0])


def _at(where: str, first_line: int | None, row: int) -> str:
    """Where sample ``row`` is: its line in a file, else its index."""
    return f"{where}: sample {row}" if first_line is None else f"{where}: line {first_line + row}"


def check_samples(samples: np.ndarray, columns: list, rate_hz: float, where: str,
                  first_line: int | None = None) -> None:
    """Finite values, increasing time at about ``rate_hz``, unit quaternions, suction 0
    or 1 that switches at least once. ``first_line``: the file's line of the first
    sample (None: the samples are not from a file)."""
    bad = ~np.isfinite(samples)
    if bad.any():
        row, col = np.argwhere(bad)[0]
        raise DemoFileError(f"{_at(where, first_line, row)}: {columns[col]} is {samples[row, col]}")
    dt = np.diff(samples[:, 0])
    if np.any(dt <= 0):
        row = _first(dt <= 0) + 1
        raise DemoFileError(f"{_at(where, first_line, row)}: time goes backwards or stands still "
                            f"({samples[row - 1, 0]:g} s, then {samples[row, 0]:g} s)")
    interval = float(np.median(dt))
    if not 0.5 < interval * rate_hz < 2.0:
        raise DemoFileError(f"{where}: rate_hz: {rate_hz:g} Hz, but the samples are {interval:.4g} s apart "
                            f"({1 / interval:.4g} Hz); give the rate the demo was recorded at")
    for arm in ARMS:
        i = columns.index(f"{arm}_qx")
        norms = np.linalg.norm(samples[:, i: i + 4], axis=1)
        if np.any(np.abs(norms - 1) > 1e-6):
            row = _first(np.abs(norms - 1) > 1e-6)
            raise DemoFileError(f"{_at(where, first_line, row)}: the {arm} TCP quaternion has norm "
                                f"{norms[row]:.6g}; it must be a unit quaternion (qx, qy, qz, qw)")
        suction = samples[:, columns.index(f"{arm}_suction")]
        if not np.all((suction == 0) | (suction == 1)):
            row = _first((suction != 0) & (suction != 1))
            raise DemoFileError(f"{_at(where, first_line, row)}: {arm}_suction must be 0 or 1")
    switches = sum(int(np.count_nonzero(np.diff(samples[:, columns.index(f"{arm}_suction")]))) for arm in ARMS)
    if switches == 0:
        raise DemoFileError(f"{where}: the suction never switches: a demo must grasp (On) and "
                            f"release (Off) at least one part")


def stored_objects(text: str, where: str) -> list:
    """The objects a database stores as JSON (``SceneObject.to_dict`` records)."""
    try:
        return [SceneObject.from_dict(item) for item in json.loads(text)]
    except (json.JSONDecodeError, KeyError, TypeError) as err:
        raise DemoFileError(f"{where}: its objects are not a list of objects ({type(err).__name__})") from err


def check_stored_demo(demo, columns: list, where: str) -> None:
    """What learning needs of a stored demo: a positive finite rate, objects named once
    each with finite poses and positive sizes, samples as a file's must be."""
    rate = _number(f"{where}: rate_hz", demo.rate_hz, positive=True, bound=_MAX_RATE_HZ)
    _objects(where, [o.to_dict() for o in demo.objects], None, strict=False)
    check_samples(demo.samples, columns, rate, where)


def _forward(kinematics, q: np.ndarray) -> tuple:
    """TCP positions (n, 3) and quaternions (n, 4; x, y, z, w) by forward kinematics."""
    positions, quaternions = np.empty((len(q), 3)), np.empty((len(q), 4))
    for row, joints in enumerate(q):
        pose = kinematics.tcp_pose(joints)
        positions[row] = pose.translation()
        quaternion = pose.rotation().ToQuaternion()
        quaternions[row] = (quaternion.x(), quaternion.y(), quaternion.z(), quaternion.w())
    return positions, quaternions


def check_kinematics(demo, kinematics: dict, *, where: str, first_line: int | None,
                     tolerance_m: float = TCP_TOLERANCE_M, tolerance_deg: float = TCP_TOLERANCE_DEG) -> None:
    """Every sample's joints within the plant's limits, and its TCP within ``tolerance_m``
    and ``tolerance_deg`` of forward kinematics of its joints through this cell.
    ``first_line``: the file's line of the first sample (None: not from a file)."""
    for arm in ARMS:
        arm_kinematics, q, tcp = kinematics[arm], demo.joints(arm), demo.tcp(arm)
        low, high = arm_kinematics.lower - _JOINT_LIMIT_SLACK, arm_kinematics.upper + _JOINT_LIMIT_SLACK
        outside = (q < low) | (q > high)
        if outside.any():
            row, joint = np.argwhere(outside)[0]
            raise DemoFileError(
                f"{_at(where, first_line, row)}: {arm}_q{joint + 1} = {q[row, joint]:.6g} rad is outside the "
                f"joint's limits [{arm_kinematics.lower[joint]:.4g}, {arm_kinematics.upper[joint]:.4g}]")
        positions, quaternions = _forward(arm_kinematics, q)
        error = np.linalg.norm(positions - tcp[:, :3], axis=1)
        angle = np.degrees(2 * np.arccos(np.clip(np.abs(np.sum(quaternions * tcp[:, 3:], axis=1)), 0.0, 1.0)))
        for name, misfit, limit, unit, scale in (("position", error, tolerance_m, "mm", 1000.0),
                                                 ("orientation", angle, tolerance_deg, "deg", 1.0)):
            if np.any(misfit > limit):
                row = _first(misfit > limit)
                raise DemoFileError(
                    f"{_at(where, first_line, row)}: the {arm} TCP {name} is {scale * misfit[row]:.3g} {unit} "
                    f"from forward kinematics of its joints through this cell's UR10 and gripper (tolerance "
                    f"{scale * limit:g} {unit}): was it recorded with another tool or mount?")



def check_collisions(demo, directives_url: str, where: str, first_line: int | None,
                     tolerance_m: float | None = None) -> float | None:
    """Refuse a demo whose path passes deeper than ``tolerance_m`` (default
    :data:`workcell.penetration.PENETRATION_TOLERANCE_M`) into the cell's collision
    geometry: the robot into itself, the torso, the table or the other arm. Such a
    motion was made by another tool or for another cell, not by this robot. Returns the
    smallest clearance seen (m; None when nothing came within 5 cm).
    ``first_line``: the file's line of the first sample (None: not from a file)."""
    tolerance = PENETRATION_TOLERANCE_M if tolerance_m is None else tolerance_m
    joints = {arm: demo.joints(arm) for arm in ARMS}
    suction = {arm: demo.suction(arm) for arm in ARMS}
    deepest, nearest = deepest_penetration(demo.times, joints, suction, directives_url)
    if deepest is not None and -deepest.distance > tolerance:
        raise DemoFileError(
            f"{_at(where, first_line, deepest.row)} (t = {deepest.time:.3f} s): the {deepest.body_a} and the "
            f"{deepest.body_b} overlap by {-1000 * deepest.distance:.0f} mm (at most {1000 * tolerance:g} mm is "
            f"allowed): not a motion this cell's robot can make (made by another tool, or for another cell?); "
            f"record the demo again on this cell, or fix its joint angles there")
    return None if nearest is None else nearest.distance
