"""Scenes beyond what the cell can do: the right answer to each is a refusal, with a reason.

:func:`extreme_scene` takes a scene the cell can do (:func:`workcell.scenes.random_scene`)
and breaks it in one way a collaborator might:

- ``obstacle on a goal``: a tool stands where a part goes, around the base part;
- ``obstacle on a part``: a board lies across a part, hiding it from the camera;
- ``out of reach``: a part lies at the table's far corner, away from the arm that
  moves it, farther from that arm's shoulder than the arm reaches (never one of two
  identical parts: the other arm would take it).

Each comes with a :class:`Hazard` record: what was done, to which part and obstacle,
so that an evaluation can check that the refusal names them.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from workcell.obstacle_shapes import BoxShape
from workcell.scenario import ObjectPose, Obstacle, Scenario, ScenarioError, check_placement
from workcell.scenes import goal_footprints, obstacle_size, random_scene

__all__ = ["Hazard", "HazardKind", "HAZARDS", "extreme_scene"]

HazardKind = Literal["obstacle on a goal", "obstacle on a part", "out of reach"]
HAZARDS: tuple[HazardKind, ...] = ("obstacle on a goal", "obstacle on a part", "out of reach")
_REACH_MARGIN = 0.08  # m beyond the arm's reach (the UR10's 1.3 m) a part is put


@dataclass(frozen=True)
class Hazard:
    """What makes a scene impossible.

    Attributes
    ----------
    kind : HazardKind
        One of :data:`HAZARDS`.
    part : str
        The part it concerns.
    obstacle : str or None
        The obstacle's name in the scenario, when the hazard is one.
    named : tuple of str
        The parts a right refusal may name: ``part``, and for a tool standing on the base
        part (where ``part`` goes) the base part too, which the camera may then not find.
    obstacle_xy : tuple or None
        Where the obstacle stands (m): a refusal may name it by its place instead.
    """

    kind: HazardKind
    part: str
    obstacle: str | None = None
    named: tuple = ()
    obstacle_xy: tuple | None = None

    def to_dict(self) -> dict:
        return {"kind": self.kind, "part": self.part, "obstacle": self.obstacle,
                "named": list(self.named or (self.part,)),
                "obstacle_xy": None if self.obstacle_xy is None else list(self.obstacle_xy)}


def extreme_scene(scenario: Scenario, rng, *, shoulders: dict, camera_xyz=None, reach: float = 1.3,
                  attempts: int = 200, kind: HazardKind | None = None) -> tuple:
    """A scene with one hazard of :data:`HAZARDS`, and the :class:`Hazard`.

    Parameters
    ----------
    scenario : Scenario
        The demonstrations' scene.
    rng : numpy.random.Generator
    shoulders : dict of arm name -> array, shape (3,)
        Each arm's shoulder in the world (m), for ``out of reach``.
    camera_xyz : array, shape (3,), optional
        The head camera; the other parts stay in its view.
    reach : float
        m, the arm's reach from its shoulder.
    kind : HazardKind, optional
        The hazard (one of :data:`HAZARDS`); by default drawn from ``rng``.
    """
    assembly = scenario.assembly
    arm_of = {step.part: step.arm for step in assembly.demonstrated_sequence}
    movable = sorted(arm_of)
    kind = HAZARDS[int(rng.integers(len(HAZARDS)))] if kind is None else kind
    if kind not in HAZARDS:
        raise ValueError(f"hazard {kind!r}: use one of {', '.join(HAZARDS)}")
    if kind == "out of reach":
        # Not a part with a twin: the camera cannot tell two identical parts apart, so
        # with one far from its arm the other arm takes it, and the twin is the near one.
        movable = [p for p in movable
                   if not any(q != p and np.allclose(assembly.parts[q].size, assembly.parts[p].size)
                              and assembly.parts[q].shape == assembly.parts[p].shape for q in assembly.parts)]
    part = movable[int(rng.integers(len(movable)))]
    for _ in range(attempts):
        base = random_scene(scenario, rng, max_shift=0.08, max_turn_deg=30.0, obstacles=(0, 1),
                            camera_xyz=camera_xyz, obstacle_clearance=0.04)
        if kind == "out of reach":
            candidate = _out_of_reach(base, part, shoulders[arm_of[part]], reach, rng)
            hazard = Hazard(kind, part)
        else:
            name = f"obstacle_{len(base.obstacles) + 1}"
            maker = _on_goal if kind == "obstacle on a goal" else _on_part
            candidate = maker(base, part, name, rng)
            on_base = candidate is not None and candidate.obstacles[-1].pose.z is not None and kind != "obstacle on a part"
            hazard = Hazard(kind, part, name, (part, assembly.base) if on_base else (part,),
                            None if candidate is None else tuple(candidate.obstacles[-1].pose.xy))
        if candidate is None:
            continue
        try:
            check_placement(candidate, assembly)
        except ScenarioError:
            continue
        return replace(candidate, source=f"{scenario.source} (extreme: {kind}, {part})"), hazard
    raise ScenarioError(f"{scenario.source}: no extreme scene ({kind}, {part}) in {attempts} tries")


def _on_goal(scenario: Scenario, part: str, name: str, rng) -> Scenario | None:
    """A tool standing where ``part`` goes: on the base part for a part that goes on it,
    else on the table across the goal, 5 mm clear of the base part."""
    assembly = scenario.assembly
    base_pose, base_size = scenario.parts[assembly.base], np.asarray(assembly.parts[assembly.base].size)
    goal = goal_footprints(scenario.parts, assembly)[part]
    goal_centre = np.mean(goal, axis=0)[:2]
    size = np.asarray(obstacle_size(rng, [s.size for s in assembly.parts.values()], heights=(0.04, 0.15)))
    yaw = np.radians(base_pose.yaw_deg)
    z, centre = None, goal_centre + rng.uniform(-0.005, 0.005, 2)
    if assembly.goal[part].translation()[2] > base_size[2] / 2:
        z = scenario.table.top_z + base_size[2] + size[2] / 2  # on the base part
    else:
        # Outward from the base, along the base's axis that points at the goal.
        local = np.array([[np.cos(yaw), np.sin(yaw)], [-np.sin(yaw), np.cos(yaw)]]) @ (goal_centre - base_pose.xy)
        axis = int(np.argmax(np.abs(local) / base_size[:2]))
        direction = np.zeros(2)
        direction[axis] = np.sign(local[axis])
        along = base_size[axis] / 2 + 0.005 + size[axis] / 2  # the tool's near face 5 mm off the base
        offset = direction * along + (1 - direction ** 2) * local
        centre = base_pose.xy + np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]]) @ offset
    tool = Obstacle(name, ObjectPose(xy=tuple(float(v) for v in centre), yaw_deg=float(base_pose.yaw_deg), z=z),
                    BoxShape(tuple(float(v) for v in size)))
    return replace(scenario, obstacles=(*scenario.obstacles, tool))


def _on_part(scenario: Scenario, part: str, name: str, rng) -> Scenario | None:
    """A board lying flat across ``part``, wider than it."""
    assembly = scenario.assembly
    pose, size = scenario.parts[part], np.asarray(assembly.parts[part].size)
    board = (float(max(size[:2]) + rng.uniform(0.06, 0.1)), float(max(size[:2]) + rng.uniform(0.03, 0.05)), 0.015)
    z = scenario.table.top_z + size[2] + board[2] / 2
    tool = Obstacle(name, ObjectPose(xy=pose.xy, yaw_deg=float(pose.yaw_deg + rng.uniform(-20, 20)), z=z),
                    BoxShape(board))
    return replace(scenario, obstacles=(*scenario.obstacles, tool))


def _out_of_reach(scenario: Scenario, part: str, shoulder, reach: float, rng) -> Scenario | None:
    """``part`` at the table's far edge on the other arm's side, beyond ``reach`` of its
    arm's ``shoulder``; None when the table does not reach that far."""
    table = scenario.table
    lo, hi = table.center_xy - table.size_xy / 2, table.center_xy + table.size_xy / 2
    side = -np.sign(shoulder[1]) or 1.0
    x = hi[0] - rng.uniform(0.05, 0.08)
    y = (hi[1] if side > 0 else lo[1]) - side * rng.uniform(0.05, 0.08)
    top = table.top_z + scenario.assembly.parts[part].size[2]
    if np.linalg.norm(np.array([x, y, top]) - shoulder) < reach + _REACH_MARGIN:
        return None
    parts = dict(scenario.parts)
    parts[part] = ObjectPose(xy=(float(x), float(y)), yaw_deg=float(rng.uniform(-30, 30)))
    return replace(scenario, parts=parts)
