"""``lfd scene`` and ``lfd sim``: the simulated cell itself (shown, its camera recorded as a bag)."""

from __future__ import annotations

import json
from pathlib import Path

from lfd.cli._camera_bags import add_topics, driver_of, topics_of
from lfd.cli._common import MAX_FRAMES, add_scenario, at_least, command, output_file, output_folder
from workcell import build_station, load_scenario
from workcell.camera import DEFAULT_FRAMES
from workcell.files import write_atomically
from workcell.local_meshcat import local_meshcat
from workcell.pictures import frame_cell, render_overview, write_html, write_png
from workcell.rgbd_recording import STORAGES, record_scene_bag
from workcell.ros2_images import COLOR_FORMATS, DEPTH_ENCODINGS
from workcell.scripted import simulate_pick_place

__all__ = ["add_commands"]


def add_commands(commands) -> None:
    scene = commands.add_parser("scene", help="the simulated workcell").add_subparsers(
        dest="scene_command", required=True)
    show = command(scene, "show", "write a self-contained meshcat page of the scene", _scene_show)
    add_scenario(show)
    show.add_argument("--html", type=output_file, required=True, help="output HTML file")
    show.add_argument("--png", type=output_file, default=None, help="also render the cell and the head camera to PNG")
    record = command(scene, "record-bag", "record the head camera's RGB-D frames of the scene as a rosbag2",
                     _scene_record_bag)
    add_scenario(record)
    record.add_argument("--out", type=output_folder, required=True, help="the bag folder to make (must not exist)")
    record.add_argument("--frames", type=at_least(1, MAX_FRAMES), default=DEFAULT_FRAMES,
                        help=f"frames to record, at 30 Hz (default {DEFAULT_FRAMES}: what lfd perceive filters)")
    record.add_argument("--storage", choices=sorted(STORAGES), default="sqlite3",
                        help="the bag's storage (default: sqlite3, ROS 2 Humble's)")
    record.add_argument("--color", choices=COLOR_FORMATS, default="raw",
                        help="the colour image: raw rgb8, or image_transport's jpeg or png (default: raw)")
    record.add_argument("--depth", choices=DEPTH_ENCODINGS, default="32FC1",
                        help="the depth image: 32FC1 metres (the simulated depth exactly) or 16UC1 millimetres, "
                             "as the Azure Kinect driver publishes it (default: 32FC1)")
    add_topics(record)
    sim = commands.add_parser("sim", help="run motions in the simulator").add_subparsers(
        dest="sim_command", required=True)
    pick = command(sim, "pick-place", "a scripted pick-and-place of one part to its goal", _sim_pick_place)
    add_scenario(pick)
    pick.add_argument("--part", default="black_part", help="which part (default: black_part)")
    pick.add_argument("--out", type=output_folder, default="out", help="output folder (default: out)")


def _scene_show(args) -> int:
    scenario = load_scenario(args.scenario)
    meshcat = local_meshcat()
    station = build_station(scenario, meshcat=meshcat, overview_camera=bool(args.png))
    context = station.create_context()
    station.diagram.ForcedPublish(context)
    frame_cell(meshcat)
    print(f"wrote {write_html(meshcat, args.html)}")
    if args.png:
        overview, head = render_overview(station, context)
        print(f"wrote {write_png([overview, head], ['cell', 'head camera'], args.png)}")
    return 0


def _scene_record_bag(args) -> int:
    scenario = load_scenario(args.scenario)
    station = build_station(scenario)
    bag = record_scene_bag(station, station.create_context(), args.out, frames=args.frames, storage=args.storage,
                           color_format=args.color, depth_encoding=args.depth, topics=topics_of(args),
                           camera_frames=driver_of(args).frames)
    counts = ", ".join(f"{topic} {count}" for topic, count in bag.messages.items())
    print(f"wrote {bag.path}: {bag.frames} frames of {scenario.source} ({args.depth} depth, {args.color} colour, "
          f"{args.storage}); messages: {counts}")
    return 0


def _sim_pick_place(args) -> int:
    meshcat = local_meshcat()
    summary = simulate_pick_place(load_scenario(args.scenario), args.part, meshcat)
    frame_cell(meshcat)
    out = Path(args.out)
    html = write_html(meshcat, out / "pick_place.html")
    path = write_atomically(out / "pick_place.json", json.dumps(summary, indent=2) + "\n")
    print(f"{summary['arm']} arm moved {args.part} to its goal ({summary['motion_s']:.1f} s of motion): placed "
          f"{summary['placement_error_mm']:.2f} mm, {summary['placement_error_deg']:.2f} deg from the goal "
          f"(simulated {summary['simulated_s']:.1f} s in {summary['wall_s']:.1f} s)")
    print(f"wrote {html} and {path}")
    return 0
