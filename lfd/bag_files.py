"""Opening a rosbag2 a user names, for every reader of bags (:mod:`lfd.bags`, a demo;
:mod:`lfd.rgbd_bags`, a scene's picture).

Before rosbags opens anything, every file of the bag it would open (the path given,
metadata.yaml and the storage files it lists) must be a regular file (a named pipe, a
device or a folder is named as such and never opened) of bounded size
(:data:`MAX_METADATA_BYTES`, :data:`MAX_STORAGE_BYTES`). A damaged or cut bag is named
so; a topic missing or of another type is refused with the topics the bag holds; a
message that cannot be read names its topic. Each refusal is a :class:`BagError`.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path, PurePath

import yaml
from rosbags.rosbag2 import Reader

from workcell.errors import UserError, clip, cut
from workcell.reading import read_bounded, regular_file
from workcell.ros2_types import typestore

__all__ = ["BagError", "open_bag", "topic_connections", "raw_messages", "deserialized", "bag_sha256", "MAX_METADATA_BYTES",
           "MAX_STORAGE_BYTES"]

MAX_METADATA_BYTES = 1 << 20  # metadata.yaml, which rosbags reads whole: a few KiB for any recording
MAX_STORAGE_BYTES = 8 << 30  # one .db3 or .mcap file: an hour of the driver's topics is well under 1 GiB
_STORAGE_SUFFIXES = (".db3", ".mcap", ".zstd")
_BAG = "rosbag2 (the folder 'ros2 bag record' wrote, or its .db3 or .mcap file)"


class BagError(UserError):
    """A rosbag2 that cannot be read as asked (a demo, a scene's picture); the message
    names the problem and the fix."""


def open_bag(path: Path):
    """The bag's rosbags Reader, opened."""
    where = clip(path, 200)
    if not path.exists():
        raise BagError(f"{where}: no such file or folder; give the folder 'ros2 bag record' wrote")
    _check_files(path)
    try:
        reader = Reader(path)
        reader.open()
    except Exception as err:  # rosbags, sqlite, mcap, YAML: a folder or file rosbags cannot read
        looks_like_one = (path / "metadata.yaml").is_file() if path.is_dir() else path.suffix in _STORAGE_SUFFIXES
        fix = ("the bag is damaged or cut short (copied while 'ros2 bag record' was still writing?): copy it again "
               "from the recording computer, or record again" if looks_like_one else
               "give the folder 'ros2 bag record' wrote (its metadata.yaml and .db3 or .mcap files)")
        raise BagError(f"{where}: not a rosbag2 lfd can read ({type(err).__name__}: {cut(str(err), 160)}); "
                       f"{fix}") from err
    return reader


def _check_files(path: Path) -> None:
    """Every file of the bag rosbags would open is a regular file of bounded size: a
    named pipe, a device or a folder in its place is named as such and never opened
    (rosbags would wait on a pipe for ever and read a device without end)."""
    if not path.is_dir():
        _check_storage_file(path)
        return
    metadata = path / "metadata.yaml"
    names = []
    if metadata.exists() or metadata.is_symlink():
        raw = read_bounded(metadata, what=f"bag's metadata.yaml; give the {_BAG}", limit=MAX_METADATA_BYTES,
                           error=BagError, too_large="not the metadata.yaml 'ros2 bag record' writes (a few "
                                                     "KiB); give the folder it wrote")
        names = _listed_files(raw)
    with os.scandir(path) as entries:
        names += [e.name for e in entries if e.name.endswith(_STORAGE_SUFFIXES)]
    for name in dict.fromkeys(names):
        member = path / name
        if member.exists() or member.is_symlink():
            _check_storage_file(member)


def _listed_files(raw: bytes) -> list:
    """The file names metadata.yaml lists (``relative_file_paths``), as rosbags takes
    them (the last part of each); none when it cannot be read (rosbags then says why)."""
    try:
        data = yaml.safe_load(raw)
        listed = data["rosbag2_bagfile_information"]["relative_file_paths"]
    except Exception:  # not YAML, not a bag's metadata: rosbags' own refusal names it
        return []
    if not isinstance(listed, list):
        return []
    return [PurePath(x).name for x in listed if isinstance(x, str) and PurePath(x).name]


def _check_storage_file(path: Path) -> None:
    regular_file(path, what=_BAG, error=BagError)
    size = path.stat().st_size
    if size > MAX_STORAGE_BYTES:
        raise BagError(f"{clip(path, 200)}: {size / (1 << 30):.3g} GiB, larger than the "
                       f"{MAX_STORAGE_BYTES >> 30} GiB lfd reads of one bag file (an hour of the driver's "
                       f"topics is under 1 GiB); record the demo alone ('ros2 bag record' of the joint states and "
                       f"IO topics) or split the bag ('ros2 bag convert')")


def bag_sha256(path: Path) -> str:
    """The SHA-256 of a bag's bytes: of its one storage file, or of the regular files of
    its folder (metadata.yaml and the storage files), each name with its bytes, in name
    order. Raises BagError for a path that is no bag's."""
    path = Path(path)
    _check_files(path)
    digest = hashlib.sha256()
    members = [path] if not path.is_dir() else sorted(
        p for p in path.iterdir() if p.name == "metadata.yaml" or p.name.endswith(_STORAGE_SUFFIXES))
    for member in members:
        digest.update(member.name.encode() + b"\0")
        with open(regular_file(member, what=_BAG, error=BagError), "rb") as file:
            while block := file.read(1 << 20):
                digest.update(block)
    return digest.hexdigest()


def topic_connections(reader, topic: str, msgtype: str, where: str, option: str) -> list:
    """The bag's connections of ``topic``, which must hold ``msgtype`` messages."""
    found = [c for c in reader.connections if c.topic == topic]
    if not found:
        topics = sorted({f"{c.topic} ({c.msgtype})" for c in reader.connections})
        shown = ", ".join(topics[:12]) + (f" and {len(topics) - 12} more" if len(topics) > 12 else "")
        raise BagError(f"{where}: no topic {clip(topic)} in the bag (it holds {shown or 'no topics'}); record it "
                       f"('ros2 bag record {clip(topic)} ...') or name the topic that has the {msgtype} messages "
                       f"with {option}")
    wrong = [c for c in found if c.msgtype != msgtype]
    if wrong:
        raise BagError(f"{where}: topic {clip(topic)} holds {clip(wrong[0].msgtype)} messages, not {msgtype}; name "
                       f"the right topic with {option}")
    if not sum(c.msgcount for c in found):
        raise BagError(f"{where}: topic {clip(topic)} holds no messages; record again with the driver running")
    return found


def raw_messages(reader, connections: list, where: str):
    """(receive time ns, CDR bytes) of ``connections``, in the bag's order."""
    try:
        for _, timestamp, raw in reader.messages(connections=connections):
            yield timestamp, raw
    except Exception as err:  # sqlite or mcap: a damaged file
        raise BagError(f"{where}: the bag cannot be read on {clip(connections[0].topic)} ({type(err).__name__}: "
                       f"{cut(str(err), 160)}); the bag is damaged: record again") from err


def deserialized(raw, msgtype: str, topic: str, where: str):
    try:
        return typestore().deserialize_cdr(raw, msgtype)
    except Exception as err:  # a corrupt record, a definition that does not match the data
        raise BagError(f"{where}: a message on {clip(topic)} cannot be read as {msgtype} ({type(err).__name__}: "
                       f"{cut(str(err), 160)}); the bag is damaged: record again") from err
