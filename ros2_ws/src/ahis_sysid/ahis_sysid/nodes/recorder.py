"""Node ``recorder``: every rig topic into a rosbag2-compatible MCAP bag.

Subscribes (raw CDR bytes) to every recorded topic of ahis_common.topics from
the start, so discovery is done before a recording begins; messages are
written only while a recording is active. Services ``/recorder/start``
(StartRecording) and ``/recorder/stop`` (StopRecording; with ``until_sequence`` the
stop first waits, up to ``wait_s``, for every 1 kHz stream to reach that tick). SIGINT/SIGTERM
finalise an open bag (summary, footer, metadata.yaml). The writing itself is
ahis_sysid.bag.BagWriter.

Log time = reception time (rmw ``received_timestamp``), publish time = the
publisher's ``source_timestamp``, as rosbag2 records them. With ``use_sim_time:=true``
the log time is the node's ROS time at reception instead (/clock, which a lockstep plant
publishes), as ``ros2 bag record --use-sim-time`` stamps: a bag of an experiment run in
emulated time then spans the experiment's time, and a replay keeps its timing (one reading of
that clock serves the messages taken within :data:`SIM_CLOCK_REUSE_NS` after it). Latched state
topics (``latched_replay``, default /safety/status): the last message received
before the start is written at the start, as rosbag2 would receive it on
subscribing. Step markers are latched too but are events of one run, so they
are not replayed into the next bag.

Samples DDS reports lost to the recorder while a bag is open (a reliable writer's history
moved past what this reader had taken: the recorder fell that far behind) are said at
once in a warning and again in the stop's answer (or the finalising line), per topic. DDS's
count is a lower bound (a recorder stopped 2 s under a 5 kHz stream: equal to the bag's gap in
most runs, 3 522 of 3 757 and 3 533 of 4 271 in two); the bag's sequence numbers give the gaps.
"""
from __future__ import annotations

import os
import time
from datetime import datetime, timezone
from pathlib import Path

from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message

from ahis_common.paths import config_dir
from ahis_common.paramfile import Field
from ahis_common.ros_parameters import load_node_configuration
from ahis_common.ros import drained_subscription, qos_profile, run_node, service_server, use_fast_heartbeats
from ahis_common.topics import recorded_topics, topic
from ahis_sysid.bag import BagError, BagTopic, BagWriter

SCHEMA = {
    "bag_root": Field("str", doc="directory of the bags; '' = <repo>/runs/bags (AHIS_ROOT) or ./runs/bags"),
    "chunk_size_bytes": Field("int", check="positive", doc="a chunk is written (and flushed) whole at this size [bytes]"),
    "flush_period_s": Field("float", check="positive",
                            doc="the open chunk is closed and flushed at least this often"),
    "queue_depth": Field("int", check="positive",
                         doc="subscription queue per topic (samples), absorbs writer pauses"),
    "pace_s": Field("float", check=lambda v: None if 0 <= v <= 0.1 else
                    "must be in [0, 0.1] s",
                    doc="sleep after each drain so wake-ups find batches (ahis_common.ros.drained_subscription)"),
    "compression": Field("str", choices=("none", "zstd", "lz4"), doc="chunk compression"),
    "latched_replay": Field("str", doc="comma-separated latched (state) topics whose last message is written at the start"),
}

STOP_WAIT_MAX_S = 60.0
"""The longest wait a stop may ask for (StopRecording ``wait_s``)."""
SIM_CLOCK_REUSE_NS = 500_000
"""``use_sim_time``: how long (steady time) one reading of /clock serves as the log time of the
messages taken after it. rclpy's ``Clock.now()`` costs ~6 µs, and one per message was a tenth of a
core in ``ahis bench lockstep`` (py-spy); a message is logged when it is taken, up to ``pace_s``
after it arrived, so 0.5 ms more spread costs a bag nothing."""


def default_bag_root() -> Path:
    root = os.environ.get("AHIS_ROOT")
    return (Path(root) if root else Path.cwd()) / "runs" / "bags"


