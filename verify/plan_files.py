"""A plan's folder: one set of files, written whole and read back only whole.

``lfd plan`` (and ``lfd run``) write, into one folder (see docs/verification_format.md):

- ``verification.json``: the verdict of every subtask, the stage times, the summary
  (scenario, model, order) and, once executed, what the simulator did;
- ``plan.npz``: what execution needs to check and run: each subtask's joint trajectory
  (100 Hz samples and the suction switch times), its TCP path, who moves what where,
  and the scene the plan was verified in;
- ``report.html`` (plots of every check against its limit) and, for a plan that passed,
  ``preview.html`` (the meshcat animation);
- ``manifest.json``: the format, when, and the SHA-256 of each of them.

:func:`write_plan_folder` builds the set in a fresh folder that then takes the old
one's place in one step (:func:`workcell.files.replaced_folder`), so a re-plan killed
half way leaves the old plan whole. :func:`read_plan_folder` refuses a folder whose files
do not match their manifest. Neither trusts the stored verdict: ``lfd execute`` verifies
the stored trajectories again against the scene it is about to run in.
"""

from __future__ import annotations

import hashlib
import io
import json
import shutil
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from verify.plan import NotVerifiedError, SubtaskMotion
from workcell.files import replaced_folder, write_atomically
from workcell.objects import SceneObject

__all__ = ["PlanContext", "StoredPlan", "write_plan_folder", "read_plan_folder", "FORMAT", "now"]

