"""Who may watch and steer a live server: a token, its cookie, the page's origin.

As Jupyter does: the server makes an unguessable token (:func:`secrets.token_urlsafe`)
and prints the URL holding it once.  The first load of that URL exchanges the token
for a cookie (``HttpOnly``, ``SameSite=Strict``) and is redirected to the URL without
it, so the token leaves the address bar and the history.  Every other request needs
the cookie (or the token); without either it gets 403.  A websocket opened from a
page of another origin is refused, whatever it carries.
"""

from __future__ import annotations

import ipaddress
import secrets
from urllib.parse import urlsplit

#: The ``ssh -L`` line printed with the URL (the local port forwarded to the server).
SSH_LINE = "ssh -L {port}:localhost:{port} {host}"


class Access:
    """The token of one server and the checks made with it.

    Parameters
    ----------
    port : int
        The server's port: it names the cookie (browsers share cookies between
        the ports of one host).
    token : str, optional
        Default: a fresh ``secrets.token_urlsafe(32)``.
    """

    def __init__(self, port: int, token: str | None = None):
        self.port = port
        self.token = token or secrets.token_urlsafe(32)
        self.cookie = f"taichi_slider_{port}"

    def matches(self, value: str | None) -> bool:
        """Whether ``value`` is this server's token (a constant-time comparison)."""
        return bool(value) and secrets.compare_digest(
            str(value).encode(), self.token.encode()
        )

    def allows(self, token: str | None, cookie: str | None) -> bool:
        """Whether a request carrying ``token`` (URL) and ``cookie`` may proceed."""
        return self.matches(token) or self.matches(cookie)

    def cookie_options(self) -> dict:
        """How the cookie is set: for this server's pages only, not readable by
        scripts, never sent from another site's page."""
        return {"httponly": True, "samesite": "Strict", "path": "/"}

    def url(self, host: str, port: int, with_token: bool = True) -> str:
        """The page's address (a wildcard host given as ``localhost``)."""
        shown = "localhost" if host in ("", "0.0.0.0", "::") else host
        if ":" in shown:
            shown = f"[{shown}]"
        tail = f"/?token={self.token}" if with_token else "/"
        return f"http://{shown}:{port}{tail}"


def origin_allowed(origin: str | None, host: str | None) -> bool:
    """Whether a websocket upgrade with header ``Origin: origin`` may open on a
    request for ``Host: host``: the page must come from this very server (scheme
    http, same host and port).  Clients that are not browsers send no origin."""
    if origin is None:
        return True
    if not host:
        return False
    parts = urlsplit(origin)
    return parts.scheme == "http" and parts.netloc.lower() == host.lower()


def is_loopback(host: str) -> bool:
    """Whether binding ``host`` keeps the server to this machine."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False
