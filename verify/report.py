"""The verification report: ``verification.json``, ``report.html`` and ``preview.html``.

``verification.json`` (see docs/verification_format.md): top-level ``passed`` (true only
if every subtask passed), ``order``, ``seconds`` (stage times), and per subtask ``key``,
``arm``, ``pick``, ``place``, ``passed``, ``min_clearance_m``, ``closest`` (time, distance,
the two bodies), ``violations`` (each with ``kind`` and ``time_s``: collision, joint
position/velocity/acceleration limit, TCP off the adapted path, near a singularity,
planning), ``max_path_error_m``, ``min_singular_value``, ``max_velocity_ratio``,
``max_acceleration_ratio``, ``duration_s``, ``grasp_time_s``, ``release_time_s``; after
execution, ``execution`` with the simulated placement of every part.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from verify.verification import ACCELERATION_LIMITS
from workcell.files import write_atomically
from workcell.report import HtmlReport, new_figure

__all__ = ["write_json", "write_html_report", "append_execution", "write_preview", "save_plan", "load_plan",
           "write_plan_reports"]


def write_json(plan_dict: dict, path: str | Path) -> Path:
    return write_atomically(path, json.dumps(plan_dict, indent=2) + "\n")


def _subtask_figure(planned, kinematics):
    verdict, trajectory = planned.verdict, planned.trajectory
    fig, axes = new_figure(4, 1, size=(11, 10.5), sharex=True)
    t, world, own = np.array(verdict.clearance_curve).T
    axes[0].plot(t, 1000 * np.minimum(world, 0.3), color="k", lw=1, label="to table, parts, obstacles, other arm")
    axes[0].plot(t, 1000 * np.minimum(own, 0.3), color="tab:blue", lw=0.8, label="within the arm")
    axes[0].legend(fontsize=7)
    axes[0].axhline(0, color="tab:red", lw=0.8)
    for violation in verdict.violations:
        axes[0].axvline(violation.time_s, color="tab:red", lw=0.6, ls=":")
    axes[0].set_ylabel("clearance (mm, cut at 300)")
    dt = 0.01
    times = np.arange(0, trajectory.end_time, dt)
    q = np.array([trajectory.trajectory.value(x).ravel() for x in times])
    v = np.gradient(q, dt, axis=0)
    v_max = kinematics.plant.GetVelocityUpperLimits()
    for j in range(6):
        axes[1].plot(times, q[:, j], lw=1, label=f"q{j + 1}")
        axes[2].plot(times, v[:, j] / v_max[j], lw=1)
    axes[1].set_ylabel("joints (rad)")
    axes[1].legend(fontsize=7, ncol=6)
    axes[2].axhline(1, color="tab:red", lw=0.8)
    axes[2].axhline(-1, color="tab:red", lw=0.8)
    axes[2].set_ylabel("velocity / limit")
    te, error = np.array(verdict.path_error_curve).T
    axes[3].plot(te, 1000 * error, color="k", lw=1)
    axes[3].set_ylabel("TCP off the path (mm)")
    axes[3].set_xlabel("time (s)")
    for ax in axes:
        for mark in (trajectory.grasp_time, trajectory.release_time):
            ax.axvline(mark, color="0.5", lw=0.6, ls="--")
    fig.suptitle(f"{planned.key} ({planned.arm} arm, {planned.pick}): "
                 f"{'passed' if planned.passed else 'FAILED'}; min clearance {1000 * verdict.min_clearance_m:.1f} mm")
    return fig


def append_execution(path: str | Path, execution: dict) -> Path:
    """Add the simulated result to a written report.html."""
    section = HtmlReport("")
    section.heading("Executed in the simulator")
    section.table(["part", "against the demos mm", "deg", "against the catalogue goal mm", "deg", "fastened"],
                  [[p, f"{e['demonstrated_mm']:.2f}", f"{e['demonstrated_deg']:.2f}", f"{e['position_mm']:.2f}",
                    f"{e['angle_deg']:.2f}", e["fastened"]] for p, e in execution["placement"].items()])
    page = Path(path).read_text()
    return write_atomically(path, page.replace("</body>", section.body(title=False) + "\n</body>", 1))


def write_html_report(plan, kinematics: dict, path: str | Path, execution: dict | None = None) -> Path:
    report = HtmlReport("Verification report")
    report.text("PASSED: the plan may be executed" if plan.passed else
                "FAILED: the plan is not executed", "pass" if plan.passed else "fail")
    rows = []
    for s in plan.subtasks:
        if s.error:
            rows.append([s.key, s.arm, s.pick, "FAILED", "-", s.error])
            continue
        v = s.verdict
        what = "; ".join(x.describe() for x in v.violations[:3]) or "-"
        rows.append([s.key, s.arm, s.pick, "passed" if s.passed else "FAILED",
                     f"{1000 * v.min_clearance_m:.1f} ({v.closest.robot_body} / {v.closest.other_body})", what])
    report.table(["subtask", "arm", "part", "verdict", "min clearance mm (closest pair)", "violations"], rows)
    report.text(f"Joint acceleration limits (rad/s^2): {ACCELERATION_LIMITS.tolist()}; collision checking "
                f"certified between samples by conservative advancement (verify/collision.py).")
    if execution:
        report.heading("Executed in the simulator")
        report.table(["part", "placement error mm", "deg", "fastened"],
                     [[p, f"{e['position_mm']:.2f}", f"{e['angle_deg']:.2f}", e["fastened"]]
                      for p, e in execution["placement"].items()])
    for s in plan.subtasks:
        if s.error is None:
            report.heading(s.key)
            report.figure(_subtask_figure(s, kinematics[s.arm]), "clearance, joints and velocities over time")
    return report.write(path)


def write_preview(scenario, plan, path: str | Path) -> Path:
    """A self-contained meshcat animation of the whole plan, held parts moving with the cup."""
    from pydrake.geometry import Meshcat

    from verify.plan import execution_plan
    from workcell.pictures import frame_cell, write_html
    from workcell.station import build_station

    joint_plan, boundaries = execution_plan(plan)
    meshcat = Meshcat()
    station = build_station(scenario, meshcat=meshcat)
    context = station.create_context()
    plant = station.plant
    plant_context = plant.GetMyMutableContextFromRoot(context)
    visualizer = station.visualizer
    visualizer.StartRecording(False)
    held = {}
    fps = 25.0
    for t in np.arange(0.0, joint_plan.end_time, 1.0 / fps):
        context.SetTime(t)
        for arm, trajectory in joint_plan.trajectories.items():
            plant.SetPositions(plant_context, station.arms[arm].arm, trajectory.value(t).ravel())
        for (key, pick, t0, t1), s in zip(boundaries, plan.subtasks):
            grasp, release = t0 + s.trajectory.grasp_time, t0 + s.trajectory.release_time
            X_tcp = station.arms[s.arm].tcp.CalcPoseInWorld(plant_context)
            if grasp <= t < release:
                if pick not in held:
                    held[pick] = X_tcp.inverse() @ plant.EvalBodyPoseInWorld(plant_context, station.part_bodies[pick])
                plant.SetFreeBodyPose(plant_context, station.part_bodies[pick], X_tcp @ held[pick])
        visualizer.ForcedPublish(visualizer.GetMyContextFromRoot(context))
    visualizer.StopRecording()
    visualizer.PublishRecording()
    frame_cell(meshcat)
    return write_html(meshcat, path)


def save_plan(plan, scenario_source: str, path: str | Path) -> Path:
    """The verified joint plan, for ``lfd execute``: 100 Hz samples per subtask."""
    arrays = {"order": np.array(plan.order), "passed": np.array(plan.passed), "scenario": np.array(scenario_source)}
    for k, s in enumerate(plan.subtasks):
        if s.trajectory is None:
            continue
        times = np.linspace(0, s.trajectory.end_time, max(2, int(s.trajectory.end_time / 0.01) + 1))
        arrays[f"s{k}_q"] = np.array([s.trajectory.trajectory.value(t).ravel() for t in times])
        arrays[f"s{k}_t"] = times
        arrays[f"s{k}_meta"] = np.array([s.key, s.arm, s.pick, s.place])
        arrays[f"s{k}_events"] = np.array([s.trajectory.grasp_time, s.trajectory.release_time])
        arrays[f"s{k}_placement"] = np.array(s.placement, dtype=float)
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
    return write_atomically(path, buffer.getvalue())


def load_plan(path: str | Path):
    """A saved plan as a ScenePlan whose trajectories are the saved samples."""
    from pydrake.trajectories import PiecewisePolynomial

    from verify.plan import PlannedSubtask, ScenePlan
    from verify.trajectory import ArmTrajectory

    data = np.load(path)
    subtasks = []
    k = 0
    while f"s{k}_q" in data:
        key, arm, pick, place = (str(x) for x in data[f"s{k}_meta"])
        trajectory = PiecewisePolynomial.CubicShapePreserving(data[f"s{k}_t"], data[f"s{k}_q"].T, True)
        grasp, release = (float(x) for x in data[f"s{k}_events"])
        arm_trajectory = ArmTrajectory(arm, trajectory, grasp, release, np.array([]), np.empty((0, 6)))
        subtasks.append(PlannedSubtask(key, arm, pick, place, arm_trajectory, None, verified=bool(data["passed"]),
                                       placement=tuple(float(v) for v in data[f"s{k}_placement"])))
        k += 1
    return ScenePlan(order=[str(x) for x in data["order"]], subtasks=subtasks, seconds={}), str(data["scenario"])


def write_plan_reports(plan, scenario, kinematics: dict, out: str | Path) -> list:
    """``verification.json``, ``plan.npz``, ``report.html`` and, for a passed plan,
    ``preview.html`` in the folder ``out``; their paths."""
    out = Path(out)
    result = plan.to_dict()
    result["scenario"] = scenario.source
    paths = [write_json(result, out / "verification.json"), save_plan(plan, scenario.source, out / "plan.npz"),
             write_html_report(plan, kinematics, out / "report.html")]
    if plan.passed:
        paths.append(write_preview(scenario, plan, out / "preview.html"))
    return paths
