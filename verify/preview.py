"""``preview.html``: the verified motion in the cell, a self-contained meshcat animation.

Drake's meshcat records the plan's joint trajectories at 25 frames a second (the held
parts moving with the cup) and writes one offline page. This module adds what a person
needs to read it: a title, the animation controls open (play, pause, the time
scrubber), a banner that says which subtask and which action (approach, grasp, carry,
release, retreat) is playing, a legend of the parts' and obstacles' colours, and a
camera that frames the table.
"""

from __future__ import annotations

import gc
import html
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
from pydrake.geometry import Role

from verify.plan import _joint_plan, execution_plan
from workcell.files import write_atomically
from workcell.local_meshcat import local_meshcat
from workcell.station import build_station

__all__ = ["write_preview", "animate", "frame_table", "timeline", "legend"]

# Where the preview looks from and at (world frame, m): the table from the front left,
# both arms in view.
PREVIEW_EYE = (1.62, 0.78, 1.42)
PREVIEW_TARGET = (0.72, 0.0, 0.86)
_FPS = 25.0
_HALF_DWELL = 0.15  # s: the hold at a grasp or release around the suction switch


def timeline(plan, boundaries: list) -> list:
    """[(start s, end s, text)] of the whole plan: each subtask's actions, and the rests."""
    out, previous = [], 0.0
    for (key, pick, t0, t1), s in zip(boundaries, plan.subtasks):
        grasp, release = t0 + s.trajectory.grasp_time, t0 + s.trajectory.release_time
        if t0 > previous:
            out.append((previous, t0, "both arms at rest"))
        where = f"{key}: {s.arm} arm, {pick} to {s.place}"
        out += [(t0, grasp - _HALF_DWELL, f"{where}: approach"),
                (grasp - _HALF_DWELL, grasp + _HALF_DWELL, f"{where}: grasp (suction On)"),
                (grasp + _HALF_DWELL, release - _HALF_DWELL, f"{where}: carry"),
                (release - _HALF_DWELL, release + _HALF_DWELL, f"{where}: release (suction Off)"),
                (release + _HALF_DWELL, t1, f"{where}: retreat to rest")]
        previous = t1
    out.append((previous, previous + 1e3, "done: both arms at rest"))
    return [(float(a), float(b), text) for a, b, text in out]


def write_preview(scenario, plan, path: str | Path, context=None, refused: bool = False) -> Path:
    """Write the animation of ``plan`` (verified; verify.plan.ScenePlan) in ``scenario``'s
    cell to ``path``. With ``refused``, a plan verification refused is animated too (to
    see what it refused; its title says so), as far as it was planned."""
    plan = _planned(plan) if refused else plan
    joint_plan, boundaries = _joint_plan_of(plan, refused)
    meshcat = local_meshcat()
    station = _draw(meshcat, scenario, plan, joint_plan, boundaries)
    title = ("Preview of a plan verification refused" if refused and not plan.passed else
             "Preview of the verified plan") + (f": {Path(context.scenario).name}, {', '.join(plan.order)}"
                                                if context is not None else "")
    page = meshcat.StaticHtml().replace("<title>Drake MeshCat</title>", f"<title>{html.escape(title)}</title>", 1)
    overlay = _overlay(title, timeline(plan, boundaries), legend(station), joint_plan.end_time)
    # A meshcat must end in the thread that made it, and the garbage collector frees the
    # cell (which holds this one from C++) in whichever thread it runs: the cell is freed
    # here, and the meshcat, held until then, as this returns.
    del station
    gc.collect()
    return write_atomically(path, page.replace("</body>", overlay + "\n</body>", 1))


def _planned(plan):
    """``plan`` with just its subtasks that have a trajectory (planning may have failed on some)."""
    return replace(plan, subtasks=[s for s in plan.subtasks if s.trajectory is not None])


def _joint_plan_of(plan, refused: bool):
    """(JointPlan, boundaries) of a verified plan; with ``refused``, of any plan whose
    subtasks all have a trajectory (:func:`_planned`)."""
    return _joint_plan(plan) if refused and not plan.passed else execution_plan(plan)


