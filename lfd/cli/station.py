"""``lfd station``: the collaborator's station, a page in the browser on localhost."""

from __future__ import annotations

from lfd.cli._camera_bags import add_bag, scene_bag
from lfd.cli._common import (
    DEFAULT_SCENARIO,
    DEMOS,
    MAX_DEMOS,
    MAX_WORKERS,
    PORT,
    SEED,
    add_db,
    add_frames,
    add_scenario,
    at_least,
    command,
    output_folder,
    realtime_rate,
)
from lfd.session import precheck_run_folder
from lfd.station import StationOptions, StationSession, serve
from workcell import load_scenario
from workcell.scenario import CHANGED_SCENARIO

__all__ = ["add_commands"]


def add_commands(commands) -> None:
    station = command(commands, "station", "the collaborator's station: a local web page to choose the order, "
                                           "watch the plan, execute with your go-ahead and rate", _station)
    add_scenario(station, CHANGED_SCENARIO, "the changed scene to work in")
    station.add_argument("--demo-scenario", default=None, help=f"the scene of the demos (default: {DEFAULT_SCENARIO})")
    add_db(station)
    station.add_argument("--out", type=output_folder, default="out", help="folder for the reports (default: out)")
    station.add_argument("--port", type=PORT, default=0,
                         help="the page's port on 127.0.0.1, 0 to 65535 (default 0: a free one)")
    station.add_argument("--seed", type=SEED, default=0, help="seeds the demos and learning (default 0)")
    station.add_argument("--demos", type=DEMOS, default=9,
                         help=f"demos to have in the database, 1 to {MAX_DEMOS} (default 9)")
    station.add_argument("--workers", type=at_least(0, MAX_WORKERS), default=0,
                         help="processes recording demos (default: up to 2)")
    station.add_argument("--realtime-rate", type=realtime_rate, default=1.0,
                         help="how fast execution plays: 1 as the cell would move (default), 0 as fast as it can, "
                              "else 0.01 to 100")
    add_frames(station)
    add_bag(station)


def _station(args) -> int:
    precheck_run_folder(args.out)  # a folder of the user's is refused before the cell starts
    bag = scene_bag(args)
    if bag is not None:
        bag.precheck(load_scenario(args.scenario or CHANGED_SCENARIO).models)
    session = StationSession(StationOptions(db=str(args.db), out=args.out, scenario=args.scenario,
                                            demo_scenario=args.demo_scenario, demos=args.demos, seed=args.seed,
                                            workers=args.workers, frames=args.frames,
                                            realtime_rate=args.realtime_rate, bag=bag))
    serve(session, args.port, on_ready=lambda url: print(f"station at {url} (open it in a browser; Ctrl-C ends it)",
                                                         flush=True))
    return 0
