"""A scene recorded on a cell: a rosbag2 of an RGB-D camera driver's and the UR driver's
topics -> the :class:`workcell.camera.Frame` perception takes (``lfd perceive --bag``,
docs/real_camera.md).

From the bag (:class:`workcell.ros2_images.CameraTopics` names the topics; the Azure
Kinect ROS driver's by default):

- the first ``frames`` depth images (``sensor_msgs/msg/Image``, 16UC1 or 32FC1), their
  per-pixel median as the live camera takes it (:func:`workcell.camera.median_depth`);
  a bag with fewer frames gives the median of those it has, and says so;
- the colour image (an Image, or image_transport's CompressedImage) stamped nearest to
  the first depth image, at most :data:`MAX_SYNC_S` from it;
- each image's CameraInfo nearest in time to it (the intrinsics and the lens distortion,
  taken out of the image with OpenCV's undistortion maps: :func:`workcell.lens.undistorted`,
  as the live camera's colour is), and from
  ``/tf_static`` the pose of each image's ``frame_id`` in the cell's ``world`` frame
  (through any chain of static transforms);
- the colour registered to the depth image (for pictures): each depth pixel's point
  projected into the raw colour image through its lens with OpenCV's ``projectPoints``
  and sampled there with ``remap`` (:func:`workcell.camera.registered_color`); a depth
  image the driver registered to the colour camera (one frame, one K) takes the
  undistorted colour as it is;
- the arms' JointState nearest to the first depth image (at most
  :data:`MAX_JOINTS_OFFSET_S` from it): the robot's own pixels are masked by rendering
  the cell at those joints (:func:`workcell.self_filter.robot_mask`).

A calibration file (:mod:`workcell.camera_calibration`) places the cameras instead of
``/tf_static``; a CameraInfo's binning and region of interest are folded into its
image's intrinsics (:mod:`workcell.camera_info_binning`); a camera pose that does not
see the table is refused before perception (:mod:`workcell.camera_view`).

The bag is opened with the demo reader's checks (:mod:`lfd.bag_files`: every file a
regular file of bounded size, a damaged bag named so, a missing topic listed with the
topics there are); images are read only near the frames used, and each message is checked
against its CameraInfo. A bag that cannot give a picture is refused with a
:class:`lfd.bag_files.BagError` naming the problem and the fix.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lfd.bag_camera_poses import MAX_TF_MESSAGES, pose_from_calibration, pose_in_world, static_poses
from lfd.bag_files import BagError, deserialized, open_bag, raw_messages, topic_connections
from workcell.assembly import ARMS
from workcell.camera import CameraModel, Frame, median_depth, registered_color
from workcell.camera_calibration import CameraCalibration, cell_frames, check_calibration_frames, read_calibration
from workcell.camera_info_binning import BinningError, published_info
from workcell.camera_view import table_view_problem
from workcell.errors import clip
from workcell.lens import undistorted
from workcell.ros2_images import (
    CAMERA_INFO,
    COMPRESSED_IMAGE,
    IMAGE,
    CameraFrames,
    CameraTopics,
    ImageMessageError,
    camera_model_from_info,
    color_from_message,
    depth_from_message,
    lens_distortion_from_info,
    stamp_ns,
)
from workcell.ros2_types import JOINT_STATE, joint_names
from workcell.scenario import ModelFiles, read_table_top
from workcell.self_filter import robot_mask

__all__ = ["SceneBag", "BagPicture", "read_bag_picture", "registered_color", "MAX_SYNC_S", "MAX_JOINTS_OFFSET_S",
           "MAX_TF_MESSAGES"]

MAX_SYNC_S = 0.02  # colour and depth of one frame: a synchronised driver stamps them within a millisecond
MAX_JOINTS_OFFSET_S = 0.1  # the joints the self-filter renders: at most this long before or after the picture
_WINDOW_NS = 2_000_000_000  # messages received this long around the first depth image are searched
_STAMP = struct.Struct("<iI")  # every message here begins with a Header, whose stamp follows the CDR header


@dataclass
class BagPicture:
    """The picture a bag holds, and what was read to make it.

    Attributes
    ----------
    frame : Frame
        What perception takes (its ``color`` registered to the depth image from the
        colour image, for pictures).
    frames : int
        Depth frames in the median; ``frames_asked`` how many were asked.
    joints : dict of arm -> array, shape (6,)
        The joints the robot's pixels were rendered at.
    notes : list of str
        What a person should know (fewer frames than asked).
    """

    frame: Frame
    frames: int
    frames_asked: int
    joints: dict
    notes: list


@dataclass(frozen=True)
class SceneBag:
    """A bag to take the scene's picture from, instead of the simulator's camera: where it
    is, its topics and its frames' names."""

    path: Path
    topics: CameraTopics = CameraTopics()
    camera_frames: CameraFrames = CameraFrames()
    calibration: Path | None = None  # a calibration file that places the camera (it wins over /tf_static)

    def precheck(self, models: ModelFiles) -> None:
        """Refuse, before any work, what can be told without the bag's images: the bag's
        files (not a bag, too large) and the calibration file (malformed, or in a frame
        the cell of ``models`` lacks)."""
        open_bag(self.path).close()
        if self.calibration is not None:
            check_calibration_frames(read_calibration(self.calibration), cell_frames(models))

    def picture(self, models: ModelFiles, frames: int) -> BagPicture:
        """:func:`read_bag_picture` of this bag (its calibration file read first)."""
        calibration = None if self.calibration is None else read_calibration(self.calibration)
        return read_bag_picture(self.path, models=models, frames=frames, topics=self.topics,
                                camera_frames=self.camera_frames, calibration=calibration)


