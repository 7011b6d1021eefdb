"""Perception against the truth on the evaluation's worlds: every part and every tool.

    python bench/bench_tool_coverage.py [--difficulty perception|hard|cluttered] [--scenes N]
                                        [--seed S] [--workers W] [--db DB] [--cases] [--json FILE]

The scenes are ``lfd evaluate``'s (``--difficulty``, ``--scenes``, ``--seed``: the same
layouts, tools 2-35 cm high, as close as 2.5 cm to parts), or with ``--difficulty
perception`` bench_perception.py's (0-2 tools up to 12 cm, seeded ``--seed`` onwards). Each is perceived as the
online phase does it (``OnlinePhase.perceive``: the 9-frame median depth and the colour
frame, identification, the known-size refit of the parts, the hidden sides of the tools
taken as far as they may reach), and compared with the plant's true poses:

- a part: its position and yaw error; above 3 mm or 2 degrees without "position" or
  "yaw" flagged uncertain, it is a silent error;
- a tool: how far its farthest true footprint corner lies outside the reported tool that
  covers it best, and how far its true top lies above that tool's top. Beyond 2 mm it is
  uncovered; "unseen" when no reported tool overlaps it, else "short". Beside it, the
  same for the tools as measured (before their hidden sides were taken farther out),
  which is what the reach adds. An uncovered tool whose top, where uncovered, stands
  where another tool hides it from the camera (within 1 cm) is the collaborator's to
  look at (the plan that goes there asks); the rest are defects.

It prints the counts and, with ``--cases`` (and always for defects), every case with its
seed and scene: ``lfd evaluate --difficulty D --scenes N --seed S --only I`` reproduces it.
``--json`` writes every scene's reported objects, to compare two versions scene by scene.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial import ConvexHull

from lfd.evaluation import scene_jobs
from lfd.cli._common import existing_database
from lfd.identification import identify, originals_from_demos
from lfd.learning import newest_or_learned_model
from lfd.online import OnlinePhase
from verify.unseen import hidden_volume
from workcell import build_station
from workcell.objects import canonical_box, footprint_corners, scene_objects, symmetric_yaw_difference
from workcell.perception.box_pixels import to_box_frame
from workcell.scenario import DEFAULT_SCENARIO, load_scenario
from workcell.scenes import random_scene

COVERED_M = 0.002  # m: a tool is covered when no true corner lies farther outside
SILENT_POSITION_M = 0.003
SILENT_YAW_DEG = 2.0
HIDDEN_MARGIN_M = 0.01  # m: beside a depth step the camera has no reliable depth either


@dataclass(frozen=True)
class ToolCase:
    name: str
    size: tuple
    outside_m: float  # the farthest true corner (or the top) outside the best reported tool
    measured_outside_m: float  # the same, against the tools as measured
    kind: str  # "covered", "unseen" or "short"
    flagged: tuple  # what perception flagged uncertain of the best reported tool
    top_short_m: float  # how far the true top lies above that tool's top
    behind_another: bool  # all of its top that is uncovered is hidden from the camera by another tool


def _outside(true_corners: np.ndarray, true_top: float, reported) -> float:
    """How far (m) the farthest of ``true_corners`` (4, 2) lies outside ``reported``'s
    footprint, or the true top above its top, whichever is more."""
    local = np.abs(to_box_frame(true_corners, reported.position[:2], reported.yaw)) - np.asarray(reported.size[:2]) / 2
    top = true_top - (reported.position[2] + reported.size[2] / 2)
    return float(max(0.0, local.max(), top))


def _box_grid(xy, yaw_deg: float, size, bottom_z: float, n: int = 5) -> np.ndarray:
    u = np.linspace(-0.5, 0.5, n)
    local = np.stack(np.meshgrid(u, u, u + 0.5, indexing="ij"), axis=-1).reshape(-1, 3) * np.asarray(size)
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    world = local[:, :2] @ np.array([[c, s], [-s, c]]) + np.asarray(xy)
    return np.column_stack([world, bottom_z + np.clip(local[:, 2], 0.001, None)])


def _inside(points: np.ndarray, obj, grow: float) -> np.ndarray:
    local = to_box_frame(points[:, :2], obj.position[:2], obj.yaw)
    return np.all(np.abs(local) <= np.asarray(obj.size[:2]) / 2 + grow, axis=1) & \
        (np.abs(points[:, 2] - obj.position[2]) <= obj.size[2] / 2 + grow)


def measure_scene(job, originals) -> dict:
    """Perceive ``job``'s scene as the online phase does; the errors of its parts and tools."""
    started = time.perf_counter()
    phase = OnlinePhase(job.scenario, originals)
    scene = phase.perceive()
    measured = identify(scene.detections.objects, originals, frame=scene.frame,
                        table_z=scene.detections.table_height).obstacles
    station = build_station(job.scenario, cameras=False)
    truth = {o.name: o for o in scene_objects(station, station.create_context())}
    parts = []
    for name, detected in scene.parts.items():
        true = truth[name]
        error_m = float(np.linalg.norm(np.asarray(detected.position[:2]) - true.position[:2]))
        yaw_c, _ = canonical_box(detected.yaw, true.size)
        error_deg = abs(math.degrees(symmetric_yaw_difference(yaw_c, true.yaw, true.size, true.yaw_symmetry)))
        silent = (error_m > SILENT_POSITION_M and "position" not in detected.uncertain) or \
                 (error_deg > SILENT_YAW_DEG and "yaw" not in detected.uncertain)
        parts.append({"name": name, "error_mm": 1000 * error_m, "error_deg": error_deg, "silent": silent,
                      "uncertain": list(detected.uncertain)})
    table_z = scene.detections.table_height
    tools = []
    for obstacle in job.scenario.obstacles:
        true = truth[obstacle.name]
        corners = footprint_corners(true.position[:2], math.degrees(true.yaw), true.size)
        top = float(true.position[2] + true.size[2] / 2)
        best = min(scene.obstacles, key=lambda r: _outside(corners, top, r), default=None)
        outside = math.inf if best is None else _outside(corners, top, best)
        before = min((_outside(corners, top, r) for r in measured), default=math.inf)
        grid = _box_grid(true.position[:2], math.degrees(true.yaw), true.size, table_z)
        known = np.zeros(len(grid), dtype=bool)
        for reported in scene.obstacles:
            known |= _inside(grid, reported, COVERED_M)
        # What the camera could see of it is its top: uncovered there and hidden by another
        # (3 mm inside its edges: a point on an edge falls in the pixel beside).
        inset = np.maximum(np.asarray(true.size[:2]) - 0.006, 0.0)
        top_grid = _box_grid(true.position[:2], math.degrees(true.yaw), (*inset, true.size[2]), table_z)
        top_grid = top_grid[top_grid[:, 2] >= top_grid[:, 2].max() - 1e-9]
        top_known = np.zeros(len(top_grid), dtype=bool)
        for reported in scene.obstacles:
            top_known |= _inside(top_grid, reported, COVERED_M)
        hidden = np.zeros(len(top_grid), dtype=bool)
        for other in scene.obstacles:
            if other.seen_from is not None and not _inside(np.asarray(true.position)[None], other, 0.0)[0]:
                equations = ConvexHull(hidden_volume(other, other.seen_from)).equations
                hidden |= np.all(top_grid @ equations[:, :3].T + equations[:, 3] <= HIDDEN_MARGIN_M, axis=1)
        kind = "covered" if outside <= COVERED_M else ("short" if known.any() else "unseen")
        flagged = () if best is None or kind == "unseen" else tuple(best.uncertain)
        top_short = 0.0 if best is None else max(0.0, top - float(best.position[2] + best.size[2] / 2))
        tools.append(ToolCase(obstacle.name, tuple(round(float(v), 3) for v in true.size), outside, before, kind,
                              flagged, top_short, bool(np.all(hidden | top_known))).__dict__)
    pushed = sum(not np.allclose(a.size, b.size) for a, b in zip(measured, scene.obstacles, strict=True))
    reported = {"parts": {n: _pose(o) for n, o in sorted(scene.parts.items())},
                "obstacles": sorted(_pose(o) for o in scene.obstacles)}
    return {"index": job.index, "parts": parts, "tools": tools, "seconds": time.perf_counter() - started,
            "missing": list(scene.missing), "tools_pushed": int(pushed), "reported": reported}


