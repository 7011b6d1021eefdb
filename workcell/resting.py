"""Bodies at rest are held still, as physics engines let bodies sleep.

A part lying on the table with no arm near has nothing to compute: SAP would solve its
four support contacts and six velocities every step for a part that does not move.
:class:`RestingBodies` locks the joints of what rests (Drake drops locked velocities and
the contacts between bodies that cannot move from the problem) and unlocks them before
anything can touch them:

- an **arm** moves only within its trajectory's motion (and a settling time after it) or
  while its cup is commanded on; outside that it rests, locked where it stands (with
  gravity compensated, exactly at its commanded rest);
- a **part** wakes when it is held, when it moves, when the TCP of a moving arm comes
  within reach of it (``WAKE_MARGIN`` beyond the part's and a held part's size), or when
  a moving part comes near it; it sleeps again once it has been still for
  ``STILL_TIME``;
- the base part and the parts fastened to it wake and sleep together;
- contact between two bodies that cannot move (resting, or welded to the world) is not
  looked for (a transient collision filter, lifted when one of them wakes).

A collision is never hidden by this: a moving body that touches a resting one is in
contact with it as before (the resting one just does not give way), and the executor
sees that contact. The checks run every ``CHECK_PERIOD`` of simulated time, between
simulator steps; a TCP moves at most a few centimetres in that time, well inside
``WAKE_MARGIN``.
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import CollisionFilterDeclaration, GeometrySet

from workcell.assembly import ARMS
from workcell.poses import vector_length

__all__ = ["RestingBodies", "CHECK_PERIOD", "WAKE_MARGIN", "STILL_TIME"]

CHECK_PERIOD = 0.02  # s of simulated time between checks
WAKE_MARGIN = 0.15  # m beyond the bodies' bounding spheres within which a part wakes
STILL_TIME = 0.2  # s a part must be still before it sleeps
STILL_SPEED = 0.002  # m/s, and rad/s divided by 10: a part this slow is still
ARM_SETTLE_TIME = 0.5  # s an arm is left to settle after its motion ends
ARM_LEAD_TIME = 0.05  # s an arm is woken before its motion starts
HELD_PART_REACH = 0.25  # m: how far a held part may reach from the TCP (the largest part)


def motion_windows(trajectory, suction_on: list, step: float = 0.004) -> list:
    """When an arm moves: (t0, t1) intervals of ``trajectory`` (q(t), 6 rows) with a
    joint velocity, and the ``suction_on`` intervals, widened by the lead and settling
    times and merged."""
    windows = [tuple(w) for w in suction_on]
    if trajectory is not None and trajectory.end_time() > trajectory.start_time():
        times = np.arange(trajectory.start_time(), trajectory.end_time() + step, step)
        moving = np.abs(trajectory.MakeDerivative().vector_values(times)).max(axis=0) > 1e-6
        edges = np.flatnonzero(np.diff(np.r_[0, moving.astype(int), 0]))
        windows += [(times[a], times[min(b, len(times) - 1)]) for a, b in zip(edges[::2], edges[1::2])]
    windows = sorted((t0 - ARM_LEAD_TIME, t1 + ARM_SETTLE_TIME) for t0, t1 in windows)
    merged: list[tuple[float, float]] = []
    for t0, t1 in windows:
        if merged and t0 <= merged[-1][1]:
            merged[-1] = (merged[-1][0], max(merged[-1][1], t1))
        else:
            merged.append((t0, t1))
    return merged


def suction_on_intervals(events: list, arm: str) -> list:
    """(t_on, t_off) of ``arm``'s cup from On/Off ``events`` (an On without Off lasts for
    ever)."""
    intervals, start = [], None
    for event in sorted((e for e in events if e.arm == arm), key=lambda e: e.time):
        if event.on and start is None:
            start = event.time
        elif not event.on and start is not None:
            intervals.append((start, event.time))
            start = None
    if start is not None:
        intervals.append((start, np.inf))
    return intervals


class RestingBodies:
    """Locks what rests in the executor's plant and unlocks it before it can be touched.

    Parameters
    ----------
    station : Station
    plan : JointPlan
        The arms' trajectories and the suction events (when each arm moves).
    """

    def __init__(self, station, plan):
        self.station = station
        plant = station.plant
        self._plant = plant
        self._arms = {arm: station.arms[arm] for arm in ARMS if arm in station.arms}
        self._windows: dict = {}
        self.replan(plan)
        self._part_joint = {name: plant.get_joint(plant.GetJointIndices(body.model_instance())[0])
                            for name, body in station.part_bodies.items()}
        self._radius = {name: _bounding_radius(station.assembly.parts[name]) for name in station.part_bodies}
        self._still_since = {name: 0.0 for name in station.part_bodies}
        self._groups = {name: {name} for name in station.part_bodies}
        self._asleep_parts: set = set()
        self._asleep_arms: set = set()
        self._part_geometries = {name: plant.GetCollisionGeometriesForBody(body)
                                 for name, body in station.part_bodies.items()}
        self._arm_geometries = {arm: [g for index in plant.GetBodyIndices(h.arm) + plant.GetBodyIndices(h.gripper)
                                      for g in plant.GetCollisionGeometriesForBody(plant.get_body(index))]
                                for arm, h in self._arms.items()}
        self._fixed_geometries = [g for body in plant.GetBodiesWeldedTo(plant.world_body())
                                  for g in plant.GetCollisionGeometriesForBody(body)]
        self._filter = None

    def replan(self, plan) -> None:
        """When each arm moves, from ``plan`` (a :class:`workcell.execution.JointPlan`; the
        executor's plan, continued after a stop)."""
        self._windows = {
            arm: motion_windows(plan.trajectories.get(arm), suction_on_intervals(plan.suction, arm))
            for arm in self._arms}

    @property
    def asleep(self) -> set:
        """Names of the parts and arms held still now."""
        return set(self._asleep_parts) | set(self._asleep_arms)

    def fasten(self, part: str) -> None:
        """``part`` is welded to the base part from now on: they rest and wake together."""
        base = self.station.body_of(self.station.assembly.base)
        group = self._groups[base] | self._groups[part]
        for name in group:
            self._groups[name] = group

    def update(self, context) -> None:
        """Lock and unlock joints for the state in ``context`` (the executor's root
        context), between simulator steps."""
        plant_context = self._plant.GetMyMutableContextFromRoot(context)
        t = context.get_time()
        awake_arms = {arm for arm, windows in self._windows.items() if any(a <= t <= b for a, b in windows)}
        held = self.station.suction.held(context)
        awake = self._awake_parts(plant_context, t, awake_arms, {self.station.part_names[int(k)] for k in held if k >= 0})
        for name in list(awake):
            awake |= self._groups[name]
        asleep = set(self._part_joint) - awake
        if not awake and not awake_arms:
            # SAP cannot step a plant with every velocity locked: one arm stays awake.
            awake_arms = {next(iter(self._arms))}
        arms_changed = self._lock_arms(plant_context, set(self._arms) - awake_arms)
        for name in asleep - self._asleep_parts:
            self._part_joint[name].Lock(plant_context)
        for name in self._asleep_parts - asleep:
            self._part_joint[name].Unlock(plant_context)
        changed = asleep != self._asleep_parts
        self._asleep_parts = asleep
        if changed or arms_changed:
            self._filter_still_pairs(context)

    def _filter_still_pairs(self, context) -> None:
        """No contact query between bodies that cannot move: resting parts and arms, and
        what is welded to the world (replacing the filter of the last change)."""
        scene_graph = self.station.scene_graph
        manager = scene_graph.collision_filter_manager(scene_graph.GetMyMutableContextFromRoot(context))
        if self._filter is not None:
            manager.RemoveDeclaration(self._filter)
            self._filter = None
        still = [g for name in self._asleep_parts for g in self._part_geometries[name]]
        still += [g for arm in self._asleep_arms for g in self._arm_geometries[arm]]
        if still:
            self._filter = manager.ApplyTransient(
                CollisionFilterDeclaration().ExcludeWithin(GeometrySet(still + self._fixed_geometries)))

    def _lock_arms(self, plant_context, asleep: set) -> bool:
        """Lock the ``asleep`` arms' joints, unlock the others'; whether anything changed."""
        changed = asleep != self._asleep_arms
        for arm in asleep - self._asleep_arms:
            for joint in self._arms[arm].joints:
                joint.Lock(plant_context)
        for arm in self._asleep_arms - asleep:
            for joint in self._arms[arm].joints:
                joint.Unlock(plant_context)
        self._asleep_arms = asleep
        return changed

    def _awake_parts(self, plant_context, t: float, awake_arms: set, held: set) -> set:
        plant = self._plant
        bodies = self.station.part_bodies
        centres = {name: plant.EvalBodyPoseInWorld(plant_context, body).translation() for name, body in bodies.items()}
        moving, unsettled = set(held), set()
        for name, body in bodies.items():
            if name in self._asleep_parts:
                continue
            V = plant.EvalBodySpatialVelocityInWorld(plant_context, body)
            if (vector_length(V.translational()) > STILL_SPEED
                    or vector_length(V.rotational()) > 10 * STILL_SPEED):
                self._still_since[name] = t
                moving.add(name)
            elif t - self._still_since[name] < STILL_TIME:
                unsettled.add(name)
        tcps = [self._arms[arm].tcp.CalcPoseInWorld(plant_context).translation() for arm in awake_arms]
        awake = moving | unsettled
        for name, centre in centres.items():
            near_tcp = any(vector_length(centre - p) < self._radius[name] + HELD_PART_REACH + WAKE_MARGIN
                           for p in tcps)
            near_moving = any(vector_length(centre - centres[other]) < self._radius[name] + self._radius[other]
                              + WAKE_MARGIN for other in moving if other != name)
            if near_tcp or near_moving:
                awake.add(name)
                if name in self._asleep_parts:
                    self._still_since[name] = t
        return awake


def _bounding_radius(spec) -> float:
    """The radius of a sphere about the part's frame origin that holds the part (m)."""
    if spec.shape == "mesh":
        return float(np.linalg.norm(np.asarray(spec.hull, float), axis=1).max())
    return float(np.linalg.norm(spec.size) / 2)