def _stamp_of(raw, msgtype: str, topic: str, where: str) -> int:
    """The header stamp (ns) of a message's CDR bytes: read in place when little-endian
    (what ROS 2 writes), else from the message deserialized."""
    if len(raw) >= 12 and bytes(raw[:2]) == b"\x00\x01":
        sec, nanosec = _STAMP.unpack_from(bytes(raw[4:12]))
        return sec * 1_000_000_000 + nanosec
    return stamp_ns(deserialized(raw, msgtype, topic, where).header.stamp)


def _option(name: str) -> str:
    return f"--{name.replace('_', '-')}-topic"


def _read(raw, *, msgtype: str, topic: str, where: str, k: int, read):
    """``read`` of message ``k`` on ``topic``; its ImageMessageError said with the bag and the message."""
    message = deserialized(raw, msgtype, topic, where)
    try:
        return message, read(message)
    except ImageMessageError as err:
        raise BagError(f"{where}: message {k} on {clip(topic)}: {err}") from err


def _depth_frames(reader, topics: CameraTopics, frames: int, where: str) -> tuple:
    """(images (n,) of shape (h, w), their stamps ns, the first one's receive time ns,
    the first message, how many the topic holds)."""
    connections = topic_connections(reader, topics.depth, IMAGE, where, _option("depth"))
    held = sum(c.msgcount for c in connections)
    images: list[np.ndarray] = []
    stamps: list[int] = []
    first = None
    received = 0
    for k, (receive_ns, raw) in enumerate(raw_messages(reader, connections, where)):
        message, depth = _read(raw, msgtype=IMAGE, topic=topics.depth, where=where, k=k, read=depth_from_message)
        if images and depth.shape != images[0].shape:
            raise BagError(f"{where}: depth image {k} on {clip(topics.depth)} is {depth.shape[1]} x {depth.shape[0]}, "
                           f"the first {images[0].shape[1]} x {images[0].shape[0]}: record one camera mode")
        if first is None:
            first, received = message, receive_ns
        stamp = stamp_ns(message.header.stamp)
        if stamps and stamp <= stamps[-1]:
            raise BagError(f"{where}: depth image {k} on {clip(topics.depth)} is stamped "
                           f"{(stamp - stamps[-1]) * 1e-6:+.1f} ms from the one before it: the depth frames are "
                           f"out of order (or one is repeated); record the camera driver's topic as it publishes it "
                           f"(one 'ros2 bag record', no bag merged or re-stamped)")
        images.append(depth)
        stamps.append(stamp)
        if len(images) == frames:
            break
    if not images:
        raise BagError(f"{where}: topic {clip(topics.depth)} holds no messages; record again with the camera "
                       f"driver running")
    return images, stamps, received, first, held


