"""Perception: time per frame and accuracy over seeded random scenes, beside Open3D.

    python bench/bench_perception.py [--scenes N] [--first-seed S] [--frames K] [--profile P] [--bag]

Scenes are seeded S, S + 1, ... (S = 0 by default: seeds 0..99 are the measure; other
seeds, e.g. --first-seed 100, check that nothing was tuned to those). Each scene: the
default scene with parts moved up to 10 cm and turned up to 45 degrees,
0-2 obstacles, noise on, no part hidden from the camera. Ours: workcell.perception on
the K-frame median depth and the colour camera's frame, then identification and the
known-size refinement; and the same on depth alone (what the colour adds).
``--profile`` names the head camera's profile (``kinect_v2``, the default, or
``realsense_d435``: docs/cell.md); ``--bag`` also records each scene as a rosbag2
(``lfd scene record-bag``: 32FC1 depth, raw colour) and perceives it through the bag
reader, and prints the time per frame through the bag (reading: decoding, the median,
the self-filter's rendering, the undistortion, the registration; then perception)
beside the live camera's (the capture, then perception). ``--per-part`` prints every
identified part's errors to every digit, to compare two versions by.
Beside it, when installed (``pip install open3d``), what a user would otherwise write
with Open3D on the same point cloud: RANSAC plane, DBSCAN clusters above it, and each
cluster's minimal oriented bounding box. Accuracy is against the plant's true poses;
times are wall times of the perception step alone (rendering excluded), the
process's CPU time beside them (on a shared machine the steadier of the two).
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

import workcell
from lfd.identification import identify
from lfd.rgbd_bags import read_bag_picture
from workcell import build_station, load_scenario, parse_scenario
from workcell.camera import DEFAULT_FRAMES, capture, registered_color
from workcell.camera_profiles import PROFILES
from workcell.lens import undistorted
from workcell.objects import canonical_box, scene_objects, symmetric_yaw_difference
from workcell.perception import perceive_frame
from workcell.perception.table import back_project
from workcell.rgbd_recording import record_scene_bag
from workcell.scenario import DEFAULT_SCENARIO
from workcell.scenes import random_scene
from workcell.yaml_files import read_yaml


def open3d_clusters(frame, table_threshold=0.008) -> list:
    """Open3D: the point clouds of the clusters above the table plane (RANSAC plane,
    DBSCAN clusters of 40 points or more), the robot's pixels left out."""
    import open3d as o3d

    points, _, valid = back_project(frame.depth.astype(np.float64), frame.camera)
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points[valid & ~frame.robot_mask]))
    plane, inliers = cloud.segment_plane(table_threshold, 3, 200)
    a, b, c, d = plane
    xyz = np.asarray(cloud.points)
    height = (xyz @ np.array([a, b, c]) + d) / math.copysign(math.sqrt(a * a + b * b + c * c), c)
    above = cloud.select_by_index(np.flatnonzero((height > 0.006) & (height < 0.5)))
    labels = np.asarray(above.cluster_dbscan(eps=0.01, min_points=10))
    clusters = [above.select_by_index(np.flatnonzero(labels == k))
                for k in range(labels.max() + 1 if len(labels) else 0)]
    return [cluster for cluster in clusters if len(cluster.points) >= 40]


def open3d_box(cluster) -> tuple:
    """(centre (3,), yaw, size (3,)) of a cluster's minimal oriented bounding box (Open3D)."""
    box = cluster.get_minimal_oriented_bounding_box()
    R = np.asarray(box.R)
    extent = np.asarray(box.extent)
    up = int(np.argmax(np.abs(R[2, :])))
    horizontal = [i for i in range(3) if i != up]
    yaw = math.atan2(R[1, horizontal[0]], R[0, horizontal[0]])
    yaw, size = canonical_box(yaw, (extent[horizontal[0]], extent[horizontal[1]], extent[up]))
    return np.asarray(box.center), yaw, np.array(size)


def open3d_boxes(frame, table_threshold=0.008):
    """Open3D baseline: (centre (3,), yaw, size (3,)) per cluster above the table plane."""
    return [open3d_box(cluster) for cluster in open3d_clusters(frame, table_threshold)]


