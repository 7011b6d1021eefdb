"""What every request to the station passes before a handler sees it.

The station answers only the person at this machine's browser:

* the ``Host`` header must name the station as it serves itself (``127.0.0.1:PORT`` or
  ``localhost:PORT``): a page on another site whose name was made to resolve to
  127.0.0.1 (DNS rebinding) sends its own name and is refused 400;
* a request that changes something (POST, DELETE, ...) from a browser must come from
  the station's own page: an ``Origin`` other than the station's is refused 403, as is
  ``Sec-Fetch-Site`` other than same-origin. Browsers send ``Origin`` on every POST and
  DELETE fetch; a request with neither header comes from a program on this machine
  (curl, a script), which could drive the cell through the page anyway, and is let on;
* a body is read only up to :data:`MAX_BODY` bytes: a larger ``Content-Length`` is
  refused 413 before any of it is read, and a streamed (chunked) body is cut off, 413,
  as soon as it passes the limit.

A refusal is JSON ``{"reason": ...}`` that a person reads.
"""

from __future__ import annotations

import json

from workcell.errors import clip

__all__ = ["Guard", "MAX_BODY"]

MAX_BODY = 8 * 1024  # bytes: a command is a few keys; a comment is at most 500 characters
_SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})


class Guard:
    """ASGI middleware: the Host allow-list, the Origin check, the body's size limit.

    Parameters
    ----------
    app
        The ASGI application behind it.
    port : int
        The port the station listens on (the Host and Origin name it).
    """

    def __init__(self, app, port: int):
        self.app = app
        self.port = port
        self.hosts = frozenset({f"127.0.0.1:{port}", f"localhost:{port}"})
        self.origins = frozenset(f"http://{host}" for host in self.hosts)

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        headers = _headers(scope)
        refused = self._refused(scope["method"], headers)
        if refused is not None:
            return await _answer(send, *refused)
        if _declared_too_big(headers.get("content-length")):
            return await _answer(send, 413, _too_big())
        body = await _bounded_body(receive)
        if body is None:
            return await _answer(send, 413, _too_big())
        return await self.app(scope, _replay(body, receive), send)

    def _refused(self, method: str, headers: dict) -> tuple[int, str] | None:
        """(status, reason) of a request from elsewhere than the station's page, or None."""
        host = headers.get("host", "").lower()
        if host not in self.hosts:
            return 400, (f"this station answers only as http://127.0.0.1:{self.port}/ (the request named the host "
                         f"{clip(host) or 'nothing'}): open that address in a browser on this machine")
        if method.upper() in _SAFE_METHODS:
            return None
        origin = headers.get("origin")
        if origin is not None and origin.lower() not in self.origins:
            return 403, (f"a page from {clip(origin)} may not command the station: use the station's own page, "
                         f"http://127.0.0.1:{self.port}/")
        fetch_site = headers.get("sec-fetch-site")
        if fetch_site is not None and fetch_site.lower() not in ("same-origin", "none"):
            return 403, (f"a {clip(fetch_site)} request may not command the station: use the station's own page, "
                         f"http://127.0.0.1:{self.port}/")
        return None


def _headers(scope) -> dict:
    """The request's headers by lower-case name (the first of a repeated one)."""
    found: dict[str, str] = {}
    for name, value in scope.get("headers", []):
        found.setdefault(name.decode("latin-1").lower(), value.decode("latin-1").strip())
    return found


def _declared_too_big(length: str | None) -> bool:
    """Whether a Content-Length is over the limit (or no length at all, as ``-1`` or ``1e9``)."""
    if length is None:
        return False
    return not (length.isascii() and length.isdigit()) or len(length) > 12 or int(length) > MAX_BODY


async def _bounded_body(receive) -> bytes | None:
    """The whole body, or None once it passes :data:`MAX_BODY` (the rest is not read)."""
    chunks: list[bytes] = []
    size = 0
    while True:
        message = await receive()
        if message["type"] == "http.disconnect":
            return b"".join(chunks)
        chunk = message.get("body", b"")
        size += len(chunk)
        if size > MAX_BODY:
            return None
        chunks.append(chunk)
        if not message.get("more_body", False):
            return b"".join(chunks)


def _replay(body: bytes, receive):
    """A ``receive`` that hands the app the body already read, then waits as the server's does."""
    sent = False

    async def replay():
        nonlocal sent
        if not sent:
            sent = True
            return {"type": "http.request", "body": body, "more_body": False}
        return await receive()

    return replay


def _too_big() -> str:
    return f"the request's body is larger than the station takes ({MAX_BODY} bytes): a command is a few short fields"


async def _answer(send, status: int, reason: str) -> None:
    body = json.dumps({"reason": reason}).encode()
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode()),
                            (b"connection", b"close")]})
    await send({"type": "http.response.body", "body": body})
