"""Drake's meshcat on the loopback interface only.

``pydrake.geometry.Meshcat()`` listens on every interface (``MeshcatParams.host`` is
``*``): from another machine its page loads and its websocket streams the scene. Every
meshcat lfd makes, for a live view or only to write a static page, is made here and
listens on 127.0.0.1; its ``web_url()`` names that address.
"""

from __future__ import annotations

from pydrake.geometry import Meshcat, MeshcatParams

__all__ = ["LOOPBACK", "local_meshcat"]

LOOPBACK = "127.0.0.1"


def local_meshcat(*, show_stats_plot: bool = True):
    """A :class:`pydrake.geometry.Meshcat` that listens on 127.0.0.1 only (a free port
    from Drake's usual range); without ``show_stats_plot``, its page has no real-time
    rate plot (the "rtr%" corner)."""
    return Meshcat(MeshcatParams(host=LOOPBACK, show_stats_plot=show_stats_plot))
