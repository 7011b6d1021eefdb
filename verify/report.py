"""``report.html``: the evidence that a plan is safe, as a page a person can check.

On top the summary: scenario, when, model and demos, order, verdict, and once the plan
ran, what the simulator did (every part's placement, fastened, contacts); links to the
preview and the run's other pages. Then each subtask's verdict with its clearances (to
the world, of the held part, of the arm to itself, per body) and its checks plotted
against their limits: clearance and the required margin, joint positions and their
limits, velocity and acceleration over their limits, and how far the TCP strays from
the adapted path against the tolerance; the grasp and the release marked.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from verify.collision import INFLUENCE_DISTANCE
from verify.timing import joint_samples
from verify.verification import VerificationParameters
from workcell.files import write_atomically
from workcell.report import HtmlReport, figure_png, new_figure

__all__ = ["write_json", "write_html_report", "JOINT_NAMES"]

JOINT_NAMES = ("shoulder pan", "shoulder lift", "elbow", "wrist 1", "wrist 2", "wrist 3")
_LEGEND = 9  # pt


def write_json(data: dict, path: str | Path) -> Path:
    return write_atomically(path, json.dumps(data, indent=2) + "\n")


def _mm(contact) -> str:
    if contact is None:
        return "-"
    return f"{1000 * contact.distance:.1f} ({contact.robot_body} / {contact.other_body}, at {contact.time:.2f} s)"


def write_html_report(plan, kinematics: dict, path: str | Path, *, context, execution: dict | None = None,
                      parameters: VerificationParameters | None = None, figures: dict | None = None) -> Path:
    """Write the report of ``plan`` (a verify.plan.ScenePlan) to ``path``.

    ``context`` is a :class:`verify.plan_files.PlanContext`; ``execution`` what the
    simulator did (lfd.online.ExecutionOutcome.to_dict), once the plan ran. ``figures``,
    a dict kept between two reports of the same plan (before and after it ran), keeps
    the subtasks' figures, which depend on the plan alone (1-1.5 s each to draw).
    """
    parameters = parameters or VerificationParameters()
    a_max = next(iter(kinematics.values())).plant.GetAccelerationUpperLimits()
    report = HtmlReport("Verification report")
    _summary(report, plan, context, execution)
    _verdicts(report, plan)
    if execution is not None:
        _execution(report, execution)
    report.heading("The checks, subtask by subtask", anchor="subtasks")
    report.text("Clearance is certified between the samples by conservative advancement (no point of the arm "
                "moves farther than the joint motion allows), so a thin obstacle between two samples is still "
                "found. Pairs that cannot meet (adjacent links, and those the cell's directives filter) are not "
                f"counted. Joint acceleration limits: {np.round(a_max, 3).tolist()} rad/s^2 (ours; UR publishes "
                f"none); planned to half of them and half the velocity limits.")
    for s in plan.subtasks:
        report.heading(f"{s.key}: {s.pick} with the {s.arm} arm", anchor=s.key)
        if s.error is not None:
            report.text(f"FAILED: {s.error}", "fail")
            continue
        _body_table(report, s.verdict)
        report.image(_subtask_png(s, kinematics[s.arm], parameters, {} if figures is None else figures),
                     "Each check over the subtask's time, its limit drawn in red.")
    return report.write(path)


def _summary(report: HtmlReport, plan, context, execution) -> None:
    rows = [("scenario", context.scenario)]
    if plan.scene is not None:
        gripper = plan.scene.scenario.gripper
        rows.append(("gripper", f"{gripper.name}: {gripper.description}, {gripper.holding_force:g} N"))
    rows += [("planned", context.created), ("model", context.model or "-"),
            ("order", ", ".join(f"{s.key} ({s.pick})" for s in plan.subtasks)),
            ("verdict", ("PASSED: every subtask may be executed", "pass") if plan.passed else
             (f"FAILED: {_first_failure(plan)}; nothing is executed", "fail"))]
    closest = min((s.verdict.closest for s in plan.subtasks if s.verdict is not None),
                  key=lambda c: c.distance, default=None)
    rows.append(("smallest clearance", _mm(closest)))
    if execution is not None:
        placed = execution["placement"]
        rows.append(("executed", (("success: " if execution["success"] else "NOT a success: ")
                                  + f"{sum(p['at_goal'] for p in placed.values())} of {len(placed)} parts at their "
                                    f"goal, {sum(p['fastened'] for p in placed.values())} fastened, "
                                    f"{len(execution['collisions'])} unintended contacts",
                                  "pass" if execution["success"] else "fail")))
    else:
        rows.append(("executed", "not yet"))
    report.heading("Summary", anchor="summary")
    report.facts(rows, anchor="summary-facts")
    links = ([("the motion (preview)", "preview.html")] if plan.passed else []) + list(context.links.items())
    if links:
        report.links(links)


def _first_failure(plan) -> str:
    failure = plan.first_failure()
    if failure is None:
        return ""
    subtask, violation = failure
    return f"{subtask.key}: {violation.describe() if violation else 'not verified'}"


def _verdicts(report: HtmlReport, plan) -> None:
    rows = []
    for s in plan.subtasks:
        if s.error is not None:
            rows.append([s.key, s.arm, s.pick, "FAILED", "-", "-", "-", "-", s.error])
            continue
        v = s.verdict
        rows.append([s.key, s.arm, s.pick, "passed" if s.passed else "FAILED", _mm(v.closest), _mm(v.closest_held),
                     _mm(v.closest_self), f"{1000 * v.max_path_error_m:.1f}",
                     "; ".join(x.describe() for x in v.violations[:3]) or "-"])
    report.heading("Verdict per subtask", anchor="verdicts")
    report.table(["subtask", "arm", "part", "verdict", "clearance to the world mm (pair, when)",
                  "held part's clearance mm", "arm to itself mm", "TCP off the path, max mm", "violations"], rows)
    notes = [(s.key, note) for s in plan.subtasks if s.trajectory is not None for note in s.trajectory.notes]
    if notes:
        report.text("Planning besides the path: " + "; ".join(f"{key}: {note}" for key, note in notes)
                    + " (the TCP path check skips joint moves; collisions and limits are checked there too)")


def _execution(report: HtmlReport, execution: dict) -> None:
    report.heading("Executed in the simulator", anchor="execution")
    report.table(["part", "against the demonstrated placement mm", "deg", "against the catalogue goal mm", "deg",
                  "fastened", "at its goal"],
                 [[p, f"{e['demonstrated_mm']:.2f}", f"{e['demonstrated_deg']:.2f}", f"{e['position_mm']:.2f}",
                   f"{e['angle_deg']:.2f}", "yes" if e["fastened"] else f"no: {e['message']}",
                   "yes" if e["at_goal"] else "no"] for p, e in execution["placement"].items()])
    contacts = execution["collisions"]
    report.text(f"{len(contacts)} contacts the plan did not intend"
                + (": " + "; ".join(f"{c['between'][0]} / {c['between'][1]} at {c['time_s']:.2f} s"
                                    for c in contacts[:5]) if contacts else "")
                + f"; {len(execution['disturbed'])} parts pushed; simulated {execution['simulated_s']:.1f} s"
                + ("" if execution["complete"] else f"; stopped after {execution['stopped_after']}"))


def _body_table(report: HtmlReport, verdict) -> None:
    report.table(["moving body", "smallest clearance mm", "to", "at s"],
                 [[body, f"{1000 * c.distance:.1f}", c.other_body, f"{c.time:.2f}"]
                  for body, c in verdict.body_clearance.items()]
                 + ([[verdict.closest_held.robot_body, f"{1000 * verdict.closest_held.distance:.1f}",
                      verdict.closest_held.other_body, f"{verdict.closest_held.time:.2f}"]]
                    if verdict.closest_held else []))


def _subtask_png(planned, kinematics, parameters: VerificationParameters, figures: dict) -> bytes:
    """The subtask's figure as PNG, from ``figures`` when it holds this very verdict's."""
    verdict, png = figures.get(planned.key, (None, None))
    if verdict is not planned.verdict:
        png = figure_png(_subtask_figure(planned, kinematics, parameters))
        figures[planned.key] = (planned.verdict, png)
    return png


def _subtask_figure(planned, kinematics, parameters: VerificationParameters):
    verdict, trajectory = planned.verdict, planned.trajectory
    fig, axes = new_figure(5, 1, size=(12, 17), sharex=True)
    _clearance_panel(axes[0], verdict, parameters)
    times, q, v, a = joint_samples(trajectory.trajectory, 0.01)
    lower, upper = kinematics.plant.GetPositionLowerLimits(), kinematics.plant.GetPositionUpperLimits()
    v_max, a_max = kinematics.plant.GetVelocityUpperLimits(), kinematics.plant.GetAccelerationUpperLimits()
    colours = [f"C{j}" for j in range(6)]
    for j in range(6):
        axes[1].plot(times, q[:, j], lw=1.2, color=colours[j], label=JOINT_NAMES[j])
        axes[2].plot(times, v[:, j] / v_max[j], lw=1.2, color=colours[j], label=JOINT_NAMES[j])
        axes[3].plot(times[2:-2], a[:, j] / a_max[j], lw=1.2, color=colours[j], label=JOINT_NAMES[j])
    for limit in np.unique(np.round(np.r_[lower, upper], 6)):  # sorted, each once
        axes[1].axhline(limit, color="tab:red", lw=1, ls="--")
    axes[1].plot([], [], color="tab:red", ls="--", label="position limits (elbow +-pi, others +-2 pi)")
    axes[1].set_ylabel("joint position (rad)")
    axes[1].set_ylim(min(lower) - 0.4, max(upper) + 4.5)
    for ax, name in ((axes[2], "velocity"), (axes[3], "acceleration")):
        ax.axhline(1, color="tab:red", lw=1)
        ax.axhline(-1, color="tab:red", lw=1, label=f"{name} limit")
        ax.set_ylabel(f"joint {name} / its limit (1)")
        ax.set_ylim(-1.15, 1.9)
    te, error = np.array(verdict.path_error_curve).T
    axes[4].plot(te, 1000 * error, color="k", lw=1.2, label="TCP distance from the adapted path")
    axes[4].axhline(1000 * parameters.max_path_error, color="tab:red", lw=1,
                    label=f"tolerance {1000 * parameters.max_path_error:g} mm")
    axes[4].set_ylabel("TCP off the path (mm)")
    axes[4].set_xlabel("time from the subtask's start (s)")
    for ax in axes:
        ax.axvline(trajectory.grasp_time, color="tab:green", lw=1, ls=":", label="grasp (suction On)")
        ax.axvline(trajectory.release_time, color="tab:purple", lw=1, ls=":", label="release (suction Off)")
        ax.legend(fontsize=_LEGEND, loc="upper right", framealpha=0.85, ncol=2)
        ax.tick_params(labelsize=_LEGEND)
    fig.suptitle(f"{planned.key} ({planned.arm} arm, {planned.pick}): {'passed' if planned.passed else 'FAILED'}; "
                 f"clearance to the world {1000 * verdict.min_clearance_m:.1f} mm "
                 f"({verdict.closest.robot_body} / {verdict.closest.other_body})", fontsize=12)
    return fig


def _clearance_panel(ax, verdict, parameters: VerificationParameters) -> None:
    cap = 1000 * INFLUENCE_DISTANCE  # mm: the checker measures no farther
    t, world, own = np.array(verdict.clearance_curve).T
    ax.plot(t, np.minimum(1000 * world, cap), color="k", lw=1.2,
            label="arm, gripper and held part to the world (table, torso, parts, obstacles, other arm)")
    if verdict.held_curve:
        th, held = np.array(verdict.held_curve).T
        ax.plot(th, np.minimum(1000 * held, cap), color="tab:orange", lw=1.2, label="the held part itself")
    ax.plot(t, np.minimum(1000 * own, cap), color="tab:blue", lw=1, ls="-.", label="the arm to itself")
    ax.axhline(1000 * parameters.min_clearance, color="tab:red", lw=1,
               label=f"required clearance ({1000 * parameters.min_clearance:g} mm: no contact)")
    for violation in verdict.violations:
        if violation.time_s is not None:
            ax.axvline(violation.time_s, color="tab:red", lw=0.8, ls=":")
    ax.set_ylabel(f"clearance (mm, cut at {cap:g})")
    ax.set_ylim(-10, 1.45 * cap)  # room for the legend above the curves
