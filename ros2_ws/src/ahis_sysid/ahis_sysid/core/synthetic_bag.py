"""Synthetic rosbag2-compatible MCAP bags of stepped-sine runs (for tests and benchmarks).

The layout is what the recorder writes (issue 5): a directory ``<name>/`` with
``metadata.yaml`` (rosbag2 version 9) and ``<name>_0.mcap``: profile ``ros2``,
schema encoding ``ros2msg`` (root ``.msg`` text, then each dependency once after
a line of 80 ``=`` and ``MSG: pkg/Type``), message encoding ``cdr``. Messages
are encoded by ``mcap_ros2``'s own encoder for one template per topic, and the
per-sample numeric fields are then written into copies of that template at the
offsets the reader computes (:mod:`ahis_sysid.core.bag_reader`) — fast, and the
test suite checks the bytes against ``mcap_ros2``'s decoder.

:func:`simulate_stepped_sine` runs a continuous-time plant (ZOH-exact, as the
emulator applies a command over [t_k, t_k+1)) through a stepped-sine schedule
and returns the samples and step markers.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional, Sequence

import numpy as np
import yaml

from ahis_sysid.core.bag_reader import PRIMITIVES, _flatten, _norm, _walk, parse_ros2msg

ROOT = Path(__file__).resolve().parents[5]


def _msg_dirs() -> list[Path]:
    """Where .msg files live: the installed shares (AMENT_PREFIX_PATH), then the source tree."""
    import os
    dirs = []
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(":"):
        if prefix:
            dirs.append(Path(prefix) / "share")
    venv = os.environ.get("VIRTUAL_ENV")
    if venv:
        dirs.append(Path(venv) / "share")
    dirs.append(ROOT / "ros2_ws" / "src")
    dirs.append(ROOT / ".venv" / "share")
    return dirs


def msg_text(type_name: str) -> str:
    """The .msg text of ``pkg/Type`` (or ``pkg/msg/Type``)."""
    pkg, _, name = _norm(type_name).partition("/")
    for d in _msg_dirs():
        path = d / pkg / "msg" / f"{name}.msg"
        if path.is_file():
            return path.read_text()
    raise FileNotFoundError(f"no {name}.msg of package {pkg} under {', '.join(map(str, _msg_dirs()))}")


def ros2msg_schema(type_name: str) -> str:
    """rosbag2's ros2msg schema text: the root definition, then each dependency once."""
    root = _norm(type_name)
    text = msg_text(root)
    seen: list[str] = []

    def deps(owner: str, body: str) -> None:
        for raw in body.splitlines():
            line = raw.split("#", 1)[0].strip()
            if not line:
                continue
            parts = line.split()
            t = re.sub(r"\[.*\]$", "", parts[0])
            t = re.sub(r"<=\d+$", "", t)
            if t in PRIMITIVES or t in ("string", "wstring") or len(parts) < 2:
                continue
            full = "std_msgs/Header" if t == "Header" else (t if "/" in t else f"{owner.split('/')[0]}/{t}")
            full = _norm(full)
            if full not in seen and full != root:
                seen.append(full)
                deps(full, msg_text(full))

    deps(root, text)
    out = text.rstrip("\n") + "\n"
    for dep in seen:
        out += "=" * 80 + f"\nMSG: {dep}\n" + msg_text(dep).rstrip("\n") + "\n"
    return out


@dataclass
class TopicSpec:
    topic: str
    type_name: str          # e.g. ahis_msgs/msg/LvdtReading
    qos_yaml: str = ""


def _template(type_name: str, schema: str, constants: dict[str, Any]) -> bytes:
    from mcap_ros2._dynamic import serialize_dynamic
    enc = serialize_dynamic(_norm(type_name), schema)[_norm(type_name)]
    return enc(_nested(constants))