def animate(meshcat, scenario, plan, refused: bool = False):
    """Draw the cell of ``scenario`` in ``meshcat`` and record ``plan``'s motion there as an
    animation to play and scrub (its controls under Animations); the station it drew.
    ``refused``: as in :func:`write_preview`."""
    plan = _planned(plan) if refused else plan
    return _draw(meshcat, scenario, plan, *_joint_plan_of(plan, refused))


def _draw(meshcat, scenario, plan, joint_plan, boundaries):
    """:func:`animate` of a plan whose joint plan is made already."""
    station = build_station(scenario, meshcat=meshcat, cameras=False)
    _record(station, plan, joint_plan, boundaries)
    frame_table(meshcat)
    return station


def frame_table(meshcat) -> None:
    """The view a person wants: the table from the front left, both arms in it, without
    the world frame's triad on the floor."""
    meshcat.SetProperty("/Axes", "visible", False)
    meshcat.SetCameraPose(np.array(PREVIEW_EYE), np.array(PREVIEW_TARGET))


def _record(station, plan, joint_plan, boundaries) -> None:
    context = station.create_context()
    plant = station.plant
    plant_context = plant.GetMyMutableContextFromRoot(context)
    visualizer = station.visualizer
    visualizer.StartRecording(False)
    held = {}
    for t in np.arange(0.0, joint_plan.end_time, 1.0 / _FPS):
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


def legend(station) -> list:
    """(name, CSS colour) of every part and obstacle, as meshcat draws them."""
    inspector = station.scene_graph.model_inspector()
    out = []
    for kind, bodies in (("part", station.part_bodies), ("obstacle", station.obstacle_bodies)):
        for name, body in bodies.items():
            geometry = station.plant.GetVisualGeometriesForBody(body)[0]
            rgba = inspector.GetProperties(geometry, Role.kIllustration).GetProperty("phong", "diffuse")
            colour = f"rgb({int(255 * rgba.r())}, {int(255 * rgba.g())}, {int(255 * rgba.b())})"
            out.append((name if kind == "part" else f"{name} (obstacle)", colour))
    return out


def _overlay(title: str, phases: list, legend: list, end_time: float) -> str:
    swatches = "".join(f'<div><span class="lfd-swatch" style="background:{c}"></span>{html.escape(n)}</div>'
                       for n, c in legend)
    return f"""<div id="lfd-overlay">
  <div id="lfd-title">{html.escape(title)}</div>
  <div id="lfd-timeline">t = 0.0 s: both arms at rest</div>
  <div id="lfd-hint">The animation plays in a loop; pause it or drag its time under
  Animations in the controls on the right ({end_time:.0f} s in all).</div>
  <div id="lfd-legend">{swatches}</div>
  <div><a href="report.html">the checks: report.html</a></div>
</div>
<style>
  #lfd-overlay {{ position: fixed; top: 8px; left: 8px; max-width: 30em; padding: 8px 10px;
    background: rgba(255, 255, 255, 0.88); font: 14px sans-serif; color: #222; border-radius: 4px; }}
  #lfd-title {{ font-weight: bold; font-size: 16px; margin-bottom: 4px; }}
  #lfd-timeline {{ font-weight: bold; color: #0b5394; margin: 4px 0; }}
  #lfd-hint {{ font-size: 12px; color: #555; margin-bottom: 4px; }}
  .lfd-swatch {{ display: inline-block; width: 12px; height: 12px; margin-right: 6px; vertical-align: middle;
    border: 1px solid #444; }}
</style>
<script>
  (function () {{
    const phases = {json.dumps(phases)};
    function now() {{
      const actions = (viewer.animator && viewer.animator.actions) || [];
      return actions.reduce((t, action) => Math.max(t, action.time), 0);
    }}
    function show() {{
      const t = now();
      const phase = phases.find(p => t >= p[0] && t < p[1]) || phases[phases.length - 1];
      document.getElementById("lfd-timeline").textContent = "t = " + t.toFixed(1) + " s: " + phase[2];
    }}
    function openControls() {{
      if (!viewer.gui) {{ return setTimeout(openControls, 200); }}
      viewer.gui.open();
      if (viewer.animator && viewer.animator.folder) {{ viewer.animator.folder.open(); }}
    }}
    openControls();
    setInterval(show, 100);
  }})();
</script>"""
