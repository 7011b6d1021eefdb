"""The station's web server: one page, its JSON API, the plan's pages; on localhost only.

Starlette (the ASGI toolkit) routes the requests and uvicorn serves them; the page is
one HTML file with its script and style, shipped in the package, so nothing is fetched
from the web. The 3-D view is Drake's meshcat, which serves itself on its own port and
which the page embeds.

Every browser gets a cookie naming it. One of them drives: the first to take control
(``POST /api/control``), until it releases control (``DELETE /api/control``, or its tab
closes: then it stops asking for the state, and after a few seconds another browser may
take over). The others see everything and can change nothing: their commands are
answered 409 with the reason. A cookie counts only if this server issued it.

:mod:`lfd.station.guard` checks every request first (the Host, the Origin of what
changes something, the body's size); :mod:`lfd.station.commands` checks a command's
arguments before the cell thread sees them.
"""

from __future__ import annotations

import errno
import hashlib
import secrets
import signal
import socket
import sys
from collections import OrderedDict
from importlib import resources

import uvicorn
from starlette.applications import Starlette
from starlette.responses import FileResponse, HTMLResponse, JSONResponse, Response
from starlette.routing import Route

from lfd.station.commands import ARGUMENTS, CommandError, parse_arguments
from lfd.station.guard import Guard
from workcell.errors import UserError, clip

__all__ = ["make_app", "serve", "PortInUse"]

_COOKIE = "lfd_station"
_PLAN_FILES = ("report.html", "preview.html", "verification.json")
_MAX_TOKENS = 1000  # browsers remembered; the oldest is forgotten first (its page reloads for a new one)


class PortInUse(UserError):
    """The port asked for is taken by another program."""


def make_app(session, port: int):
    """The ASGI application over a :class:`lfd.station.session.StationSession`, served
    on 127.0.0.1:``port`` (the requests' Host and Origin must name it)."""
    api = _Api(session, resources.files("lfd.station").joinpath("static/station.html").read_text())
    routes = [Route("/", api.index), Route("/api/state", api.state),
              Route("/api/control", api.control, methods=["POST", "DELETE"]),
              Route("/api/command/{name}", api.command, methods=["POST"]),
              Route("/api/gone", api.gone, methods=["POST"]),
              Route("/plan/{name}", api.out_file), Route("/{name}", api.out_file)]
    return Guard(Starlette(routes=routes), port)


class _Tokens:
    """The cookies this server issued. Kept as their SHA-256 digests: a lookup compares
    digests, so how long it takes says nothing about a token's characters."""

    def __init__(self, limit: int = _MAX_TOKENS):
        self.limit = limit
        self._digests: OrderedDict = OrderedDict()

    def issue(self) -> str:
        token = secrets.token_urlsafe(24)
        self._digests[_digest(token)] = None
        while len(self._digests) > self.limit:
            self._digests.popitem(last=False)
        return token

    def known(self, token) -> bool:
        return isinstance(token, str) and len(token) <= 64 and _digest(token) in self._digests


def _digest(token: str) -> bytes:
    return hashlib.sha256(token.encode("utf-8", "replace")).digest()