def _nested(flat: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in flat.items():
        node = out
        parts = key.split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = value
    return out


def encode_series(type_name: str, columns: dict[str, np.ndarray], constants: Optional[dict[str, Any]] = None,
                  schema: Optional[str] = None) -> list[bytes]:
    """CDR bytes of N messages: numeric ``columns`` (dotted names) vary, ``constants`` are fixed."""
    schema = schema or ros2msg_schema(type_name)
    consts = dict(constants or {})
    template = _template(type_name, schema, consts)
    leaves = _flatten(_norm(type_name), parse_ros2msg(type_name, schema))
    offsets, _ = _walk(leaves, template, set(columns))
    n = len(next(iter(columns.values())))
    rows = np.tile(np.frombuffer(template, np.uint8), (n, 1))
    for name, values in columns.items():
        off, code = offsets[name]
        arr = np.asarray(values).astype(np.dtype(code))
        rows[:, off:off + arr.dtype.itemsize] = arr.view(np.uint8).reshape(n, -1)
    return [r.tobytes() for r in rows]


def write_bag(directory: str | Path, topics: Sequence[TopicSpec],
              messages: Sequence[tuple[int, int, bytes]], *, truncate_at: Optional[float] = None,
              chunk_size: int = 256 * 1024) -> Path:
    """Write a bag directory ``<name>/`` with ``<name>_0.mcap`` and ``metadata.yaml``.

    Parameters
    ----------
    topics : the channels (index into this list in ``messages``)
    messages : (topic index, log_time_ns, CDR bytes), in time order
    truncate_at : if given, cut the .mcap file to this fraction of its length and
        leave no metadata.yaml (a recorder killed mid-run)
    """
    import struct
    import zstandard

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=False)
    name = directory.name
    mcap_path = directory / f"{name}_0.mcap"
    counts = [0] * len(topics)

    def sstr(v: str) -> bytes:
        b = v.encode()
        return struct.pack("<I", len(b)) + b

    def record(op: int, body: bytes) -> bytes:
        return struct.pack("<BQ", op, len(body)) + body

    # a minimal valid MCAP (spec: magic, header, schemas, channels, chunks, data end, footer, magic)
    out = [b"\x89MCAP0\r\n", record(0x01, sstr("ros2") + sstr("ahis_sysid synthetic_bag"))]
    for i, t in enumerate(topics, start=1):
        schema = ros2msg_schema(t.type_name).encode()
        out.append(record(0x03, struct.pack("<H", i) + sstr(_norm(t.type_name).replace("/", "/msg/", 1))
                          + sstr("ros2msg") + struct.pack("<I", len(schema)) + schema))
        meta = sstr("offered_qos_profiles") + sstr(t.qos_yaml) + sstr("topic_type_hash") + sstr("")
        out.append(record(0x04, struct.pack("<HH", i, i) + sstr(t.topic) + sstr("cdr")
                          + struct.pack("<I", len(meta)) + meta))
    pack_msg = struct.Struct("<BQHIQQ").pack
    comp = zstandard.ZstdCompressor(level=1)
    buf: list[bytes] = []
    size = 0
    t_first = t_last = None

    def flush() -> None:
        nonlocal buf, size, t_first, t_last
        if not buf:
            return
        raw = b"".join(buf)
        data = comp.compress(raw)
        out.append(record(0x06, struct.pack("<QQQI", t_first, t_last, len(raw), 0) + sstr("zstd")
                          + struct.pack("<Q", len(data)) + data))
        buf, size, t_first, t_last = [], 0, None, None

    for ti, log_time, data in messages:
        buf.append(pack_msg(0x05, 22 + len(data), ti + 1, counts[ti], log_time, log_time) + data)
        counts[ti] += 1
        size += 31 + len(data)
        t_first = log_time if t_first is None else t_first
        t_last = log_time
        if size >= chunk_size:
            flush()
    flush()
    out.append(record(0x0F, struct.pack("<I", 0)))
    out.append(record(0x02, struct.pack("<QQI", 0, 0, 0)))
    out.append(b"\x89MCAP0\r\n")
    mcap_path.write_bytes(b"".join(out))
    if truncate_at is not None:
        size = mcap_path.stat().st_size
        with open(mcap_path, "r+b") as fh:
            fh.truncate(int(size * truncate_at))
        return directory
    t0 = messages[0][1] if messages else 0
    t1 = messages[-1][1] if messages else 0
    meta = {"rosbag2_bagfile_information": {
        "version": 9, "storage_identifier": "mcap", "relative_file_paths": [mcap_path.name],
        "duration": {"nanoseconds": t1 - t0}, "starting_time": {"nanoseconds_since_epoch": t0},
        "message_count": len(messages),
        "topics_with_message_count": [
            {"topic_metadata": {"name": t.topic, "type": t.type_name, "serialization_format": "cdr",
                                "offered_qos_profiles": t.qos_yaml, "type_description_hash": ""},
             "message_count": c} for t, c in zip(topics, counts)],
        "compression_format": "", "compression_mode": "",
        "files": [{"path": mcap_path.name, "starting_time": {"nanoseconds_since_epoch": t0},
                   "duration": {"nanoseconds": t1 - t0}, "message_count": len(messages)}],
        "custom_data": {}, "ros_distro": "jazzy"}}
    (directory / "metadata.yaml").write_text(yaml.safe_dump(meta, sort_keys=False))
    return directory


