"""The options of a scene's rosbag2 of RGB-D frames: the topics (``lfd scene record-bag``
writes them, ``lfd perceive/adapt/plan --bag`` reads them) and the bag itself."""

from __future__ import annotations

from pathlib import Path

from lfd.cli._common import joint_prefix, topic_name
from lfd.rgbd_bags import SceneBag
from workcell.ros2_images import CameraTopics

__all__ = ["add_topics", "add_bag", "topics_of", "scene_bag"]

_DEFAULT = CameraTopics()
_TOPICS = (("depth", "the depth image"), ("depth_info", "the depth camera's CameraInfo"),
           ("color", "the colour image (compressed: on its /compressed)"),
           ("color_info", "the colour camera's CameraInfo"), ("joint", "the arms' JointState"),
           ("tf", "the static transforms"))
_FIELDS = {"depth": "depth", "depth_info": "depth_info", "color": "color", "color_info": "color_info",
           "joint": "joints", "tf": "tf_static"}


def add_topics(parser) -> None:
    """--depth-topic ... --tf-topic and --prefix-left/--prefix-right, defaults the Azure
    Kinect ROS driver's and the UR driver's names."""
    for name, what in _TOPICS:
        default = getattr(_DEFAULT, _FIELDS[name])
        parser.add_argument(f"--{name.replace('_', '-')}-topic", dest=f"{name}_topic", type=topic_name,
                            default=default, help=f"{what} (default: {default})")
    for arm, prefix in _DEFAULT.prefixes.items():
        parser.add_argument(f"--prefix-{arm}", type=joint_prefix, default=prefix,
                            help=f"the {arm} arm's joint-name prefix in the joint states (default: {prefix})")


def add_bag(parser) -> None:
    """--bag BAG and its topics."""
    parser.add_argument("--bag", default=None,
                        help="perceive the scene in this rosbag2 of RGB-D frames (lfd scene record-bag, or a real "
                             "camera's: docs/real_camera.md) instead of the simulator's camera; --frames of its "
                             "depth images are filtered")
    add_topics(parser)


def topics_of(args) -> CameraTopics:
    return CameraTopics(**{_FIELDS[name]: getattr(args, f"{name}_topic") for name, _ in _TOPICS},
                        prefixes={"left": args.prefix_left, "right": args.prefix_right})


def scene_bag(args) -> SceneBag | None:
    """The bag ``--bag`` names, or None (the simulator's camera)."""
    return None if args.bag is None else SceneBag(Path(args.bag), topics_of(args))
