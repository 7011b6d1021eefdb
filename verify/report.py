"""``report.html``: the evidence that a plan is safe, as a page a person can check.

On top a contents list and the summary: scenario, when, model and demos, order, verdict,
the clearance in transit and at the grasp and the release, each with its required margin,
and once the plan ran, what the simulator did (every part's placement, fastened,
contacts); links to the preview and the run's other pages. Then the scene from above,
each subtask's verdict, the checks' own parameters, and each subtask's clearances (in
transit and at the approaches, :mod:`verify.clearance_groups`; of the held part, of the
arm to itself, per body) and its checks plotted against their limits: clearance and the
required margin, each joint's position against its own limits, velocity and
acceleration over their limits, and how far the TCP strays from the adapted path against
the tolerance; the grasp and the release marked.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from verify.clearance_groups import APPROACH_GROUPS, TRANSIT_GROUPS, ClearanceGroups, GroupClearance
from verify.collision import INFLUENCE_DISTANCE, OBSTACLE_PADDING
from verify.scene_figure import scene_figure
from verify.timing import joint_samples
from verify.verification import VerificationParameters
from workcell.files import write_atomically
from workcell.report import HtmlReport, figure_png, new_figure

__all__ = ["write_json", "write_html_report", "joint_position_figure", "JOINT_NAMES", "JOINT_COLOURS"]

JOINT_NAMES = ("shoulder pan", "shoulder lift", "elbow", "wrist 1", "wrist 2", "wrist 3")
# Each joint's trace colour: none of them red, the colour of every limit on the page,
# nor the grasp's green and the release's purple.
JOINT_COLOURS = ("tab:blue", "tab:orange", "tab:olive", "tab:pink", "tab:brown", "tab:cyan")
_LEGEND = 9  # pt
_GROUP_TITLES = {"grasp": "approach at the grasp", "release": "approach at the release"}


def write_json(data: dict, path: str | Path) -> Path:
    return write_atomically(path, json.dumps(data, indent=2) + "\n")


def _mm(contact) -> str:
    if contact is None:
        return "-"
    return f"{1000 * contact.distance:.1f} mm ({contact.robot_body} / {contact.other_body}, at {contact.time:.2f} s)"


def _nearest(groups: list[tuple[str, GroupClearance]], influence: float) -> tuple[str, GroupClearance] | None:
    """The (subtask key, group) that came nearest among ``groups``."""
    return min(groups, key=lambda kg: influence if kg[1].closest is None else kg[1].closest.distance, default=None)


def _group_cell(group: GroupClearance | None, influence: float) -> str:
    """A table cell: the distance in mm and the required margin beside it."""
    if group is None:
        return "-"
    required = f"required > {1000 * group.required_m:g} mm"
    if group.closest is None:
        return f"> {1000 * influence:g} mm ({required})"
    return f"{1000 * group.closest.distance:.1f} mm ({required})"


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
    report.contents()
    _summary(report, plan, context, execution)
    if plan.scene is not None:
        report.heading("The scene from above", anchor="scene")
        report.image(_scene_png(plan, {} if figures is None else figures),
                     "The parts and obstacles as verification had them, and each subtask's TCP path.")
    _verdicts(report, plan, parameters)
    _check_parameters(report, parameters, next(iter(kinematics.values())))
    if execution is not None:
        _execution(report, execution)
    report.heading("The checks, subtask by subtask", anchor="subtasks")
    report.text("Clearance is certified between the samples by conservative advancement (no point of the arm "
                "moves farther than the joint motion allows), so a thin obstacle between two samples is still "
                "found. Pairs that cannot meet (adjacent links, and those the cell's directives filter) are not "
                f"counted. Joint acceleration limits: {np.round(a_max, 3).tolist()} rad/s^2 (ours; UR publishes "
                f"none); planned to half of them and half the velocity limits.")
    for s in plan.subtasks:
        report.heading(f"{s.key}: {s.pick} with the {s.arm} arm", anchor=s.key, level=3)
        if s.error is not None:
            report.text(f"FAILED: {s.error}", "fail")
            continue
        _group_table(report, s.verdict.clearance_groups)
        _body_table(report, s.verdict)
        checks_png, joints_png = _subtask_pngs(s, kinematics[s.arm], parameters, {} if figures is None else figures)
        report.image(checks_png, "Each check over the subtask's time, its limit drawn in red.")
        report.image(joints_png, "Each joint's position against its own limits (red).")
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
    groups = [(s.key, s.verdict.clearance_groups) for s in plan.subtasks
              if s.verdict is not None and s.verdict.clearance_groups is not None]
    influence = groups[0][1].influence_m if groups else INFLUENCE_DISTANCE
    for name in TRANSIT_GROUPS:
        nearest = _nearest([(key, g.transit[name]) for key, g in groups], influence)
        if nearest is not None:
            rows.append((f"in transit, to the {name}", f"{nearest[1].describe(influence)} ({nearest[0]})"))
    for name in APPROACH_GROUPS:
        nearest = _nearest([(key, g.approach[name]) for key, g in groups], influence)
        if nearest is not None:
            rows.append((_GROUP_TITLES[name], f"{nearest[1].describe(influence)} ({nearest[0]})"))
    closest = min((s.verdict.closest for s in plan.subtasks if s.verdict is not None),
                  key=lambda c: c.distance, default=None)
    rows.append(("smallest clearance, any pair", _mm(closest)))
    for s in plan.subtasks:
        for tool, entry in ({} if s.verdict is None else s.verdict.hidden_space).items():
            rows.append((f"behind {tool}, where the camera cannot see",
                         (f"{s.key} goes {-1000 * entry.distance:.0f} mm into what {tool} hides ({entry.robot_body} at "
                          f"{entry.time:.2f} s): another tool may stand there unseen; the collaborator confirms "
                          f"that space clear before it runs", "fail")))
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


def _verdicts(report: HtmlReport, plan, parameters: VerificationParameters) -> None:
    rows = []
    for s in plan.subtasks:
        if s.error is not None:
            rows.append([s.key, s.arm, s.pick, "FAILED", "-", "-", "-", "-", "-", "-", s.error])
            continue
        v = s.verdict
        groups = v.clearance_groups
        influence = INFLUENCE_DISTANCE if groups is None else groups.influence_m
        transit = None if groups is None else groups.smallest_transit()
        rows.append([s.key, s.arm, s.pick, "passed" if s.passed else "FAILED",
                     "-" if transit is None else f"{_group_cell(transit, influence)}, to the {transit.group}",
                     *(_group_cell(None if groups is None else groups.approach[name], influence)
                       for name in APPROACH_GROUPS),
                     _mm(v.closest_self), f"{1000 * v.max_path_error_m:.1f} mm (tolerance "
                                          f"{1000 * parameters.max_path_error:g} mm)" + _left_path(v.left_path),
                     f"{v.min_singular_value:.3f} m/rad (required > {parameters.min_singular_value:g})",
                     "; ".join(x.describe() for x in v.violations[:3]) or "-"])
    report.heading("Verdict per subtask", anchor="verdicts")
    report.table(["subtask", "arm", "part", "verdict", "clearance in transit", "at the grasp", "at the release",
                  "arm to itself", "TCP off the path, max", "nearest a singularity: singular value", "violations"],
                 rows)
    notes = [(s.key, note) for s in plan.subtasks if s.trajectory is not None for note in s.trajectory.notes]
    if notes:
        report.text("Planning besides the path: " + "; ".join(f"{key}: {note}" for key, note in notes)
                    + " (the TCP path check skips joint moves and the stretches the whole-arm step replaced; "
                      "collisions and limits are checked there too)")


def _left_path(left: dict | None) -> str:
    """Where the whole-arm step left the learned path by design, for the path error's cell."""
    if left is None:
        return ""
    windows = ", ".join(f"{t0:.2f}-{t1:.2f} s" for t0, t1 in left["windows_s"])
    return f"; left the path by design at {windows} to keep the arm clear, by up to " \
           f"{left['max_tcp_deviation_mm']:.0f} mm"