class Recorder(Node):
    def __init__(self):
        super().__init__("recorder")
        cfg = load_node_configuration(self, SCHEMA, config_dir("ahis_sysid") / "recorder.yaml", "recorder").values
        self.bag_root = Path(cfg["bag_root"] or default_bag_root()).expanduser()
        self.cfg = cfg
        self.sim_time = bool(self.get_parameter("use_sim_time").value)
        self._sim_read = (-SIM_CLOCK_REUSE_NS, 0)   # (steady ns, /clock ns) of the last reading
        self.writer: BagWriter | None = None
        self.last_closed: tuple[Path, int] | None = None   # (bag, messages) of the last stop
        self.active_topics: set[str] = set()
        self.latched: dict[str, tuple[bytes, int, int]] = {}
        # the newest sample of each tick stream written to the open bag: a stop with until_sequence
        # reads its sequence (one deserialize per stream and check, not one per message)
        self.newest: dict[str, bytes] = {}
        self.lost: dict[str, int] = {}   # samples DDS reported lost per topic, in the open bag
        self.subs = []
        self.tick_subs = {}   # tick stream name -> its subscription
        replay = {n.strip() for n in cfg["latched_replay"].split(",") if n.strip()}
        for t in recorded_topics():
            qos = qos_profile(t.qos)
            qos = QoSProfile(history=qos.history, depth=max(qos.depth, cfg["queue_depth"]),
                             reliability=qos.reliability, durability=qos.durability)
            cb = self._callback(t.name, t.name in replay, t.tick_stream)
            sub = drained_subscription(self, t.msg_class, t.ros_name, cb, qos, raw=True, batch=2000,
                                       pace_s=cfg["pace_s"],
                                       event_callbacks=SubscriptionEventCallbacks(message_lost=self._on_lost(t.name)))
            self.subs.append(sub)
            if t.tick_stream:
                self.tick_subs[t.name] = sub
        service_server(self, "record_start", self.on_start)
        service_server(self, "record_stop", self.on_stop)
        # on the steady clock: a killed recorder's bag must be complete up to the last flush period of
        # wall time, whatever /clock does (use_sim_time; a stopped plant stops it)
        self.create_timer(cfg["flush_period_s"], self.on_flush, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f"recorder ready; bags in {self.bag_root}"
                               + ("; log times on /clock (use_sim_time)" if self.sim_time else ""))

    def _callback(self, name: str, latched: bool, tick_stream: bool):
        def callback(data: bytes, info) -> None:
            wall = int(info.get("received_timestamp", 0)) or time.time_ns()
            recv = self._sim_now() if self.sim_time else wall
            sent = int(info.get("source_timestamp", 0)) or wall
            if latched:
                self.latched[name] = (data, recv, sent)
            w = self.writer
            if w is not None and name in self.active_topics:
                w.write(name, data, recv, sent)
                if tick_stream:
                    self.newest[name] = data
        return callback

    def _sim_now(self) -> int:
        steady = time.monotonic_ns()
        read_at, now = self._sim_read
        if steady - read_at >= SIM_CLOCK_REUSE_NS:
            now = self.get_clock().now().nanoseconds
            self._sim_read = (steady, now)
        return now

    def _on_lost(self, name: str):
        def on_lost(info) -> None:
            if self.writer is None or name not in self.active_topics:
                return
            self.lost[name] = self.lost.get(name, 0) + int(info.total_count_change)
            self.get_logger().warning(f"{name}: DDS reported {self.lost[name]} samples lost so far; the bag "
                                      f"{self.writer.path.name} misses them (this recorder fell behind)",
                                      throttle_duration_sec=5.0)
        return on_lost

    def _lost_text(self) -> str:
        """What the last bag lost, for its closing line ('' when DDS reported nothing)."""
        if not self.lost:
            return ""
        return "; samples lost (DDS's count, at least): " + ", ".join(f"{n} {c}" for n, c in sorted(self.lost.items()))

    def on_start(self, request, response):
        response.success = False
        try:
            wanted = [topic_by_any(n) for n in request.topics] if request.topics else recorded_topics()
        except KeyError as exc:
            response.message = str(exc.args[0])
            return response
        if self.writer is not None:
            response.bag_path = str(self.writer.path)
            # the same start again is answered as the first was: a client that got no answer in
            # time (the request or the reply delayed or lost on the way) can send it again
            # without a second recording or a refusal
            if request.name and request.name == self.writer.path.name \
                    and {t.name for t in wanted} == self.active_topics:
                response.success = True
                response.message = f"already recording {self.writer.path} (this start, repeated)"
            else:
                response.message = f"already recording {self.writer.path}; stop it first"
            return response
        not_recordable = [t.name for t in wanted if not t.recorded]
        if not_recordable:
            response.message = (f"not a recorded topic: {', '.join(not_recordable)} "
                                f"(recordable: {', '.join(t.name for t in recorded_topics())})")
            return response
        name = request.name or datetime.now(timezone.utc).strftime("run_%Y%m%d_%H%M%S")
        try:
            self.writer = BagWriter(self.bag_root, name, [BagTopic(t.name, t.type_name, t.qos) for t in wanted],
                                    chunk_size=self.cfg["chunk_size_bytes"], compression=self.cfg["compression"])
        except (BagError, OSError) as exc:
            response.message = str(exc)
            return response
        self.active_topics = {t.name for t in wanted}
        self.newest = {}
        self.lost = {}
        for tname, (data, recv, sent) in self.latched.items():
            if tname in self.active_topics:
                self.writer.write(tname, data, recv, sent)
        response.success = True
        response.bag_path = str(self.writer.path)
        response.message = f"recording {len(wanted)} topics into {self.writer.path}"
        self.get_logger().info(response.message)
        return response

    def on_stop(self, request, response):
        wait_s, until = float(request.wait_s), int(request.until_sequence)
        if not 0.0 <= wait_s <= STOP_WAIT_MAX_S:   # NaN fails too
            response.success = False
            response.message = (f"wait_s {wait_s:g} refused: must be in [0, {STOP_WAIT_MAX_S:g}] s"
                                + ("; the bag stays open" if self.writer is not None else ""))
            return response
        if self.writer is None:
            response.success = False
            response.message = "not recording"
            if self.last_closed is not None:
                # a client whose first stop went unanswered learns from bag_path that its bag is closed
                response.bag_path, response.message_count = str(self.last_closed[0]), self.last_closed[1]
                response.message += f" (the last bag, {self.last_closed[0]}, was closed with {self.last_closed[1]} messages)"
            return response
        short = self._record_until(until, wait_s) if until else []
        path, count = self._finish()
        response.success = True
        response.bag_path = str(path)
        response.message_count = count
        response.short_topics = short
        response.message = f"bag {path} closed with {count} messages"
        if short:
            response.message += f"; {', '.join(short)} had not reached tick {until} within {wait_s:g} s"
        response.message += self._lost_text()
        if short or self.lost:
            self.get_logger().warning(response.message)
        else:
            self.get_logger().info(response.message)
        return response

    def _record_until(self, until: int, wait_s: float) -> list[str]:
        """Keep writing what arrives until every tick stream of the bag has reached tick ``until``
        or ``wait_s`` passed; the streams still short of it (:meth:`_streams_short_of`).

        A window's samples can be published long before the stop and still be on their way: a
        reader descheduled on a loaded machine is seconds behind in DDS delivery. A stream that
        has stopped (its node gone) costs the whole wait and is named in the answer."""
        deadline = time.monotonic() + wait_s
        while True:
            self._drain()
            short = self._streams_short_of(until)
            if not short or time.monotonic() >= deadline:
                return short
            time.sleep(0.01)

    def _streams_short_of(self, until: int) -> list[str]:
        """The bag's tick streams whose newest sample is before tick ``until``, or that have a
        publisher but no sample in the bag yet (a stream nobody publishes is not waited for)."""
        short = []
        for name, sub in self.tick_subs.items():
            data = self.newest.get(name)
            if name not in self.active_topics or (data is None and sub.get_publisher_count() == 0):
                continue
            if data is None or deserialize_message(data, sub.msg_type).sequence < until:
                short.append(name)
        return short

    def on_flush(self) -> None:
        if self.writer is not None:
            self.writer.flush()

    def _drain(self) -> None:
        """Write every message still queued in the subscriptions (taken directly, in order per topic)."""
        for sub in self.subs:
            try:
                while sub.take_queued():
                    pass
            except Exception:  # noqa: BLE001 - destroyed during shutdown
                continue

    def _finish(self):
        self._drain()
        w, self.writer = self.writer, None
        self.active_topics = set()
        w.close()
        self.last_closed = (w.path, w.message_count)
        return self.last_closed

    def close(self) -> None:
        """SIGINT/SIGTERM: finalise the open bag."""
        if self.writer is not None:
            path, count = self._finish()
            print(f"[recorder] finalised {path} ({count} messages){self._lost_text()}", flush=True)


def topic_by_any(name: str):
    """A recorded topic by ROS name or key."""
    from ahis_common.topics import by_name
    return by_name(name) if name.startswith("/") else topic(name)


def main(args=None) -> int:
    use_fast_heartbeats()   # a dropped start/stop reply is resent within ~10 ms
    return run_node(Recorder, args, loopback_udp=True)   # must lose none of the 1 kHz streams


if __name__ == "__main__":
    raise SystemExit(main())
