"""Node ``live_view``: the graph's topics over the Foxglove WebSocket protocol, and a browser scope.

Thin shell over ``ahis_live.core``. Every topic of ahis_common.topics is offered
as a foxglove-sdk channel with its ROS 2 schema (``ros2msg`` text, CDR messages
forwarded as received). The 1 kHz streams are offered decimated for display
(``display_rate_hz``, per topic ``topic_rates``; core/decimate.py) under their
ROS name and undecimated under ``<name>/full_rate``. A ROS subscription exists
only while some client is subscribed to one of its channels, and it is an
observer's: best effort (the publishers never keep or resend a sample for it),
so a slow viewer loses display samples, never loop samples. Display-only
streams are read from a one-sample history by a polling thread at twice the
display rate (DDS drops the samples in between, in C++); a full-rate channel
or a status topic is read from a deep history by the same thread, every sample
in order. No executor wakes up per message.
In lockstep faster than 2x real time the polls see fewer samples than the
display grid asks for (the display rate drops; full_rate has every sample).

The same port serves the scope page (``web/``) and, behind the origin and host
checks of core/origin.py, the Foxglove WebSocket (core/gate.py). Bound to
127.0.0.1 unless ``address`` says otherwise. Read-only: the server offers no
client publishing, services or parameters, and the node publishes nothing.
"""
from __future__ import annotations

import json
import os
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ahis_common.paths import config_dir
from ahis_common.paramfile import Field
from ahis_common.ros_parameters import load_node_configuration
from ahis_common.ros import qos_profile, run_node, take_next
from ahis_common.topics import TOPICS, Topic

TOPICS_BY_NAME = {t.name: t for t in TOPICS.values()}
from ahis_live.core.cdr import CdrError, leading_stamp_ns
from ahis_live.core.decimate import FULL_RATE_SUFFIX, Decimator, is_tick_stream, rate_plan
from ahis_live.core.gate import Gate, Site
from ahis_live.core.origin import OriginPolicy, parse_origins
from ahis_live.core.page import scope_config, urls

WEB_DIR = Path(__file__).resolve().parents[1] / "web"

SCHEMA = {
    "address": Field("str", doc="bind address of the page and WebSocket (127.0.0.1 unless exposed on purpose)"),
    "port": Field("int", bounds=(0, 65535),
                  doc="TCP port of the page and the Foxglove WebSocket (0 = any free port)"),
    "display_rate_hz": Field("float", bounds=(0.001, 1000.0),
                             doc="rate [Hz, sample time] of the 1 kHz streams' display channels"),
    "topic_rates": Field("str", doc="per-topic display rates, 'TOPIC=HZ|full' comma-separated"),
    "allowed_origins": Field("str", doc="browser origins allowed besides the page's own, comma-separated"),
    "poll_rate_hz": Field("float", bounds=(0.0, 1000.0),
                          doc="how often the readers are polled [Hz]; 0 = twice the highest display rate, 10-500 Hz"),
    "queue_depth": Field("int", bounds=(1, 100000),
                         doc="best-effort reader queue per 1 kHz stream [samples]"),
    "url_file": Field("str", doc="write the page/WebSocket/Foxglove URLs (JSON) here once listening"),
}
"""The live view's parameters (ahis_common.ros_parameters: declared, typed, ranged, read-only)."""


@dataclass
class _Output:
    channel: object            # foxglove.Channel
    decimator: Decimator
    active: bool = False       # some client subscribed (refreshed by reconcile(), not per message)


@dataclass
class _Stream:
    topic: Topic
    outputs: list[_Output]
    sub: object | None = None
    mode: str | None = None    # None | "tap" (latest sample, polled) | "all" (every sample, drained)
    received: int = 0
    bad: int = 0
    extra: dict = field(default_factory=dict)


