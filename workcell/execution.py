"""Run joint trajectories and a suction schedule through the simulated cell.

:class:`Executor` wraps the station in a diagram that plays a :class:`JointPlan` (one
joint trajectory per arm, a list of suction On/Off events), logs the arms and the suction
at the UR10 controller's 125 Hz, and lets the caller pause between subtasks for the
human's fastening step (:meth:`Executor.fasten`). An arm without a trajectory holds its
rest configuration.
"""

from __future__ import annotations

import math
import time
import weakref
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import cast

import numpy as np
from pydrake.geometry import QueryObject, Role
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialVelocity
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, EventStatus
from pydrake.systems.primitives import LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from workcell.assembly import ARMS
from workcell.errors import UserError
from workcell.objects import part_yaw_symmetry, symmetric_angle
from workcell.resting import CHECK_PERIOD as RESTING_CHECK_PERIOD
from workcell.resting import RestingBodies
from workcell.scenario import Scenario
from workcell.station import REST_CONFIGURATION, Station, build_station, goal_twins
from workcell.suction import COUPLING_CHECK_PERIOD

__all__ = [
    "SuctionEvent",
    "JointPlan",
    "Executor",
    "ExecutionResult",
    "FasteningError",
    "PlacementError",
    "placement_error",
    "LOG_RATE_HZ",
]

LOG_RATE_HZ = 125.0
# The human can fasten a part only when it lies this close to its goal on the base: the
# person slides it into line with the screw holes by hand; farther off is placing it
# again, not fastening. (The teachers' own placements scatter up to about 1 cm.)
FASTEN_POSITION_TOLERANCE = 0.010  # m
FASTEN_ANGLE_TOLERANCE = np.radians(5.0)


CONTACT_CHECK_PERIOD = 0.01  # s between the executor's looks at the contacts
# Paced, the simulation that falls this far (simulated s) behind the wall clock starts its
# pace afresh from where it is: it does not race to catch up, which a person watching
# sees as the arms jumping ahead.
MAX_PACE_LAG = 0.25
_SUCCEEDED = EventStatus.Succeeded()  # the monitor's answer every step: made once


@dataclass(frozen=True)
class SuctionEvent:
    time: float  # s
    arm: str  # "left" or "right"
    on: bool


@dataclass
class JointPlan:
    """What the arms do: ``trajectories[arm]`` is q(t), 6 rows; suction events in time."""

    trajectories: dict
    suction: list = field(default_factory=list)

    @property
    def end_time(self) -> float:
        ends = [t.end_time() for t in self.trajectories.values()]
        ends += [e.time for e in self.suction]
        return max(ends, default=0.0)


@dataclass(frozen=True)
class PlacementError:
    """A part's pose relative to the base part against its goal."""

    part: str
    position_m: float
    angle_rad: float

    @property
    def angle_deg(self) -> float:
        return float(np.degrees(self.angle_rad))


class FasteningError(UserError):
    """The human cannot fasten a part that lies too far from its goal on the base."""


def _resampled(sample_times: np.ndarray, samples: np.ndarray, times: np.ndarray) -> np.ndarray:
    """``samples`` (array, shape (n, m), column j taken at ``sample_times[j]``, increasing)
    linearly interpolated at ``times`` (array, shape (k,)): array, shape (n, k). At a
    sample's own time it is that sample exactly; outside their span, the nearest one."""
    last = len(sample_times) - 1
    left = np.clip(np.searchsorted(sample_times, times, side="right") - 1, 0, last)
    right = np.minimum(left + 1, last)
    span = sample_times[right] - sample_times[left]
    weight = np.clip((times - sample_times[left]) / np.where(span > 0, span, 1.0), 0.0, 1.0)
    return samples[:, left] + weight * (samples[:, right] - samples[:, left])


