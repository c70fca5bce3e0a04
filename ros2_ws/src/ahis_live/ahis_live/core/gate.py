"""The live view's one public port: the scope page over HTTP, the Foxglove WebSocket behind a check.

foxglove-sdk's ``WebSocketServer`` speaks the Foxglove protocol but does not look
at the ``Origin`` or ``Host`` of a handshake, so it listens on an ephemeral
loopback port and :class:`Gate` stands in front of it on the public port:
it reads each request head, applies :class:`~ahis_live.core.origin.OriginPolicy`,
answers page and file requests itself, and splices an accepted WebSocket
handshake byte-for-byte to the SDK server (no re-framing, so the cost is a
socket read and write per burst). asyncio in one daemon thread; pure Python.
"""
from __future__ import annotations

import asyncio
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from ahis_live.core.origin import OriginPolicy

MAX_HEAD_BYTES = 16384
HEAD_TIMEOUT_S = 10.0
CONTENT_TYPES = {".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8",
                 ".css": "text/css; charset=utf-8", ".json": "application/json", ".png": "image/png",
                 ".svg": "image/svg+xml"}
REASONS = {200: "OK", 400: "Bad Request", 403: "Forbidden", 404: "Not Found", 405: "Method Not Allowed",
           421: "Misdirected Request", 431: "Request Header Fields Too Large", 502: "Bad Gateway"}


@dataclass
class Site:
    """What the gate serves over HTTP: files of one folder plus generated documents.

    ``documents`` maps a path (``/config.json``) to a function returning
    (content type, body), called per request.
    """

    root: Path
    documents: dict[str, Callable[[], tuple[str, bytes]]] = field(default_factory=dict)
    index: str = "index.html"

    def lookup(self, path: str) -> tuple[str, bytes] | None:
        """The document or file a request path names.

        Parameters
        ----------
        path : str
            Request path (query and fragment are ignored); ``/`` or empty names ``index``.

        Returns
        -------
        tuple of (str, bytes) or None
            Content type and body; None for a path into a sub-folder, a hidden name, a backslash, or no
            such file in ``root``.
        """
        path = path.split("?", 1)[0].split("#", 1)[0]
        if path in self.documents:
            return self.documents[path]()
        name = self.index if path in ("", "/") else path.lstrip("/")
        if "/" in name or name.startswith(".") or "\\" in name:
            return None               # one flat folder: no traversal, no hidden files
        file = self.root / name
        if not file.is_file():
            return None
        return CONTENT_TYPES.get(file.suffix, "application/octet-stream"), file.read_bytes()


@dataclass(frozen=True)
class Request:
    method: str
    path: str
    headers: dict[str, str]
    head: bytes            # the raw head, forwarded unchanged to the WebSocket server

    @property
    def is_websocket(self) -> bool:
        return self.headers.get("upgrade", "").lower() == "websocket"


class HeadError(ValueError):
    def __init__(self, status: int, reason: str):
        super().__init__(reason)
        self.status = status


def parse_head(head: bytes) -> Request:
    """Request line and headers of an HTTP/1.1 request head (ending in a blank line).

    Parameters
    ----------
    head : bytes
        The raw request head, lines separated by CRLF, decoded as latin-1.

    Returns
    -------
    Request
        Method, path, headers (names lower-cased, values stripped) and the raw head.

    Raises
    ------
    HeadError
        Status 400 for a request line that is not ``METHOD PATH HTTP/1.x`` or a malformed header line.
    """
    try:
        text = head.decode("latin-1")
    except UnicodeDecodeError:   # latin-1 decodes every byte; kept for clarity
        raise HeadError(400, "request head is not text") from None
    lines = text.split("\r\n")
    parts = lines[0].split(" ")
    if len(parts) != 3 or not parts[2].startswith("HTTP/1."):
        raise HeadError(400, f"not an HTTP/1.x request line: {lines[0][:80]!r}")
    headers: dict[str, str] = {}
    for line in lines[1:]:
        if not line:
            continue
        name, sep, value = line.partition(":")
        if not sep or not name.strip():
            raise HeadError(400, f"malformed header line {line[:80]!r}")
        headers[name.strip().lower()] = value.strip()
    return Request(parts[0], parts[1], headers, head)