# ---------------------------------------------------------------- stepped-sine simulation

@dataclass
class StepSpec:
    frequency_hz: float
    periods: int
    settle_s: float
    amplitude: float


@dataclass
class SteppedSineRun:
    """Samples at the tick and the step windows of a simulated run."""

    sample_period_s: float
    sequence: np.ndarray
    stamp_ns: np.ndarray
    excitation: np.ndarray        # the commanded input (N·m or rad/s)
    response: np.ndarray          # the measured output (SI)
    steps: list[dict] = field(default_factory=list)   # StepMarker fields


def simulate_stepped_sine(num: Sequence[float], den: Sequence[float], steps: Sequence[StepSpec], *,
                          sample_period_s: float = 1e-3, input_scale: float = 1.0, output_scale: float = 1.0,
                          noise_std: float = 0.0, seed: int = 0, start_ns: int = 1_000_000_000_000,
                          first_sequence: int = 1000, channel: str = "disturbance") -> SteppedSineRun:
    """Simulate y = G(s)·u (s in rad/s) under a stepped sine, ZOH-exact at ``sample_period_s``.

    ``input_scale``/``output_scale`` convert the signals into the model's units
    (u_model = input_scale·u, y = y_model / output_scale): e.g. the research's
    w→y model in kN·m → mrad is driven with input_scale = 1e-3, output_scale = 1e3.
    The command at tick k acts over [t_k, t_k+1); the output at tick k is measured
    at t_k (strictly proper plant: y_k depends on u up to k−1).
    """
    from scipy.signal import cont2discrete, tf2ss

    A, B, C, D = tf2ss(np.asarray(num, float), np.asarray(den, float))
    Ad, Bd, Cd, Dd, _ = cont2discrete((A, B, C, D), sample_period_s, method="zoh")
    ts = sample_period_s
    u_parts, markers = [], []
    k = 0
    for i, st in enumerate(steps):
        n_settle = int(round(st.settle_s / ts))
        n_rec = int(round(st.periods / (st.frequency_hz * ts)))
        kk = np.arange(n_settle + n_rec)
        u_parts.append(st.amplitude * np.sin(2 * math.pi * st.frequency_hz * kk * ts))
        start = k + n_settle
        markers.append(dict(step_index=i, frequency_hz=st.frequency_hz, amplitude=st.amplitude,
                            periods=st.periods, first_index=start, sample_count=n_rec))
        k += n_settle + n_rec
    u = np.concatenate(u_parts) if u_parts else np.zeros(0)
    from scipy.signal import dlsim
    _, y_model, _ = dlsim((Ad, Bd, Cd, Dd, ts), input_scale * u)
    y = np.ravel(y_model) / output_scale
    rng = np.random.default_rng(seed)
    if noise_std:
        y = y + rng.normal(0.0, noise_std, y.size)
    seq = first_sequence + np.arange(u.size, dtype=np.int64)
    stamp = start_ns + np.rint(np.arange(u.size) * ts * 1e9).astype(np.int64)
    run = SteppedSineRun(ts, seq, stamp, u, y)
    for m in markers:
        i0 = m.pop("first_index")
        n = m["sample_count"]
        m.update(kind="stepped_sine", channel=channel, run_name="synthetic", controller_mode="passive",
                 first_sequence=int(seq[i0]), window_start_ns=int(stamp[i0]),
                 window_end_ns=int(stamp[i0] + round(n * ts * 1e9)),
                 frequencies_hz=[m["frequency_hz"]])
        run.steps.append(m)
    return run


