"""``ahis live``: the live view (Foxglove WebSocket + browser scope) against the running graph.

Starts the ``live_view`` node in the foreground (Ctrl-C stops it), prints the
page URL and the Foxglove URL once it listens, and with ``--open`` opens the
page in the default browser. ``ahis up --live`` starts the same node with the graph.
"""
from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def register(subparsers) -> None:
    p = subparsers.add_parser("live", help="live view: Foxglove WebSocket and a browser scope (read-only)",
                              description=__doc__.splitlines()[0])
    p.add_argument("--port", type=int, default=None, help="TCP port of the page and the WebSocket (default 8765)")
    p.add_argument("--address", default=None,
                   help="bind address (default 127.0.0.1; anything else exposes the rig's streams on purpose)")
    p.add_argument("--open", action="store_true", help="open the page in the default browser")
    p.add_argument("--display-rate", type=str, default=None, metavar="HZ",
                   help="rate of the 1 kHz streams' display channels (default 100; 'full' = every sample)")
    p.add_argument("--rate", action="append", default=[], metavar="TOPIC=HZ",
                   help="per-topic display rate, e.g. /sensors/pressure=50 or /rig/adc=full (repeatable)")
    p.add_argument("--allow-origin", action="append", default=[], metavar="ORIGIN",
                   help="browser origin allowed besides the page's own and https://app.foxglove.dev (repeatable)")
    p.add_argument("--timeout", type=float, default=60.0, help="seconds to wait for the server to listen [60]")
    from ahis_common.cli import add_namespace_argument
    add_namespace_argument(p)
    p.set_defaults(func=run)


def overrides(args: argparse.Namespace) -> dict[str, object]:
    """The node parameters asked for on the command line, validated before anything starts."""
    from ahis_common.errors import UsageError
    from ahis_live.core.decimate import RateSpecError, rate_plan
    from ahis_live.core.origin import DEFAULT_EXTRA_ORIGINS, OriginConfigError, parse_origins
    out: dict[str, object] = {}
    if args.port is not None:
        if not 0 <= args.port <= 65535:
            raise UsageError(f"--port {args.port}: must be in [0, 65535]")
        out["port"] = args.port
    if args.address is not None:
        out["address"] = args.address
    rates = ",".join(args.rate)
    try:
        plan_default = args.display_rate if args.display_rate is not None else 100.0
        rate_plan(plan_default, rates)
        origins = parse_origins(list(DEFAULT_EXTRA_ORIGINS) + list(args.allow_origin))
    except (RateSpecError, OriginConfigError) as exc:
        raise UsageError(str(exc)) from None
    if args.display_rate is not None:
        if args.display_rate.strip().lower() == "full":
            rates = ",".join(f"{t}=full" for t in _tick_stream_names()) + ("," + rates if rates else "")
        else:
            out["display_rate_hz"] = float(args.display_rate)
    if rates:
        out["topic_rates"] = rates
    if args.allow_origin:
        out["allowed_origins"] = ",".join(origins)
    return out


def _tick_stream_names() -> list[str]:
    from ahis_common.topics import TOPICS
    from ahis_live.core.decimate import is_tick_stream
    return [t.name for t in TOPICS.values() if is_tick_stream(t)]


def wait_for_urls(url_file: Path, proc: subprocess.Popen | None, timeout_s: float) -> dict | None:
    """The URLs the node writes once it listens (None if it exited or the time ran out)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if url_file.exists():
            try:
                return json.loads(url_file.read_text())
            except ValueError:
                pass
        if proc is not None and proc.poll() is not None:
            return None
        time.sleep(0.1)
    return None


def print_urls(urls: dict, prefix: str = "") -> None:
    print(f"{prefix}live scope page: {urls['page']}")
    print(f"{prefix}Foxglove:        {urls['websocket']}  (Foxglove web app: {urls['foxglove']})", flush=True)


def run(args: argparse.Namespace) -> int:
    from ahis_bringup.graph import LIVE_VIEW
    from ahis_common.cli import namespace_of
    namespace = namespace_of(args)
    params = overrides(args)
    url_file = Path(tempfile.mkdtemp(prefix="ahis-live-")) / "urls.json"
    params["url_file"] = str(url_file)
    proc = subprocess.Popen(LIVE_VIEW.argv(params, namespace))
    try:
        urls = wait_for_urls(url_file, proc, args.timeout)
        if urls is None:
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
            print("ahis live: the live view did not start (see its messages above)", file=sys.stderr)
            return proc.wait(timeout=10) or 1
        print_urls(urls)
        print("read-only view of the running graph; Ctrl-C stops it", flush=True)
        if args.open:
            import webbrowser
            webbrowser.open(urls["page"])
        return proc.wait()
    except KeyboardInterrupt:
        proc.send_signal(signal.SIGINT)
        try:
            return proc.wait(timeout=10) and 0
        except subprocess.TimeoutExpired:
            proc.kill()
            return 130