def measure(frame, scenario, truth, originals, stats) -> None:
    """Our perception and identification on one frame: time and errors into ``stats``."""
    start, start_cpu = time.perf_counter(), time.process_time()
    result = perceive_frame(frame)
    found = identify(result.objects, originals, frame=frame, table_z=result.table_height)
    stats["time"].append(time.perf_counter() - start)
    stats["cpu"].append(time.process_time() - start_cpu)
    stats["parts"] += len(scenario.parts)
    stats["obstacles"] += len(scenario.obstacles)
    stats["obstacles_right"] += min(len(found.obstacles), len(scenario.obstacles))
    for name, detected in found.parts.items():
        real = truth[name]
        stats["found"] += 1
        stats["position"].append(np.linalg.norm(detected.position - real.position))
        stats["yaw"].append(abs(math.degrees(symmetric_yaw_difference(detected.yaw, real.yaw, real.size))))
        stats["per_part"].append((scenario.seed, name, stats["position"][-1], stats["yaw"][-1]))
    for detected in result.objects:
        name = min(truth, key=lambda n: np.linalg.norm(truth[n].position[:2] - detected.position[:2]))
        if name in scenario.parts and not detected.uncertain:
            stats["size"].append(np.max(np.abs(detected.size - truth[name].size)))


def measure_open3d(frame, scenario, truth, stats) -> None:
    """The Open3D baseline on one frame: time and errors into ``stats``."""
    start, start_cpu = time.perf_counter(), time.process_time()
    boxes = open3d_boxes(frame)
    stats["time"].append(time.perf_counter() - start)
    stats["cpu"].append(time.process_time() - start_cpu)
    for name in scenario.parts:
        real = truth[name]
        if not boxes:
            continue
        centre, yaw, size = min(boxes, key=lambda b: np.linalg.norm(b[0][:2] - real.position[:2]))
        if np.linalg.norm(centre[:2] - real.position[:2]) < 0.03:
            stats["found"] += 1
            stats["position"].append(np.linalg.norm(centre[:2] - real.position[:2]))
            stats["yaw"].append(abs(math.degrees(symmetric_yaw_difference(yaw, real.yaw, real.size))))
            stats["size"].append(np.max(np.abs(size - real.size)))


def line(label, stats, parts) -> None:
    p = np.array(stats["position"]) * 1000
    y = np.array(stats["yaw"])
    s = np.array(stats["size"]) * 1000
    t = np.array(stats["time"]) * 1000
    cpu = 1000 * np.median(stats["cpu"])
    print(f"{label:<22} {np.median(t):7.1f} ms (CPU {cpu:.1f})  found {stats['found']}/{parts}  "
          f"position mm p50 {np.median(p):.2f} p95 {np.percentile(p, 95):.2f} max {p.max():.2f}  "
          f"yaw deg p50 {np.median(y):.2f} p95 {np.percentile(y, 95):.2f} max {y.max():.2f}  "
          f"size mm p50 {np.median(s):.2f} p95 {np.percentile(s, 95):.2f} max {s.max():.2f}")


def _stats() -> dict:
    return {"time": [], "cpu": [], "position": [], "yaw": [], "size": [], "found": 0, "parts": 0,
            "obstacles_right": 0, "obstacles": 0, "per_part": []}


def per_part_lines(label: str, stats) -> list:
    """One line per identified part: its scene's seed, its name, its position error (m)
    and yaw error (degrees) to every digit (a fingerprint to compare two versions by)."""
    return [f"{label}: seed {seed} {name} position_m {float(position)!r} yaw_deg {float(yaw)!r}"
            for seed, name, position, yaw in stats["per_part"]]


def base_scenario(profile: str | None):
    """The default scene, with the head camera of ``profile`` (None: the scenario's own)."""
    if profile is None:
        return load_scenario()
    data = read_yaml(DEFAULT_SCENARIO)
    data["camera"] = {"profile": profile}  # the profile's sizes, not the Kinect's written there
    return parse_scenario(data, source=str(DEFAULT_SCENARIO))