def _check_parameters(report: HtmlReport, parameters: VerificationParameters, kinematics) -> None:
    """The checks' own parameters: what each check holds the motion to."""
    plant = kinematics.plant
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    report.heading("The checks and their parameters", anchor="checks")
    report.table(["check", "parameter", "value"], [
        ["clearance (every pair of the moving arm, its gripper and held part with the rest of the cell)",
         "required clearance", f"> {1000 * parameters.min_clearance:g} mm (no contact)"],
        ["clearance to an obstacle", "obstacle growth: each obstacle's box grown on every side, the clearance "
         "measured to that", f"{1000 * OBSTACLE_PADDING:g} mm"],
        ["clearance at the grasp and the release", "intended contacts exempt (the cup on its part, the held part "
         "on its place and the table) while the TCP is within", f"{1000 * parameters.contact_zone:g} mm"],
        ["clearance grouping (the report's, no check)", "the table and the parts count as approached, not passed "
         "in transit, while the TCP is within", f"{1000 * parameters.approach_zone:g} mm of the grasp or the release"],
        ["clearance", "measured up to (farther counts as that)", f"{1000 * INFLUENCE_DISTANCE:g} mm"],
        ["clearance between samples", "first samples every, then certified by conservative advancement",
         f"{1000 * parameters.resolution:g} ms"],
        ["singularities", "smallest singular value of the TCP Jacobian at least",
         f"{parameters.min_singular_value:g} m/rad"],
        ["TCP on the adapted path", "the most the TCP may stray", f"{1000 * parameters.max_path_error:g} mm"],
        ["joint positions", "each joint within its own limits (rad)",
         "; ".join(f"{name} {lo:+.2f} to {hi:+.2f}" for name, lo, hi in zip(JOINT_NAMES, lower, upper))],
        ["joint velocities", "each joint within its limit (rad/s)",
         "; ".join(f"{name} {v:.2f}" for name, v in zip(JOINT_NAMES, plant.GetVelocityUpperLimits()))],
        ["joint accelerations", "each joint within its limit (rad/s^2)",
         "; ".join(f"{name} {a:.2f}" for name, a in zip(JOINT_NAMES, plant.GetAccelerationUpperLimits()))],
    ])


