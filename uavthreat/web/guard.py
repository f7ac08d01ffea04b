"""Who may talk to the local server: the Host, the Origin, the page's token and the body type.

The server listens on 127.0.0.1, but any web page the analyst has open can still send it
requests (a form or a ``fetch`` in ``no-cors`` mode needs no permission), and a site whose
name resolves to 127.0.0.1 can even read the answers (DNS rebinding). :class:`Guard`, an ASGI
middleware in front of every route, refuses with a JSON 4xx:

* a ``Host`` that is not one of the server's own names (:func:`allowed_hosts`), which stops
  DNS rebinding: the attacker's page sends its own name;
* under ``/api/``, an ``Origin`` other than the page's own, or a ``Sec-Fetch-Site`` other
  than ``same-origin`` or ``none`` (a browser says where a request comes from);
* a ``POST`` under ``/api/`` without the page's token (header :data:`TOKEN_HEADER`; the page
  reads it from its ``<meta name="uavthreat-token">``, scripts from ``GET /api/info``), or
  whose body is not ``application/json`` (``application/octet-stream`` for the upload; a
  job's cancel has no body). A
  custom header and these types make a cross-site request need a CORS preflight, which the
  server never grants.

Every answer also gets headers that keep the page out of other sites' frames, stop the
browser from guessing content types and allow scripts, styles and connections only from the
server itself (nothing from outside).
"""

from __future__ import annotations

import ipaddress
import secrets
import socket
import time
from collections.abc import Iterable

from starlette.datastructures import Headers
from starlette.responses import JSONResponse
from starlette.types import ASGIApp, Message, Receive, Scope, Send

__all__ = ["Guard", "TOKEN_HEADER", "LOOPBACK_NAMES", "allowed_hosts", "new_token"]

#: The request header carrying the page's token.
TOKEN_HEADER = "x-uavthreat-token"
#: Names of this machine on the loopback interface: a server bound to it answers only these.
LOOPBACK_NAMES = frozenset({"127.0.0.1", "localhost", "::1"})
#: Body types of the POST endpoints (the upload takes the file's bytes).
_JSON = "application/json"
_BYTES = "application/octet-stream"
_RAW_PATHS = frozenset({"/api/upload"})
_BODILESS = "/api/jobs/"  # cancel: a POST without a body

_HEADERS = [
    (b"x-content-type-options", b"nosniff"),
    (b"x-frame-options", b"DENY"),
    (b"referrer-policy", b"no-referrer"),
    (b"cross-origin-resource-policy", b"same-origin"),
    (
        b"content-security-policy",
        b"default-src 'self'; img-src 'self' data: blob:; style-src 'self'; "
        b"script-src 'self'; connect-src 'self'; object-src 'none'; base-uri 'none'; "
        b"form-action 'none'; frame-ancestors 'none'",
    ),
]


def new_token() -> str:
    """A fresh random token for the page (one per server run)."""
    return secrets.token_urlsafe(24)


def allowed_hosts(bind_host: str) -> frozenset[str]:
    """The ``Host`` names a server bound to ``bind_host`` answers.

    Loopback binds answer only :data:`LOOPBACK_NAMES`. A server bound to another interface
    (``--host 0.0.0.0``, a LAN address) also answers its IP literals and this machine's names:
    an IP literal cannot be rebound to another site, so rebinding still fails. ``"*ip"`` in the
    result stands for any IP literal (a bind to every interface).
    """
    names = set(LOOPBACK_NAMES)
    host = bind_host.strip("[]").lower()
    if _is_loopback(host):
        return frozenset(names)
    names.update({socket.gethostname().lower(), socket.getfqdn().lower()})
    if host in ("0.0.0.0", "::", ""):
        names.add("*ip")
    else:
        names.add(host)
    return frozenset(names)


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _hostname(value: str) -> str:
    """The name part of a ``Host`` header (``[::1]:8000`` -> ``::1``), lower case."""
    value = value.strip().lower()
    if value.startswith("["):
        return value[1:].partition("]")[0]
    if value.count(":") == 1:
        return value.partition(":")[0]
    return value


def _is_ip(name: str) -> bool:
    try:
        ipaddress.ip_address(name)
    except ValueError:
        return False
    return True


class Guard:
    """ASGI middleware applying the module's rules before ``app`` sees a request.

    Parameters
    ----------
    app : ASGI app
    hosts : iterable of str
        Allowed ``Host`` names (:func:`allowed_hosts`); ``"*ip"`` allows any IP literal.
    token : str
        The token a POST under ``/api/`` must carry in :data:`TOKEN_HEADER`.
    """

    def __init__(self, app: ASGIApp, *, hosts: Iterable[str], token: str) -> None:
        self.app = app
        self.hosts = frozenset(h.lower() for h in hosts)
        self.token = token

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        refused = self.check(scope)
        if refused is not None:
            status, message = refused
            response = JSONResponse({"error": message}, status_code=status)
            await response(scope, receive, self._with_headers(send))
            return
        await self.app(scope, receive, self._with_headers(send))

    @staticmethod
    def _with_headers(send: Send) -> Send:
        t0 = time.perf_counter()

        async def send_with_headers(message: Message) -> None:
            if message["type"] == "http.response.start":
                # the server's time for the request, for the page's own latency accounting
                took = f"app;dur={1000.0 * (time.perf_counter() - t0):.1f}".encode()
                extra = [*_HEADERS, (b"server-timing", took)]
                message = {**message, "headers": [*message.get("headers", []), *extra]}
            await send(message)

        return send_with_headers

    def host_allowed(self, host: str) -> bool:
        name = _hostname(host)
        return name in self.hosts or ("*ip" in self.hosts and _is_ip(name))

    def check(self, scope: Scope) -> tuple[int, str] | None:
        """``(status, message)`` of a refused request, or ``None``."""
        headers = Headers(scope=scope)
        host = headers.get("host", "")
        if not self.host_allowed(host):
            return 421, (
                f"Host {host[:100]!r} is not a name of this server: open the page at the "
                "address 'uavthreat serve' printed (e.g. http://127.0.0.1:8000/)."
            )
        path = scope.get("path", "")
        if not path.startswith("/api/"):
            return None
        origin = headers.get("origin")
        if origin is not None and origin.lower() != f"http://{host.lower()}":
            return 403, (
                f"cross-origin request from {origin[:100]!r} refused: only the page served "
                "here may call the API."
            )
        site = headers.get("sec-fetch-site")
        if site is not None and site not in ("same-origin", "none"):
            return 403, f"a {site} request is refused: only the page served here may call the API."
        if scope.get("method") != "POST":
            return None
        if not secrets.compare_digest(headers.get(TOKEN_HEADER, ""), self.token):
            return 403, (
                f"the request has no valid {TOKEN_HEADER} header: reload the page (the server "
                "may have been restarted), or read the token from GET /api/info."
            )
        if path.startswith(_BODILESS):
            return None
        want = _BYTES if path in _RAW_PATHS else _JSON
        got = headers.get("content-type", "").partition(";")[0].strip().lower()
        if got != want:
            return 415, f"the body of POST {path} must be sent as {want}, not {got or 'untyped'}."
        return None