def bag_frame(station, context, scenario, frames: int, folder: Path, stats) -> object:
    """The scene recorded as a bag and read back: the frame, its reading and undistortion
    times into ``stats``."""
    bag = folder / f"scene_{scenario.seed}"
    record_scene_bag(station, context, bag, frames=frames, start_ns=1_765_000_000 * 1_000_000_000)
    start = time.perf_counter()
    picture = read_bag_picture(bag, models=scenario.models, frames=frames)
    stats["read"].append(time.perf_counter() - start)
    frame = picture.frame
    lens = scenario.camera.profile.color_distortion
    if lens is not None:
        start = time.perf_counter()
        undistorted(frame.color_hd, frame.color_camera, lens)
        stats["undistort"].append(time.perf_counter() - start)
    start = time.perf_counter()
    registered_color(frame.depth, frame.camera, frame.color_hd, frame.color_camera, distortion=lens)
    stats["register"].append(time.perf_counter() - start)
    return frame


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenes", type=int, default=100)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--frames", type=int, default=DEFAULT_FRAMES)
    parser.add_argument("--profile", choices=sorted(PROFILES), default=None,
                        help="the head camera's profile (default: the default scene's, kinect_v2)")
    parser.add_argument("--bag", action="store_true", help="also perceive each scene through a recorded bag")
    parser.add_argument("--per-part", action="store_true",
                        help="also print every identified part's position and yaw error to every digit")
    args = parser.parse_args()
    try:
        import open3d  # noqa: F401

        with_open3d = True
    except ImportError:
        with_open3d = False
    base = base_scenario(args.profile)
    default = build_station(base)
    originals = scene_objects(default, default.create_context())
    camera_xyz = default.plant.GetFrameByName("camera_optical").CalcPoseInWorld(
        default.plant.CreateDefaultContext()).translation()
    ours, depth_only, theirs, bagged = _stats(), _stats(), _stats(), _stats()
    ours.update(capture=[])
    bagged.update(read=[], undistort=[], register=[])
    folder = Path(tempfile.mkdtemp(prefix="bench_perception_"))
    for seed in range(args.first_seed, args.first_seed + args.scenes):
        scenario = random_scene(base, np.random.default_rng(seed), camera_xyz=camera_xyz).with_seed(seed)
        station = build_station(scenario)
        context = station.create_context()
        start = time.perf_counter()
        frame = capture(station, context, frames=args.frames)
        ours["capture"].append(time.perf_counter() - start)
        truth = {o.name: o for o in scene_objects(station, context)}
        measure(frame, scenario, truth, originals, ours)
        measure(replace(frame, color_hd=None), scenario, truth, originals, depth_only)
        if with_open3d:
            measure_open3d(frame, scenario, truth, theirs)
        if args.bag:
            measure(bag_frame(station, context, scenario, args.frames, folder, bagged), scenario, truth, originals,
                    bagged)
    camera = base.camera
    print(f"perception from {os.path.dirname(os.path.dirname(workcell.__file__))}")
    print(f"{args.scenes} scenes (seeds {args.first_seed}..{args.first_seed + args.scenes - 1}), camera "
          f"{camera.profile.name}: {args.frames}-frame median depth {camera.width} x {camera.height}, one colour "
          f"frame {camera.color_width} x {camera.color_height}")
    line("ours (identified)", ours, ours["parts"])
    print(f"{'':<22} obstacles reported as obstacles: {ours['obstacles_right']}/{ours['obstacles']}")
    line("ours, depth alone", depth_only, depth_only["parts"])
    if with_open3d:
        line("open3d plane+DBSCAN+OBB", theirs, ours["parts"])
    else:
        print("open3d is not installed: pip install open3d to run the baseline beside ours")
    print(colour_time_line(ours, theirs if with_open3d else None))
    if args.bag:
        line("ours, through a bag", bagged, bagged["parts"])
        print(frame_time_lines(ours, bagged, args.frames))
    if args.per_part:
        for label, stats in (("ours", ours), ("depth alone", depth_only)) + ((("bag", bagged),) if args.bag else ()):
            print("\n".join(per_part_lines(label, stats)))


def frame_time_lines(live, bagged, frames: int) -> str:
    """Median time per frame (ms) of the live camera and of the bag, side by side: getting
    the frame, then perception and identification on it."""
    def ms(values) -> float:
        return 1000 * float(np.median(values))

    live_total = ms(live["capture"]) + ms(live["time"])
    bag_total = ms(bagged["read"]) + ms(bagged["time"])
    parts = f"registration {ms(bagged['register']):.1f} ms"
    if bagged["undistort"]:
        parts = f"undistortion {ms(bagged['undistort']):.1f} ms, " + parts
    return (f"time per frame (median): live camera {live_total:.1f} ms = capture {ms(live['capture']):.1f} ms "
            f"(the simulator rendering {frames} depth frames and the colour frame, the median; with a lens its "
            f"undistortion and the registration) + perception {ms(live['time']):.1f} ms\n"
            f"{'':<25}through the bag {bag_total:.1f} ms = reading {ms(bagged['read']):.1f} ms ({frames} depth "
            f"frames and the colour frame decoded, the median, the self-filter's rendering; {parts}) + perception "
            f"{ms(bagged['time']):.1f} ms")


def colour_time_line(ours, theirs=None) -> str:
    """Median time per frame with the colour fit (perception and identification), the
    peer's beside it when it ran, and their ratio."""
    ours_ms = 1000 * np.median(ours["time"])
    text = f"per frame with the colour fit: ours {ours_ms:.1f} ms"
    if ours.get("cpu"):
        text += f" (CPU {1000 * np.median(ours['cpu']):.1f} ms)"
    if theirs is not None:
        theirs_ms = 1000 * np.median(theirs["time"])
        text += f", open3d {theirs_ms:.1f} ms, time ratio open3d / ours {theirs_ms / ours_ms:.2f}"
    return text


if __name__ == "__main__":
    main()
