"""Who may load the page and open the WebSocket: the origin and host policy.

Secure by default: the server binds 127.0.0.1 unless an address is given on
purpose, and every request passes :meth:`OriginPolicy.check` before the page,
a file or the Foxglove WebSocket is served:

- ``Host`` must name this server (loopback names, or the explicit bind
  address): a page on another site that re-points its own DNS name at
  127.0.0.1 (DNS rebinding) arrives with its own name and is refused. Bound
  to every interface (``0.0.0.0``), the server cannot know its names: it takes
  any IP address (a rebinding page cannot arrive with one) and a name only when
  ``http://<name:port>`` is among the allowed origins (``--allow-origin``).
- ``Origin``, which browsers send on every WebSocket handshake and every
  cross-origin request, must be the page's own origin (``http://<Host>``) or
  one of ``extra_origins`` (default: the Foxglove web app). A script on any
  other site therefore cannot read the rig's streams. A request without
  ``Origin`` is a top-level navigation or a non-browser client (the Foxglove
  desktop app, a Python client): those are allowed, as on any local tool.
- ``Sec-Fetch-Site: cross-site``/``same-site`` on anything but a navigation (another
  site embedding the page's files as scripts or images) is refused.
"""
from __future__ import annotations

import ipaddress
from dataclasses import dataclass
from typing import Iterable, Mapping

LOOPBACK_NAMES = ("127.0.0.1", "localhost", "[::1]")
DEFAULT_EXTRA_ORIGINS = ("https://app.foxglove.dev",)
"""The Foxglove web app, whose URL ``ahis live`` prints."""


class OriginConfigError(ValueError):
    """An allowed-origin entry is not a scheme://host[:port] origin."""


@dataclass(frozen=True)
class Verdict:
    allowed: bool
    status: int = 200          # HTTP status to answer with when refused
    reason: str = ""


def is_loopback(address: str) -> bool:
    """True for a loopback address (``127.0.0.1``, ``::1``, ``[::1]``) or ``localhost``.

    Parameters
    ----------
    address : str
        IPv4 or IPv6 address (brackets allowed) or host name.

    Returns
    -------
    bool
        True for any loopback IP address (all of 127.0.0.0/8, ``::1``) or exactly ``localhost``.
    """
    try:
        return ipaddress.ip_address(address.strip("[]")).is_loopback
    except ValueError:
        return address == "localhost"


def is_wildcard(address: str) -> bool:
    """True for an address that listens on every interface (``0.0.0.0``, ``::``, or empty).

    Parameters
    ----------
    address : str
        Bind address.

    Returns
    -------
    bool
        True for ``0.0.0.0``, ``::``, ``[::]`` or the empty string.
    """
    return address in ("0.0.0.0", "::", "[::]", "")


def parse_origins(text: str | Iterable[str]) -> tuple[str, ...]:
    """Allowed origins from ``"https://a.example, http://b.example:8080"`` (or a list).

    Parameters
    ----------
    text : str or iterable of str
        Comma-separated origins, or the origins one per item; blank entries are skipped.

    Returns
    -------
    tuple of str
        The origins, lower-cased, in the given order.

    Raises
    ------
    OriginConfigError
        For an entry that is not ``http://`` or ``https://`` followed by a host (and port), with no path.
    """
    items = [s.strip() for s in (text.split(",") if isinstance(text, str) else text)]
    out = []
    for item in (i for i in items if i):
        scheme, sep, rest = item.partition("://")
        if scheme not in ("http", "https") or not sep or not rest or "/" in rest:
            raise OriginConfigError(f"allowed origin {item!r}: expected scheme://host[:port] "
                                    "(http or https, no path), e.g. https://app.foxglove.dev")
        out.append(item.lower())
    return tuple(out)


class OriginPolicy:
    """The host and origin checks of the live view's HTTP and WebSocket server.

    Parameters
    ----------
    bind_address : str
        Address the server listens on (``127.0.0.1`` by default).
    extra_origins : iterable of str
        Browser origins allowed besides the page's own.
    """

    def __init__(self, bind_address: str = "127.0.0.1", extra_origins: Iterable[str] = DEFAULT_EXTRA_ORIGINS):
        self.bind_address = bind_address
        self.extra_origins = frozenset(parse_origins(extra_origins))

    def hosts(self, port: int) -> frozenset[str]:
        """``Host`` header values that name this server.

        Parameters
        ----------
        port : int
            TCP port the server answers on.

        Returns
        -------
        frozenset of str
            ``name:port`` (lower case) for the loopback names and, unless it is a wildcard, the bind
            address (IPv6 bracketed); for port 80 also the bare names.
        """
        names = set(LOOPBACK_NAMES)
        if not is_wildcard(self.bind_address):
            addr = self.bind_address
            names.add(f"[{addr}]" if ":" in addr and not addr.startswith("[") else addr)
        return frozenset(f"{n}:{port}".lower() for n in names) | (
            frozenset(n.lower() for n in names) if port == 80 else frozenset())

    def check(self, headers: Mapping[str, str], port: int, websocket: bool) -> Verdict:
        """Whether a request with these (lower-case keyed) headers is served.

        Parameters
        ----------
        headers : mapping of str to str
            Request headers, keys in lower case.
        port : int
            TCP port the server answers on (for the ``Host`` check).
        websocket : bool
            True for a WebSocket handshake (the ``Sec-Fetch-Site`` rule does not apply to it).

        Returns
        -------
        Verdict
            Allowed, or refused with status 400 (no ``Host``), 421 (``Host`` names another server; bound
            to a wildcard address: a name that is not an allowed origin's) or 403 (origin not allowed,
            or a cross-site / same-site non-navigation request without ``Origin``) and the reason.
        """
        host = headers.get("host", "").strip().lower()
        if not host:
            return Verdict(False, 400, "request without a Host header")
        if is_wildcard(self.bind_address):
            if not (_is_ip_host(host) or host in self.hosts(port) or f"http://{host}" in self.extra_origins):
                return Verdict(False, 421, f"Host {host!r} is a name, and this server listens on every interface: "
                                           f"open it by IP address, or allow the name with --allow-origin "
                                           f"http://{host} (a DNS-rebinding page arrives with a name of its own)")
        elif host not in self.hosts(port):
            return Verdict(False, 421, f"Host {host!r} does not name this server "
                                        f"(expected one of {', '.join(sorted(self.hosts(port)))})")
        origin = headers.get("origin")
        if origin is not None:
            origin = origin.strip().lower()
            if origin != f"http://{host}" and origin not in self.extra_origins:
                return Verdict(False, 403, f"origin {origin!r} is not allowed "
                                           "(allowed: this page's own origin"
                                           + (", " + ", ".join(sorted(self.extra_origins)) if self.extra_origins else "")
                                           + "; add one with --allow-origin)")
        site = headers.get("sec-fetch-site", "").lower()
        mode = headers.get("sec-fetch-mode", "").lower()
        if not websocket and origin is None and site in ("cross-site", "same-site") and mode != "navigate":
            return Verdict(False, 403, f"cross-site {headers.get('sec-fetch-dest', 'request')} of this "
                                       "server's files is not allowed")
        return Verdict(True)


def _is_ip_host(host: str) -> bool:
    """A ``Host`` value that is an IP address literal (with or without ``:port``)."""
    name = host[1:host.index("]")] if host.startswith("[") and "]" in host else host.rsplit(":", 1)[0]
    try:
        ipaddress.ip_address(name)
    except ValueError:
        return False
    return True
