"""The simulated scene recorded as a rosbag2 of RGB-D frames, as a camera driver and the
UR driver would publish it (``lfd scene record-bag``, docs/real_camera.md).

Each of ``frames`` frames at 30 Hz (the frames :func:`workcell.camera.capture`
filters: the same noise, frame by frame) gives a depth image and its CameraInfo, the
colour camera's image (through its lens, as a driver's ``image_raw``) and its CameraInfo
(stating the lens's distortion), and the arms' JointState; ``/tf_static``
places both cameras' optical frames in the cell's ``world`` frame once, at the start.
Every message is stamped with its frame's time from ``start_ns`` and received 2 ms
later. The bag is written in a hidden folder beside ``out`` and moved there whole: a
failed recording leaves nothing.
"""

from __future__ import annotations

import os
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer

from workcell.camera import DEFAULT_FRAMES, camera_models, depth_frames, frame_times
from workcell.errors import UserError, clip
from workcell.ros2_images import (
    CAMERA_INFO,
    COLOR_FORMATS,
    COMPRESSED_IMAGE,
    DEPTH_ENCODINGS,
    IMAGE,
    TF_MESSAGE,
    CameraFrames,
    CameraTopics,
    camera_info_message,
    color_message,
    depth_message,
    header,
    transform_message,
)
from workcell.ros2_types import JOINT_STATE, joint_names, typestore

__all__ = ["RecordedBag", "RecordingError", "record_scene_bag", "STORAGES", "RECEIVE_DELAY_NS"]

STORAGES = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP}
RECEIVE_DELAY_NS = 2_000_000  # the recorder receives each message 2 ms after its stamp


class RecordingError(UserError):
    """A scene bag that cannot be written where it was asked."""


@dataclass(frozen=True)
class RecordedBag:
    """What :func:`record_scene_bag` wrote: the bag folder, its topics and message counts."""

    path: Path
    frames: int
    messages: dict  # topic -> count


def _joint_state(stamp: int, names: list, positions: np.ndarray):
    types = typestore().types
    return types[JOINT_STATE](header=header(stamp, ""), name=names, position=np.asarray(positions, dtype=np.float64),
                              velocity=np.zeros(len(names)), effort=np.zeros(len(names)))


def record_scene_bag(station, context, out, *, frames: int = DEFAULT_FRAMES, storage: str = "sqlite3",
                     color_format: str = "raw", depth_encoding: str = "32FC1",
                     topics: CameraTopics = CameraTopics(), camera_frames: CameraFrames = CameraFrames(),
                     start_ns: int | None = None) -> RecordedBag:
    """Record the station's head camera at the context's state into a new rosbag2 ``out``.

    Parameters
    ----------
    station : workcell.station.Station
        With its cameras.
    context
        The station's context: the scene (the arms' joints, the parts) and the first
        frame's time.
    out : str or Path
        The bag folder to make; it must not exist.
    frames : int
        Depth and colour frames, at 30 Hz.
    storage : str
        ``sqlite3`` or ``mcap``.
    color_format : str
        ``raw`` (an rgb8 Image), ``jpeg`` or ``png`` (a CompressedImage on the colour
        topic's ``/compressed``).
    depth_encoding : str
        ``32FC1`` (metres: the simulated depth exactly) or ``16UC1`` (millimetres).
    start_ns : int, optional
        The first frame's stamp (ns since 1970); default: now, to the second.
    """
    if storage not in STORAGES or color_format not in COLOR_FORMATS or depth_encoding not in DEPTH_ENCODINGS:
        raise ValueError(f"storage {storage!r}, colour {color_format!r}, depth {depth_encoding!r}")
    out = Path(out)
    if not station.diagram.HasOutputPort("depth_image"):
        raise RecordingError(f"{station.scenario.source}: the scenario's camera is off (camera: enabled: false); "
                             f"turn it on to record its pictures")
    if out.exists() or out.is_symlink():
        raise RecordingError(f"{clip(out, 200)} exists: a bag is a new folder (as 'ros2 bag record -o' makes); give "
                             f"another name or remove it")
    if topics.depth_info == topics.color_info or camera_frames.depth == camera_frames.color:
        raise RecordingError(f"one CameraInfo topic or optical frame for depth and colour ({clip(topics.depth_info)}, "
                             f"{clip(camera_frames.depth)}) is a driver's depth registered to its colour camera; the "
                             f"simulated camera's depth and colour are two cameras: record another driver's names")
    start = int(time.time()) * 1_000_000_000 if start_ns is None else int(start_ns)
    depth_camera, color_camera = camera_models(station, context)
    color_lens = station.scenario.camera.profile.color_distortion  # the colour is written as its lens bends it
    color_topic = topics.color if color_format == "raw" else topics.compressed_color
    plant = station.plant
    plant_context = plant.GetMyContextFromRoot(context)
    names, positions = [], []
    for arm, handles in station.arms.items():
        names += joint_names(topics.prefixes[arm])
        positions += list(plant.GetPositions(plant_context, handles.arm))
    store = typestore()
    kinds = {topics.depth: IMAGE, topics.depth_info: CAMERA_INFO, color_topic: COMPRESSED_IMAGE if
             color_format != "raw" else IMAGE, topics.color_info: CAMERA_INFO, topics.joints: JOINT_STATE,
             topics.tf_static: TF_MESSAGE}
    counts = dict.fromkeys(kinds, 0)
    # rosbags names the storage file after the bag's folder: the bag is written under its
    # own name in a hidden folder beside ``out``, then moved.
    staging = out.parent / f".{out.name}.partial-{os.getpid()}"
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir()
    partial = staging / out.name
    try:
        with Writer(partial, version=8, storage_plugin=STORAGES[storage]) as writer:
            connections = {topic: writer.add_connection(topic, kind, typestore=store) for topic, kind in kinds.items()}

            def write(topic: str, stamp: int, message) -> None:
                writer.write(connections[topic], stamp + RECEIVE_DELAY_NS, store.serialize_cdr(message, kinds[topic]))
                counts[topic] += 1

            tf = store.types[TF_MESSAGE](transforms=[
                transform_message(camera.X_WC, parent=camera_frames.world, child=child, stamp=start)
                for camera, child in ((depth_camera, camera_frames.depth), (color_camera, camera_frames.color))])
            write(topics.tf_static, start, tf)
            hd_port = station.diagram.GetOutputPort("color_image_hd")
            later = context.Clone()
            for k, (depth, t) in enumerate(zip(depth_frames(station, context, frames), frame_times(context, frames))):
                stamp = start + int(round((t - context.get_time()) * 1e9))
                later.SetTime(t)
                color = np.array(hd_port.Eval(later if k else context).data)[:, :, :3]
                write(topics.depth, stamp, depth_message(depth, depth_encoding, stamp=stamp,
                                                         frame_id=camera_frames.depth))
                write(topics.depth_info, stamp, camera_info_message(depth_camera, width=depth.shape[1],
                                                                    height=depth.shape[0], stamp=stamp,
                                                                    frame_id=camera_frames.depth))
                write(color_topic, stamp, color_message(color, color_format, stamp=stamp,
                                                        frame_id=camera_frames.color))
                write(topics.color_info, stamp, camera_info_message(color_camera, width=color.shape[1],
                                                                    height=color.shape[0], stamp=stamp,
                                                                    frame_id=camera_frames.color,
                                                                    distortion=color_lens))
                write(topics.joints, stamp, _joint_state(stamp, names, np.array(positions)))
        os.rename(partial, out)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return RecordedBag(path=out, frames=frames, messages=counts)