@dataclass(kw_only=True)
class ExecutionResult:
    """What the simulator did.

    Attributes
    ----------
    times : array, shape (n,)
        Log times at 125 Hz.
    q : dict of arm -> array, shape (n, 6)
    held : array, shape (n, 2)
        Part index held by the left and right cup (-1 none); names in ``part_names``.
    final_part_poses : dict of part -> RigidTransform
    placement : dict of part -> PlacementError, for every part that has a goal
    fastened : list of str
    """

    times: np.ndarray
    q: dict
    held: np.ndarray
    part_names: list
    final_part_poses: dict
    placement: dict
    fastened: list

    def attach_intervals(self, arm: str) -> list:
        """(part, t_attach, t_release) for each part the arm's cup held."""
        column = self.held[:, ARMS.index(arm)].astype(int)
        intervals, start = [], None
        for i, k in enumerate(column):
            if start is None and k >= 0:
                start = i
            elif start is not None and k != column[start]:
                intervals.append((self.part_names[column[start]], self.times[start], self.times[i]))
                start = i if k >= 0 else None
        if start is not None:
            intervals.append((self.part_names[column[start]], self.times[start], self.times[-1]))
        return intervals


def _against_goal(station: Station, context, part: str) -> RigidTransform:
    """The body ``part``'s pose in the frame of its goal on the base part (the goal of the
    part it was perceived as, :attr:`Station.identity`): of the goal at the end of the base
    it lies nearest (the base's symmetric twin, see :func:`goal_twins`)."""
    base = station.body_of(station.assembly.base)
    X_BaseP = station.part_pose(context, base).inverse() @ station.part_pose(context, part)
    return min((X.inverse() @ X_BaseP for X in goal_twins(station.assembly, station.identity[part])),
               key=lambda X: np.linalg.norm(X.translation()))


def placement_error(station: Station, context, part: str) -> PlacementError:
    """How far the body ``part`` lies from its goal pose relative to the base part (at the
    base's end it lies nearest; the goal of the part it was perceived as)."""
    X_err = _against_goal(station, context, part)
    # A box fits its goal turned by any of its symmetries (a square part by 90 degrees), a
    # mesh part by its own.
    spec = station.assembly.parts[station.identity[part]]
    return PlacementError(
        part=part,
        position_m=float(np.linalg.norm(X_err.translation())),
        angle_rad=symmetric_angle(X_err.rotation(), spec.size, yaw_symmetry=part_yaw_symmetry(spec)),
    )


def _on_segments(schedule: PiecewisePolynomial) -> list:
    """(start, end) times (s) of the pieces of a suction ``schedule`` in which a cup is
    On (the last one lasts for ever)."""
    times = schedule.get_segment_times()
    segments = []
    for i in range(len(times) - 1):
        if schedule.value(times[i]).max() >= 0.5:
            end = math.inf if i == len(times) - 2 else times[i + 1]
            segments.append((times[i], end))
    return segments


def _suction_trajectory(events: list) -> PiecewisePolynomial:
    """Piecewise-constant (left, right) commands from On/Off events."""
    state = np.zeros(2)
    times, values = [0.0], [state.copy()]
    for event in sorted(events, key=lambda e: e.time):
        if event.arm not in ARMS:
            raise ValueError(f"suction event at t={event.time:g}: unknown arm {event.arm!r}")
        state[ARMS.index(event.arm)] = 1.0 if event.on else 0.0
        if event.time <= times[-1]:
            values[-1] = state.copy()
        else:
            times.append(event.time)
            values.append(state.copy())
    # A zero-order hold drops its last sample: hold the final state for one more second.
    times.append(times[-1] + 1.0)
    values.append(state.copy())
    return PiecewisePolynomial.ZeroOrderHold(times, np.array(values).T)


# How far a continuation may start from where the arm was told to be: the executor's plans
# are samples of the verified trajectories every 10 ms, joined by straight lines, which lie
# some 1e-5 rad off the trajectory between two samples.
_JOIN_TOLERANCE_RAD = 1e-3


