"""What a plan folder keeps of the bag its scene was perceived in, and the check that it
is still that bag (``lfd execute``, docs/real_camera.md): the bag's absolute path and
the SHA-256 of its files, its topics, the cell's frame, and the calibration file's path
and SHA-256."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from lfd.bag_files import BagError, bag_sha256
from lfd.rgbd_bags import SceneBag
from workcell.assembly import ARMS
from workcell.errors import clip
from workcell.reading import read_bounded
from workcell.ros2_images import CameraFrames, CameraTopics
from workcell.yaml_files import MAX_YAML_BYTES

__all__ = ["bag_record", "bag_from_record", "changed_since", "file_sha256"]

_TOPIC_FIELDS = ("depth", "depth_info", "color", "color_info", "joints", "tf_static")


def file_sha256(path) -> str:
    """The SHA-256 of a calibration file's bytes (read bounded, as it is read)."""
    return hashlib.sha256(read_bounded(path, what="calibration file", limit=MAX_YAML_BYTES, error=BagError)).hexdigest()


def bag_record(bag: SceneBag) -> dict:
    """What a plan keeps of ``bag`` (:func:`bag_from_record` reads it back)."""
    topics = {name: getattr(bag.topics, name) for name in _TOPIC_FIELDS}
    calibration = None if bag.calibration is None else {
        "path": os.path.abspath(bag.calibration), "sha256": file_sha256(bag.calibration)}
    return {"path": os.path.abspath(bag.path), "sha256": bag_sha256(bag.path),
            "topics": {**topics, "prefixes": dict(bag.topics.prefixes)}, "world": bag.camera_frames.world,
            "calibration": calibration}


def bag_from_record(record: dict, where: str) -> SceneBag:
    """The bag a plan's record names; ``where`` (the plan) in the refusal of a record lfd
    did not write."""
    try:
        topics = dict(record["topics"])
        recorded_prefixes = dict(topics.pop("prefixes"))
        prefixes = {arm: str(recorded_prefixes[arm]) for arm in ARMS}
        calibration = record.get("calibration")
        return SceneBag(Path(str(record["path"])),
                        CameraTopics(**{name: str(topics[name]) for name in _TOPIC_FIELDS}, prefixes=prefixes),
                        CameraFrames(world=str(record["world"])),
                        calibration=None if calibration is None else Path(str(calibration["path"])))
    except (KeyError, TypeError, ValueError, AttributeError) as err:
        raise BagError(f"{where}: the record of the bag the plan was made from is not as lfd writes it "
                       f"({type(err).__name__}); plan again (lfd plan --bag BAG)") from err


def changed_since(bag: SceneBag, record: dict) -> str | None:
    """What changed in ``bag`` (or its calibration file) since ``record`` was made, or
    None when nothing did."""
    now = bag_sha256(bag.path)
    if now != record.get("sha256"):
        return (f"the bag {clip(bag.path, 200)} has changed since the plan was made from it (SHA-256 now "
                f"{now[:16]}..., then {str(record.get('sha256'))[:16]}...)")
    calibration = record.get("calibration")
    if bag.calibration is not None and isinstance(calibration, dict):
        now = file_sha256(bag.calibration)
        if now != calibration.get("sha256"):
            return (f"the calibration {clip(bag.calibration, 200)} has changed since the plan was made with it "
                    f"(SHA-256 now {now[:16]}..., then {str(calibration.get('sha256'))[:16]}...)")
    return None