class Gate:
    """HTTP + guarded WebSocket front server on ``address:port`` (port 0 = any free port).

    Parameters
    ----------
    policy : OriginPolicy
        Host and origin checks applied to every request.
    site : Site
        Page, files and generated documents served over HTTP.
    upstream_port : int
        Loopback port of the foxglove-sdk WebSocket server.
    address : str
        Address to bind (``127.0.0.1`` by default).
    port : int
        Port to bind (0 = any free port).
    """

    def __init__(self, policy: OriginPolicy, site: Site, upstream_port: int,
                 address: str = "127.0.0.1", port: int = 8765) -> None:
        self.policy = policy
        self.site = site
        self.upstream_port = upstream_port
        self.address = address
        self.requested_port = port
        self.port = 0
        self.refused = 0           # requests refused by the policy (for status and tests)
        self.websockets_open = 0
        self._loop: asyncio.AbstractEventLoop | None = None
        self._server: asyncio.AbstractServer | None = None
        self._thread: threading.Thread | None = None

    # ---------------------------------------------------------------- life cycle
    def start(self) -> int:
        """Bind and serve in a daemon thread; returns the bound port. Raises OSError if it cannot bind.

        Returns
        -------
        int
            The bound TCP port (also stored in ``port``).
        """
        ready = threading.Event()
        error: list[BaseException] = []

        def run() -> None:
            loop = asyncio.new_event_loop()
            self._loop = loop
            try:
                self._server = loop.run_until_complete(
                    asyncio.start_server(self._handle, self.address, self.requested_port, limit=MAX_HEAD_BYTES,
                                         reuse_address=True))
                self.port = self._server.sockets[0].getsockname()[1]
            except BaseException as exc:  # noqa: BLE001 - handed to the starting thread
                error.append(exc)
                ready.set()
                loop.close()
                return
            ready.set()
            try:
                loop.run_forever()
            finally:
                loop.close()

        self._thread = threading.Thread(target=run, name="ahis-live-gate", daemon=True)
        self._thread.start()
        ready.wait()
        if error:
            raise error[0]
        return self.port

    def stop(self) -> None:
        """Close the server, cancel its connections and stop the thread (waits up to 5 s each); no-op if not running."""
        loop = self._loop
        if loop is None or loop.is_closed():
            return

        async def shutdown() -> None:
            if self._server is not None:
                self._server.close()
            for task in [t for t in asyncio.all_tasks() if t is not asyncio.current_task()]:
                task.cancel()

        try:
            asyncio.run_coroutine_threadsafe(shutdown(), loop).result(timeout=5)
        except Exception:  # noqa: BLE001 - stopping anyway
            pass
        loop.call_soon_threadsafe(loop.stop)
        if self._thread is not None:
            self._thread.join(timeout=5)

    # ---------------------------------------------------------------- requests
    async def _handle(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        try:
            try:
                head = await asyncio.wait_for(reader.readuntil(b"\r\n\r\n"), HEAD_TIMEOUT_S)
                req = parse_head(head)
            except asyncio.LimitOverrunError:
                return await self._answer(writer, 431, "request head too large")
            except (asyncio.IncompleteReadError, asyncio.TimeoutError, ConnectionError):
                return
            except HeadError as exc:
                return await self._answer(writer, exc.status, str(exc))
            verdict = self.policy.check(req.headers, self.port, websocket=req.is_websocket)
            if not verdict.allowed:
                self.refused += 1
                return await self._answer(writer, verdict.status, verdict.reason)
            if req.is_websocket:
                return await self._splice(req, reader, writer)
            if req.method not in ("GET", "HEAD"):
                return await self._answer(writer, 405, "read-only server: GET and HEAD only",
                                          extra={"Allow": "GET, HEAD"})
            found = self.site.lookup(req.path)
            if found is None:
                return await self._answer(writer, 404, f"no such file: {req.path}")
            ctype, body = found
            await self._answer(writer, 200, body, ctype=ctype, head_only=req.method == "HEAD",
                               host=req.headers.get("host", ""))
        finally:
            if not writer.is_closing():
                writer.close()

    async def _answer(self, writer: asyncio.StreamWriter, status: int, body: bytes | str,
                      ctype: str = "text/plain; charset=utf-8", head_only: bool = False, host: str = "",
                      extra: dict[str, str] | None = None) -> None:
        data = body.encode() if isinstance(body, str) else body
        ws = f" ws://{host}" if host else ""
        headers = {
            "Content-Type": ctype, "Content-Length": str(len(data)), "Cache-Control": "no-store",
            "X-Content-Type-Options": "nosniff", "X-Frame-Options": "DENY", "Referrer-Policy": "no-referrer",
            "Cross-Origin-Resource-Policy": "same-origin",
            # every script is this server's own: no CDN, no inline script, no other site to talk to
            "Content-Security-Policy": (f"default-src 'self'; script-src 'self'; style-src 'self'; "
                                        f"img-src 'self' data: blob:; connect-src 'self'{ws}; "
                                        "frame-ancestors 'none'; base-uri 'none'; form-action 'none'"),
            "Connection": "close", **(extra or {})}
        out = f"HTTP/1.1 {status} {REASONS.get(status, 'Error')}\r\n" + "".join(
            f"{k}: {v}\r\n" for k, v in headers.items()) + "\r\n"
        try:
            writer.write(out.encode("latin-1") + (b"" if head_only else data))
            await writer.drain()
        except ConnectionError:
            pass

    async def _splice(self, req: Request, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        try:
            up_reader, up_writer = await asyncio.open_connection("127.0.0.1", self.upstream_port)
        except OSError as exc:
            return await self._answer(writer, 502, f"Foxglove server not reachable: {exc}")
        up_writer.write(req.head)
        self.websockets_open += 1

        async def pump(src: asyncio.StreamReader, dst: asyncio.StreamWriter) -> None:
            try:
                while True:
                    data = await src.read(1 << 16)
                    if not data:
                        break
                    dst.write(data)
                    await dst.drain()
            except (ConnectionError, asyncio.CancelledError):
                pass
            finally:
                if not dst.is_closing():
                    dst.close()

        try:
            await asyncio.gather(pump(reader, up_writer), pump(up_reader, writer))
        finally:
            self.websockets_open -= 1
