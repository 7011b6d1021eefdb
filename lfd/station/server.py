"""The station's web server: one page, its JSON API, the plan's pages; on localhost only.

Starlette (the ASGI toolkit) routes the requests and uvicorn serves them; the page is
one HTML file with its script and style, shipped in the package, so nothing is fetched
from the web. The 3-D view is Drake's meshcat, which serves itself on its own port and
which the page embeds.

Every browser gets a cookie naming it. One of them drives: the first to take control
(``POST /api/control``), until it releases control (``DELETE /api/control``, or its tab
closes: then it stops asking for the state, and after a few seconds another browser may
take over). The others see everything and can change nothing: their commands are
answered 409 with the reason.
"""

from __future__ import annotations

import secrets
import socket
from importlib import resources

from starlette.applications import Starlette
from starlette.responses import FileResponse, HTMLResponse, JSONResponse, Response
from starlette.routing import Route

__all__ = ["make_app", "serve"]

_COOKIE = "lfd_station"
_PLAN_FILES = ("report.html", "preview.html", "verification.json")


def make_app(session):
    """The ASGI application over a :class:`lfd.station.session.StationSession`."""
    api = _Api(session, resources.files("lfd.station").joinpath("static/station.html").read_text())
    routes = [Route("/", api.index), Route("/api/state", api.state),
              Route("/api/control", api.control, methods=["POST", "DELETE"]),
              Route("/api/command/{name}", api.command, methods=["POST"]),
              Route("/api/gone", api.gone, methods=["POST"]),
              Route("/plan/{name}", api.out_file), Route("/{name}", api.out_file)]
    return Starlette(routes=routes)


class _Api:
    """The request handlers: each browser named by its cookie, one of them driving."""

    def __init__(self, session, page: str):
        self.session = session
        self.page = page

    @staticmethod
    def token(request) -> str | None:
        return request.cookies.get(_COOKIE)

    async def index(self, request):
        response = HTMLResponse(self.page)
        if self.token(request) is None:
            response.set_cookie(_COOKIE, secrets.token_hex(16), httponly=True, samesite="strict")
        return response

    async def state(self, request):
        control = self.session.control
        control.seen(self.token(request))
        body = self.session.state()
        body["control"] = {"you_drive": control.drives(self.token(request)), "held": control.held()}
        return JSONResponse(body)

    async def control(self, request):
        control = self.session.control
        if request.method == "DELETE":
            control.release(self.token(request))
            return JSONResponse({"released": True})
        if self.token(request) is None:
            return JSONResponse({"reason": "this browser has no station cookie: reload the page"}, status_code=400)
        if not control.take(self.token(request)):
            return JSONResponse({"reason": "another browser drives the cell: it must release control (or close "
                                           "its tab) before you can take over"}, status_code=409)
        return JSONResponse({"you_drive": True})

    async def command(self, request):
        name = request.path_params["name"].replace("-", "_")
        if not self.session.control.drives(self.token(request)):
            return JSONResponse({"reason": "you do not drive the cell: take control first (another browser may "
                                           "hold it)"}, status_code=409)
        try:
            arguments = await request.json() if (await request.body()) else {}
        except ValueError:
            return JSONResponse({"reason": "the request is not JSON"}, status_code=400)
        if not isinstance(arguments, dict):
            return JSONResponse({"reason": "the request must be a JSON object"}, status_code=400)
        refused = self.session.command(name, **arguments)
        if refused is not None:
            return JSONResponse({"reason": refused}, status_code=409)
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
            return JSONResponse({"reason": f"{name}: no such page of this run"}, status_code=404)
        return FileResponse(path)


def serve(session, port: int = 0, on_ready=None) -> None:
    """Serve the station on 127.0.0.1 (``port`` 0: a free one) until interrupted;
    ``on_ready(url)`` once it listens."""
    import uvicorn

    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind(("127.0.0.1", port))
    sock.listen(128)  # a browser that connects before uvicorn accepts waits instead of being refused
    url = f"http://127.0.0.1:{sock.getsockname()[1]}/"
    server = uvicorn.Server(uvicorn.Config(make_app(session), log_level="warning", access_log=False))
    session.start()
    if on_ready is not None:
        on_ready(url)
    try:
        server.run(sockets=[sock])
    finally:
        session.shutdown()
