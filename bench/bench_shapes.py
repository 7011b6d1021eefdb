"""Perception of parts of known outline (a cylinder, an L-bracket) among boxes: accuracy
and time per frame over seeded scenes, beside Open3D.

    python bench/bench_shapes.py [--scenes N] [--first-seed S] [--frames K]

Scenes are seeded S, S + 1, ... (S = 0 and N = 50 by default): workcell.scenes.shape_scene,
the mesh-parts product (models/scenarios/mesh_parts.yaml: a box base part, a cylinder 7 cm
across, an L-bracket 10 x 8 cm) with every part moved up to 12 cm and turned any amount,
one or two box obstacles, noise on, no part hidden from the camera. Ours:
workcell.perception given the catalogue's outlines (known_outlines) on the K-frame median
depth and the colour camera's frame, then identification against the demonstration
scene's objects; and the same on depth alone. Per part: how often it was found (an
object reported within 2 cm of it) and identified (by name), the position error of its
bounding box's centre (mm) and the yaw error modulo its symmetry (deg; none for the
cylinder, 360-degree-unique for the L), against the bounds of 3 mm and 1.5 degrees.

Beside it, when installed (``pip install open3d``), what a user would otherwise write with
Open3D for parts of known shape, on the same point cloud: RANSAC plane and DBSCAN
clusters above it (as bench/bench_perception.py), then each cluster registered to each
mesh part's model cloud (FPFH features, RANSAC global registration, point-to-plane ICP),
the part with the best fitness taken; the box part by its minimal oriented bounding box.
Times are wall times of the perception step alone (rendering and the models' sampling
excluded), and the CPU time of the process over it (all its threads: less disturbed by
other work on a shared machine).
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import replace

import numpy as np
from bench_perception import open3d_box, open3d_clusters

from lfd.identification import identify
from workcell import build_station, load_scenario
from workcell.camera import DEFAULT_FRAMES, capture
from workcell.meshes import load_part_mesh
from workcell.objects import scene_objects, symmetric_yaw_difference
from workcell.perception import known_outlines, perceive_frame
from workcell.scenes import SHAPES_SCENARIO, shape_scene

POSITION_BOUND_MM = 3.0
YAW_BOUND_DEG = 1.5
_VOXEL = 0.003  # m: Open3D's downsampling and feature scale


def yaw_error_deg(yaw, real) -> float:
    """|yaw - real.yaw| in degrees, modulo the real object's symmetry."""
    return abs(math.degrees(symmetric_yaw_difference(yaw, real.yaw, real.size, real.yaw_symmetry)))


def measure(frame, scenario, truth, originals, known, stats) -> None:
    """Our perception and identification on one frame: time and per-part errors."""
    start, cpu = time.perf_counter(), time.process_time()
    result = perceive_frame(frame, known=known)
    found = identify(result.objects, originals, frame=frame, table_z=result.table_height)
    stats["time"].append(time.perf_counter() - start)
    stats["cpu"].append(time.process_time() - cpu)
    stats["obstacles"] += len(scenario.obstacles)
    stats["obstacles_right"] += min(len(found.obstacles), len(scenario.obstacles))
    for name in scenario.parts:
        real = truth[name]
        part = stats["parts"].setdefault(name, _part_stats())
        part["n"] += 1
        part["found"] += any(np.linalg.norm(o.position[:2] - real.position[:2]) < 0.02 for o in result.objects)
        if name in found.parts:
            detected = found.parts[name]
            part["identified"] += 1
            part["position"].append(1000 * np.linalg.norm(detected.position - real.position))
            part["yaw"].append(yaw_error_deg(detected.yaw, real))


def open3d_models(parts: dict) -> dict:
    """Open3D: each mesh part's model cloud (2000 points on its surface, in its frame,
    downsampled as the clusters are) and its FPFH features."""
    import open3d as o3d

    models = {}
    for name, spec in parts.items():
        if spec.shape == "box":
            continue
        mesh = load_part_mesh(spec.mesh_file, name)
        surface = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(mesh.vertices),
                                            o3d.utility.Vector3iVector(mesh.faces))
        models[name] = _features(surface.sample_points_uniformly(2000))
    return models


def _features(cloud):
    """(downsampled cloud with normals, its FPFH features)."""
    import open3d as o3d

    cloud = cloud.voxel_down_sample(_VOXEL)
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=3 * _VOXEL, max_nn=30))
    fpfh = o3d.pipelines.registration.compute_fpfh_feature(
        cloud, o3d.geometry.KDTreeSearchParamHybrid(radius=8 * _VOXEL, max_nn=100))
    return cloud, fpfh


def open3d_parts(frame, models: dict) -> list:
    """Open3D baseline: (part name or None, centre (3,), yaw) per cluster above the table:
    the mesh part whose model registers best to it (FPFH + RANSAC, then ICP) when its
    fitness is at least 0.6, else its oriented bounding box as a box."""
    import open3d as o3d

    registration = o3d.pipelines.registration
    out = []
    for cluster in open3d_clusters(frame):
        centre, yaw, _ = open3d_box(cluster)
        source, source_fpfh = _features(cluster)
        best = (0.6, None, None)
        for name, (model, model_fpfh) in models.items():
            coarse = registration.registration_ransac_based_on_feature_matching(
                source, model, source_fpfh, model_fpfh, True, 2 * _VOXEL,
                registration.TransformationEstimationPointToPoint(False), 3,
                [registration.CorrespondenceCheckerBasedOnEdgeLength(0.9),
                 registration.CorrespondenceCheckerBasedOnDistance(2 * _VOXEL)],
                registration.RANSACConvergenceCriteria(20000, 0.999))
            fine = registration.registration_icp(source, model, _VOXEL, coarse.transformation,
                                                  registration.TransformationEstimationPointToPlane())
            if fine.fitness > best[0]:
                best = (fine.fitness, name, np.linalg.inv(fine.transformation))
        if best[1] is None:
            out.append((None, centre, yaw))
        else:
            X = best[2]  # the model's pose in the world
            out.append((best[1], X[:3, 3], math.atan2(X[1, 0], X[0, 0])))
    return out