def _nearest(reader, connections: list, *, msgtype: str, stamp: int, received: int, where: str):
    """(index, raw) of the message of ``connections`` stamped nearest to ``stamp``,
    among those received within :data:`_WINDOW_NS` of ``received``; None when none was."""
    best = None
    for k, raw in enumerate(_window(reader, connections, received, where)):
        offset = abs(_stamp_of(raw, msgtype, connections[0].topic, where) - stamp)
        if best is None or offset < best[0]:
            best = (offset, k, raw)
    return None if best is None else best[1:]


def _window(reader, connections: list, received: int, where: str):
    try:
        for _, _, raw in reader.messages(connections=connections, start=received - _WINDOW_NS,
                                         stop=received + _WINDOW_NS):
            yield raw
    except Exception as err:  # sqlite or mcap: a damaged file
        raise BagError(f"{where}: the bag cannot be read on {clip(connections[0].topic)} ({type(err).__name__}); the "
                       f"bag is damaged: record again") from err


def _color_connections(reader, topics: CameraTopics, where: str) -> tuple:
    """(topic, its connections, Image or CompressedImage) of the colour image."""
    for topic in (topics.color, topics.compressed_color):
        found = [c for c in reader.connections if c.topic == topic]
        if found and found[0].msgtype in (IMAGE, COMPRESSED_IMAGE):
            kind = found[0].msgtype
            return topic, topic_connections(reader, topic, kind, where, _option("color")), kind
    found = [c for c in reader.connections if c.topic == topics.color]
    if found:
        raise BagError(f"{where}: topic {clip(topics.color)} holds {clip(found[0].msgtype)} messages, not {IMAGE} or "
                       f"{COMPRESSED_IMAGE}; name the colour image's topic with {_option('color')}")
    topic_connections(reader, topics.color, IMAGE, where, _option("color"))  # refuses: the topics there are
    raise AssertionError("unreachable")


def _image_near(reader, connections: list, *, msgtype: str, stamp: int, received: int, where: str, read,
                what: str) -> tuple:
    """(message, what ``read`` made of it) of the message of ``connections`` nearest to
    ``stamp``, refused when it is more than :data:`MAX_SYNC_S` away."""
    topic = connections[0].topic
    found = _nearest(reader, connections, msgtype=msgtype, stamp=stamp, received=received, where=where)
    if found is None:
        raise BagError(f"{where}: no {what} on {clip(topic)} was recorded within {_WINDOW_NS * 1e-9:g} s of the first "
                       f"depth image: record the camera's topics together (one 'ros2 bag record')")
    k, raw = found
    offset = (_stamp_of(raw, msgtype, topic, where) - stamp) * 1e-9
    if abs(offset) > MAX_SYNC_S:
        raise BagError(f"{where}: the {what} on {clip(topic)} nearest to the first depth image is stamped "
                       f"{offset * 1000:+.1f} ms from it (at most {MAX_SYNC_S * 1000:g} ms): they are not one "
                       f"picture; turn on the driver's synchronised capture (colour and depth of each frame)")
    return _read(raw, msgtype=msgtype, topic=topic, where=where, k=k, read=read)


def _checked_size(info, image_shape: tuple, *, image_topic: str, info_topic: str, option: str, where: str) -> None:
    height, width = image_shape[:2]
    if (int(info.width), int(info.height)) != (width, height):
        raise BagError(f"{where}: the image on {clip(image_topic)} is {width} x {height} pixels, its CameraInfo on "
                       f"{clip(info_topic)} says {info.width} x {info.height}: they are not one camera's; record the "
                       f"image's own camera_info topic (give it with {option})")


def _published(info, topic: str, where: str):
    """``info`` for its image as published (binning and region of interest folded in)."""
    try:
        return published_info(info)
    except BinningError as err:
        raise BagError(f"{where}: the CameraInfo on {clip(topic)}: {err}") from err


def _checked_view(camera: CameraModel, *, shape: tuple, table, frame: str, source: str, where: str) -> None:
    problem = table_view_problem(camera, width=shape[1], height=shape[0], table=table)
    if problem is not None:
        raise BagError(f"{where}: the pose of {clip(frame)} from {source} does not see the table: {problem}; check "
                       f"the calibration (its parent frame, the translation in metres, the quaternion x y z w) "
                       f"against the cell")


