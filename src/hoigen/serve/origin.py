"""Refusing requests from elsewhere: ``SameOriginOnly`` and ``KnownHostsOnly``.

Cross-site requests that change something: another web site open in the same browser can
send a POST to a server on 127.0.0.1 (a form or ``fetch`` in no-cors mode needs no permission), and
so start generations or fill the upload store without the user knowing. Browsers name the page that
sent a request in its ``Origin`` header (always on a POST); a request whose Origin is there and is
not this server's own (scheme, host and port of its ``Host`` header) gets 403. Clients that are not
browsers (curl, scripts) send no Origin and pass, as do GETs, whose answers a foreign page cannot
read (no CORS headers are sent).
"""

from __future__ import annotations

from urllib.parse import urlsplit

from starlette.datastructures import Headers
from starlette.responses import JSONResponse

CHANGING = frozenset({"POST", "PUT", "PATCH", "DELETE"})
DEFAULT_PORTS = {"http": 80, "https": 443}


def same_origin(origin: str, scheme: str, host: str) -> bool:
    """Whether the Origin header ``origin`` is ``scheme://host`` (``host``: the Host header)."""
    try:
        o, h = urlsplit(origin), urlsplit(f"{scheme}://{host}")
        ports = (o.port or DEFAULT_PORTS.get(o.scheme), h.port or DEFAULT_PORTS.get(scheme))
    except ValueError:  # a port that is not a number
        return False
    if o.path or o.query or o.username is not None:  # an Origin is scheme://host[:port], nothing else
        return False
    return o.scheme == scheme and o.hostname is not None and o.hostname == h.hostname and ports[0] == ports[1]


class SameOriginOnly:
    """ASGI middleware: a changing request (``CHANGING``) from another origin gets a one-line 403."""

    def __init__(self, app):
        self.app = app

    async def __call__(self, scope, receive, send):
        if scope["type"] == "http" and scope["method"] in CHANGING:
            headers = Headers(scope=scope)
            origin = headers.get("origin")
            scheme, host = scope.get("scheme", "http"), headers.get("host", "")
            if origin is not None and not same_origin(origin, scheme, host):
                message = (
                    f"cross-site request refused: it comes from the page of {origin[:100]!r}, not from "
                    f"this server's ({scheme}://{host[:100]}); open the server's own page, or send no Origin"
                )
                await JSONResponse({"error": message}, status_code=403)(scope, receive, send)
                return
        await self.app(scope, receive, send)


def host_name(host: str) -> str:
    """The name of a Host header, without its port: ``[::1]:8000`` -> ``[::1]``, ``a:80`` -> ``a``."""
    if host.startswith("["):
        return host[: host.find("]") + 1] if "]" in host else host
    return host.split(":")[0]


class KnownHostsOnly:
    """ASGI middleware: a request whose Host header names none of ``hosts`` gets a one-line 400, in
    the JSON error shape of every other refusal.

    A web page elsewhere can point a name of its own at 127.0.0.1 (DNS rebinding) and then read
    this API as its own origin; its requests carry that name, not one of ours.
    """

    def __init__(self, app, hosts: list[str]):
        self.app, self.hosts = app, {h.lower() for h in hosts}

    async def __call__(self, scope, receive, send):
        if scope["type"] == "http":
            host = Headers(scope=scope).get("host", "")
            if host_name(host).lower() not in self.hosts:
                message = f"unknown Host {host[:100]!r}: this server answers {', '.join(sorted(self.hosts))}"
                await JSONResponse({"error": message}, status_code=400)(scope, receive, send)
                return
        await self.app(scope, receive, send)
