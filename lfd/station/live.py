"""The page's account of an execution as the simulator runs it: the station's
:class:`lfd.execution_watch.ExecutionWatch`.

It keeps the page's ``execution`` state current: the simulated time, the real-time rate
the simulation achieves (measured over the last wall seconds) against the chosen one,
the timeline of the plan with the action under way, and, after each subtask, where
every part lies (the scene table follows the run). The 3-D view's names follow the
parts (:class:`lfd.cell_view.CellView`).
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable
from dataclasses import asdict, dataclass

from lfd.cell_view import CellView
from lfd.execution_watch import PartPlace, TimelineSegment

__all__ = ["LiveExecution", "Halt", "KEEPING_UP"]

KEEPING_UP = 0.9  # below this share of the chosen rate, the page says the simulation cannot keep up
_WINDOW_S = 2.0  # wall seconds the achieved rate is measured over
_PAUSE_S = 0.5  # a gap this long between two reports is a pause (a go-ahead awaited): the measure starts afresh
_SHOWN_PERIOD_S = 0.1  # how often the page's state is changed while the arms move


@dataclass(frozen=True)
class Halt:
    """Where a protective stop left the cell: during ``subtask`` (its action under way,
    ``segment``), the parts' and cups' places, ``held``: arm -> the part its cup holds."""

    subtask: str
    segment: TimelineSegment | None
    places: dict
    cups: dict
    held: dict


class LiveExecution:
    """The station's watch of one execution.

    Parameters
    ----------
    session : lfd.station.session.StationSession
        Where the page's state goes (``update_execution``).
    view : lfd.cell_view.CellView
        The live 3-D view's names and colours.
    realtime_rate : float
        The chosen rate (0: as fast as it can, nothing to keep up with).
    measured : callable
        ``measured(places, after=subtask key)``: the parts' places once a subtask is done.
    """

    def __init__(self, session, view: CellView, realtime_rate: float, *,
                 measured: Callable[..., None]):
        self.session, self.view, self.realtime_rate, self.measured = session, view, realtime_rate, measured
        self.timeline: list[TimelineSegment] = []
        self.places: dict[str, PartPlace] = {}
        self.cups: dict[str, PartPlace] = {}
        self.halt: Halt | None = None  # where a protective stop left the cell
        self.simulated_s = 0.0
        self._samples: deque = deque()  # (wall s, simulated s)
        self._shown_at = 0.0

    def started(self, timeline: list[TimelineSegment]) -> None:
        self.timeline = timeline
        self.view.decorate()
        self.session.update_execution(timeline=[asdict(s) for s in timeline], simulated_s=0.0, segment=None,
                                      rate=None, target_rate=self.realtime_rate, behind=False)

    def advanced(self, simulated_s: float, places: dict[str, PartPlace]) -> None:
        now = time.perf_counter()
        if self._samples and now - self._samples[-1][0] > _PAUSE_S:
            self._samples.clear()
        self._samples.append((now, simulated_s))
        while now - self._samples[0][0] > _WINDOW_S:
            self._samples.popleft()
        self.simulated_s, self.places = simulated_s, places
        if now - self._shown_at < _SHOWN_PERIOD_S:
            return
        self.view.send_again_if_due()
        if self._shown_at == 0.0:  # the simulator's first steps are drawn: its visualizer's colours are there
            self.view.recolour()
        self._shown_at = now
        self.view.follow(places)
        rate = self.achieved_rate()
        self.session.update_execution(simulated_s=round(simulated_s, 2), segment=self.segment_at(simulated_s),
                                      rate=None if rate is None else round(rate, 3),
                                      behind=bool(rate is not None and self.realtime_rate > 0
                                                  and rate < KEEPING_UP * self.realtime_rate))

    def settled(self, subtask: str, places: dict[str, PartPlace], cups: dict[str, PartPlace]) -> None:
        self.places, self.cups = places, cups
        self.view.follow(places)
        self.measured(places, after=subtask)
        self.session.update_execution(simulated_s=round(self.simulated_s, 2),
                                      segment=self.segment_at(self.simulated_s))

    def halted(self, subtask: str, places: dict[str, PartPlace], cups: dict[str, PartPlace],
               held: dict[str, str | None]) -> None:
        self.places, self.cups = places, cups
        self.view.follow(places)
        self.halt = Halt(subtask, self.segment(), dict(places), dict(cups), dict(held))
        self.session.update_execution(simulated_s=round(self.simulated_s, 2),
                                      segment=self.segment_at(self.simulated_s))

    # -- what the page is told --------------------------------------------------------
    def achieved_rate(self) -> float | None:
        """Simulated seconds per wall second over the last ``_WINDOW_S`` (None: too few)."""
        if len(self._samples) < 2 or self._samples[-1][0] - self._samples[0][0] < 0.5:
            return None
        (wall0, sim0), (wall1, sim1) = self._samples[0], self._samples[-1]
        return (sim1 - sim0) / (wall1 - wall0)

    def segment_at(self, simulated_s: float) -> int | None:
        """The index in the timeline of the action under way at ``simulated_s``."""
        for k, segment in enumerate(self.timeline):
            if segment.start_s <= simulated_s < segment.end_s:
                return k
        return len(self.timeline) - 1 if self.timeline and simulated_s >= self.timeline[-1].end_s else None

    def segment(self) -> TimelineSegment | None:
        k = self.segment_at(self.simulated_s)
        return None if k is None else self.timeline[k]
