"""The ``lfd`` command line.

    lfd scene show [--scenario FILE] --html OUT [--png OUT]
    lfd sim pick-place [--scenario FILE] [--part NAME] [--out DIR]

Errors in the user's input (a bad scenario, an unreachable pose) end with a one-line
message naming the problem and exit status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from workcell.scenario import DEFAULT_SCENARIO


def _scene_show(args) -> int:
    from pydrake.geometry import Meshcat

    from workcell import build_station, load_scenario
    from workcell.pictures import frame_cell, render_overview, write_html, write_png

    scenario = load_scenario(args.scenario)
    meshcat = Meshcat()
    station = build_station(scenario, meshcat=meshcat, overview_camera=bool(args.png))
    context = station.create_context()
    station.diagram.ForcedPublish(context)
    frame_cell(meshcat)
    print(f"wrote {write_html(meshcat, args.html)}")
    if args.png:
        overview, head = render_overview(station, context)
        print(f"wrote {write_png([overview, head], ['cell', 'head camera'], args.png)}")
    return 0


def _sim_pick_place(args) -> int:
    from pydrake.geometry import Meshcat
    from pydrake.math import RigidTransform

    from workcell import (
        ArmKinematics,
        Executor,
        PickPlace,
        build_station,
        grasp_pose,
        load_scenario,
        pick_and_place_plan,
    )
    from workcell.pictures import frame_cell, write_html

    scenario = load_scenario(args.scenario)
    assembly = scenario.assembly
    if args.part not in assembly.goal:
        raise ValueError(f"--part {args.part}: not a part with a goal; choose one of {', '.join(assembly.goal)}")
    for name in (args.part, assembly.base):
        if name not in scenario.parts:
            raise ValueError(f"--part {args.part}: {name} is not in the scene {scenario.source}")
    arm = next(s.arm for s in assembly.demonstrated_sequence if s.part == args.part)
    station = build_station(scenario)
    context = station.create_context()
    X_WP = station.part_pose(context, args.part)
    X_goal = assembly.goal_pose(args.part, station.part_pose(context, assembly.base))
    height = assembly.parts[args.part].height
    release = RigidTransform(X_goal.rotation(), X_goal.translation() + [0, 0, 0.001])
    plan = pick_and_place_plan(ArmKinematics(scenario.models, arm),
                               PickPlace(arm, grasp_pose(X_WP, height), grasp_pose(release, height)))
    print(f"{arm} arm moves {args.part} to its goal: {plan.end_time:.1f} s of motion")
    meshcat = Meshcat()
    executor = Executor(scenario, plan, meshcat=meshcat)
    station = executor.station
    station.visualizer.StartRecording(False)
    start = time.perf_counter()
    result = executor.run()
    wall = time.perf_counter() - start
    station.visualizer.StopRecording()
    station.visualizer.PublishRecording()
    frame_cell(meshcat)
    error = result.placement[args.part]
    out = Path(args.out)
    summary = {
        "part": args.part,
        "arm": arm,
        "placement_error_mm": 1000 * error.position_m,
        "placement_error_deg": error.angle_deg,
        "simulated_s": float(result.times[-1]),
        "wall_s": wall,
        "real_time_factor": float(result.times[-1]) / wall,
    }
    html = write_html(meshcat, out / "pick_place.html")
    (out / "pick_place.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(f"placed {error.position_m * 1000:.2f} mm, {error.angle_deg:.2f} deg from the goal "
          f"(simulated {summary['simulated_s']:.1f} s in {wall:.1f} s)")
    print(f"wrote {html} and {out / 'pick_place.json'}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="lfd", description=__doc__.split("\n\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)

    scene = commands.add_parser("scene", help="the simulated workcell").add_subparsers(
        dest="scene_command", required=True)
    show = scene.add_parser("show", help="write a self-contained meshcat page of the scene")
    show.add_argument("--scenario", default=None, help=f"scenario YAML (default: {DEFAULT_SCENARIO})")
    show.add_argument("--html", required=True, help="output HTML file")
    show.add_argument("--png", default=None, help="also render the cell and the head camera to PNG")
    show.set_defaults(func=_scene_show)

    sim = commands.add_parser("sim", help="run motions in the simulator").add_subparsers(
        dest="sim_command", required=True)
    pick = sim.add_parser("pick-place", help="a scripted pick-and-place of one part to its goal")
    pick.add_argument("--scenario", default=None, help=f"scenario YAML (default: {DEFAULT_SCENARIO})")
    pick.add_argument("--part", default="black_part", help="which part (default: black_part)")
    pick.add_argument("--out", default="out", help="output folder (default: out)")
    pick.set_defaults(func=_sim_pick_place)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from workcell.kinematics import IKError
    from workcell.scenario import ScenarioError

    try:
        return args.func(args)
    except (ScenarioError, IKError, ValueError) as err:
        print(f"lfd: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