def measure_open3d(frame, scenario, truth, models, stats) -> None:
    """The Open3D baseline on one frame: time and per-part errors."""
    start, cpu = time.perf_counter(), time.process_time()
    found = open3d_parts(frame, models)
    stats["time"].append(time.perf_counter() - start)
    stats["cpu"].append(time.process_time() - cpu)
    for name in scenario.parts:
        real = truth[name]
        part = stats["parts"].setdefault(name, _part_stats())
        part["n"] += 1
        near = [f for f in found if np.linalg.norm(f[1][:2] - real.position[:2]) < 0.03]
        if not near:
            continue
        part["found"] += 1
        label, centre, yaw = min(near, key=lambda f: np.linalg.norm(f[1][:2] - real.position[:2]))
        if label == (name if name in models else None):
            part["identified"] += 1
            part["position"].append(1000 * np.linalg.norm(centre[:2] - real.position[:2]))
            part["yaw"].append(yaw_error_deg(yaw, real))


def _part_stats() -> dict:
    return {"n": 0, "found": 0, "identified": 0, "position": [], "yaw": []}


def _stats() -> dict:
    return {"time": [], "cpu": [], "parts": {}, "obstacles": 0, "obstacles_right": 0}


def report(label: str, stats: dict, bounds: bool) -> None:
    t, cpu = np.array(stats["time"]) * 1000, np.array(stats["cpu"]) * 1000
    print(f"{label}: {np.median(t):.1f} ms a frame (p95 {np.percentile(t, 95):.1f}), "
          f"CPU {np.median(cpu):.1f} ms (p95 {np.percentile(cpu, 95):.1f})")
    for name, part in stats["parts"].items():
        p, y = np.array(part["position"]), np.array(part["yaw"])
        line = f"  {name:<10} found {part['found']}/{part['n']} identified {part['identified']}/{part['n']}"
        if len(p):
            line += (f"  position mm p50 {np.median(p):.2f} p95 {np.percentile(p, 95):.2f} max {p.max():.2f}"
                     f"  yaw deg p50 {np.median(y):.2f} p95 {np.percentile(y, 95):.2f} max {y.max():.2f}")
            if bounds:
                within = p.max() <= POSITION_BOUND_MM and y.max() <= YAW_BOUND_DEG \
                    and part["identified"] == part["n"]
                line += "  within bounds" if within else "  OUTSIDE the bounds"
        print(line)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenes", type=int, default=50)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--frames", type=int, default=DEFAULT_FRAMES)
    args = parser.parse_args()
    try:
        import open3d

        open3d.utility.random.seed(0)
        with_open3d = True
    except ImportError:
        with_open3d = False
    base = load_scenario(SHAPES_SCENARIO)
    default = build_station(base)
    originals = scene_objects(default, default.create_context())
    known = known_outlines(base.assembly.parts)
    models = open3d_models(base.assembly.parts) if with_open3d else {}
    camera_xyz = default.plant.GetFrameByName("camera_optical").CalcPoseInWorld(
        default.plant.CreateDefaultContext()).translation()
    ours, depth_only, theirs = _stats(), _stats(), _stats()
    for seed in range(args.first_seed, args.first_seed + args.scenes):
        scenario = shape_scene(seed, camera_xyz=camera_xyz, scenario=base)
        station = build_station(scenario)
        context = station.create_context()
        frame = capture(station, context, frames=args.frames)
        truth = {o.name: o for o in scene_objects(station, context)}
        measure(frame, scenario, truth, originals, known, ours)
        measure(replace(frame, color_hd=None), scenario, truth, originals, known, depth_only)
        if with_open3d:
            measure_open3d(frame, scenario, truth, models, theirs)
    print(f"{args.scenes} scenes (seeds {args.first_seed}..{args.first_seed + args.scenes - 1}), "
          f"{args.frames}-frame median depth 512 x 424, one colour frame 1920 x 1080; "
          f"bounds {POSITION_BOUND_MM:g} mm, {YAW_BOUND_DEG:g} deg")
    report("ours (identified)", ours, bounds=True)
    print(f"  obstacles reported as obstacles: {ours['obstacles_right']}/{ours['obstacles']}")
    report("ours, depth alone", depth_only, bounds=True)
    if with_open3d:
        report("open3d plane+DBSCAN+FPFH/RANSAC+ICP", theirs, bounds=False)
        print(f"time ratio open3d / ours: {np.median(theirs['time']) / np.median(ours['time']):.2f} "
              f"(CPU {np.median(theirs['cpu']) / np.median(ours['cpu']):.2f})")
    else:
        print("open3d is not installed: pip install open3d to run the baseline beside ours")


if __name__ == "__main__":
    main()