def _pose(obj) -> list:
    """x, y (mm, to 0.01), yaw (deg, to 0.01) and size (mm) of a reported object: what two
    versions are compared by."""
    return [round(1000 * float(obj.position[0]), 2), round(1000 * float(obj.position[1]), 2),
            round(math.degrees(obj.yaw), 2), *(round(1000 * float(v), 2) for v in obj.size)]


@dataclass(frozen=True)
class PerceptionJob:
    """One of bench/bench_perception.py's scenes: its seed is its index."""

    index: int
    scenario: object


def perception_jobs(base, *, first_seed: int, n_scenes: int) -> list:
    station = build_station(base, cameras=False)
    camera_xyz = station.plant.GetFrameByName("camera_optical").CalcPoseInWorld(
        station.plant.CreateDefaultContext()).translation()
    return [PerceptionJob(seed, random_scene(base, np.random.default_rng(seed), camera_xyz=camera_xyz).with_seed(seed))
            for seed in range(first_seed, first_seed + n_scenes)]


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--difficulty", choices=["perception", "hard", "cluttered"], default="cluttered",
                        help="perception: bench_perception.py's scenes, seeded --seed, --seed + 1, ...")
    parser.add_argument("--scenes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--db", default="lfd.db", help="the robot database whose demos' parts are identified")
    parser.add_argument("--cases", action="store_true", help="print every tool not covered, not only defects")
    parser.add_argument("--json", default=None, metavar="FILE",
                        help="also write every scene's reported objects and errors there (to compare two versions)")
    args = parser.parse_args(argv)
    with existing_database(args.db) as db:
        model = newest_or_learned_model(db)
        originals = list(originals_from_demos(db.demo(d) for d in model.demo_ids))
    base = load_scenario(DEFAULT_SCENARIO)
    if args.difficulty == "perception":
        jobs = perception_jobs(base, first_seed=args.seed, n_scenes=args.scenes)
    else:
        jobs = scene_jobs(base, model.task, n_scenes=args.scenes, seed=args.seed, difficulty=args.difficulty)
    started = time.perf_counter()
    with ProcessPoolExecutor(args.workers) as pool:
        results = list(pool.map(measure_scene, jobs, [originals] * len(jobs)))
    wall = time.perf_counter() - started
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))
    if args.difficulty == "perception":
        where = f"bench_perception.py's seeds {args.seed}..{args.seed + args.scenes - 1}"

        def again(i):
            return f"bench/bench_perception.py --first-seed {i} --scenes 1"
    else:
        where = f"--difficulty {args.difficulty} --scenes {args.scenes} --seed {args.seed}"

        def again(i):
            return f"lfd evaluate {where} --only {i}"
    parts = [(r["index"], p) for r in results for p in r["parts"]]
    tools = [(r["index"], t) for r in results for t in r["tools"]]
    missing = [(r["index"], m) for r in results for m in r["missing"]]
    print(f"{len(results)} scenes ({where}), {wall:.0f} s on {args.workers} workers")
    print(f"parts: {len(parts)} identified, {len(missing)} missing; silent errors (> {1000 * SILENT_POSITION_M:g} mm "
          f"or {SILENT_YAW_DEG:g} deg, not flagged): {sum(p['silent'] for _, p in parts)}")
    errors = np.array([p["error_mm"] for _, p in parts])
    if len(errors):
        print(f"  position error: median {np.median(errors):.2f} mm, 95th {np.percentile(errors, 95):.2f}, "
              f"worst {errors.max():.2f}")
    for kind in ("covered", "short", "unseen"):
        group = [t for _, t in tools if t["kind"] == kind]
        behind = sum(t["behind_another"] for t in group)
        print(f"tools {kind}: {len(group)}" + ("" if kind == "covered" else f" ({behind} wholly behind another tool)"))
    before = sum(t["measured_outside_m"] <= COVERED_M for _, t in tools)
    print(f"tools covered within {1000 * COVERED_M:g} mm: {sum(t['kind'] == 'covered' for _, t in tools)} of "
          f"{len(tools)} as reported, {before} as measured (before the hidden sides were taken farther out)")
    pushed = [r["index"] for r in results if r["tools_pushed"]]
    print(f"scenes with a tool taken farther out than measured: {len(pushed)} ({','.join(map(str, pushed))})")
    defects = [(i, t) for i, t in tools if t["kind"] != "covered" and not t["behind_another"]]
    print(f"defects: {len(defects)} tools uncovered and not behind another tool, "
          f"{sum(p['silent'] for _, p in parts)} silent part errors")
    for i, t in tools:
        if t["kind"] != "covered" and (args.cases or not t["behind_another"]):
            print(f"  scene {i} ({again(i)}): {t['name']} {t['size']} {t['kind']}, "
                  f"{1000 * t['outside_m']:.1f} mm outside (measured: {1000 * t['measured_outside_m']:.1f}; top "
                  f"{1000 * t['top_short_m']:.1f} mm short), flagged {list(t['flagged'])}"
                  + (", behind another tool" if t["behind_another"] else ""))
    for i, p in parts:
        if p["silent"]:
            print(f"  scene {i} ({again(i)}): {p['name']} {p['error_mm']:.1f} mm, {p['error_deg']:.2f} deg, "
                  f"flagged {p['uncertain']}")


if __name__ == "__main__":
    main()
