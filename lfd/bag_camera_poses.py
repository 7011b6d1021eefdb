"""Where a bag's cameras are in the cell: ``/tf_static``'s transforms, an image's frame
placed through them in the cell's world, or by a calibration file that wins over them
(:mod:`workcell.camera_calibration`; docs/real_camera.md)."""

from __future__ import annotations

import numpy as np

from lfd.bag_files import BagError, deserialized, raw_messages, topic_connections
from workcell.camera_calibration import CameraCalibration
from workcell.errors import clip
from workcell.ros2_images import TF_MESSAGE, CameraTopics, ImageMessageError, pose_from_transform

__all__ = ["static_poses", "pose_in_world", "pose_from_calibration", "MAX_TF_MESSAGES"]

MAX_TF_MESSAGES = 1000  # /tf_static: a few messages of a few transforms in any recording
_MAX_CHAIN = 64  # static transforms from an image's frame to the world


def static_poses(reader, topics: CameraTopics, where: str) -> dict:
    """child frame -> (parent frame, X_PC (4, 4)) of every transform on ``/tf_static``."""
    connections = topic_connections(reader, topics.tf_static, TF_MESSAGE, where, "--tf-topic")
    if sum(c.msgcount for c in connections) > MAX_TF_MESSAGES:
        raise BagError(f"{where}: {clip(topics.tf_static)} holds more than {MAX_TF_MESSAGES} messages; static "
                       f"transforms are a few: record the drivers' /tf_static")
    poses = {}
    for k, (_, raw) in enumerate(raw_messages(reader, connections, where)):
        message = deserialized(raw, TF_MESSAGE, topics.tf_static, where)
        for transform in message.transforms:
            try:
                poses[str(transform.child_frame_id)] = (str(transform.header.frame_id),
                                                        pose_from_transform(transform.transform))
            except ImageMessageError as err:
                raise BagError(f"{where}: message {k} on {clip(topics.tf_static)}, frame "
                               f"{clip(transform.child_frame_id)}: {err}") from err
    return poses


def pose_in_world(poses: dict, frame: str, *, world: str, image_topic: str, where: str) -> np.ndarray:
    """X_WF of ``frame`` through the static transforms up to ``world``."""
    X = np.eye(4)
    at = frame
    for _ in range(_MAX_CHAIN):
        if at == world:
            return X
        if at not in poses:
            known = sorted({*poses, *(p for p, _ in poses.values())})
            shown = ", ".join(clip(n, 40) for n in known[:12]) + (" ..." if len(known) > 12 else "")
            chain = "" if at == frame else f" (through {clip(at)})"
            raise BagError(f"{where}: /tf_static does not place {clip(frame)}{chain}, the frame of the images on "
                           f"{clip(image_topic)}, in {clip(world)} (its frames: {shown or 'none'}); record the "
                           f"camera driver's and the cell's static transforms (robot_state_publisher) with the images")
        parent, X_PC = poses[at]
        X = X_PC @ X
        at = parent
    raise BagError(f"{where}: /tf_static's transforms from {clip(frame)} do not end in {clip(world)} within "
                   f"{_MAX_CHAIN} frames (a loop?); record the drivers' /tf_static again")


def _up_the_tree(poses: dict, frame: str) -> list:
    """[(frame, X_FA)] from ``frame`` up ``/tf_static``'s tree: each frame met and the
    pose of ``frame`` in it, ``frame`` itself first, the tree's root last."""
    chain = [(frame, np.eye(4))]
    while chain[-1][0] in poses and len(chain) <= _MAX_CHAIN:
        parent, X_PC = poses[chain[-1][0]]
        chain.append((parent, X_PC @ chain[-1][1]))
    return chain


def pose_from_calibration(poses: dict, frame: str, *, calibration: CameraCalibration, cell: dict,
                          image_topic: str, where: str) -> np.ndarray:
    """X_WF of an image's ``frame``, the calibration file winning over ``/tf_static``: the
    frame the file places, or one of ``/tf_static``'s frames between ``frame`` and its
    root that it places, or else one it places under the same root (the depth camera
    through the colour camera the file places, by the driver's extrinsics)."""
    placed = calibration.children
    chain = _up_the_tree(poses, frame)
    for at, X_AF in chain:
        if at in placed:
            return calibration.pose_in_cell(at, cell) @ X_AF
    root, X_RF = chain[-1]
    for child in placed:
        above = _up_the_tree(poses, child)
        if above[-1][0] == root and len(above) > 1:
            return calibration.pose_in_cell(child, cell) @ np.linalg.inv(above[-1][1]) @ X_RF
    raise BagError(f"{where}: the calibration {clip(calibration.source, 200)} places {', '.join(map(clip, placed))}, "
                   f"and the bag's /tf_static links none of them with {clip(frame)}, the frame of the images on "
                   f"{clip(image_topic)}: place {clip(frame)} in the file too (a transform from a frame it places), "
                   f"or record the camera driver's /tf_static with the images")