class _Api:
    """The request handlers: each browser named by the cookie it was issued, one of them driving."""

    def __init__(self, session, page: str):
        self.session = session
        self.page = page
        self.tokens = _Tokens()

    def token(self, request) -> str | None:
        """The request's cookie if this server issued it, else None."""
        token = request.cookies.get(_COOKIE)
        return token if self.tokens.known(token) else None

    async def index(self, request):
        response = HTMLResponse(self.page)
        if self.token(request) is None:  # none, or one from an earlier station or never issued
            response.set_cookie(_COOKIE, self.tokens.issue(), httponly=True, samesite="strict")
        return response

    async def state(self, request):
        control = self.session.control
        token = self.token(request)
        control.seen(token)
        body = self.session.state()
        body["control"] = {"you_drive": control.drives(token), "held": control.held()}
        return JSONResponse(body)

    async def control(self, request):
        control = self.session.control
        token = self.token(request)
        if token is None:
            return _refused(400, "this browser has no cookie from this station (or one it never issued): reload "
                                 "the page")
        if request.method == "DELETE":
            if not control.release(token):
                return _refused(409, "you do not drive the cell, so there is no control of yours to release")
            return JSONResponse({"released": True})
        if not control.take(token):
            return _refused(409, "another browser drives the cell: it must release control (or close its tab) "
                                 "before you can take over")
        return JSONResponse({"you_drive": True})

    async def command(self, request):
        name = request.path_params["name"].replace("-", "_")
        if name not in ARGUMENTS:
            return _refused(404, f"{clip(name)}: not a command of the station (it takes "
                                 f"{', '.join(n.replace('_', '-') for n in ARGUMENTS)})")
        if not self.session.control.drives(self.token(request)):
            return _refused(409, "you do not drive the cell: take control first (another browser may hold it)")
        try:
            arguments = parse_arguments(name, await request.body())
        except CommandError as err:
            return _refused(400, str(err))
        refused = self.session.command(name, arguments)
        if refused is not None:
            return _refused(409, refused)
        return JSONResponse({"accepted": name})

    async def gone(self, request):
        """The page is being closed (sent by the browser as it unloads)."""
        self.session.control.release(self.token(request))
        return Response(status_code=204)

    async def out_file(self, request):
        name = request.path_params["name"]
        folder = self.session.out / "plan" if request.url.path.startswith("/plan/") else self.session.out
        allowed = _PLAN_FILES if folder.name == "plan" else ("learning.html", "run.json")
        path = folder / name
        if name not in allowed or not path.is_file():
            return _refused(404, f"{clip(name)}: no such page of this run")
        return FileResponse(path)


def _refused(status: int, reason: str) -> JSONResponse:
    return JSONResponse({"reason": reason}, status_code=status)


def listening_socket(port: int) -> socket.socket:
    """A socket listening on 127.0.0.1:``port`` (0: a free one).

    Raises
    ------
    PortInUse
        When another program holds the port.
    """
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind(("127.0.0.1", port))
    except OSError as err:
        sock.close()
        if err.errno in (errno.EADDRINUSE, errno.EACCES):
            why = "is in use" if err.errno == errno.EADDRINUSE else "may not be used by you (below 1024)"
            raise PortInUse(f"port {port} {why}: give another --port or 0 for a free one") from None
        raise
    sock.listen(128)  # a browser that connects before uvicorn accepts waits instead of being refused
    return sock


def _terminated(signum, frame) -> None:
    raise KeyboardInterrupt  # the run under way is recorded as interrupted, as on Ctrl-C


def serve(session, port: int = 0, on_ready=None) -> None:
    """Serve the station on 127.0.0.1 (``port`` 0: a free one) until interrupted;
    ``on_ready(url)`` once it listens."""
    sock = listening_socket(port)
    port = sock.getsockname()[1]
    url = f"http://127.0.0.1:{port}/"
    server = uvicorn.Server(uvicorn.Config(make_app(session, port), log_level="warning", access_log=False))
    session.start()
    if on_ready is not None:
        on_ready(url)
    # uvicorn raises the signal that stopped it again once it has shut down, with the
    # handler it found: SIGTERM (a service manager, kill) then ends the station as Ctrl-C does.
    previous = signal.signal(signal.SIGTERM, _terminated)
    try:
        server.run(sockets=[sock])
        if server.should_exit:
            # A signal stopped it, and uvicorn raised it again with the handler it
            # found, which ignored it: a station started with Ctrl-C ignored (a script's
            # background job) still ends as interrupted.
            raise KeyboardInterrupt
    finally:
        signal.signal(signal.SIGTERM, previous)
        ended = session.shutdown()
        if ended:
            print(f"station: {ended}", file=sys.stderr, flush=True)
