"""``preview.html``: the verified motion in the cell, a self-contained meshcat animation.

Drake's meshcat records the plan's joint trajectories at 25 frames a second (the held
parts moving with the cup) and writes one offline page. This module adds what a person
needs to read it: a title, the clearances verification found (in transit and at the
grasp and the release, each with its required margin), a banner that says which subtask
and which action (approach, grasp, carry, release, retreat) is playing, a legend of the
parts' and obstacles' colours, a camera that frames the table, and the page's own
controls along its foot: a timeline as wide as the page with each subtask a segment
(click to go there), play and pause, a step back and forward, a jump to each subtask,
and loop on or off. They drive meshcat's animation (its own controls, under Animations
on the right, stay).
"""

from __future__ import annotations

import gc
import html
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
from pydrake.geometry import Rgba, Role
from scipy.spatial import ConvexHull

from verify.plan import _joint_plan, execution_plan
from workcell.files import write_atomically
from workcell.local_meshcat import local_meshcat
from workcell.station import build_station

__all__ = ["write_preview", "animate", "frame_table", "timeline", "legend", "segments", "clearance_lines"]

# Where the preview looks from and at (world frame, m): the table from the front left,
# both arms in view.
PREVIEW_EYE = (1.62, 0.78, 1.42)
PREVIEW_TARGET = (0.72, 0.0, 0.86)
_FPS = 25.0
_HALF_DWELL = 0.15  # s: the hold at a grasp or release around the suction switch
_STEP = 0.5  # s: what the step buttons move the animation by
# A subtask's colour on the timeline, by its place in the order (report.html's paths' colours).
_SEGMENT_COLOURS = ("#1f77b4", "#ff7f0e", "#bcbd22", "#e377c2", "#8c564b", "#17becf", "#7f7f7f")
# What a tool hides from the camera where the plan goes there: translucent orange.
HIDDEN_RGBA = Rgba(1.0, 0.55, 0.0, 0.3)
_HIDDEN_CSS = "rgba(255, 140, 0, 0.5)"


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


def segments(plan, boundaries: list) -> list:
    """[(start s, end s, subtask key or "", label)] of the timeline: each subtask, and the rests between."""
    out, previous = [], 0.0
    for (key, pick, t0, t1), s in zip(boundaries, plan.subtasks):
        if t0 > previous:
            out.append((float(previous), float(t0), "", "both arms at rest"))
        out.append((float(t0), float(t1), key, f"{key}: {pick} ({s.arm} arm)"))
        previous = t1
    return out


def clearance_lines(plan) -> list:
    """What verification found of the clearance, in lines a person reads beside the motion:
    the smallest in transit and at the grasp and the release, each with its required margin."""
    groups = [(s.key, s.verdict.clearance_groups) for s in plan.subtasks
              if s.verdict is not None and s.verdict.clearance_groups is not None]
    if not groups:
        return []
    influence = groups[0][1].influence_m

    def nearest(pick):
        return min(((key, pick(g)) for key, g in groups),
                   key=lambda kg: influence if kg[1].closest is None else kg[1].closest.distance)

    key, transit = nearest(lambda g: g.smallest_transit())
    lines = [f"Clearance in transit, to the {transit.group}: {transit.describe(influence)} ({key})"]
    for name in ("grasp", "release"):
        key, group = nearest(lambda g, name=name: g.approach[name])
        lines.append(f"At the {name} (intended approach): {group.describe(influence)} ({key})")
    return lines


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
    shown = legend(station) + [(f"what {tool} hides from the camera: the plan goes there", _HIDDEN_CSS)
                               for tool in plan.hidden_solids()]
    overlay = _overlay(title, timeline(plan, boundaries), shown, end_time=joint_plan.end_time,
                       segments=segments(plan, boundaries), clearances=clearance_lines(plan))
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
    for tool, (_, corners) in plan.hidden_solids().items():
        hull = ConvexHull(corners)
        meshcat.SetTriangleMesh(f"/hidden/{tool}", corners.T, hull.simplices.T.astype(np.int32), HIDDEN_RGBA)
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


