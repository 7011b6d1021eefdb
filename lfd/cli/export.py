"""``lfd export``: a verified plan as the real cell's driver goals (docs/ros2.md)."""

from __future__ import annotations

import sys

from lfd.cli._common import at_least, command, joint_prefix, output_folder, shown, topic_name
from lfd.cli.online import plan_scenario
from lfd.online import hidden_space_question, refuse_unverified, verified_again
from verify.plan_files import check_scenario, read_plan_folder
from verify.ros2_export import EXPORT_FILES, CellNames, export_plan
from workcell import arm_kinematics
from workcell.errors import UserError
from workcell.files import precheck
from workcell.ros2_types import MAX_PIN

__all__ = ["add_commands"]


def add_commands(commands) -> None:
    names = CellNames()
    export = command(commands, "export", "write a verified plan as the UR ROS 2 driver's goals (trajectories, "
                                         "set-IO requests, one rosbag2), after verifying it again", _export)
    export.add_argument("--plan", required=True, help="the plan's folder ('lfd plan --out', or a run's out/plan)")
    export.add_argument("--format", required=True, choices=["ros2"], help="what to write: ros2 (docs/ros2.md)")
    export.add_argument("--out", type=output_folder, required=True, help="the folder to write (made if missing)")
    export.add_argument("--storage", choices=["sqlite3", "mcap"], default="sqlite3",
                        help="the bag's storage (default: sqlite3, ROS 2 Humble's own; mcap for Jazzy and later)")
    export.add_argument("--hidden-space-clear", action="store_true",
                        help="you looked behind the tools the plan goes behind, where the camera cannot see, and the "
                             "space there is clear (a plan that goes there is not exported without it)")
    cell = export.add_argument_group("the real cell's names")
    cell.add_argument("--controller", type=joint_prefix, default=names.controller,
                      help=f"each arm's trajectory controller (default: {names.controller})")
    for arm in ("left", "right"):
        cell.add_argument(f"--prefix-{arm}", type=joint_prefix, default=names.prefixes[arm], metavar="PREFIX",
                          help=f"the {arm} arm's joint-name prefix, the driver's tf_prefix (default: "
                               f"{names.prefixes[arm]!r}; '' for none)")
        cell.add_argument(f"--namespace-{arm}", type=topic_name, default=names.namespaces[arm], metavar="NAMESPACE",
                          help=f"the {arm} arm's driver namespace (default: {names.namespaces[arm]}: "
                               f"{names.action(arm)})")
        cell.add_argument(f"--io-service-{arm}", type=topic_name, default=names.io_services[arm], metavar="SERVICE",
                          help=f"the ur_msgs/srv/SetIO service of the {arm} suction (default: "
                               f"{names.io_services[arm]})")
        cell.add_argument(f"--pin-{arm}", type=at_least(0, MAX_PIN), default=names.pins[arm], metavar="PIN",
                          help=f"the digital output of the {arm} suction valve (default: {names.pins[arm]})")


def _export(args) -> int:
    precheck(args.out, what="export folder", expect=EXPORT_FILES)
    stored = read_plan_folder(args.plan)  # refuses files that are not the set the manifest lists
    refuse_unverified(stored, "exported")
    scenario = plan_scenario(stored)
    check_scenario(stored, scenario)  # the catalogue must be the plan's product
    # What the gate checks against: the scene stored with the plan, by its digest the one
    # it was verified in (the camera's scene now is the execute gate's, not the export's).
    print(f"{args.plan}: verifying the plan again in the scene it was verified in ({len(stored.parts)} parts, "
          f"{len(stored.obstacles)} obstacles, stored with the plan) with {scenario.source}'s cell and catalogue "
          f"...", file=sys.stderr)
    plan = verified_again(stored, scenario, kinematics=arm_kinematics(scenario.models), parts=stored.parts,
                          obstacles=stored.obstacles,
                          scene_words="in the scene it was verified in", consequence="nothing was written")
    question = hidden_space_question(plan)
    if question is not None and not args.hidden_space_clear:
        raise UserError(f"{args.plan}: {question} Nothing was written: look there, and if it is clear export "
                               f"again with --hidden-space-clear")
    names = CellNames(prefixes={"left": args.prefix_left, "right": args.prefix_right},
                      namespaces={"left": args.namespace_left, "right": args.namespace_right},
                      controller=args.controller,
                      io_services={"left": args.io_service_left, "right": args.io_service_right},
                      pins={"left": args.pin_left, "right": args.pin_right})
    subtasks = export_plan(plan, args.out, names=names, created=stored.context.created, source=str(args.plan),
                           storage=args.storage)
    for k, s in enumerate(subtasks):
        print(f"{k + 1}. {s.key}: {names.action(s.arm)}, {len(s.times)} points ({s.max_error_rad:.1g} rad from the "
              f"verified trajectory at most), {s.times_from_start[-1]:.2f} s ({s.lead_in_s:g} s to its start); "
              f"suction on at {s.due[0][0]:.2f} s, off at {s.due[1][0]:.2f} s")
    print(f"wrote {shown(args.out)}: steps.yaml, goals/, io/, bag/ ({args.storage})")
    return 0
