"""The live view's public port without ROS: page, files, origin/host refusal, Foxglove WebSocket splice.

A real foxglove-sdk WebSocketServer with one CDR channel stands behind a real
:class:`~ahis_live.core.gate.Gate`; clients are raw HTTP (http.client) and the
``websockets`` package speaking the Foxglove protocol (``foxglove.sdk.v1``).
"""
from __future__ import annotations

import asyncio
import http.client
import json
import re
import socket
import struct

import pytest

foxglove = pytest.importorskip("foxglove")
pytest.importorskip("websockets")
from websockets.asyncio.client import connect  # noqa: E402
from websockets.exceptions import InvalidStatus  # noqa: E402

from ahis_live.core.gate import Gate, Site  # noqa: E402
from ahis_live.core.origin import OriginPolicy  # noqa: E402
from ahis_live.nodes.live_view import WEB_DIR  # noqa: E402

SUBPROTOCOL = "foxglove.sdk.v1"


@pytest.fixture
def served():
    ctx = foxglove.Context()
    server = foxglove.start_server(name="test", host="127.0.0.1", port=0, context=ctx, supported_encodings=["cdr"])
    channel = foxglove.Channel("/sensors/lvdt", message_encoding="cdr", context=ctx,
                               schema=foxglove.Schema(name="ahis_msgs/msg/LvdtReading", encoding="ros2msg",
                                                      data=b"float64 roll_angle_rad\n"))
    gate = Gate(OriginPolicy(), Site(WEB_DIR, {"/config.json": lambda: ("application/json", b"{}")}),
                server.port, port=0)
    gate.start()
    yield gate, channel
    gate.stop()
    server.stop()


def get(gate, path="/", method="GET", **headers):
    conn = http.client.HTTPConnection("127.0.0.1", gate.port, timeout=10)
    hdrs = {"Host": f"127.0.0.1:{gate.port}"}
    hdrs.update({k.replace("_", "-"): v for k, v in headers.items()})
    conn.request(method, path, headers=hdrs)
    resp = conn.getresponse()
    return resp.status, dict(resp.getheaders()), resp.read()


def test_binds_loopback_only_by_default(served):
    gate, _ = served
    assert gate._server.sockets[0].getsockname()[0] == "127.0.0.1"
    # nothing answers on this machine's other addresses
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        probe.connect(("10.255.255.255", 9))          # no packet is sent; picks the outgoing interface
        other = probe.getsockname()[0]
    except OSError:
        other = "127.0.0.1"
    finally:
        probe.close()
    if other.startswith("127."):
        pytest.skip(f"host name resolves to loopback ({other}); no other address to try")
    with pytest.raises(OSError):
        socket.create_connection((other, gate.port), timeout=2).close()


def test_page_is_served_with_its_own_scripts_only(served):
    gate, _ = served
    status, headers, body = get(gate, "/")
    assert status == 200 and headers["Content-Type"].startswith("text/html")
    assert "script-src 'self'" in headers["Content-Security-Policy"]
    scripts = re.findall(r'<script[^>]*src="([^"]+)"', body.decode())
    styles = re.findall(r'<link[^>]*href="([^"]+)"', body.decode())
    assert scripts, "the page loads its scripts"
    for src in scripts + styles:
        assert "//" not in src, f"{src}: every script and style is shipped with the project (no CDN)"
        st, _h, content = get(gate, "/" + src)
        assert st == 200 and content == (WEB_DIR / src).read_bytes()
    for js in WEB_DIR.glob("*.js"):   # nor does any script fetch or import from elsewhere
        assert not re.search(r"""(import\s|fetch\(|src=)\s*["'`]https?://""", js.read_text()), js.name


def test_page_and_files_refuse_other_origins_and_hosts(served):
    gate, _ = served
    assert get(gate, "/config.json", Origin="http://evil.example")[0] == 403
    assert get(gate, "/", Host=f"evil.example:{gate.port}")[0] == 421
    assert get(gate, "/scope.js", Sec_Fetch_Site="cross-site", Sec_Fetch_Mode="no-cors",
               Sec_Fetch_Dest="script")[0] == 403
    assert get(gate, "/config.json", Origin=f"http://127.0.0.1:{gate.port}")[0] == 200
    assert gate.refused == 3


def test_read_only_and_flat(served):
    gate, _ = served
    assert get(gate, "/", method="POST")[0] == 405
    assert get(gate, "/../setup.py")[0] == 404
    assert get(gate, "/.hidden")[0] == 404
    assert get(gate, "/nothing.js")[0] == 404


def test_oversized_request_head_is_refused(served):
    gate, _ = served
    with socket.create_connection(("127.0.0.1", gate.port), timeout=10) as s:
        s.sendall(b"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Big: " + b"a" * 40000 + b"\r\n\r\n")
        assert s.recv(100).startswith(b"HTTP/1.1 431")


async def _handshake(port: int, origin: str | None):
    return await connect(f"ws://127.0.0.1:{port}/", subprotocols=[SUBPROTOCOL], origin=origin,
                                    compression=None, open_timeout=10)


def test_websocket_from_another_origin_is_refused(served):
    gate, _ = served

    async def attempt():
        with pytest.raises(InvalidStatus) as err:
            await _handshake(gate.port, "http://evil.example")
        return err.value.response.status_code
    assert asyncio.run(attempt()) == 403


@pytest.mark.parametrize("origin", [None, "own", "https://app.foxglove.dev"])
def test_allowed_websocket_gets_the_foxglove_protocol_through_the_gate(served, origin):
    gate, channel = served
    if origin == "own":
        origin = f"http://127.0.0.1:{gate.port}"
    payload = b"\x00\x01\x00\x00" + struct.pack("<d", 0.0123)

    async def session():
        ws = await _handshake(gate.port, origin)
        async with ws:
            assert ws.subprotocol == SUBPROTOCOL
            info = json.loads(await ws.recv())
            assert info["op"] == "serverInfo" and info["capabilities"] == []     # read-only: nothing to call or set
            adv = json.loads(await ws.recv())
            ch = next(c for c in adv["channels"] if c["topic"] == "/sensors/lvdt")
            assert (ch["encoding"], ch["schemaEncoding"], ch["schemaName"]) == ("cdr", "ros2msg", "ahis_msgs/msg/LvdtReading")
            await ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 5, "channelId": ch["id"]}]}))
            for _ in range(100):
                if channel.has_sinks():
                    break
                await asyncio.sleep(0.05)
            channel.log(payload, log_time=42)
            frame = await asyncio.wait_for(ws.recv(), 10)
            op, sub_id, log_time = struct.unpack_from("<BIQ", frame)
            return op, sub_id, log_time, frame[13:]
    assert asyncio.run(session()) == (1, 5, 42, payload)