def _time(ns: int) -> dict:
    return {"sec": int(ns // 1_000_000_000), "nanosec": int(ns % 1_000_000_000)}


def write_run_bag(directory: str | Path, run: SteppedSineRun, *, channel: str = "disturbance",
                  extra_streams: bool = False, truncate_at: Optional[float] = None,
                  marker_delay_ns: int = 0) -> Path:
    """A bag of a simulated run, as the emulated rig would record it.

    disturbance channel: /rig/disturbance_command.roll_moment_nm (input = reference) and
    /sensors/lvdt.roll_angle_rad (output). motor_speed channel: /rig/motor_speed_command
    (motor_speed_rad_s = excitation_rad_s = the input) and the same output.
    ``extra_streams`` adds /rig/adc and /sensors/pressure (load for the benchmarks).
    Step markers go on /experiment/step_marker at the end of each window.
    """
    from mcap_ros2._dynamic import serialize_dynamic

    specs = [TopicSpec("/sensors/lvdt", "ahis_msgs/msg/LvdtReading")]
    sec = (run.stamp_ns // 1_000_000_000).astype(np.int64)
    nsec = (run.stamp_ns % 1_000_000_000).astype(np.int64)
    hdr = {"header.stamp.sec": sec, "header.stamp.nanosec": nsec, "sequence": run.sequence}
    streams = [encode_series("ahis_msgs/msg/LvdtReading",
                             {**hdr, "roll_angle_rad": run.response,
                              "left_displacement_m": -0.36 * run.response, "right_displacement_m": 0.36 * run.response},
                             {"valid": True, "header.frame_id": ""})]
    if channel == "disturbance":
        specs.append(TopicSpec("/rig/disturbance_command", "ahis_msgs/msg/DisturbanceCommand"))
        streams.append(encode_series("ahis_msgs/msg/DisturbanceCommand", {**hdr, "roll_moment_nm": run.excitation},
                                     {"profile": "sine", "header.frame_id": ""}))
    else:
        specs.append(TopicSpec("/rig/motor_speed_command", "ahis_msgs/msg/MotorSpeedCommand"))
        streams.append(encode_series("ahis_msgs/msg/MotorSpeedCommand",
                                     {**hdr, "motor_speed_rad_s": run.excitation, "excitation_rad_s": run.excitation},
                                     {"header.frame_id": ""}))
    if extra_streams:
        specs.append(TopicSpec("/rig/adc", "ahis_msgs/msg/AdcFrame"))
        streams.append(encode_series("ahis_msgs/msg/AdcFrame",
                                     {**hdr, "lvdt_left_v": run.response, "lvdt_right_v": -run.response},
                                     {"header.frame_id": "", "pressure_left_v": 2.0, "pressure_right_v": 2.0,
                                      "saturated_channels": 0}))
        specs.append(TopicSpec("/sensors/pressure", "ahis_msgs/msg/PressureReading"))
        streams.append(encode_series("ahis_msgs/msg/PressureReading", {**hdr, "differential_pa": run.response},
                                     {"header.frame_id": "", "left_pa": 1e6, "right_pa": 1e6, "valid": True}))
    marker_index = len(specs)
    specs.append(TopicSpec("/experiment/step_marker", "ahis_msgs/msg/StepMarker"))
    enc = serialize_dynamic("ahis_msgs/StepMarker", ros2msg_schema("ahis_msgs/msg/StepMarker"))["ahis_msgs/StepMarker"]
    events: list[tuple[int, int, int, bytes]] = []
    for ti, rows in enumerate(streams):
        for j, data in enumerate(rows):
            events.append((int(run.stamp_ns[j]), ti, j, data))
    for m in run.steps:
        t = m["window_end_ns"] + marker_delay_ns
        data = enc({"header": {"stamp": _time(t), "frame_id": ""}, "run_name": m["run_name"], "kind": m["kind"],
                    "channel": m["channel"], "step_index": m["step_index"], "frequency_hz": m["frequency_hz"],
                    "amplitude": m["amplitude"], "periods": m["periods"],
                    "window_start": _time(m["window_start_ns"]), "window_end": _time(m["window_end_ns"]),
                    "first_sequence": m["first_sequence"], "sample_count": m["sample_count"],
                    "controller_mode": m["controller_mode"], "frequencies_hz": list(m["frequencies_hz"])})
        events.append((t, marker_index, 10 ** 12, data))
    progress_index = len(specs)
    specs.append(TopicSpec("/experiment/progress", "ahis_msgs/msg/SweepProgress"))
    penc = serialize_dynamic("ahis_msgs/SweepProgress",
                             ros2msg_schema("ahis_msgs/msg/SweepProgress"))["ahis_msgs/SweepProgress"]
    t_start = int(run.stamp_ns[0]) if run.stamp_ns.size else 0
    events.append((t_start, progress_index, -1, penc({
        "header": {"stamp": _time(t_start), "frame_id": ""}, "run_name": "synthetic", "kind": "stepped_sine",
        "state": "starting", "channel": channel, "step_index": 0, "step_count": len(run.steps),
        "frequency_hz": 0.0, "amplitude": 0.0, "percent": 0.0, "elapsed_s": 0.0, "eta_s": 0.0,
        "bag_path": "", "message": ""})))
    events.sort(key=lambda e: (e[0], e[2], e[1]))
    return write_bag(directory, specs, [(ti, t, data) for t, ti, _j, data in events], truncate_at=truncate_at)
