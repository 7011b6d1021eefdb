"""A plan's folder: one set of files, written whole and read back only whole.

``lfd plan`` (and ``lfd run``) write, into one folder (see docs/verification_format.md):

- ``verification.json``: the verdict of every subtask, the stage times, the summary
  (scenario, model, order, the product and the digest of the scene it was verified in)
  and, once executed, what the simulator did;
- ``plan.npz``: what execution needs to check and run: each subtask's joint trajectory
  (100 Hz samples and the suction switch times), its TCP path, who moves what where,
  and the scene the plan was verified in;
- ``report.html`` (plots of every check against its limit) and, for a plan that passed,
  ``preview.html`` (the meshcat animation);
- ``manifest.json``: the format, when, and the SHA-256 of each of them.

:func:`write_plan_folder` writes the set into a folder lfd owns
(:func:`workcell.files.owned_set`): every file whole, the manifest removed first and
written last; anything else in the folder (the user's ``.git/``, notes, the learning
report beside a run's plan) is left as it is. :func:`read_plan_folder` reads a plan
folder as hostile input: every file through :mod:`workcell.reading` (no pipe, no device,
bounded sizes), the manifest's names inside the folder, ``plan.npz``'s members bounded
from the zip's headers before one is inflated, every stored number finite, every motion
of an arm of the cell. Neither trusts the stored verdict: ``lfd execute`` verifies the
stored trajectories again against the scene it is about to run in.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import re
import shutil
import zipfile
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
from numpy.lib import format as npy
from pydrake.trajectories import PiecewisePolynomial

from verify.plan import NotVerifiedError, SubtaskMotion
from verify.preview import write_preview
from verify.report import write_html_report
from verify.trajectory import ArmTrajectory
from verify.verification import VerificationParameters
from workcell.assembly import ARMS
from workcell.errors import clip
from workcell.files import claim_folder, owned_set, write_atomically
from workcell.grippers import DEFAULT_GRIPPER
from workcell.objects import SceneObject
from workcell.reading import name_inside, read_bounded

__all__ = ["PlanContext", "StoredPlan", "write_plan_folder", "read_plan_folder", "check_scenario", "FORMAT",
           "PLAN_FILES", "now", "scene_digest", "product_of"]

FORMAT = "lfd-plan 3"  # 3: the product and the scene digest in verification.json
# 3: each subtask's clearance in transit and at the approaches, the checks' parameters
# (keys added only: a reader of 2 reads 3, and lfd reads a 2 as before).
VERIFICATION_FORMAT = "lfd-verification 3"
# The names of a plan's set: a refused plan has no preview, and leaves none of the plan before.
PLAN_FILES = ("verification.json", "plan.npz", "report.html", "preview.html", "manifest.json")
_SAMPLE_DT = 0.01  # s between the stored joint samples
# What a plan's files may be (bytes): far above any plan of the cell, far below harm.
_LIMITS = {"manifest.json": 1 << 20, "verification.json": 32 << 20, "plan.npz": 128 << 20}
_PAGE_LIMIT = 512 << 20  # report.html, preview.html
_MEMBER_LIMIT = 128 << 20  # one array of plan.npz, inflated
_INFLATED_LIMIT = 512 << 20  # all of them
_MEMBER = re.compile(r"(meta|s\d{1,3}_(path|t|q|events|joint_moves|detours))\.npy")
_MAX_MOTIONS, _MAX_OBJECTS = 64, 256


def now() -> str:
    """A timestamp for the files: UTC, to the second, ISO 8601."""
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


@dataclass
class PlanContext:
    """What the plan's pages say it is: plain data the front end knows.

    Attributes
    ----------
    scenario : str
        The scene's scenario file.
    model : str
        The learned model, as a person reads it ("model 1, learned from demos 1-9").
    order : list of str
    created : str
        When the plan was made (UTC, ISO 8601).
    links : dict of label -> path
        Other pages of the same run, relative to the plan's folder.
    scene_bag : dict
        The recording the scene was perceived in (its path, its bytes' SHA-256, its
        topics: the front end's record of it), empty for the simulator's camera.
    """

    scenario: str
    model: str = ""
    order: list = field(default_factory=list)
    created: str = field(default_factory=now)
    links: dict = field(default_factory=dict)
    scene_bag: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        out = {"scenario": self.scenario, "model": self.model, "order": list(self.order), "created": self.created,
               "links": dict(self.links)}
        if self.scene_bag:  # a plan of the simulator's camera is written as before
            out["scene_bag"] = dict(self.scene_bag)
        return out

    @staticmethod
    def from_dict(data: dict) -> "PlanContext":
        return PlanContext(scenario=data["scenario"], model=data.get("model", ""), order=list(data.get("order", [])),
                           created=data.get("created", ""), links=dict(data.get("links", {})),
                           scene_bag=dict(data.get("scene_bag", {})))


@dataclass
class StoredPlan:
    """A plan folder read back: what it claims, and what execution must check and run."""

    folder: Path
    context: PlanContext
    motions: list  # SubtaskMotion, in order
    trajectories: dict  # key -> verify.trajectory.ArmTrajectory (from the stored samples)
    parts: dict  # name -> SceneObject: the scene it was verified in
    obstacles: list  # SceneObject
    verification: dict  # verification.json as written


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def scene_digest(parts: dict, obstacles: list) -> str:
    """The SHA-256 of a scene (its parts and obstacles as ``plan.npz`` stores them)."""
    scene = {"parts": {name: _record(name, obj) for name, obj in sorted(parts.items())},
             "obstacles": [_record(f"obstacle_{k}", obj) for k, obj in enumerate(obstacles)]}
    return _sha256(json.dumps(scene, sort_keys=True).encode())


def product_of(assembly) -> dict:
    """What a plan is a plan of: its catalogue's parts (size, mass, shape), base and goal,
    with their SHA-256."""
    parts = {name: {"size": [round(float(v), 9) for v in spec.size], "mass": round(float(spec.mass), 9),
                    "shape": spec.shape} for name, spec in sorted(assembly.parts.items())}
    goal = {name: [round(float(v), 9) for v in X.GetAsMatrix4().ravel()] for name, X in sorted(assembly.goal.items())}
    product = {"base": assembly.base, "parts": parts, "goal": goal}
    return {"base": assembly.base, "parts": sorted(parts), "sha256": _sha256(json.dumps(product, sort_keys=True)
                                                                             .encode())}


def write_plan_folder(out, plan, context: PlanContext, execution: dict | None = None,
                      figures: dict | None = None) -> list:
    """Write the plan's set of files into ``out`` as one set; their paths.

    ``plan`` is a :class:`verify.plan.ScenePlan` with its scene (the motions planned, the
    parts and obstacles they were verified in, the scenario and the kinematics);
    ``context`` what its pages say it is; ``execution`` what the simulator did (once
    executed). A preview already in ``out`` for the same plan is kept, not made again,
    and so are the report's figures kept in ``figures``
    (:func:`verify.report.write_html_report`). ``out`` is a folder lfd owns, or new, or
    empty (:func:`workcell.files.owned_set`).
    """
    scene = plan.scene
    scenario = scene.scenario
    out = Path(out)
    names = ["verification.json", "plan.npz", "report.html"] + (["preview.html"] if plan.passed else [])
    purpose = "planned" if execution is None else "executed"
    with owned_set(out, what="plan folder", last="manifest.json", purpose=purpose,
                   expect=PLAN_FILES) as folder:
        _write_json(folder / "verification.json",
                    _verification(plan, scenario, context=context, execution=execution, parts=scene.parts,
                                                                obstacles=scene.obstacles))
        write_atomically(folder / "plan.npz", _plan_arrays(plan, scene.motions, scene.parts, scene.obstacles,
                                                           scenario.source))
        write_html_report(plan, scene.kinematics, folder / "report.html", context=context, execution=execution,
                          figures=figures)
        if plan.passed:
            if execution is not None and claim_folder(out, what="plan folder").owns("preview.html"):
                shutil.copyfile(out / "preview.html", folder / "preview.html")
            else:
                write_preview(scenario, plan, folder / "preview.html", context)
        manifest = {"format": FORMAT, "created": now(), "passed": plan.passed,
                    "files_sha256": {name: _file_sha256(folder / name) for name in names}}
        _write_json(folder / "manifest.json", manifest)
    return [out / name for name in names + ["manifest.json"]]


def _file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as file:
        while chunk := file.read(1 << 20):
            digest.update(chunk)
    return digest.hexdigest()


def _write_json(path: Path, data: dict) -> Path:
    return write_atomically(path, json.dumps(data, indent=2) + "\n")


def _verification(plan, scenario, *, context: PlanContext, execution: dict | None, parts: dict,
                  obstacles: list) -> dict:
    out = {"format": VERIFICATION_FORMAT, "created": now(), **context.to_dict(), **plan.to_dict(),
           "checks": VerificationParameters().to_dict(),
           "scenario": scenario.source, "product": product_of(scenario.assembly), "gripper": scenario.gripper.name,
           "scene_sha256": scene_digest(parts, obstacles)}
    if execution is not None:
        out["executed"] = now()
        out["execution"] = execution
    return out


def _plan_arrays(plan, motions: list, parts: dict, obstacles: list, scenario_source: str) -> bytes:
    meta = {"format": FORMAT, "scenario": scenario_source, "order": list(plan.order),
            "motions": [{"key": m.key, "arm": m.arm, "pick": m.pick, "place": m.place, "relation": m.relation,
                         "ee_on": int(m.ee_on), "ee_off": int(m.ee_off), "placement": list(m.placement),
                         "set_down": m.set_down}
                        for m in motions],
            "parts": {name: _record(name, obj) for name, obj in parts.items()},
            "obstacles": [_record(f"obstacle_{k}", obj) for k, obj in enumerate(obstacles)]}
    arrays = {"meta": np.array(json.dumps(meta))}
    for k, (m, s) in enumerate(zip(motions, plan.subtasks)):
        arrays[f"s{k}_path"] = np.asarray(m.path, dtype=float)
        if s.trajectory is None:
            continue
        times = np.linspace(0, s.trajectory.end_time, max(2, int(s.trajectory.end_time / _SAMPLE_DT) + 1))
        arrays[f"s{k}_t"] = times
        arrays[f"s{k}_q"] = np.array([s.trajectory.trajectory.value(t).ravel() for t in times])
        arrays[f"s{k}_events"] = np.array([s.trajectory.grasp_time, s.trajectory.release_time])
        arrays[f"s{k}_joint_moves"] = np.array(s.trajectory.joint_moves, dtype=float).reshape(-1, 2)
        if s.trajectory.detours:  # written only where the whole-arm step left the path
            arrays[f"s{k}_detours"] = np.array(s.trajectory.detours, dtype=float).reshape(-1, 2)
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)  # type: ignore[arg-type]  # numpy's stub: **arrays could reach allow_pickle
    return buffer.getvalue()


def _record(name: str, obj) -> dict:
    out = {"name": name, "position": [float(v) for v in obj.position], "yaw": float(obj.yaw),
           "size": [float(v) for v in obj.size]}
    seen_from = getattr(obj, "seen_from", None)
    if seen_from is not None:  # an obstacle hides what lies beyond it from there
        out["seen_from"] = [float(v) for v in seen_from]
    return out


# -- reading a plan folder: hostile input ------------------------------------------------------

class _Bad(ValueError):
    """A stored value that is not as lfd writes it (the message names where)."""


def _no_constant(name: str):
    raise _Bad(f"holds {name}, not a finite number")


def _json(data: bytes):
    return json.loads(data.decode("utf-8"), parse_constant=_no_constant)


def _read(out: Path, name: str, limit: int) -> bytes:
    path = name_inside(out, name, what="file", error=NotVerifiedError)
    return read_bounded(path, what=f"plan's {name}", limit=limit, error=NotVerifiedError,
                        too_large="not a file of a plan lfd wrote; plan again")


def _incomplete(out: Path) -> bool:
    """Whether the folder holds parts of a plan without its manifest."""
    return any((out / name).exists() for name in PLAN_FILES) or any(out.glob(".lfd-staging-*"))


def _check_manifest(out: Path) -> dict:
    """The bytes of plan.npz and verification.json, once every file is the set the
    manifest lists (each read once: the bytes checked are the bytes parsed)."""
    manifest_path = out / "manifest.json"
    try:
        manifest_path.lstat()
    except FileNotFoundError:
        if _incomplete(out):
            raise NotVerifiedError(f"{out}: the plan there is being written or incomplete (no manifest.json): "
                                   f"plan again (lfd plan --out {out}), or wait for the plan being made") from None
        raise NotVerifiedError(f"{out}: no plan there (no manifest.json); run 'lfd plan --out {out}' first") from None
    except OSError as err:
        raise NotVerifiedError(f"{out}: cannot read the plan folder: {err.strerror}") from None
    raw = _read(out, "manifest.json", _LIMITS["manifest.json"])
    try:
        manifest = _json(raw)
        digests = manifest["files_sha256"]
        if not isinstance(digests, dict) or not all(isinstance(d, str) for d in digests.values()):
            raise TypeError("files_sha256 is not a mapping of names to digests")
    except (ValueError, UnicodeDecodeError, KeyError, TypeError) as err:
        raise NotVerifiedError(f"{manifest_path}: not a plan manifest ({clip(err)}); plan again") from err
    if manifest.get("format") != FORMAT:
        raise NotVerifiedError(f"{manifest_path}: format {clip(manifest.get('format'))}, this lfd reads {FORMAT!r}; "
                               f"plan again")
    for name in ("plan.npz", "verification.json"):
        if name not in digests:
            raise NotVerifiedError(f"{manifest_path}: lists no {name}; the folder does not hold one verified plan; "
                                   f"plan again")
    if len(digests) > len(PLAN_FILES):
        raise NotVerifiedError(f"{manifest_path}: lists {len(digests)} files, a plan has at most "
                               f"{len(PLAN_FILES) - 1}; plan again")
    kept = {}
    for name, digest in digests.items():
        try:
            path = name_inside(out, name, what="manifest's file", error=NotVerifiedError)
            present = path.exists() or path.is_symlink()
        except (OSError, RuntimeError) as err:  # a name too long, a link that loops
            raise NotVerifiedError(f"{manifest_path}: lists {clip(name)}, which cannot be read "
                                   f"({getattr(err, 'strerror', None) or err}); plan again") from None
        if not present:
            raise NotVerifiedError(f"{path} is missing: the folder does not hold one verified plan (being written "
                                   f"or incomplete); plan again")
        data = _read(out, name, _LIMITS.get(name, _PAGE_LIMIT))
        if _sha256(data) != digest:
            raise NotVerifiedError(f"{path} is not the file that was verified (it changed since, or is being "
                                   f"written): the folder does not hold one verified plan; plan again")
        if name in ("plan.npz", "verification.json"):
            kept[name] = data
    return kept


def _npz(data: bytes) -> dict:
    """The arrays of ``plan.npz``: each member's name, type and size checked from the
    zip's headers and the array's own header before it is inflated."""
    try:
        archive = zipfile.ZipFile(io.BytesIO(data))
    except (zipfile.BadZipFile, ValueError, OSError, EOFError) as err:
        raise _Bad(f"not a zip archive ({clip(err)})") from None
    with archive:
        members = archive.infolist()
        if len(members) > 1 + 5 * _MAX_MOTIONS:
            raise _Bad(f"{len(members)} members, more than a plan holds")
        names = [m.filename for m in members]
        if len(set(names)) != len(names):
            raise _Bad("a member twice")
        total = 0
        for member in members:
            if not _MEMBER.fullmatch(member.filename):
                raise _Bad(f"a member {clip(member.filename)} that no plan holds")
            if member.file_size > _MEMBER_LIMIT:
                raise _Bad(f"{member.filename} inflates to {member.file_size >> 20} MiB, more than "
                           f"{_MEMBER_LIMIT >> 20} MiB (a zip bomb?)")
            total += member.file_size
        if total > _INFLATED_LIMIT:
            raise _Bad(f"its members inflate to {total >> 20} MiB, more than {_INFLATED_LIMIT >> 20} MiB (a zip bomb?)")
        return {m.filename[:-4]: _member(archive, m) for m in members}


def _member(archive: zipfile.ZipFile, member: zipfile.ZipInfo) -> np.ndarray:
    name = member.filename
    try:
        with archive.open(member) as file:
            version = npy.read_magic(file)
            reader = {(1, 0): npy.read_array_header_1_0, (2, 0): npy.read_array_header_2_0}.get(version)
            if reader is None:
                raise _Bad(f"{name}: .npy version {version}")
            shape, fortran, dtype = reader(file)
            if dtype.hasobject or dtype.kind not in ("f", "U") or (dtype.kind == "U") != (name == "meta.npy"):
                raise _Bad(f"{name}: holds {dtype}, not the numbers lfd stores")
            if math.prod(shape) * dtype.itemsize != member.file_size - file.tell():
                raise _Bad(f"{name}: its header's shape {shape} is not the member's size")
            count = math.prod(shape)
            array = np.frombuffer(file.read(count * dtype.itemsize), dtype=dtype, count=count).copy()
            return array.reshape(shape, order="F" if fortran else "C")
    except _Bad:
        raise
    except (zipfile.BadZipFile, ValueError, OSError, EOFError, RuntimeError, NotImplementedError) as err:
        raise _Bad(f"{name}: {type(err).__name__}: {clip(err)}") from None


def _finite(array: np.ndarray, what: str, shape: tuple) -> np.ndarray:
    """``array`` as floats of ``shape`` (None: any length there), every value finite."""
    if array.dtype.kind != "f" or array.ndim != len(shape) or any(
            n is not None and a != n for a, n in zip(array.shape, shape)):
        raise _Bad(f"{what} has shape {array.shape}, not {tuple('n' if n is None else n for n in shape)}")
    if not np.all(np.isfinite(array)):
        raise _Bad(f"{what} holds NaN or infinite values")
    return np.asarray(array, dtype=float)


def _number(value, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise _Bad(f"{what} is {clip(value)}, not a finite number")
    return float(value)


def _object(record, what: str) -> SceneObject:
    if not isinstance(record, dict) or not isinstance(record.get("name"), str):
        raise _Bad(f"{what} is not an object record")
    position, size = record.get("position"), record.get("size")
    if not isinstance(position, list) or len(position) != 3 or not isinstance(size, list) or len(size) != 3:
        raise _Bad(f"{what}: position and size are three numbers each")
    position = [_number(v, f"{what}'s position") for v in position]
    size = [_number(v, f"{what}'s size") for v in size]
    if min(size) <= 0:
        raise _Bad(f"{what}'s size {size} is not positive")
    _number(record.get("yaw"), f"{what}'s yaw")
    symmetry = record.get("yaw_symmetry")
    if symmetry is not None and (not isinstance(symmetry, int) or isinstance(symmetry, bool) or symmetry < 0):
        raise _Bad(f"{what}'s yaw_symmetry is {clip(symmetry)}")
    seen_from = record.get("seen_from")
    if seen_from is not None:
        if not isinstance(seen_from, list) or len(seen_from) != 3:
            raise _Bad(f"{what}: seen_from is three numbers (the camera's place, m)")
        if _number(seen_from[2], f"{what}'s seen_from") <= position[2] + size[2] / 2:
            raise _Bad(f"{what}: seen from {seen_from}, not above its top; a camera looks down on the table")
        for v in seen_from[:2]:
            _number(v, f"{what}'s seen_from")
    return SceneObject.from_dict(record)


def _motion(m, k: int, arrays: dict, parts: dict) -> SubtaskMotion:
    if not isinstance(m, dict):
        raise _Bad(f"motion {k} is not a record")
    for name in ("key", "arm", "pick", "place", "relation"):
        if not isinstance(m.get(name), str) or not m[name] or len(m[name]) > 100:
            raise _Bad(f"motion {k}'s {name} is {clip(m.get(name))}")
    if m["arm"] not in ARMS:
        raise _Bad(f"motion {m['key']} names the arm {clip(m['arm'])}; the cell's arms are {' and '.join(ARMS)}")
    for name in ("pick", "place"):
        if m[name] not in parts:
            raise _Bad(f"motion {m['key']}'s {name} {clip(m[name])} is no part of the stored scene")
    if f"s{k}_path" not in arrays:
        raise _Bad(f"motion {m['key']} has no stored path (s{k}_path)")
    path = _finite(arrays[f"s{k}_path"], f"s{k}_path", (None, 8))
    steps = len(path)
    for name in ("ee_on", "ee_off"):
        if not isinstance(m.get(name), int) or isinstance(m[name], bool) or not 0 <= m[name] < steps:
            raise _Bad(f"motion {m['key']}'s {name} is {clip(m.get(name))}, not a step of its path")
    placement = m.get("placement", [])
    if not isinstance(placement, list) or len(placement) not in (0, 4):
        raise _Bad(f"motion {m['key']}'s placement is not (x, y, z, yaw)")
    set_down = m.get("set_down", False)
    if not isinstance(set_down, bool):
        raise _Bad(f"motion {m['key']}'s set_down is {clip(set_down)}, not true or false")
    return SubtaskMotion(key=m["key"], arm=m["arm"], pick=m["pick"], place=m["place"], relation=m["relation"],
                         path=path, ee_on=m["ee_on"], ee_off=m["ee_off"],
                         placement=tuple(_number(v, f"motion {m['key']}'s placement") for v in placement),
                         set_down=set_down)


def _trajectory(k: int, arm: str, arrays: dict):
    if f"s{k}_q" not in arrays:
        return "no joint trajectory was found when it was planned"
    times = _finite(arrays.get(f"s{k}_t", np.empty(0)), f"s{k}_t", (None,))
    q = _finite(arrays[f"s{k}_q"], f"s{k}_q", (len(times), 6))
    if len(times) < 2 or not np.all(np.diff(times) > 0):
        raise _Bad(f"s{k}_t: not two or more increasing times")
    events = _finite(arrays.get(f"s{k}_events", np.empty(0)), f"s{k}_events", (2,))
    if not times[0] <= events[0] <= events[1] <= times[-1]:
        raise _Bad(f"s{k}_events: the grasp and release at {events.tolist()} s lie outside the trajectory")
    moves = _finite(arrays.get(f"s{k}_joint_moves", np.empty((0, 2))), f"s{k}_joint_moves", (None, 2))
    detours = _finite(arrays.get(f"s{k}_detours", np.empty((0, 2))), f"s{k}_detours", (None, 2))
    trajectory = PiecewisePolynomial.CubicShapePreserving(times, q.T, True)  # type: ignore[call-overload]  # pydrake's stub lacks the (vector, matrix) overload
    return ArmTrajectory(arm, trajectory, float(events[0]), float(events[1]), np.array([]), np.empty((0, 6)),
                         joint_moves=tuple((float(a), float(b)) for a, b in moves),
                         detours=tuple((float(a), float(b)) for a, b in detours))


def _read_plan_arrays(data: bytes) -> tuple:
    """(motions, trajectories by key, parts, obstacles, meta) from a plan's ``plan.npz``."""
    arrays = _npz(data)
    if "meta" not in arrays or arrays["meta"].shape != ():
        raise _Bad("no meta record")
    meta = _json(str(arrays["meta"][()]).encode())
    if not isinstance(meta, dict) or not isinstance(meta.get("motions"), list) or not isinstance(
            meta.get("parts"), dict) or not isinstance(meta.get("obstacles"), list):
        raise _Bad("meta holds no motions, parts and obstacles")
    if not meta["motions"]:
        raise _Bad("it holds no motions: a plan with nothing to do vouches for nothing")
    if len(meta["motions"]) > _MAX_MOTIONS or len(meta["parts"]) > _MAX_OBJECTS or \
            len(meta["obstacles"]) > _MAX_OBJECTS:
        raise _Bad("more motions, parts or obstacles than a plan of the cell holds")
    parts = {name: _object(r, f"part {clip(name)}") for name, r in meta["parts"].items()}
    obstacles = [_object(r, f"obstacle {k}") for k, r in enumerate(meta["obstacles"])]
    motions, trajectories = [], {}
    for k, m in enumerate(meta["motions"]):
        motion = _motion(m, k, arrays, parts)
        if motion.key in trajectories:
            raise _Bad(f"motion {motion.key} twice")
        motions.append(motion)
        trajectories[motion.key] = _trajectory(k, motion.arm, arrays)
    return motions, trajectories, parts, obstacles, meta


def _context(verification) -> PlanContext:
    if not isinstance(verification, dict):
        raise _Bad("not a record")
    for name in ("scenario", "model", "created"):
        if not isinstance(verification.get(name, ""), str):
            raise _Bad(f"{name} is not text")
    if not isinstance(verification.get("scenario"), str) or not verification["scenario"]:
        raise _Bad("names no scenario")
    if not isinstance(verification.get("order", []), list) or not isinstance(verification.get("links", {}), dict) \
            or not isinstance(verification.get("scene_bag", {}), dict):
        raise _Bad("order or links is not as lfd writes it")
    if not isinstance(verification.get("subtasks", []), list) or not all(
            isinstance(s, dict) and isinstance(s.get("key"), str) for s in verification.get("subtasks", [])):
        raise _Bad("subtasks is not a list of records with their keys")
    return PlanContext.from_dict(verification)


def read_plan_folder(out) -> StoredPlan:
    """The plan in ``out``, once its files are the set its manifest lists.

    Raises
    ------
    NotVerifiedError
        No plan there, or one being written or left incomplete, or files that are not
        the ones verified (changed, missing, or from two different plans), or files that
        digest right and still do not read as lfd wrote them (a value that is NaN or
        infinite, an arm the cell does not have, a zip member too large, a pipe).
    """
    out = Path(out)
    files = _check_manifest(out)
    try:
        motions, trajectories, parts, obstacles, meta = _read_plan_arrays(files["plan.npz"])
    except (_Bad, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise NotVerifiedError(f"{out / 'plan.npz'}: not a plan lfd wrote: {clip(err, 300)}; plan again") from None
    except Exception as err:  # numpy, zipfile, Drake: a file lfd did not write as it is
        raise NotVerifiedError(f"{out / 'plan.npz'}: not a plan lfd wrote ({type(err).__name__}: "
                               f"{clip(err, 200)}); plan again") from err
    try:
        verification = _json(files["verification.json"])
        context = _context(verification)
    except (_Bad, ValueError, UnicodeDecodeError, KeyError, TypeError) as err:
        raise NotVerifiedError(f"{out / 'verification.json'}: not a verification report lfd wrote "
                               f"({type(err).__name__}: {clip(err, 200)}); plan again") from None
    stored = StoredPlan(folder=out, context=context, motions=motions, trajectories=trajectories, parts=parts,
                        obstacles=obstacles, verification=verification)
    _check_scene(stored)
    return stored


def _check_scene(stored: StoredPlan) -> None:
    """The scene stored in plan.npz must be the one the plan was verified in."""
    recorded = stored.verification.get("scene_sha256")
    if recorded != scene_digest(stored.parts, stored.obstacles):
        what = "records no scene digest" if recorded is None else "records another scene"
        raise NotVerifiedError(f"{stored.folder / 'plan.npz'}: its stored scene ({len(stored.parts)} parts, "
                               f"{len(stored.obstacles)} obstacles) is not the scene the plan was verified in "
                               f"(verification.json {what}); plan again")


def check_scenario(stored: StoredPlan, scenario) -> None:
    """Refuse a scenario that is not of the plan's product (its catalogue's parts, base
    and goal must be the ones the plan was made for) or whose arms carry another gripper."""
    recorded = stored.verification.get("product")
    product = product_of(scenario.assembly)
    if not isinstance(recorded, dict) or recorded.get("sha256") != product["sha256"]:
        theirs = ", ".join(map(str, recorded.get("parts", []))) if isinstance(recorded, dict) else "not recorded"
        raise NotVerifiedError(f"{scenario.source}: its catalogue (parts {', '.join(product['parts'])}) is not the "
                               f"product the plan in {stored.folder} was made for (parts {clip(theirs, 200)}), or "
                               f"the catalogue changed since: plan again with this scenario")
    # A plan from before grippers were named was made for the round cup.
    gripper = stored.verification.get("gripper", DEFAULT_GRIPPER)
    if gripper != scenario.gripper.name:
        raise NotVerifiedError(f"{scenario.source}: its arms carry the {scenario.gripper.name} gripper, but the plan "
                               f"in {stored.folder} was verified for the {clip(gripper, 60)} gripper: plan again "
                               f"with this scenario")
    missing = sorted({m.pick for m in stored.motions} - set(product["parts"]))
    if missing:
        raise NotVerifiedError(f"{scenario.source}: its catalogue has no {', '.join(missing)}, which the plan "
                               f"moves; plan again with this scenario")
