"""The options of a scene's rosbag2 of RGB-D frames: the camera driver whose topic names
it holds (``--driver``, each topic an option over it; ``lfd scene record-bag`` writes
them, ``--bag`` reads them), the bag itself and the camera's calibration."""

from __future__ import annotations

from pathlib import Path

from lfd.cli._common import joint_prefix, topic_name
from lfd.rgbd_bags import SceneBag
from workcell.camera_drivers import DEFAULT_DRIVER, DRIVERS, CameraDriver
from workcell.errors import UserError, clip
from workcell.ros2_images import CameraTopics

__all__ = ["add_topics", "add_bag", "topics_of", "driver_of", "scene_bag"]

_DEFAULT = CameraTopics()
_TOPICS = (("depth", "the depth image"), ("depth_info", "the depth camera's CameraInfo"),
           ("color", "the colour image (compressed: on its /compressed)"),
           ("color_info", "the colour camera's CameraInfo"), ("joint", "the arms' JointState"),
           ("tf", "the static transforms"))
_FIELDS = {"depth": "depth", "depth_info": "depth_info", "color": "color", "color_info": "color_info",
           "joint": "joints", "tf": "tf_static"}


def add_topics(parser) -> None:
    """--driver, --depth-topic ... --tf-topic (each over the driver's name) and
    --prefix-left/--prefix-right (the UR driver's)."""
    parser.add_argument("--driver", choices=sorted(DRIVERS), default=DEFAULT_DRIVER,
                        help=f"the camera driver whose default topic and frame names the bag holds (default: "
                             f"{DEFAULT_DRIVER}; docs/real_camera.md lists them)")
    for name, what in _TOPICS:
        default = getattr(_DEFAULT, _FIELDS[name])
        parser.add_argument(f"--{name.replace('_', '-')}-topic", dest=f"{name}_topic", type=topic_name,
                            default=None, help=f"{what} (default: the --driver's; {DEFAULT_DRIVER}: {default})")
    for arm, prefix in _DEFAULT.prefixes.items():
        parser.add_argument(f"--prefix-{arm}", type=joint_prefix, default=prefix,
                            help=f"the {arm} arm's joint-name prefix in the joint states (default: {prefix})")


def add_bag(parser) -> None:
    """--bag BAG, its topics and --calibration FILE."""
    parser.add_argument("--bag", default=None,
                        help="perceive the scene in this rosbag2 of RGB-D frames (lfd scene record-bag, or a real "
                             "camera's: docs/real_camera.md) instead of the simulator's camera; --frames of its "
                             "depth images are filtered")
    parser.add_argument("--calibration", default=None, metavar="FILE",
                        help="the camera's pose in the cell from a hand-eye calibration file (easy_handeye2's "
                             ".calib, MoveIt 2's .launch.py, or parent/child/translation/rotation YAML: "
                             "docs/real_camera.md); it wins over the bag's "
                             "/tf_static (default: the bag's /tf_static)")
    add_topics(parser)


def driver_of(args) -> CameraDriver:
    """The ``--driver``'s names."""
    return DRIVERS[args.driver]


def topics_of(args) -> CameraTopics:
    """The ``--driver``'s topics, each given topic option over it."""
    preset = driver_of(args).topics
    return CameraTopics(**{_FIELDS[name]: getattr(args, f"{name}_topic") or getattr(preset, _FIELDS[name])
                           for name, _ in _TOPICS},
                        prefixes={"left": args.prefix_left, "right": args.prefix_right})


def scene_bag(args) -> SceneBag | None:
    """The bag ``--bag`` names, or None (the simulator's camera)."""
    if args.bag is None:
        if args.calibration is not None:
            raise UserError(f"--calibration {clip(args.calibration, 200)}: a calibration places a bag's camera; "
                            f"give the bag with --bag (the simulator's camera is placed by the cell)")
        return None
    return SceneBag(Path(args.bag), topics_of(args), calibration=None if args.calibration is None else
                    Path(args.calibration))