def _joints(reader, topics: CameraTopics, stamp: int, received: int, where: str) -> dict:
    """arm -> joint positions (6,) of the JointState nearest to ``stamp`` naming the arm's joints."""
    connections = topic_connections(reader, topics.joints, JOINT_STATE, where, _option("joint"))
    wanted = {arm: joint_names(topics.prefixes[arm]) for arm in ARMS}
    best: dict = {}
    for k, raw in enumerate(_window(reader, connections, received, where)):
        offset = abs(_stamp_of(raw, JOINT_STATE, topics.joints, where) - stamp)
        if all(arm in best and best[arm][0] <= offset for arm in ARMS):
            continue
        message = deserialized(raw, JOINT_STATE, topics.joints, where)
        index = {str(n): i for i, n in enumerate(message.name)}
        position = np.asarray(message.position, dtype=float)
        for arm in ARMS:
            if all(n in index for n in wanted[arm]) and (arm not in best or offset < best[arm][0]):
                q = position[[index[n] for n in wanted[arm]]] if len(position) == len(index) else None
                if q is None or not np.all(np.isfinite(q)):
                    raise BagError(f"{where}: JointState message {k} near the picture on {clip(topics.joints)} "
                                   f"gives no finite angle of every {arm} joint: the bag is damaged; record again")
                best[arm] = (offset, q)
    for arm in ARMS:
        if arm not in best:
            raise BagError(f"{where}: no JointState on {clip(topics.joints)} near the picture names the {arm} arm's "
                           f"joints ({wanted[arm][0]} ... {wanted[arm][-1]}): the robot's own pixels cannot be "
                           f"masked; record the UR driver's joint states with the camera (or give --prefix-{arm})")
        if best[arm][0] > MAX_JOINTS_OFFSET_S * 1e9:
            raise BagError(f"{where}: the {arm} arm's joint states on {clip(topics.joints)} nearest to the picture "
                           f"are {best[arm][0] * 1e-9:.3g} s from it (at most {MAX_JOINTS_OFFSET_S:g} s): record the "
                           f"UR driver's joint states with the camera")
    return {arm: best[arm][1] for arm in ARMS}


def _registered_to_color(depth_message, color_message, *, camera: CameraModel, color_camera: CameraModel,
                         depth_shape: tuple, color_shape: tuple) -> bool:
    """Whether the depth image is already the colour camera's (kinect2_bridge's, a
    RealSense's ``aligned_depth_to_color``): one optical frame, one size, one K."""
    return (str(depth_message.header.frame_id) == str(color_message.header.frame_id)
            and tuple(depth_shape[:2]) == tuple(color_shape[:2])
            and (camera.fx, camera.fy, camera.cx, camera.cy) == (color_camera.fx, color_camera.fy, color_camera.cx,
                                                                color_camera.cy))


