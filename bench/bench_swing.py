"""How far a held part swings on the suction cup against how hard the carry accelerates.

    python bench/bench_swing.py [--parts black_part,left_side_part] [--speeds 0.2,0.4,0.8,1.2]

Measured in the simulator: the scripted pick-and-place of each part to its goal
(:func:`workcell.scripted.pick_and_place_plan`) at several speeds (fractions of the
joint velocity limits). Every 4 ms of the carry it records the TCP's acceleration and the
part's tilt on the cup (the angle of the part's pose relative to the cup against what
it was just after the grasp); after the release, the placement error. Beside each run,
the steady tilt the coupling predicts for the peak acceleration
(:func:`workcell.suction.swing_per_acceleration`), and the acceleration the planner
allows a carry of that part (:func:`verify.plan.carry_acceleration`: the placement
tolerance, 2 degrees, of tilt).
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from verify.plan import SWING_TOLERANCE_DEG, carry_acceleration
from workcell import ArmKinematics, Executor, build_station, load_scenario, pick_and_place_plan
from workcell.scripted import goal_pick_place
from workcell.suction import swing_per_acceleration

_DT = 0.004  # s between samples


def carry_swing(scenario, part: str, speed: float) -> dict:
    """One scripted pick-and-place of ``part`` at ``speed``: peak TCP acceleration while
    carrying (m/s^2), peak tilt on the cup (deg), placement error (mm, deg)."""
    arm = next(s.arm for s in scenario.assembly.demonstrated_sequence if s.part == part)
    station = build_station(scenario, cameras=False)
    plan = pick_and_place_plan(ArmKinematics(scenario.models, arm),
                               goal_pick_place(station, station.create_context(), part, arm), speed=speed)
    on, off = (e.time for e in plan.suction if e.arm == arm)
    executor = Executor(scenario, plan)
    plant = executor.station.plant
    tcp = plant.GetFrameByName("tcp", executor.station.arms[arm].gripper)
    body = executor.station.part_bodies[part]
    times, positions, tilts, reference = [], [], [], None
    t = 0.0
    while t < plan.end_time + 0.5:
        t += _DT
        executor.advance_to(t)
        context = plant.GetMyContextFromRoot(executor.context)
        X_WT = tcp.CalcPoseInWorld(context)
        if on + 0.25 <= t <= off - 0.05:  # carrying, after the part settled on the cup
            X_TP = X_WT.inverse() @ plant.EvalBodyPoseInWorld(context, body)
            reference = X_TP if reference is None else reference
            tilts.append(math.degrees((reference.rotation().inverse() @ X_TP.rotation()).ToAngleAxis().angle()))
            times.append(t)
            positions.append(X_WT.translation())
    positions = np.array(positions)
    acceleration = np.linalg.norm(np.gradient(np.gradient(positions, _DT, axis=0), _DT, axis=0)[2:-2], axis=1)
    error = executor.placement_error(part)
    return {"peak_acceleration": float(acceleration.max()), "peak_tilt_deg": float(max(tilts)),
            "error_mm": 1000 * error.position_m, "error_deg": error.angle_deg, "carry_s": off - on}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--parts", default="black_part,left_side_part")
    parser.add_argument("--speeds", default="0.2,0.4,0.8,1.2", help="fractions of the joint velocity limits")
    args = parser.parse_args()
    scenario = load_scenario()
    print(f"{'part':>16} {'speed':>6} {'carry s':>8} {'peak a m/s2':>12} {'tilt deg':>9} {'predicted':>10} "
          f"{'error mm':>9} {'error deg':>10}")
    for part in args.parts.split(","):
        spec = scenario.assembly.parts[part]
        per_acceleration = math.degrees(swing_per_acceleration(spec, scenario.time_step))
        for speed in (float(v) for v in args.speeds.split(",")):
            r = carry_swing(scenario, part, speed)
            print(f"{part:>16} {speed:6.2f} {r['carry_s']:8.2f} {r['peak_acceleration']:12.2f} "
                  f"{r['peak_tilt_deg']:9.3f} {per_acceleration * r['peak_acceleration']:10.3f} "
                  f"{r['error_mm']:9.2f} {r['error_deg']:10.3f}")
        print(f"{part:>16}: {per_acceleration:.3f} deg of steady tilt per m/s^2; the planner allows its carry "
              f"{carry_acceleration(spec, scenario.time_step):.2f} m/s^2 ({SWING_TOLERANCE_DEG:g} deg)")


if __name__ == "__main__":
    main()
