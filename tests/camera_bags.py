"""Small rosbag2s of RGB-D frames written by rosbags' writer, good and bad, for the tests
of ``lfd perceive --bag`` (tests/test_camera_bags.py): a few frames of small images
whose pixels are known, with the topics, CameraInfo, /tf_static and joint states a
camera driver and the UR driver record, or one of them broken."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw
from rosbags.rosbag2 import Writer

from workcell.arm_poses import REST
from workcell.camera import CameraModel
from workcell.rgbd_recording import STORAGES
from workcell.ros2_images import (
    CAMERA_INFO,
    COMPRESSED_IMAGE,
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

EPOCH_NS = 1_765_000_000 * 1_000_000_000
PERIOD_NS = 33_333_333  # 30 Hz

# Looking down at the table from the head, as the cell's camera does.
X_WC = RigidTransform(RollPitchYaw(np.radians([-139.6, 0.0, -90.0])), [0.45, 0.0, 1.8]).GetAsMatrix4()


@dataclass
class SyntheticBag:
    """What the bag holds; the fields below ``frames`` break it."""

    storage: str = "sqlite3"
    depth_encoding: str = "32FC1"
    color_format: str = "raw"
    frames: int = 3
    depth_shape: tuple = (48, 64)
    color_shape: tuple = (72, 128)
    seed: int = 0
    without: tuple = ()  # topics left out
    encoding: str | None = None  # written as the depth image's encoding instead
    depth_info_shape: tuple | None = None  # the depth CameraInfo's (h, w), when not the image's
    zero_depth: bool = False
    color_offset_ns: int = 0  # the colour stamped this much after the depth
    tf_frames: tuple = ("depth_camera_link", "rgb_camera_link")  # the frames /tf_static places
    distortion: str | None = None  # the colour CameraInfo's distortion model, its D not zero
    cut_depth: bool = False  # the depth images' data a row short
    reversed_stamps: bool = False  # the depth images stamped last first
    registered: bool = False  # the depth registered to the colour camera (set color_shape to depth_shape)


def depth_images(spec: SyntheticBag) -> list:
    """The depth frames, each shape (h, w), metres: 0.6 to 2.5 m, a few no-return (0) and
    too-far (+inf) pixels."""
    rng = np.random.default_rng(spec.seed)
    images = []
    for _ in range(spec.frames):
        depth = rng.uniform(0.6, 2.5, spec.depth_shape).astype(np.float32)
        depth[rng.random(spec.depth_shape) < 0.05] = 0.0
        depth[rng.random(spec.depth_shape) < 0.02] = np.inf
        images.append(np.zeros_like(depth) if spec.zero_depth else depth)
    return images


def color_image(spec: SyntheticBag) -> np.ndarray:
    """Smooth colours (JPEG keeps them close), shape (H, W, 3), uint8."""
    h, w = spec.color_shape
    rows, cols = np.mgrid[0:h, 0:w]
    return np.stack([rows * 255 // h, cols * 255 // w, (rows + cols) * 127 // (h + w)], axis=-1).astype(np.uint8)


def cameras(spec: SyntheticBag) -> tuple:
    (h, w), (ch, cw) = spec.depth_shape, spec.color_shape
    if spec.registered:  # the depth registered to the colour camera: one camera
        camera = CameraModel(50.0, 50.0, w / 2, h / 2, X_WC)
        return camera, camera
    color_pose = X_WC.copy()
    color_pose[:3, 3] += X_WC[:3, 0] * 0.052
    return CameraModel(50.0, 50.0, w / 2, h / 2, X_WC), CameraModel(90.0, 90.0, cw / 2, ch / 2, color_pose)


def write_bag(path: Path, spec: SyntheticBag, topics: CameraTopics = CameraTopics(),
              frames: CameraFrames = CameraFrames()) -> Path:
    """Write the bag ``spec`` describes at ``path`` (a new folder), in ``frames``' names
    (``spec.tf_frames`` are the Azure Kinect's names of its two frames)."""
    store = typestore()
    depth_camera, color_camera = cameras(spec)
    color_topic = topics.color if spec.color_format == "raw" else topics.compressed_color
    kinds = {topics.depth: IMAGE, topics.depth_info: CAMERA_INFO,
             color_topic: IMAGE if spec.color_format == "raw" else COMPRESSED_IMAGE,
             topics.color_info: CAMERA_INFO, topics.joints: JOINT_STATE, topics.tf_static: TF_MESSAGE}
    kinds = {t: k for t, k in kinds.items() if t not in spec.without}
    names = [n for arm in ("left", "right") for n in joint_names(topics.prefixes[arm])]
    positions = np.r_[REST["left"], REST["right"]].astype(np.float64)
    with Writer(path, version=8, storage_plugin=STORAGES[spec.storage]) as writer:
        connections = {t: writer.add_connection(t, k, typestore=store) for t, k in kinds.items()}

        def write(topic, stamp, message, received=None):
            if topic in connections:
                writer.write(connections[topic], (stamp if received is None else received) + 1_000_000,
                             store.serialize_cdr(message, kinds[topic]))

        placed = {"depth_camera_link": (frames.depth, depth_camera.X_WC),
                  "rgb_camera_link": (frames.color, color_camera.X_WC)}
        named = dict(placed[f] for f in spec.tf_frames)
        write(topics.tf_static, EPOCH_NS, store.types[TF_MESSAGE](transforms=[
            transform_message(X, parent=frames.world, child=f, stamp=EPOCH_NS) for f, X in named.items()]))
        info_shape = spec.depth_info_shape or spec.depth_shape
        for k, depth in enumerate(depth_images(spec)):
            stamp = EPOCH_NS + (spec.frames - 1 - k if spec.reversed_stamps else k) * PERIOD_NS
            message = depth_message(depth, spec.depth_encoding, stamp=stamp, frame_id=frames.depth)
            if spec.encoding is not None:
                message.encoding = spec.encoding
            if spec.cut_depth:
                message.data = message.data[:-message.step]
            write(topics.depth, stamp, message, received=EPOCH_NS + k * PERIOD_NS)
            write(topics.depth_info, stamp, camera_info_message(depth_camera, width=info_shape[1],
                                                                height=info_shape[0], stamp=stamp,
                                                                frame_id=frames.depth))
            color_stamp = stamp + spec.color_offset_ns
            write(color_topic, color_stamp, color_message(color_image(spec), spec.color_format, stamp=color_stamp,
                                                          frame_id=frames.color))
            info = camera_info_message(color_camera, width=spec.color_shape[1], height=spec.color_shape[0],
                                       stamp=color_stamp, frame_id=frames.color)
            if spec.distortion:
                info.distortion_model = spec.distortion
                info.d = np.array([0.1, -0.05, 0.0, 0.0, 0.01])
            if topics.color_info != topics.depth_info or not spec.registered:
                write(topics.color_info, color_stamp, info)
            write(topics.joints, stamp, store.types[JOINT_STATE](
                header=header(stamp, ""), name=names, position=positions, velocity=np.zeros(12),
                effort=np.zeros(12)))
    return path