def _group_table(report: HtmlReport, groups: ClearanceGroups | None) -> None:
    """The subtask's clearance in transit and at the approaches, each with its required margin."""
    if groups is None:
        return
    rows = []
    for kind, entries in (("in transit", groups.transit), ("approach", groups.approach)):
        for name, g in entries.items():
            c = g.closest
            rows.append([kind, "to the " + name if kind == "in transit" else _GROUP_TITLES[name],
                         f"> {1000 * groups.influence_m:g}" if c is None else f"{1000 * c.distance:.1f}",
                         f"> {1000 * g.required_m:g}", "-" if c is None else f"{c.robot_body} / {c.other_body}",
                         "-" if c is None else f"{c.time:.2f}", g.measured_to])
    report.table(["", "clearance", "smallest mm", "required mm", "pair", "at s", "measured to"], rows)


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


def _subtask_pngs(planned, kinematics, parameters: VerificationParameters, figures: dict) -> tuple[bytes, bytes]:
    """The subtask's figures as PNG (the checks, the joints' positions), from ``figures``
    when it holds this very verdict's."""
    verdict, pngs = figures.get(planned.key, (None, None))
    if verdict is not planned.verdict:
        pngs = (figure_png(_subtask_figure(planned, kinematics, parameters)),
                figure_png(joint_position_figure(planned, kinematics)))
        figures[planned.key] = (planned.verdict, pngs)
    return pngs


def _scene_png(plan, figures: dict) -> bytes:
    """The scene from above as PNG, from ``figures`` when it holds this very scene's."""
    scene, png = figures.get("scene from above", (None, None))
    if scene is not plan.scene:
        png = figure_png(scene_figure(plan.scene, new_figure))
        figures["scene from above"] = (plan.scene, png)
    return png