def _overlay(title: str, phases: list, legend: list, *, end_time: float, segments: list, clearances: list) -> str:
    swatches = "".join(f'<div><span class="lfd-swatch" style="background:{c}"></span>{html.escape(n)}</div>'
                       for n, c in legend)
    clearance = "".join(f"<div>{html.escape(line)}</div>" for line in clearances)
    subtasks = [(t0, key) for t0, _, key, _ in segments if key]
    colours = {key: _SEGMENT_COLOURS[k % len(_SEGMENT_COLOURS)] for k, (_, key) in enumerate(subtasks)}
    bar = "".join(f'<div class="lfd-segment" data-start="{t0!r}" title="{html.escape(label)}" '
                  f'style="flex: {max(t1 - t0, 1e-3):.3f} 0 0; background: {colours.get(key, "#ddd")}">'
                  f"{html.escape(label) if key else ''}</div>" for t0, t1, key, label in segments)
    # The suction's switches on the timeline: each grasp (green) and release (purple).
    marks = "".join(f'<div class="lfd-mark" style="left: {50 * (t0 + t1) / end_time:.3f}%; background: {colour}" '
                    f'title="{html.escape(text)}"></div>'
                    for t0, t1, text in phases if "suction" in text
                    for colour in ["#2ca02c" if "grasp" in text else "#9467bd"])
    jumps = "".join(f'<button class="lfd-jump" data-start="{t0!r}">{html.escape(key)}</button>'
                    for t0, key in subtasks)
    return f"""<div id="lfd-overlay">
  <div id="lfd-title">{html.escape(title)}</div>
  <div id="lfd-clearance">{clearance}</div>
  <div id="lfd-timeline">t = 0.0 s: both arms at rest</div>
  <div id="lfd-legend">{swatches}</div>
  <div><a id="lfd-report" href="report.html" target="_blank" rel="noopener">the checks: report.html
  (opens in a new tab)</a></div>
</div>
<div id="lfd-controls">
  <div id="lfd-bar">{bar}{marks}<div id="lfd-cursor"></div></div>
  <div id="lfd-buttons">
    <button id="lfd-play" title="play or pause">pause</button>
    <button id="lfd-back" title="{_STEP:g} s back">&#9664; {_STEP:g} s</button>
    <button id="lfd-forward" title="{_STEP:g} s on">{_STEP:g} s &#9654;</button>
    <span class="lfd-label">go to</span>{jumps}
    <label><input type="checkbox" id="lfd-loop" checked> loop</label>
    <span id="lfd-clock">0.0 / {end_time:.1f} s</span>
  </div>
</div>
<style>
  #lfd-overlay {{ position: fixed; top: 8px; left: 8px; max-width: 34em; padding: 8px 10px;
    background: rgba(255, 255, 255, 0.9); font: 14px sans-serif; color: #222; border-radius: 4px; }}
  #lfd-title {{ font-weight: bold; font-size: 16px; margin-bottom: 4px; }}
  #lfd-clearance {{ font-size: 13px; margin: 4px 0; }}
  #lfd-timeline {{ font-weight: bold; color: #0b5394; margin: 4px 0; }}
  .lfd-swatch {{ display: inline-block; width: 12px; height: 12px; margin-right: 6px; vertical-align: middle;
    border: 1px solid #444; }}
  #lfd-controls {{ position: fixed; left: 0; right: 0; bottom: 0; padding: 6px 10px 8px;
    background: rgba(255, 255, 255, 0.94); font: 14px sans-serif; color: #222; border-top: 1px solid #aaa; }}
  #lfd-bar {{ position: relative; display: flex; height: 30px; cursor: pointer; border: 1px solid #666; }}
  .lfd-segment {{ overflow: hidden; white-space: nowrap; text-overflow: ellipsis; font-size: 13px;
    line-height: 30px; padding: 0 4px; color: #111; border-right: 1px solid #fff; box-sizing: border-box; }}
  .lfd-mark {{ position: absolute; top: 0; bottom: 0; width: 3px; margin-left: -1px; pointer-events: none; }}
  #lfd-cursor {{ position: absolute; top: -3px; bottom: -3px; width: 3px; background: #000; left: 0;
    pointer-events: none; }}
  #lfd-buttons {{ margin-top: 6px; display: flex; gap: 6px; align-items: center; flex-wrap: wrap; }}
  #lfd-buttons button {{ font: 14px sans-serif; padding: 3px 10px; }}
  .lfd-label {{ margin-left: 10px; color: #555; }}
  #lfd-clock {{ margin-left: auto; font-variant-numeric: tabular-nums; }}
</style>
<script>
  (function () {{
    const phases = {json.dumps(phases)};
    const end = {end_time:.6f};
    const LOOP_REPEAT = 2201, LOOP_ONCE = 2200;  // three.js's loop modes
    function animator() {{ return typeof viewer !== "undefined" ? viewer.animator : null; }}
    function now() {{
      const actions = (animator() && animator().actions) || [];
      return actions.reduce((t, action) => Math.max(t, action.time), 0);
    }}
    function seek(t) {{
      const a = animator();
      if (!a) {{ return; }}
      t = Math.max(0, Math.min(end, t));
      a.actions.forEach(action => {{ action.paused = false; action.enabled = true; }});
      a.seek(t);
      a.display_progress(t);
      show();
    }}
    function show() {{
      const t = now();
      const phase = phases.find(p => t >= p[0] && t < p[1]) || phases[phases.length - 1];
      document.getElementById("lfd-timeline").textContent = "t = " + t.toFixed(1) + " s: " + phase[2];
      document.getElementById("lfd-clock").textContent = t.toFixed(1) + " / " + end.toFixed(1) + " s";
      document.getElementById("lfd-cursor").style.left = (100 * Math.min(t, end) / end) + "%";
      document.getElementById("lfd-play").textContent = playing() ? "pause" : "play";
    }}
    function playing() {{  // what the play button shows and what a click on it toggles
      const a = animator();
      if (!a || !a.playing || !a.actions.length) {{ return false; }}
      return !a.actions.every(action => action.paused || !action.isRunning());
    }}
    function setLoop(on) {{
      const a = animator();
      if (!a) {{ return; }}
      a.actions.forEach(action => action.setLoop(on ? LOOP_REPEAT : LOOP_ONCE, on ? Infinity : 1));
    }}
    document.getElementById("lfd-bar").addEventListener("click", event => {{
      const box = event.currentTarget.getBoundingClientRect();
      seek(end * (event.clientX - box.left) / box.width);
    }});
    document.querySelectorAll(".lfd-jump").forEach(button =>
      button.addEventListener("click", () => seek(parseFloat(button.dataset.start))));
    document.getElementById("lfd-back").addEventListener("click", () => seek(now() - {_STEP}));
    document.getElementById("lfd-forward").addEventListener("click", () => seek(now() + {_STEP}));
    document.getElementById("lfd-loop").addEventListener("change", event => setLoop(event.target.checked));
    document.getElementById("lfd-play").addEventListener("click", () => {{
      const a = animator();
      if (!a) {{ return; }}
      if (playing()) {{ a.pause(); }}
      else {{
        if (now() >= end - 1e-3) {{ seek(0); }}
        a.actions.forEach(action => {{ action.paused = false; }});
        a.play();
      }}
      show();
    }});
    function openControls() {{
      if (!viewer.gui) {{ return setTimeout(openControls, 200); }}
      viewer.gui.open();
      if (viewer.animator && viewer.animator.folder) {{ viewer.animator.folder.open(); }}
    }}
    openControls();
    function loopAsTicked() {{  // meshcat plays a recording once; the box starts ticked
      const a = animator();
      if (!a || !a.actions.length) {{ return setTimeout(loopAsTicked, 200); }}
      setLoop(document.getElementById("lfd-loop").checked);
    }}
    loopAsTicked();
    setInterval(show, 100);
  }})();
</script>"""