FORMAT = "lfd-plan 2"
# The names of a plan's set: a refused plan has no preview, and leaves none of the plan before.
_OWNED = ("verification.json", "plan.npz", "report.html", "preview.html", "manifest.json")
_SAMPLE_DT = 0.01  # s between the stored joint samples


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
    """

    scenario: str
    model: str = ""
    order: list = field(default_factory=list)
    created: str = field(default_factory=now)
    links: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"scenario": self.scenario, "model": self.model, "order": list(self.order), "created": self.created,
                "links": dict(self.links)}

    @staticmethod
    def from_dict(data: dict) -> "PlanContext":
        return PlanContext(scenario=data["scenario"], model=data.get("model", ""), order=list(data.get("order", [])),
                           created=data.get("created", ""), links=dict(data.get("links", {})))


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


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def write_plan_folder(out, plan, scenario, kinematics: dict, context: PlanContext, motions: list, parts: dict,
                      obstacles: list, execution: dict | None = None, figures: dict | None = None) -> list:
    """Write the plan's set of files into ``out`` as one set; their paths.

    ``motions`` are the SubtaskMotion records planned, ``parts`` and ``obstacles`` the
    scene they were verified in; ``execution`` what the simulator did (once executed).
    A preview already in ``out`` for the same plan is kept, not made again, and so are
    the report's figures kept in ``figures`` (:func:`verify.report.write_html_report`).
    """
    from verify.preview import write_preview
    from verify.report import write_html_report

    out = Path(out)
    names = ["verification.json", "plan.npz", "report.html"] + (["preview.html"] if plan.passed else [])
    with replaced_folder(out, owned=_OWNED) as folder:
        _write_json(folder / "verification.json", _verification(plan, scenario, context, execution))
        write_atomically(folder / "plan.npz", _plan_arrays(plan, motions, parts, obstacles, scenario.source))
        write_html_report(plan, kinematics, folder / "report.html", context, execution, figures=figures)
        if plan.passed:
            kept = out / "preview.html"
            if execution is not None and kept.is_file():
                shutil.copy2(kept, folder / "preview.html")
            else:
                write_preview(scenario, plan, folder / "preview.html", context)
        manifest = {"format": FORMAT, "created": now(), "passed": plan.passed,
                    "files_sha256": {name: _sha256(folder / name) for name in names}}
        _write_json(folder / "manifest.json", manifest)
    return [out / name for name in names + ["manifest.json"]]


def _write_json(path: Path, data: dict) -> Path:
    return write_atomically(path, json.dumps(data, indent=2) + "\n")


def _verification(plan, scenario, context: PlanContext, execution: dict | None) -> dict:
    out = {"format": "lfd-verification 2", "created": now(), **context.to_dict(), **plan.to_dict(),
           "scenario": scenario.source}
    if execution is not None:
        out["executed"] = now()
        out["execution"] = execution
    return out


def _plan_arrays(plan, motions: list, parts: dict, obstacles: list, scenario_source: str) -> bytes:
    meta = {"format": FORMAT, "scenario": scenario_source, "order": list(plan.order),
            "motions": [{"key": m.key, "arm": m.arm, "pick": m.pick, "place": m.place, "relation": m.relation,
                         "ee_on": int(m.ee_on), "ee_off": int(m.ee_off), "placement": list(m.placement)}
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
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
    return buffer.getvalue()


def _record(name: str, obj) -> dict:
    return {"name": name, "position": [float(v) for v in obj.position], "yaw": float(obj.yaw),
            "size": [float(v) for v in obj.size]}


def _check_manifest(out: Path) -> None:
    """Refuse a folder whose files are not the set its manifest lists."""
    manifest_path = out / "manifest.json"
    if not manifest_path.is_file():
        raise NotVerifiedError(f"{out}: no plan there (no manifest.json); run 'lfd plan --out {out}' first")
    try:
        manifest = json.loads(manifest_path.read_text())
        digests = manifest["files_sha256"]
        if not isinstance(digests, dict):
            raise TypeError("files_sha256 is not a mapping")
    except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError) as err:
        raise NotVerifiedError(f"{manifest_path}: not a plan manifest ({err}); plan again") from err
    if manifest.get("format") != FORMAT:
        raise NotVerifiedError(f"{manifest_path}: format {manifest.get('format')!r}, this lfd reads {FORMAT!r}; "
                               f"plan again")
    for name in ("plan.npz", "verification.json"):
        if name not in digests:
            raise NotVerifiedError(f"{manifest_path}: lists no {name}; the folder does not hold one verified plan; "
                                   f"plan again")
    for name, digest in digests.items():
        path = out / str(name)
        if not path.is_file() or _sha256(path) != digest:
            what = "is missing" if not path.is_file() else "is not the file that was verified (it changed since)"
            raise NotVerifiedError(f"{path} {what}: the folder does not hold one verified plan; plan again")


def _read_plan_arrays(path: Path) -> tuple:
    """(motions, trajectories by key, meta) from a plan's ``plan.npz``."""
    from pydrake.trajectories import PiecewisePolynomial

    from verify.trajectory import ArmTrajectory

    with np.load(path) as data:
        meta = json.loads(str(data["meta"]))
        motions, trajectories = [], {}
        for k, m in enumerate(meta["motions"]):
            motions.append(SubtaskMotion(key=m["key"], arm=m["arm"], pick=m["pick"], place=m["place"],
                                         relation=m["relation"], path=data[f"s{k}_path"], ee_on=m["ee_on"],
                                         ee_off=m["ee_off"], placement=tuple(m["placement"])))
            if f"s{k}_q" in data:
                trajectory = PiecewisePolynomial.CubicShapePreserving(data[f"s{k}_t"], data[f"s{k}_q"].T, True)
                grasp, release = (float(x) for x in data[f"s{k}_events"])
                moves = data[f"s{k}_joint_moves"] if f"s{k}_joint_moves" in data else np.empty((0, 2))
                trajectories[m["key"]] = ArmTrajectory(m["arm"], trajectory, grasp, release, np.array([]),
                                                       np.empty((0, 6)),
                                                       joint_moves=tuple((float(a), float(b)) for a, b in moves))
            else:
                trajectories[m["key"]] = "no joint trajectory was found when it was planned"
    return motions, trajectories, meta


def read_plan_folder(out) -> StoredPlan:
    """The plan in ``out``, once its files are the set its manifest lists.

    Raises
    ------
    NotVerifiedError
        No plan there, or files that are not the ones verified (changed, missing, or
        from two different plans), or files that digest right and still do not read
        as lfd wrote them.
    """
    out = Path(out)
    _check_manifest(out)
    try:
        motions, trajectories, meta = _read_plan_arrays(out / "plan.npz")
        parts = {n: SceneObject.from_dict(r) for n, r in meta["parts"].items()}
        obstacles = [SceneObject.from_dict(r) for r in meta["obstacles"]]
    except Exception as err:  # numpy, zipfile, json, Drake: a file lfd did not write as it is
        raise NotVerifiedError(f"{out / 'plan.npz'}: not a plan lfd wrote ({type(err).__name__}: "
                               f"{str(err)[:200]}); plan again") from err
    try:
        verification = json.loads((out / "verification.json").read_text())
        context = PlanContext.from_dict(verification)
    except Exception as err:
        raise NotVerifiedError(f"{out / 'verification.json'}: not a verification report lfd wrote "
                               f"({type(err).__name__}: {str(err)[:200]}); plan again") from err
    return StoredPlan(folder=out, context=context, motions=motions, trajectories=trajectories, parts=parts,
                      obstacles=obstacles, verification=verification)