def _joined(before, after, now: float) -> PiecewisePolynomial:
    """A first-order hold through ``before`` (q(t), 6 rows) up to ``now`` and ``after``
    from its start (at or after ``now``); with no ``after``, holding ``before``'s value at
    ``now``. ``before`` is sampled at its own breaks (every 10 ms, as the executor's
    plans are) and at ``now``."""
    start = before.start_time()
    breaks = [t for t in np.asarray(before.get_segment_times(), float) if t < now - 1e-9] \
        if isinstance(before, PiecewisePolynomial) else list(np.arange(start, now, 0.01))
    times = [*breaks, now]
    values = [before.value(min(max(t, start), before.end_time())).ravel() for t in times]
    if after is not None:
        if after.start_time() < now - 1e-9:
            raise ValueError(f"a continuation must start at or after now ({now:.3f} s), not at "
                             f"{after.start_time():.3f} s")
        extra = np.asarray(after.get_segment_times(), float) if isinstance(after, PiecewisePolynomial) \
            else np.arange(after.start_time(), after.end_time() + 1e-9, 0.01)
        jump = float(np.abs(after.value(after.start_time()).ravel() - values[-1]).max())
        if jump > _JOIN_TOLERANCE_RAD:
            raise ValueError(f"a continuation must start where the arm was told to be now: it starts {jump:.4f} rad "
                             f"away, and a move nobody planned would join them")
        for t in extra:
            if t > times[-1] + 1e-6:
                times.append(float(t))
                values.append(after.value(t).ravel())
    if len(times) == 1:
        times.append(now + 1.0)
        values.append(values[-1])
    return PiecewisePolynomial.FirstOrderHold(np.array(times), np.array(values).T)


def _halt_monitor(executor_ref):
    """The simulator's monitor: :meth:`Executor._check_halt` of the executor ``executor_ref``
    (a weak reference) names. The simulator keeps its monitor in C++, where Python's
    garbage collector cannot see it: a bound method there would keep the executor, and
    with it its simulator and cell, alive for ever."""
    def monitor(root_context):
        executor = executor_ref()
        return _SUCCEEDED if executor is None else executor._check_halt(root_context)
    return monitor