def joint_position_figure(planned, kinematics):
    """Each joint's position over the subtask's time in a panel of its own, against that
    joint's own limits."""
    trajectory = planned.trajectory
    times, q, _, _ = joint_samples(trajectory.trajectory, 0.01)
    lower, upper = kinematics.plant.GetPositionLowerLimits(), kinematics.plant.GetPositionUpperLimits()
    fig, axes = new_figure(2, 3, size=(12, 6.5), sharex=True,
                           margins=dict(left=0.06, right=0.99, bottom=0.08, top=0.9, wspace=0.25, hspace=0.22))
    for j, ax in enumerate(axes.ravel()):
        ax.plot(times, q[:, j], lw=1.4, color=JOINT_COLOURS[j], label=f"{JOINT_NAMES[j]}")
        ax.axhline(lower[j], color="tab:red", lw=1.2, ls="--")
        ax.axhline(upper[j], color="tab:red", lw=1.2, ls="--",
                   label=f"its limits {lower[j]:+.2f} and {upper[j]:+.2f} rad")
        ax.axvline(trajectory.grasp_time, color="tab:green", lw=1, ls=":")
        ax.axvline(trajectory.release_time, color="tab:purple", lw=1, ls=":")
        span = upper[j] - lower[j]
        ax.set_ylim(lower[j] - 0.08 * span, upper[j] + 0.3 * span)  # room for the legend
        ax.set_title(f"{JOINT_NAMES[j]}: used {q[:, j].min():+.2f} to {q[:, j].max():+.2f} rad", fontsize=10)
        ax.set_ylabel("position (rad)", fontsize=_LEGEND)
        ax.legend(fontsize=_LEGEND, loc="upper right", framealpha=0.85)
        ax.tick_params(labelsize=_LEGEND)
    for ax in axes[1]:
        ax.set_xlabel("time from the subtask's start (s)", fontsize=_LEGEND)
    fig.suptitle(f"{planned.key}: each joint's position against its own limits (dashed red); dotted: the grasp "
                 f"(green), the release (purple)", fontsize=12)
    return fig


def _subtask_figure(planned, kinematics, parameters: VerificationParameters):
    verdict, trajectory = planned.verdict, planned.trajectory
    fig, axes = new_figure(4, 1, size=(12, 14), sharex=True,
                           margins=dict(left=0.07, right=0.99, bottom=0.04, top=0.95, hspace=0.1))
    _clearance_panel(axes[0], verdict, parameters)
    times, q, v, a = joint_samples(trajectory.trajectory, 0.01)
    v_max, a_max = kinematics.plant.GetVelocityUpperLimits(), kinematics.plant.GetAccelerationUpperLimits()
    for j in range(6):
        axes[1].plot(times, v[:, j] / v_max[j], lw=1.2, color=JOINT_COLOURS[j], label=JOINT_NAMES[j])
        axes[2].plot(times[2:-2], a[:, j] / a_max[j], lw=1.2, color=JOINT_COLOURS[j], label=JOINT_NAMES[j])
    for ax, name in ((axes[1], "velocity"), (axes[2], "acceleration")):
        ax.axhline(1, color="tab:red", lw=1)
        ax.axhline(-1, color="tab:red", lw=1, label=f"{name} limit")
        ax.set_ylabel(f"joint {name} / its limit (1)")
        ax.set_ylim(-1.15, 1.9)
    te, error = np.array(verdict.path_error_curve).T
    axes[3].plot(te, 1000 * error, color="k", lw=1.2, label="TCP distance from the adapted path")
    axes[3].axhline(1000 * parameters.max_path_error, color="tab:red", lw=1,
                    label=f"tolerance {1000 * parameters.max_path_error:g} mm")
    axes[3].set_ylabel("TCP off the path (mm)")
    axes[3].set_xlabel("time from the subtask's start (s)")
    for ax in axes:
        ax.axvline(trajectory.grasp_time, color="tab:green", lw=1, ls=":", label="grasp (suction On)")
        ax.axvline(trajectory.release_time, color="tab:purple", lw=1, ls=":", label="release (suction Off)")
        ax.legend(fontsize=_LEGEND, loc="upper right", framealpha=0.85, ncol=2)
        ax.tick_params(labelsize=_LEGEND)
    groups = verdict.clearance_groups
    nearest = None if groups is None else groups.smallest_transit()
    transit = "" if nearest is None else (f"\nin transit {_group_cell(nearest, groups.influence_m)} to the "
                                          f"{nearest.group}; ")
    fig.suptitle(f"{planned.key} ({planned.arm} arm, {planned.pick}): {'passed' if planned.passed else 'FAILED'}"
                 f"{transit or '; '}smallest of any pair {1000 * verdict.min_clearance_m:.1f} mm "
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