def read_bag_picture(path, *, models: ModelFiles, frames: int, topics: CameraTopics = CameraTopics(),
                     camera_frames: CameraFrames = CameraFrames(),
                     calibration: CameraCalibration | None = None) -> BagPicture:
    """The picture of the scene in the rosbag2 at ``path`` (a bag folder, or its one
    ``.db3`` or ``.mcap`` file), as the live camera gives it.

    Parameters
    ----------
    models : workcell.scenario.ModelFiles
        The cell's models (a scenario's): the self-filter renders its robot.
    frames : int
        Depth frames to filter (median), from the bag's first.
    calibration : workcell.camera_calibration.CameraCalibration, optional
        Places the cameras in the cell instead of ``/tf_static`` (whose transforms
        between the camera's frames still give the depth-to-colour extrinsics when the
        file places one camera only).

    Raises
    ------
    BagError
        Not a bag; a topic missing or of another type; an image encoding lfd does not
        read; no CameraInfo, or one whose size is not its image's or whose distortion
        model lfd does not undistort (named);
        depth without a single return; colour stamped more than :data:`MAX_SYNC_S`
        from the depth; ``/tf_static`` without an image's frame; no joint states of
        both arms near the picture; a binning or region of interest that is not its
        image's; depth images out of order; a camera pose that does not see the table.
    workcell.camera_calibration.CalibrationError
        A calibration whose parent frame the cell does not have.
    """
    path = Path(path)
    where = clip(path, 200)
    cell = None
    if calibration is not None:
        cell = cell_frames(models)
        check_calibration_frames(calibration, cell)
    reader = open_bag(path)
    try:
        images, stamps, received, first, held = _depth_frames(reader, topics, frames, where)
        stamp = stamps[0]
        depth_info_connections = topic_connections(reader, topics.depth_info, CAMERA_INFO, where,
                                                   _option("depth_info"))
        depth_info, _ = _image_near(reader, depth_info_connections, msgtype=CAMERA_INFO, stamp=stamp,
                                    received=received, where=where, read=lambda m: m, what="CameraInfo")
        color_topic, color_connections, color_type = _color_connections(reader, topics, where)
        color_message, color = _image_near(reader, color_connections, msgtype=color_type, stamp=stamp,
                                           received=received, where=where, read=color_from_message,
                                           what="colour image")
        color_info_connections = topic_connections(reader, topics.color_info, CAMERA_INFO, where,
                                                   _option("color_info"))
        color_info, _ = _image_near(reader, color_info_connections, msgtype=CAMERA_INFO,
                                    stamp=stamp_ns(color_message.header.stamp), received=received, where=where,
                                    read=lambda m: m, what="CameraInfo")
        recorded = any(c.topic == topics.tf_static for c in reader.connections)
        poses = static_poses(reader, topics, where) if recorded or calibration is None else {}
        joints = _joints(reader, topics, stamp, received, where)
    finally:
        reader.close()
    depth_info = _published(depth_info, topics.depth_info, where)
    color_info = _published(color_info, topics.color_info, where)
    _checked_size(depth_info, images[0].shape, image_topic=topics.depth, info_topic=topics.depth_info,
                  option=_option("depth_info"), where=where)
    _checked_size(color_info, color.shape, image_topic=color_topic, info_topic=topics.color_info,
                  option=_option("color_info"), where=where)
    depth = median_depth(images)
    if not np.any(np.isfinite(depth) & (depth > 0)):
        raise BagError(f"{where}: the depth images on {clip(topics.depth)} have no return in any pixel (all zero or "
                       f"NaN{' after the median' if len(images) > 1 else ''}): the camera saw nothing; record with "
                       f"its emitter on and the cell in its range")
    placed = []
    table = read_table_top(models.directives)
    for info, topic, info_topic, message, shape in (
            (depth_info, topics.depth, topics.depth_info, first, depth.shape),
            (color_info, color_topic, topics.color_info, color_message, color.shape)):
        frame_id = str(message.header.frame_id)
        if calibration is None:
            X_WC = pose_in_world(poses, frame_id, world=camera_frames.world, image_topic=topic, where=where)
        else:
            assert cell is not None
            X_WC = pose_from_calibration(poses, frame_id, calibration=calibration, cell=cell, image_topic=topic,
                                         where=where)
        try:
            placed.append((camera_model_from_info(info, X_WC), lens_distortion_from_info(info)))
        except ImageMessageError as err:
            raise BagError(f"{where}: the CameraInfo on {clip(info_topic)}: {err}") from err
        source = "/tf_static" if calibration is None else clip(calibration.source, 200)
        _checked_view(placed[-1][0], shape=shape, table=table, frame=frame_id, source=source, where=where)
    (camera, depth_lens), (color_camera, color_lens) = placed
    if depth_lens is not None:
        depth = undistorted(depth, camera, depth_lens, nearest=True)
    color_hd = color if color_lens is None else undistorted(color, color_camera, color_lens)
    if _registered_to_color(first, color_message, camera=camera, color_camera=color_camera, depth_shape=depth.shape,
                            color_shape=color.shape):
        # The driver registered the depth to the colour image: one camera, nothing to project.
        registered = np.where((np.isfinite(depth) & (depth > 0))[:, :, None], color_hd, 0).astype(np.uint8)
    else:
        registered = registered_color(depth, camera, color, color_camera, distortion=color_lens)
    notes = []
    if len(images) < frames:
        notes.append(f"the bag holds {held} depth frame{'s' * (held != 1)} on {clip(topics.depth)}, fewer than the "
                     f"{frames} asked: the depth is the median of {len(images)}")
    frame = Frame(depth=depth, color=registered, camera=camera,
                  robot_mask=robot_mask(models, joints, camera, depth.shape), color_hd=color_hd,
                  color_camera=color_camera)
    return BagPicture(frame=frame, frames=len(images), frames_asked=frames, joints=joints, notes=notes)