class Executor:
    """Plays a :class:`JointPlan` in a freshly built cell of ``scenario``, pausing where asked.

    The cell (``self.station``) belongs to this executor: its diagram is a part of the
    executor's diagram, and ``self.context`` is the root context of both. ``halt``, a
    callable, is asked every simulator step: when it answers true the simulation stops
    there and goes no further (a protective stop). ``realtime_rate`` paces the
    simulation (0: as fast as it can; 1: as the real cell would move, to watch it),
    counted afresh at each :meth:`advance_to` and whenever it falls ``MAX_PACE_LAG``
    behind, so that it is steady rather than racing to make up lost time;
    ``on_advance(executor)`` is called after every stride (a live view's clock).
    ``rest_bodies`` holds still what rests (:mod:`workcell.resting`); False simulates
    every body at every step (the same motion, several times slower). ``bodies``
    (catalogue part -> the body perceived as it) books each body by the part it was
    perceived as (:func:`workcell.station.build_station`): it is fastened at and measured
    against that part's goal. Advance it with
    :meth:`advance_to` or :meth:`run`, not through ``self.simulator``: the suction grips
    and releases between the steps they take (:class:`workcell.suction.Suction`).
    """

    def __init__(self, scenario: Scenario, plan: JointPlan, *, meshcat=None, halt=None, realtime_rate: float = 0.0,
                 rest_bodies: bool = True, on_advance: Callable[["Executor"], None] | None = None,
                 bodies: Mapping[str, str] | None = None):
        station = build_station(scenario, meshcat=meshcat, cameras=False, bodies=bodies)
        self.station = station
        self.plan = plan
        builder = DiagramBuilder()
        workcell = builder.AddSystem(station.diagram)
        self._sources: dict[str, TrajectorySource] = {}
        self._commanded: dict = {}  # arm -> the trajectory its source plays (q(t), 6 rows)
        for arm in ARMS:
            trajectory = plan.trajectories.get(arm)
            if trajectory is None:
                trajectory = PiecewisePolynomial(REST_CONFIGURATION[arm])  # type: ignore[arg-type]  # pydrake's stub: ndarray[float64[m, 1]] fits no array
            if trajectory.rows() != 6:
                raise ValueError(f"{arm} arm trajectory: expected 6 rows (joints), got {trajectory.rows()}")
            source = cast(TrajectorySource, builder.AddSystem(TrajectorySource(trajectory, output_derivative_order=1)))
            source.set_name(f"{arm}_trajectory")
            self._sources[arm], self._commanded[arm] = source, trajectory
            builder.Connect(source.get_output_port(), workcell.GetInputPort(f"{arm}.desired_state"))
        # Logged at every plant step and resampled to the controller's 125 Hz in result():
        # a log of its own rate would make steps of their own where the plant's step does
        # not divide its 8 ms, and log a state up to a step old there.
        self._state_log = LogVectorOutput(workcell.GetOutputPort("plant_state"), builder, scenario.time_step)
        self._held_log = LogVectorOutput(workcell.GetOutputPort("held"), builder, scenario.time_step)
        self.diagram = builder.Build()
        self.context = self.diagram.CreateDefaultContext()
        plant_context = station.plant.GetMyMutableContextFromRoot(self.context)
        for welds in station.fastening.values():
            for _, constraint_id in welds:
                station.plant.SetConstraintActiveStatus(plant_context, constraint_id, False)
        for arm in ARMS:
            trajectory = plan.trajectories.get(arm)
            q0 = REST_CONFIGURATION[arm] if trajectory is None else trajectory.value(trajectory.start_time()).ravel()
            station.plant.SetPositions(plant_context, station.arms[arm].arm, q0)  # type: ignore[arg-type]  # pydrake's stub: ndarray[float64[m, 1]] fits no array
        self.simulator = Simulator(self.diagram, self.context)
        # Paced here, not by Drake's simulator: its pace sleeps holding Python's lock, and
        # every other thread of the process (a web server showing the run) waits with it.
        self.realtime_rate = realtime_rate
        self.on_advance = on_advance  # called after every stride of advance_to (a live view's clock)
        self._pace_from = (time.perf_counter(), 0.0)  # (wall s, simulated s) the pace counts from
        self.halt = halt  # a callable: true stops the simulation where it is (a protective stop)
        self.halted = False
        self.contacts: list = []  # (time, body, body): what touched an arm, a gripper or an obstacle
        self._watched = self._watched_bodies()
        self._body_names = self._geometry_bodies()
        self._watched_geometries = {g for g, (body, _) in self._body_names.items() if body in self._watched}
        self._query_port = station.diagram.GetOutputPort("query_object")
        self._station_context = station.diagram.GetMyContextFromRoot(self.context)
        self._next_contact_check = 0.0
        self._next_coupling_check = 0.0
        self._next_resting_check = math.inf  # set by advance_to when bodies rest
        self._schedule: PiecewisePolynomial  # the cups' commands in time, their On pieces, the next step they act
        self._on_segments: list
        self._look: float
        self._follow_suction(plan.suction, from_step=0)
        if halt is not None:
            self.simulator.set_monitor(_halt_monitor(weakref.ref(self)))
        self._resting = RestingBodies(station, plan) if rest_bodies else None
        self.simulator.Initialize()
        self.fastened: list[str] = []

    @property
    def time(self) -> float:
        return self.context.get_time()

    @property
    def resting(self) -> set:
        """Names of the parts and arms held still now (empty without ``rest_bodies``)."""
        return set() if self._resting is None else self._resting.asleep

    def _watched_bodies(self) -> dict:
        """Body index -> name of every arm, gripper and obstacle body."""
        plant, watched = self.station.plant, {}
        instances = [h.arm for h in self.station.arms.values()] + [h.gripper for h in self.station.arms.values()]
        for instance in instances:
            for index in plant.GetBodyIndices(instance):
                watched[index] = plant.get_body(index).name()
        for name, body in self.station.obstacle_bodies.items():
            watched[body.index()] = name
        return watched

    def _geometry_bodies(self) -> dict:
        """Collision geometry id -> (body index, body name)."""
        plant, inspector = self.station.plant, self.station.scene_graph.model_inspector()
        bodies = {}
        for geometry in inspector.GetAllGeometryIds(Role.kProximity):
            body = plant.GetBodyFromFrameId(inspector.GetFrameId(geometry))
            bodies[geometry] = (body.index(), body.name())
        return bodies

    def _check_halt(self, root_context):
        """Simulator monitor, every step: the protective stop, when ``halt`` says so."""
        if self.halt():
            self.halted = True
            return EventStatus.ReachedTermination(self.diagram, "halted: a protective stop")
        return _SUCCEEDED

    def _record_contacts(self) -> None:
        """The contacts that involve a watched body now (the geometry touching in the
        state the last step ended in)."""
        # The geometry's own penetrations: the plant's contact results would solve the
        # next step's contact problem again here (its outputs are not sampled).
        query = cast(QueryObject, self._query_port.Eval(self._station_context))
        t, watched, names = self.time, self._watched_geometries, self._body_names
        for pair in query.ComputePointPairPenetration():
            a, b = pair.id_A, pair.id_B
            if a in watched or b in watched:
                self.contacts.append((t, names[a][1], names[b][1]))

    def unintended_contacts(self, handled: list) -> list:
        """The recorded contacts the plan did not intend, as (time s, body, body).

        ``handled`` lists (part, t0, t1): a cup may touch ``part`` from shortly before
        ``t0`` to shortly after ``t1`` (the subtask that moves it, and its settling).
        Anything else an arm link, a cup or an obstacle touched was not meant to happen.
        """
        plant = self.station.plant
        cups = {plant.get_body(i).name() for h in self.station.arms.values()
                for i in plant.GetBodyIndices(h.gripper)}
        obstacles = set(self.station.obstacle_bodies)
        out = []
        for t, a, b in self.contacts:
            names = {a, b}
            if names & obstacles or any(n not in cups and n.endswith("_link") for n in names):
                out.append((t, a, b))
                continue
            other = next((n for n in names if n not in cups), None)
            if not any(part == other and t0 - 0.05 <= t <= t1 + 0.35 for part, t0, t1 in handled):
                out.append((t, a, b))
        return out

    def advance_to(self, t: float) -> bool:
        """Simulate up to time ``t``; False when a protective stop halted it before.

        In strides between the simulator's steps: the suction before each step in which a
        cup is On or holds a part (:meth:`workcell.suction.Suction.update`), a look at the
        contacts every ``CONTACT_CHECK_PERIOD``, the cups' couplings kept clear of gimbal
        lock every ``COUPLING_CHECK_PERIOD`` and, with ``rest_bodies``, at what rests
        every ``RESTING_CHECK_PERIOD`` from now (no Python runs at the other steps but the
        stop's monitor)."""
        if self._resting is not None:
            self._next_resting_check = self.time
        self._resume_pacing()  # the time spent outside (a go-ahead awaited) is not made up
        h = self.station.scenario.time_step
        while not self.halted and self.time < t:
            if self._resting is not None and self.time >= self._next_resting_check:
                self._resting.update(self.context)
                self._next_resting_check = self.time + RESTING_CHECK_PERIOD
            if self.time >= self._next_contact_check:
                self._record_contacts()
                self._next_contact_check = self.time + CONTACT_CHECK_PERIOD
            if self.time >= self._next_coupling_check:
                self.station.suction.keep_clear_of_gimbal_lock(self.context)
                self._next_coupling_check = self.time + COUPLING_CHECK_PERIOD
            # Halfway between two steps: the step at look * h is the one still to come.
            if self.time >= (self._look - 0.5) * h:  # reached: the look is a step, not inf
                step = int(self._look)
                self.station.suction.update(self.context, self._command(step))
                self._look = self._next_suction_look(step + 1)
            self.simulator.AdvanceTo(min(t, self._next_contact_check, self._next_resting_check,
                                         self._next_coupling_check, (self._look - 0.5) * h))
            self._keep_pace()
            if self.on_advance is not None:
                self.on_advance(self)
        return not self.halted

    def _resume_pacing(self) -> None:
        """The real-time pace counted from now."""
        self._pace_from = (time.perf_counter(), self.time)

    def _keep_pace(self) -> None:
        """At the chosen rate: a simulation ahead of the wall clock waits (``time.sleep``,
        which lets the process's other threads run); one more than ``MAX_PACE_LAG`` behind
        goes on from here at the rate (the pace only slows it down, never hurries it)."""
        if self.realtime_rate <= 0:
            return
        wall0, sim0 = self._pace_from
        ahead = (self.time - sim0) / self.realtime_rate - (time.perf_counter() - wall0)
        if ahead > 0:
            time.sleep(ahead)
        elif -ahead * self.realtime_rate > MAX_PACE_LAG:
            self._resume_pacing()

    def show_now(self) -> None:
        """The 3-D view brought up to the state now and every message delivered to the
        browsers (Drake's ``Meshcat.Flush``): a part fastened between two steps is shown
        at its goal before anyone is told it is fastened. Nothing without meshcat."""
        visualizer = self.station.visualizer
        if visualizer is None:
            return
        visualizer.ForcedPublish(visualizer.GetMyContextFromRoot(self.context))
        assert self.station.meshcat is not None  # a visualizer is built with its meshcat
        self.station.meshcat.Flush()

    def _command(self, k: int) -> np.ndarray:
        """The suction command (left, right) the cups act on in the plant's step ``k``
        (from time ``k`` h): the schedule's at the step before. A command takes effect one
        step after it is given, as a controller's output read at one step acts at the next."""
        if k <= 0:
            return np.zeros(len(ARMS))
        return self._schedule.value((k - 1) * self.station.scenario.time_step).ravel()

    def _next_suction_look(self, k: int) -> float:
        """The first plant step from step ``k`` on that the suction must act before: ``k``
        itself while a cup holds a part (or has lost one), else the first step in which a
        cup is On (inf: none)."""
        if self.station.suction.needs_update(self.context, self._command(k)):
            return k
        h = self.station.scenario.time_step
        for start, end in self._on_segments:
            if end <= (k - 1) * h:
                continue
            # The schedule's own value at each step's time, as a source sampled there.
            j = max(k - 1, math.floor(start / h) - 1, 0)
            while j * h < end:
                if self._schedule.value(j * h).max() >= 0.5:
                    return j + 1
                j += 1
        return math.inf

    def run(self, settle: float = 0.5) -> "ExecutionResult":
        """Play the whole plan and let the parts settle for ``settle`` seconds."""
        self.advance_to(self.plan.end_time + settle)
        return self.result()

    def placement_error(self, part: str) -> PlacementError:
        return placement_error(self.station, self.context, part)

    def continue_with(self, plan: JointPlan) -> None:
        """Go on from now with ``plan`` in place of what was left of the executor's plan
        (after a protective stop, or once the plan ran out): the cell, its parts, welds
        and cups as they are. ``plan``'s trajectories and suction events are in the
        executor's time and start at or after now; an arm it leaves out holds where it
        was told to be now. The stop brought the arms to rest: their velocities, and
        those of the parts the cups hold, are zero from here, and the stop is lifted
        (``halt`` is asked again from the next step)."""
        now = self.time
        plant = self.station.plant
        plant_context = plant.GetMyMutableContextFromRoot(self.context)
        for arm in ARMS:
            self._commanded[arm] = _joined(self._commanded[arm], plan.trajectories.get(arm), now)
            self._sources[arm].UpdateTrajectory(self._commanded[arm])
            plant.SetVelocities(plant_context, self.station.arms[arm].arm, np.zeros(6))  # type: ignore[arg-type]  # pydrake's stub: ndarray[float64[m, 1]] fits no array
        for k in self.station.suction.held(self.context):
            if k >= 0:
                body = self.station.part_bodies[self.station.part_names[int(k)]]
                plant.SetFreeBodySpatialVelocity(plant_context, body, SpatialVelocity.Zero())
        suction = [e for e in self.plan.suction if e.time <= now] + list(plan.suction)
        self.plan = JointPlan(trajectories=dict(self._commanded), suction=suction)
        self._follow_suction(suction, from_step=int(math.ceil(now / self.station.scenario.time_step - 1e-9)))
        if self._resting is not None:
            self._resting.replan(self.plan)
        self.halted = False

    def _follow_suction(self, events: list, *, from_step: int) -> None:
        """The cups follow ``events`` (SuctionEvent list) from the plant's step ``from_step``."""
        self._schedule = _suction_trajectory(events)
        self._on_segments = _on_segments(self._schedule)
        self._look = self._next_suction_look(from_step)  # the next plant step the suction acts before

    def fasten(self, part: str) -> PlacementError:
        """The human screws the body ``part`` to the base part: a weld at the goal pose (of
        the part it was perceived as) from now on.

        The human holds the base and pushes the part onto its goal as the screws go in:
        the part is set at its goal (the symmetric twin it lies nearest, at most the
        fastening tolerance away) before the weld holds it, so fastening moves the part,
        never the base. (A weld that pulled the part in from where it lay would drag the
        base along: 1.5-3 mm per part, which a later part placed on an earlier one missed.)

        Returns the placement error measured before fastening.

        Raises
        ------
        FasteningError
            When the part lies too far from its goal for the screws to go in.
        """
        if part not in self.station.fastening:
            raise FasteningError(f"{part}: has no goal on the base part in this scene")
        error = self.placement_error(part)
        if error.position_m > FASTEN_POSITION_TOLERANCE or error.angle_rad > FASTEN_ANGLE_TOLERANCE:
            raise FasteningError(
                f"{part}: cannot be fastened, it lies {1000 * error.position_m:.1f} mm and "
                f"{error.angle_deg:.1f} deg from its goal on the base (the screws need "
                f"{1000 * FASTEN_POSITION_TOLERANCE:g} mm and {np.degrees(FASTEN_ANGLE_TOLERANCE):g} deg)"
            )
        plant_context = self.station.plant.GetMyMutableContextFromRoot(self.context)
        # The weld of the twin of the goal the part lies nearest to (its own symmetry and
        # the base's), and the part set there.
        station = self.station
        X_WBase = station.part_pose(self.context, station.body_of(station.assembly.base))
        X_WP = station.part_pose(self.context, part)

        def distance(twin) -> float:
            X_err = (X_WBase @ twin[0]).inverse() @ X_WP
            return float(np.linalg.norm(X_err.translation())) + 0.1 * X_err.rotation().ToAngleAxis().angle()

        X_BaseP, weld = min(station.fastening[part], key=distance)
        body = station.part_bodies[part]
        station.plant.SetFreeBodyPose(plant_context, body, X_WBase @ X_BaseP)
        station.plant.SetFreeBodySpatialVelocity(plant_context, body, SpatialVelocity.Zero())
        station.plant.SetConstraintActiveStatus(plant_context, weld, True)
        if self._resting is not None:
            self._resting.fasten(part)
        self.fastened.append(part)
        return error

    def part_held(self, arm: str, t0: float, t1: float) -> str | None:
        """The body ``arm``'s cup held longest between ``t0`` and ``t1`` (s), or None: what
        it had in hand when a protective stop halted it."""
        log = self._held_log.FindLog(self.context)
        times, column = np.asarray(log.sample_times(), float), log.data()[ARMS.index(arm)].astype(int)
        held = column[(times >= t0) & (times <= t1)]
        held = held[held >= 0]
        if held.size == 0:
            return None
        return self.station.part_names[int(np.bincount(held).argmax())]

    def result(self) -> ExecutionResult:
        station = self.station
        log = self._state_log.FindLog(self.context)
        held = self._held_log.FindLog(self.context)
        # The controller's samples up to now (after the last step: the state it left).
        times = np.arange(int(self.time * LOG_RATE_HZ + 1e-6) + 1) * (1 / LOG_RATE_HZ)
        states = _resampled(np.asarray(log.sample_times(), float), np.asarray(log.data(), float), times)
        q = {arm: states[h.position_indices, :].T for arm, h in station.arms.items()}
        before = np.clip(np.searchsorted(held.sample_times(), times, side="right") - 1, 0, None)
        return ExecutionResult(
            times=times,
            q=q,
            held=held.data()[:, before].T.copy(),
            part_names=list(station.part_names),
            final_part_poses={p: station.part_pose(self.context, p) for p in station.part_bodies},
            placement={p: self.placement_error(p) for p in station.fastening},
            fastened=list(self.fastened),
        )
