"""Synthetic rosbag2-compatible MCAP bags of stepped-sine runs (for tests and benchmarks).

The bags are written by the recorder's own writer (:class:`ahis_sysid.bag.BagWriter`):
a directory ``<name>/`` with ``metadata.yaml`` (rosbag2 version 9) and
``<name>_0.mcap``: profile ``ros2``, schema encoding ``ros2msg``, message
encoding ``cdr``. Messages are encoded by ``mcap_ros2``'s own encoder for one
template per topic, and the per-sample numeric fields are then written into
copies of that template at the offsets the reader finds
(:class:`ahis_sysid.bag.MessageLayout`) — fast, and the test suite checks the
bytes against ``mcap_ros2``'s decoder.

:func:`simulate_stepped_sine` runs a continuous-time plant (ZOH-exact, as the
emulator applies a command over [t_k, t_k+1)) through a stepped-sine schedule
and returns the samples and step markers.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional, Sequence

import numpy as np

from ahis_common.topics import topic
from ahis_sysid.bag import BagTopic, BagWriter, MessageLayout, StepMarker, message_definition


@dataclass
class TopicSpec:
    topic: str
    type_name: str          # e.g. ahis_msgs/msg/LvdtReading
    qos_yaml: str = ""


def _encoder(type_name: str, schema: Optional[str] = None):
    """``mcap_ros2``'s CDR encoder of a type (a nested dict → bytes)."""
    from mcap_ros2._dynamic import serialize_dynamic
    short = type_name.replace("/msg/", "/")
    return serialize_dynamic(short, schema or message_definition(type_name))[short]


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
    """CDR bytes of N messages: numeric ``columns`` (dotted names) vary, ``constants`` are fixed.

    Parameters
    ----------
    type_name : str
        Message type, ``pkg/msg/Type``.
    columns : dict of str to numpy.ndarray
        Scalar numeric fields (dotted names, e.g. ``header.stamp.sec``) → (N,) values, cast to the field's type.
    constants : dict of str to Any, optional
        Fields with one value for every message (dotted names); anything else takes the encoder's default.
    schema : str, optional
        The ros2msg schema text; default: :func:`message_definition` of the installed type.

    Returns
    -------
    list of bytes
        N serialized messages.
    """
    schema = schema or message_definition(type_name)
    template = _encoder(type_name, schema)(_nested(dict(constants or {})))
    offsets, _ = MessageLayout(type_name, schema).offsets(template, columns)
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
    """Write a bag directory ``<name>/`` with the recorder's writer (:class:`ahis_sysid.bag.BagWriter`).

    Parameters
    ----------
    directory : str or pathlib.Path
        The bag directory to create (must not exist); its name is the bag name.
    topics : sequence of TopicSpec
        The channels (index into this list in ``messages``); QoS from ahis_common.topics.
    messages : sequence of (int, int, bytes)
        (topic index, log_time_ns, CDR bytes), in time order.
    truncate_at : float, optional
        If given, cut the .mcap file to this fraction of its length and
        remove metadata.yaml (a recorder killed mid-run).
    chunk_size : int
        MCAP chunk size [bytes].

    Returns
    -------
    pathlib.Path
        ``directory``.
    """
    from ahis_common import topics as topic_defs

    directory = Path(directory)
    bag_topics = []
    for t in topics:
        try:
            qos = topic_defs.by_name(t.topic).qos
        except KeyError:
            qos = topic_defs.STREAM_QOS
        bag_topics.append(BagTopic(t.topic, t.type_name, qos))
    writer = BagWriter(directory.parent, directory.name, bag_topics, chunk_size=chunk_size)
    names = [t.topic for t in topics]
    for ti, log_time, data in messages:
        writer.write(names[ti], data, log_time)
    writer.close()
    if truncate_at is not None:
        mcap_path = writer.file_path
        size = mcap_path.stat().st_size
        with open(mcap_path, "r+b") as fh:
            fh.truncate(int(size * truncate_at))
        (directory / "metadata.yaml").unlink()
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
    steps: list[StepMarker] = field(default_factory=list)   # log_time_ns = window end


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

    Parameters
    ----------
    num : sequence of float
        Numerator of G(s), highest power first (s in rad/s, model units).
    den : sequence of float
        Denominator of G(s), highest power first.
    steps : sequence of StepSpec
        The steps in order: a sine of ``amplitude`` (SI input unit) at ``frequency_hz`` [Hz],
        ``settle_s`` [s] of settling, then ``periods`` recorded periods.
    sample_period_s : float
        Tick Ts [s].
    input_scale : float
        Model input per SI input unit.
    output_scale : float
        Model output per SI output unit.
    noise_std : float
        Std of white noise added to the output (SI output unit); 0: none.
    seed : int
        Seed of the noise generator.
    start_ns : int
        Stamp of the first sample [ns].
    first_sequence : int
        Tick sequence number of the first sample.
    channel : str
        Excitation channel written into the step markers.

    Returns
    -------
    SteppedSineRun
        Samples at every tick (sequence, stamps [ns], excitation, response) and one StepMarker per step.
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
        end_ns = int(stamp[i0] + round(n * ts * 1e9))
        run.steps.append(StepMarker(kind="stepped_sine", channel=channel, run_name="synthetic",
                                    controller_mode="passive", first_sequence=int(seq[i0]),
                                    window_start_ns=int(stamp[i0]), window_end_ns=end_ns,
                                    frequencies_hz=(m["frequency_hz"],), log_time_ns=end_ns, **m))
    return run


