"""The collaborator's station in the browser: the paper's GUI and its virtual situation
awareness, over the one online phase.

``lfd station`` serves one page on localhost: the live cell (Drake's meshcat), the
perceived scene, the orders on offer and a way to compose another, the verification
verdict with the report and the preview, Execute and Stop, the go-ahead after each
subtask, feedback on the order. :mod:`lfd.station.session` is the session (the cell
thread and its state), :mod:`lfd.station.run` one run, :mod:`lfd.station.server` the web
server and the rule of who drives the cell.
"""

from lfd.station.server import make_app, serve
from lfd.station.session import Control, StationOptions, StationSession

__all__ = ["StationOptions", "StationSession", "Control", "make_app", "serve"]
