"""``lfd scene`` and ``lfd sim``: the simulated cell itself."""

from __future__ import annotations

import json
from pathlib import Path

from lfd.cli._common import add_scenario, command, output_file, output_folder
from workcell import build_station, load_scenario
from workcell.files import write_atomically
from workcell.local_meshcat import local_meshcat
from workcell.pictures import frame_cell, render_overview, write_html, write_png
from workcell.scripted import simulate_pick_place

__all__ = ["add_commands"]


def add_commands(commands) -> None:
    scene = commands.add_parser("scene", help="the simulated workcell").add_subparsers(
        dest="scene_command", required=True)
    show = command(scene, "show", "write a self-contained meshcat page of the scene", _scene_show)
    add_scenario(show)
    show.add_argument("--html", type=output_file, required=True, help="output HTML file")
    show.add_argument("--png", type=output_file, default=None, help="also render the cell and the head camera to PNG")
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
