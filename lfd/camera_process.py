"""The head camera's picture taken in a child process, for a process that lives long.

The simulated camera's station holds Python systems (the camera's noise, the colour
lens), and pydrake never frees a diagram that holds one: each picture taken in the
station's own process would keep its cell and renderer, some 50 MB, for as long as the
process lives. ``lfd station`` takes a picture every run, all day; a child process that
builds the camera's cell, takes one picture and ends gives all of it back.

The picture is the one :func:`workcell.camera.capture` takes in a freshly built station,
as :func:`take_picture` takes it in-process (the first rendering of a station differs
from later ones in a few depth values by a float's last bit, so a station kept and
reused would not give the same pictures).
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from multiprocessing import get_context

from lfd.worker_process import start_worker
from workcell.camera import Frame, capture
from workcell.scenario import Scenario
from workcell.station import build_station

__all__ = ["take_picture", "CameraProcess", "CameraProcessError"]


class CameraProcessError(RuntimeError):
    """The child process taking the camera's picture died before it answered."""


def take_picture(scenario: Scenario, frames: int) -> Frame:
    """The head camera's picture of ``scenario``'s cell, in a freshly built station
    (``frames`` depth frames filtered, :func:`workcell.camera.capture`)."""
    station = build_station(scenario)
    return capture(station, station.create_context(), frames=frames)


def _start_camera_worker() -> None:
    """The children's initializer: :func:`lfd.worker_process.start_worker`. Being of this
    module, it has the child import the camera's cell (pydrake) before it is asked for a
    picture."""
    start_worker()


class CameraProcess:
    """Pictures (:func:`take_picture`) each taken in a child process of its own, which ends
    once it has answered; the next child is started at once beside it and waits with its
    imports done (pydrake's take seconds), so a picture costs no process start. The
    children are spawned and end with their parent (:func:`lfd.worker_process.start_worker`).

    Used as a context manager, or :meth:`close` it: the waiting child ends.
    """

    def __init__(self) -> None:
        self._pool: ProcessPoolExecutor | None = None

    def picture(self, scenario: Scenario, frames: int) -> Frame:
        """:func:`take_picture` in a child. An error the child raises is raised here; a
        child that dies raises CameraProcessError (and the next picture starts another)."""
        if self._pool is None:
            self._pool = ProcessPoolExecutor(1, mp_context=get_context("spawn"), initializer=_start_camera_worker,
                                             max_tasks_per_child=1)
        try:
            return self._pool.submit(take_picture, scenario, frames).result()
        except BrokenProcessPool as err:
            self.close()
            raise CameraProcessError("the process taking the camera's picture died before it answered (the "
                                     "terminal may say why)") from err

    def close(self) -> None:
        """End the waiting child (a picture under way is not waited for)."""
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None

    def __enter__(self) -> "CameraProcess":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