class LiveView(Node):
    def __init__(self) -> None:
        super().__init__("live_view")
        import foxglove
        from foxglove import Schema

        from ahis_safety.core.monitor import installed_config
        from ahis_sysid.bag import message_definition

        p = load_node_configuration(self, SCHEMA, config_dir("ahis_live") / "live_view.yaml", "live_view").values
        self.params = p
        plan = rate_plan(p["display_rate_hz"], p["topic_rates"])       # RateSpecError: a ValueError, exit 2
        policy = OriginPolicy(p["address"], parse_origins(p["allowed_origins"]))

        self.ctx = foxglove.Context()
        # no capabilities: clients cannot publish, call services or set parameters (read-only view)
        self.server = foxglove.start_server(name="ahis live_view", host="127.0.0.1", port=0, context=self.ctx,
                                            supported_encodings=["cdr"])
        self.streams: dict[str, _Stream] = {}
        for t in TOPICS.values():
            schema = Schema(name=t.type_name, encoding="ros2msg", data=message_definition(t.type_name).encode())
            rate = plan.rate(t.name)

            def channel(name: str, r: float | None) -> _Output:
                meta = {"ros_topic": t.name, "display_rate_hz": "full" if r is None else f"{r:g}"}
                return _Output(foxglove.Channel(name, schema=schema, message_encoding="cdr", context=self.ctx,
                                                metadata=meta), Decimator(r))
            outputs = [channel(t.name, rate)]
            if is_tick_stream(t) and rate is not None:
                outputs.append(channel(t.name + FULL_RATE_SUFFIX, None))
            self.streams[t.name] = _Stream(t, outputs)

        self.trip_fraction = installed_config().trip_fraction
        page_cfg = scope_config(self.trip_fraction, plan.rate(TOPICS["lvdt"].name))
        site = Site(WEB_DIR, {"/config.json": lambda: ("application/json", json.dumps(page_cfg).encode()),
                              "/status.json": lambda: ("application/json", json.dumps(self.status()).encode())})
        self.gate = Gate(policy, site, self.server.port, p["address"], p["port"])
        try:
            port = self.gate.start()
        except OSError as exc:
            self.server.stop()
            raise ValueError(f"cannot listen on {p['address']}:{p['port']}: {exc.strerror or exc} "
                             "(another live view running? choose --port)") from None
        self.urls = urls(p["address"], port)
        self.started = time.monotonic()
        # Every reader lives on a node no executor spins; one thread polls them at twice the highest
        # display rate (an executor wake-up per message batch cost more than the messages' own work).
        # Display-only readers of the 1 kHz streams have a history of one sample: DDS overwrites the
        # samples in between in C++, so the Python cost follows the display rate, not the stream rate
        # (taking every sample cost ~35 us each under load, ~15 % of a core for the page's streams).
        from rclpy.node import Node as _Node
        # in this node's namespace and context: the topics' names are relative, as every node's
        self.taps_node = _Node("live_view_taps", namespace=self.get_namespace(), context=self.context,
                               use_global_arguments=False)
        tick_rates = [r for t, r in plan.rates.items() if r is not None and is_tick_stream(TOPICS_BY_NAME[t])]
        poll_hz = p["poll_rate_hz"] or min(500.0, max(10.0, 2.0 * max(tick_rates, default=100.0)))
        self.tap_period_s = 1.0 / poll_hz
        self._tap_lock = threading.Lock()
        self._stop = threading.Event()
        self._tap_thread = threading.Thread(target=self._poll_taps, name="live-view-taps", daemon=True)
        self._tap_thread.start()
        self.create_timer(0.2, self.reconcile)
        if p["url_file"]:
            tmp = Path(p["url_file"] + ".tmp")
            tmp.write_text(json.dumps({**self.urls.as_dict(), "pid": os.getpid()}))
            tmp.replace(p["url_file"])
        self.get_logger().info(f"live view: page {self.urls.page}  Foxglove {self.urls.websocket} "
                               f"({self.urls.foxglove}); 1 kHz streams at {p['display_rate_hz']:g} Hz for display")

    # ------------------------------------------------------------------ subscriptions
    def reconcile(self) -> None:
        """Subscribe to a topic while a client watches one of its channels, and only then."""
        for s in self.streams.values():
            for o in s.outputs:
                o.active = o.channel.has_sinks()
            if not any(o.active for o in s.outputs):
                mode = None
            elif is_tick_stream(s.topic) and not any(o.active and o.decimator.rate_hz is None for o in s.outputs):
                mode = "tap"            # display channels only: the latest sample is enough
            else:
                mode = "all"            # a full-rate channel, or a slow topic: every sample
            if mode != s.mode:
                self._unsubscribe(s)
                s.sub, s.mode = (self._subscribe(s, mode) if mode else None), mode

    def _handle(self, s: _Stream, data: bytes) -> None:
        s.received += 1
        try:
            stamp = leading_stamp_ns(data)
        except CdrError:
            s.bad += 1
            return
        for o in s.outputs:
            if o.active and o.decimator.keep(stamp):
                o.channel.log(data, log_time=stamp)

    def _subscribe(self, s: _Stream, mode: str):
        t = s.topic
        if not is_tick_stream(t):
            qos = qos_profile(t.qos)     # status topics: as published (latched ones replayed), every sample
        else:
            # an observer of a loop stream: best effort, so a reader that falls behind costs the
            # publisher nothing (no acknowledgements, no resends) and loses display samples only
            depth = 1 if mode == "tap" else self.params["queue_depth"]
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                             reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE)
        with self._tap_lock:
            return self.taps_node.create_subscription(t.msg_class, t.ros_name, lambda _m: None, qos, raw=True)

    def _unsubscribe(self, s: _Stream) -> None:
        if s.sub is not None:
            with self._tap_lock:
                self.taps_node.destroy_subscription(s.sub)
            s.sub = None

    def _poll_taps(self) -> None:
        """Take what every subscription holds, ``tap_period_s`` apart (own thread, no executor).

        A one-sample history ("tap") yields the latest sample; a deep one ("all") everything
        since the last poll, in order (the queue holds ``queue_depth`` samples, ≫ one period).
        """
        while not self._stop.wait(self.tap_period_s):
            with self._tap_lock:
                for s in self.streams.values():
                    sub = s.sub
                    if sub is None:
                        continue
                    for _ in range(4 if s.mode == "tap" else 5000):
                        taken = take_next(sub, raw=True)
                        if taken is None:
                            break
                        self._handle(s, taken[0])

    def status(self) -> dict:
        """Counters for /status.json: per topic received / forwarded, clients, refused requests."""
        return {"uptime_s": round(time.monotonic() - self.started, 1),
                "websockets_open": self.gate.websockets_open, "refused_requests": self.gate.refused,
                "topics": {name: {"subscribed": s.mode or False, "received": s.received, "malformed": s.bad,
                                  "forwarded": {o.channel.topic(): o.decimator.kept for o in s.outputs}}
                           for name, s in self.streams.items()}}

    def close(self) -> None:
        self._stop.set()
        self._tap_thread.join(timeout=2)
        self.taps_node.destroy_node()
        self.gate.stop()
        self.server.stop()
        url_file = self.params.get("url_file")
        if url_file:
            Path(url_file).unlink(missing_ok=True)


def main(args=None) -> int:
    return run_node(LiveView, args, loopback_udp=True)   # a reader of the 1 kHz streams


if __name__ == "__main__":
    raise SystemExit(main())