def _time(ns: int) -> dict:
    return {"sec": int(ns // 1_000_000_000), "nanosec": int(ns % 1_000_000_000)}


def _spec(key: str) -> TopicSpec:
    t = topic(key)
    return TopicSpec(t.name, t.type_name)


def _marker_message(m: StepMarker, stamp_ns: int) -> dict[str, Any]:
    return {"header": {"stamp": _time(stamp_ns), "frame_id": ""}, "run_name": m.run_name, "kind": m.kind,
            "channel": m.channel, "step_index": m.step_index, "frequency_hz": m.frequency_hz,
            "amplitude": m.amplitude, "periods": m.periods,
            "window_start": _time(m.window_start_ns), "window_end": _time(m.window_end_ns),
            "first_sequence": m.first_sequence, "sample_count": m.sample_count,
            "controller_mode": m.controller_mode, "frequencies_hz": list(m.frequencies_hz)}


def write_run_bag(directory: str | Path, run: SteppedSineRun, *, channel: str = "disturbance",
                  extra_streams: bool = False, truncate_at: Optional[float] = None,
                  marker_delay_ns: int = 0) -> Path:
    """A bag of a simulated run, as the emulated rig would record it.

    disturbance channel: /rig/disturbance_command.roll_moment_nm (input = reference) and
    /sensors/lvdt.roll_angle_rad (output). motor_speed channel: /rig/motor_speed_command
    (motor_speed_rad_s = excitation_rad_s = the input) and the same output.
    ``extra_streams`` adds /rig/adc and /sensors/pressure (load for the benchmarks).
    Step markers go on the step-marker topic at the end of each window (+ ``marker_delay_ns``).

    Parameters
    ----------
    directory : str or pathlib.Path
        The bag directory to create.
    run : SteppedSineRun
        The simulated samples and step markers.
    channel : {'disturbance', 'motor_speed'}
        Which command topic carries the input (any value other than disturbance: motor speed).
    extra_streams : bool
        Also write the ADC and pressure streams.
    truncate_at : float, optional
        Cut the .mcap file to this fraction of its length and remove metadata.yaml.
    marker_delay_ns : int
        Delay of each step marker after its window's end [ns].

    Returns
    -------
    pathlib.Path
        ``directory``.
    """
    specs = [_spec("lvdt")]
    sec = (run.stamp_ns // 1_000_000_000).astype(np.int64)
    nsec = (run.stamp_ns % 1_000_000_000).astype(np.int64)
    hdr = {"header.stamp.sec": sec, "header.stamp.nanosec": nsec, "sequence": run.sequence}
    streams = [encode_series(specs[0].type_name,
                             {**hdr, "roll_angle_rad": run.response,
                              "left_displacement_m": -0.36 * run.response, "right_displacement_m": 0.36 * run.response},
                             {"valid": True, "header.frame_id": ""})]
    if channel == "disturbance":
        specs.append(_spec("disturbance_command"))
        streams.append(encode_series(specs[-1].type_name, {**hdr, "roll_moment_nm": run.excitation},
                                     {"profile": "sine", "header.frame_id": ""}))
    else:
        specs.append(_spec("motor_command"))
        streams.append(encode_series(specs[-1].type_name,
                                     {**hdr, "motor_speed_rad_s": run.excitation, "excitation_rad_s": run.excitation},
                                     {"header.frame_id": ""}))
    if extra_streams:
        specs.append(_spec("adc"))
        streams.append(encode_series(specs[-1].type_name,
                                     {**hdr, "lvdt_left_v": run.response, "lvdt_right_v": -run.response},
                                     {"header.frame_id": "", "pressure_left_v": 2.0, "pressure_right_v": 2.0,
                                      "saturated_channels": 0}))
        specs.append(_spec("pressure"))
        streams.append(encode_series(specs[-1].type_name, {**hdr, "differential_pa": run.response},
                                     {"header.frame_id": "", "left_pa": 1e6, "right_pa": 1e6, "valid": True}))
    marker_index = len(specs)
    specs.append(_spec("step_marker"))
    enc = _encoder(specs[-1].type_name)
    events: list[tuple[int, int, int, bytes]] = []
    for ti, rows in enumerate(streams):
        for j, data in enumerate(rows):
            events.append((int(run.stamp_ns[j]), ti, j, data))
    for m in run.steps:
        t = m.window_end_ns + marker_delay_ns
        events.append((t, marker_index, 10 ** 12, enc(_marker_message(m, t))))
    progress_index = len(specs)
    specs.append(_spec("sweep_progress"))
    penc = _encoder(specs[-1].type_name)
    t_start = int(run.stamp_ns[0]) if run.stamp_ns.size else 0
    events.append((t_start, progress_index, -1, penc({
        "header": {"stamp": _time(t_start), "frame_id": ""}, "run_name": "synthetic", "kind": "stepped_sine",
        "state": "starting", "channel": channel, "step_index": 0, "step_count": len(run.steps),
        "frequency_hz": 0.0, "amplitude": 0.0, "percent": 0.0, "elapsed_s": 0.0, "eta_s": 0.0,
        "bag_path": "", "message": ""})))
    events.sort(key=lambda e: (e[0], e[2], e[1]))
    return write_bag(directory, specs, [(ti, t, data) for t, ti, _j, data in events], truncate_at=truncate_at)


# ---------------------------------------------------------------- FRFs with the sensor chain's noise

def lvdt_roll_chain(roll_rad: np.ndarray, rng: np.random.Generator, sensor_config=None) -> np.ndarray:
    """Roll angle [rad] as the sensor chain measures it: both LVDTs, noise, 12-bit ADC, calibration.

    The emulated chain of ``ahis_plant_sim.core.sensors`` (RIG.md §9) on whole arrays: the body's
    roll moves the LVDTs by ∓s·φ, each reads V = inverse calibration + white noise of the
    configured σ_V, quantised to the ADC's LSB over its range, and the roll is computed back
    from the calibrated displacements. The scalar per-tick :class:`SensorChain` does the same
    one sample at a time (too slow for hundreds of synthetic FRFs); the configuration,
    calibrations and ranges are the chain's own.

    Parameters
    ----------
    roll_rad : numpy.ndarray
        (N,) true roll angle φ [rad].
    rng : numpy.random.Generator
        Source of the voltage noise.
    sensor_config : SensorConfig, optional
        The chain's configuration; default ``SensorConfig()``.

    Returns
    -------
    numpy.ndarray
        (N,) measured roll angle [rad].
    """
    from ahis_plant_sim.core.sensors import SensorConfig
    c = sensor_config or SensorConfig()
    sigma = c.noise_sigmas_v()[0]
    s = c.lvdt_half_spacing_m
    lo, lsb, top = c.lvdt_range.low_v, c.lvdt_range.lsb_v, 2 ** c.lvdt_range.bits - 1
    readings = []
    for x in (-s * roll_rad, s * roll_rad):
        v = (c.lvdt_voltage(0.0) + (c.lvdt_voltage(1e-3) - c.lvdt_voltage(0.0)) * 1e3 * x
             + rng.normal(0.0, sigma, x.size))
        code = np.clip(np.rint((v - lo) / lsb), 0, top)
        readings.append((c.lvdt_displacement(0.0) + (c.lvdt_displacement(1.0) - c.lvdt_displacement(0.0))
                         * (lo + code * lsb)))
    return (readings[1] - readings[0]) / (2.0 * s)


def synthetic_frf(num: Sequence[float], den: Sequence[float], freqs_hz: Sequence[float], *,
                  output_peak_mrad: float = 3.0, periods: int = 4, seed: int = 0,
                  sample_period_s: float = 1e-3, sensor_config=None):
    """FRF table of a known model G(s) (output in mrad), measured as a stepped sine would be.

    Each step: the steady-state sine response of G to an input of the amplitude that makes
    the largest output amplitude ``output_peak_mrad`` (the demo's roll sweeps reach a few
    mrad), ``periods`` whole periods sampled at ``sample_period_s``, the output through the
    LVDT chain (:func:`lvdt_roll_chain`), then :func:`ahis_sysid.core.frf.extract_step` — so
    the points carry the chain's noise and quantisation and their std columns are estimated
    exactly as from a bag.

    Parameters
    ----------
    num : sequence of float
        Numerator of G(s), highest power first (s in rad/s, output in mrad).
    den : sequence of float
        Denominator of G(s), highest power first.
    freqs_hz : sequence of float
        Frequencies [Hz], each moved to the nearest one with a whole number of samples per period.
    output_peak_mrad : float
        Largest output amplitude over the frequencies [mrad].
    periods : int
        Whole periods per step.
    seed : int
        Seed of the sensor noise.
    sample_period_s : float
        Ts [s].
    sensor_config : SensorConfig, optional
        The LVDT chain's configuration; default ``SensorConfig()``.

    Returns
    -------
    FrfTable
        The measured points, sorted by frequency.
    """
    from ahis_sysid.core.frf import extract_step, table_from_steps
    rng = np.random.default_rng(seed)
    # whole samples per period, as the sweep manager picks its frequencies (no leakage)
    f = 1.0 / (np.rint(1.0 / (np.asarray(freqs_hz, dtype=float) * sample_period_s)) * sample_period_s)
    s = 2j * math.pi * f
    G = np.polyval(num, s) / np.polyval(den, s)
    amplitude = output_peak_mrad / float(np.max(np.abs(G)))
    points = []
    for i, (fi, gi) in enumerate(zip(f, G)):
        n = int(round(periods / (fi * sample_period_s)))
        t = np.arange(n) * sample_period_s
        u = amplitude * np.sin(2 * math.pi * fi * t)
        y_mrad = amplitude * abs(gi) * np.sin(2 * math.pi * fi * t + np.angle(gi))
        y_meas = lvdt_roll_chain(y_mrad * 1e-3, rng, sensor_config) * 1e3
        points.append(extract_step(y_meas, u, sample_period_s, frequencies_hz=[fi], step_index=i))
    return table_from_steps(points)
