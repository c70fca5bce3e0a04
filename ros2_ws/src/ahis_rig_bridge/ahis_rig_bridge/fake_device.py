"""A fake rig microcontroller on a pseudo-terminal, for tests and for running the graph without hardware.

It plays the firmware of docs/RIG_BRIDGE_PROTOCOL.md: every 1 ms it samples the
emulated rig (four transducer voltages → 12-bit counts through the conditioning
amplifiers), sends an ADC frame, and applies the latest command frame it
decoded (DAC counts → motor speed and roll moment), with the firmware's own
command watchdog (no valid command frame for ``watchdog_s`` → zero speed).

The bridge opens ``link_path``, a symlink to the pty's slave (re-pointed on
every re-plug, like a udev name). Faults on demand: corrupted bytes, partial
frames, sequence gaps, an unplug (close the pty and remove the link, or just
stop streaming) and a re-plug.

Console script::

    fake_device --link /tmp/ahis_rig_tty [--config rig_bridge.yaml] [--rate 1000]

then type (or pipe) commands on stdin, or write them to the ``--control``
named pipe: ``corrupt N``, ``partial N``, ``gap N``, ``unplug`` (close the
pty, remove the link), ``mute`` (stop streaming, keep the pty), ``replug``,
``stats``, ``quit``. ``--stats FILE`` keeps a JSON copy of the device's
statistics (frames sent, commands applied, the motor speed it applies).
"""
from __future__ import annotations

import argparse
import math
import os
import select
import sys
import threading
import time
import tty
from dataclasses import dataclass, field
from pathlib import Path

from ahis_common.paths import config_dir
from ahis_rig_bridge.core import framing as fr
from ahis_rig_bridge.core.scaling import RigScaling


@dataclass
class DeviceStats:
    frames_sent: int = 0
    frames_dropped_tx: int = 0        # pty buffer full (nobody reading)
    corrupted_sent: int = 0
    partial_sent: int = 0
    gaps_made: int = 0
    sequences_skipped: int = 0
    commands_applied: int = 0
    watchdog_zeroed_ticks: int = 0
    plugs: int = 0
    late_ticks: int = 0
    lockstep_timeouts: int = 0
    last_motor_dac: int | None = None
    last_disturbance_dac: int | None = None
    last_command_flags: int = 0
    last_command_sequence: int | None = None
    motor_speed_rad_s: float = 0.0
    roll_moment_nm: float = 0.0

    def as_dict(self) -> dict:
        return dict(self.__dict__)


class FakeDevice:
    """The fake microcontroller. ``start()`` runs it in a thread; the inject/unplug methods are thread-safe."""

    def __init__(self, link_path: str | Path, scaling: RigScaling, model=None, rate_hz: float = 1000.0,
                 n_channels: int = 4, watchdog_s: float = fr.DEVICE_WATCHDOG_S, lockstep_timeout_s: float = 0.0):
        if model is None:
            from ahis_rig_bridge.core.model import make_model
            model = make_model("identified", dt=1.0 / rate_hz)
        if not fr.MIN_CHANNELS <= n_channels <= fr.MAX_CHANNELS:
            raise ValueError(f"n_channels must be {fr.MIN_CHANNELS}..{fr.MAX_CHANNELS}, got {n_channels}")
        self.link_path = Path(link_path)
        self.scaling = scaling
        self.model = model
        self.period_s = 1.0 / rate_hz
        self.n_channels = n_channels
        self.watchdog_s = watchdog_s
        self.lockstep_timeout_s = lockstep_timeout_s
        """> 0: lockstep (emulated time): after frame k, wait this long for the command answering k."""
        self.stats = DeviceStats()
        self.decoder = fr.StreamDecoder(expect=fr.COMMAND_FRAME)
        self._lock = threading.Lock()
        self._corrupt = 0
        self._partial = 0
        self._gap = 0
        self._muted = False
        self._master: int | None = None
        self._slave: int | None = None
        self.slave_path: str | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._seq = 0
        self._last_cmd_time: float | None = None
        self._tx_overflow = False
        self._motor_dac = scaling.motor_drive.zero_counts()
        self._dist_dac = scaling.disturbance.zero_counts()
        self._enable = False
        self.on_sent = None        # optional hooks for benchmarks: on_sent(sequence, time_ns)
        self.on_command = None     # on_command(CommandFrameData, time_ns)

    # --- the pty ------------------------------------------------------------
    def plug(self) -> str:
        """Create a pty pair and point ``link_path`` at its slave. Returns the slave path."""
        with self._lock:
            if self._master is not None:
                return self.slave_path or ""
            master, slave = os.openpty()
            tty.setraw(slave)           # no echo, no line discipline: a raw serial line
            tty.setraw(master)
            os.set_blocking(master, False)
            self._master, self._slave = master, slave
            self.slave_path = os.ttyname(slave)
            tmp = self.link_path.with_name(self.link_path.name + ".tmp")
            tmp.unlink(missing_ok=True)
            os.symlink(self.slave_path, tmp)
            os.replace(tmp, self.link_path)
            self.decoder.flush()
            self._muted = False
            self._last_cmd_time = None
            self.stats.plugs += 1
            return self.slave_path

    def unplug(self, close: bool = True) -> None:
        """Pull the cable: close the pty and remove the link (``close``), or only stop streaming."""
        with self._lock:
            if not close:
                self._muted = True
                return
            self.link_path.unlink(missing_ok=True)
            for fd in (self._master, self._slave):
                if fd is not None:
                    try:
                        os.close(fd)
                    except OSError:
                        pass
            self._master = self._slave = None

    def replug(self) -> str:
        with self._lock:
            muted_only = self._master is not None
            if muted_only:
                self._muted = False
                return self.slave_path or ""
        return self.plug()

    # --- faults ---------------------------------------------------------------
    def inject_corrupt(self, n: int = 1) -> None:
        """Flip one payload byte in each of the next ``n`` frames (their CRC fails)."""
        with self._lock:
            self._corrupt += n

    def inject_partial(self, n: int = 1) -> None:
        """Send only the first half of each of the next ``n`` frames."""
        with self._lock:
            self._partial += n

    def inject_gap(self, n: int = 1) -> None:
        """Skip ``n`` sequence numbers (frames never sent)."""
        with self._lock:
            self._gap += n

    # --- running --------------------------------------------------------------
    def start(self) -> "FakeDevice":
        if self._master is None:
            self.plug()
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="fake_device", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self.unplug(close=True)

    def __enter__(self) -> "FakeDevice":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def _run(self) -> None:
        if self.lockstep_timeout_s > 0:
            while not self._stop.is_set():
                self.tick_lockstep()
            return
        t0 = time.monotonic()
        k = 0
        while not self._stop.is_set():
            due = t0 + k * self.period_s
            now = time.monotonic()
            if due > now:
                time.sleep(min(due - now, 0.01))
                continue
            if now - due > 0.2:           # far behind (machine loaded): re-anchor, keep sequence continuous
                self.stats.late_ticks += 1
                t0 = now - k * self.period_s
            self.tick(now)
            k += 1

    def tick(self, now: float | None = None) -> None:
        """One timer interrupt: read commands, apply DACs, sample, send a frame (realtime)."""
        now = time.monotonic() if now is None else now
        with self._lock:
            self._read_commands(self._master, now)
            motor, moment, watchdog = self._applied(now)
            volts = self.model.step(motor, moment)     # sample at t_k, then advance over [t_k, t_k+1)
            self._send(volts, watchdog)

    def tick_lockstep(self) -> bool:
        """Lockstep tick: sample and send frame k, wait for the command answering k, advance.

        Emulated time, like the plant's lockstep mode (ARCHITECTURE.md): the
        commands with sequence k are applied over [t_k, t_k+1). Returns False
        when the wait timed out (counted in ``lockstep_timeouts``; last value held).
        """
        with self._lock:
            k = self._seq
            volts = self.model.sample()
            self._send(volts, self._last_cmd_time is None)
            master = self._master
        got = False
        deadline = time.monotonic() + self.lockstep_timeout_s
        while not self._stop.is_set() and master is not None and not self._muted:
            with self._lock:
                self._read_commands(self._master, time.monotonic())
                seq = self.stats.last_command_sequence
            if seq is not None and seq >= k:
                got = True
                break
            if time.monotonic() > deadline:
                break
            try:
                select.select([master], [], [], 0.002)
            except (OSError, ValueError):
                break
        if not got:
            self.stats.lockstep_timeouts += 1
            if master is None or self._muted:
                time.sleep(self.period_s)
        with self._lock:
            now = time.monotonic()
            if got:
                self._last_cmd_time = now
            motor, moment, _ = self._applied(now)
            self.model.advance(motor, moment)
        return got

    def _applied(self, now: float) -> tuple[float, float, bool]:
        """(motor speed, roll moment, watchdog) the DACs give now (device watchdog applied)."""
        watchdog = self._last_cmd_time is None or now - self._last_cmd_time > self.watchdog_s
        if watchdog:
            self._motor_dac = self.scaling.motor_drive.zero_counts()
            self._dist_dac = self.scaling.disturbance.zero_counts()
            self.stats.watchdog_zeroed_ticks += 1
        motor = self.scaling.motor_drive.to_si(self._motor_dac) if (self._enable and not watchdog) else 0.0
        moment = self.scaling.disturbance.to_si(self._dist_dac)
        if abs(motor) < self.scaling.motor_drive.si_per_count / 2:
            motor = 0.0
        if abs(moment) < self.scaling.disturbance.si_per_count / 2:
            moment = 0.0
        self.stats.motor_speed_rad_s, self.stats.roll_moment_nm = motor, moment
        return motor, moment, watchdog

    def _send(self, volts, watchdog: bool) -> None:
        """Frame the sample as sequence k (k always advances; faults applied here)."""
        master = self._master
        counts, _sat = self.scaling.inputs.to_counts(volts)
        counts += [2048] * (self.n_channels - len(counts))
        seq = self._seq
        self._seq += 1
        if self._gap:
            self._gap -= 1
            self.stats.sequences_skipped += 1
            if self._gap == 0:
                self.stats.gaps_made += 1
            return
        if master is None or self._muted:
            return
        flags = (fr.DEV_FLAG_COMMAND_WATCHDOG if watchdog else 0) | (fr.DEV_FLAG_TX_OVERFLOW if self._tx_overflow else 0)
        data = bytearray(fr.encode_adc_frame(fr.AdcFrameData(sequence=seq, timestamp_us=int(seq * self.period_s * 1e6),
                                                               counts=tuple(counts), flags=flags)))
        if self._corrupt:
            self._corrupt -= 1
            data[fr.HEADER_SIZE + 6] ^= 0x5A   # a payload byte (timestamp): CRC must fail
            self.stats.corrupted_sent += 1
        elif self._partial:
            self._partial -= 1
            data = data[: len(data) // 2]
            self.stats.partial_sent += 1
        try:
            n = os.write(master, bytes(data))
            self._tx_overflow = False
            if n == len(data):
                self.stats.frames_sent += 1
                if self.on_sent is not None:
                    self.on_sent(seq, time.time_ns())
        except BlockingIOError:
            self.stats.frames_dropped_tx += 1
            self._tx_overflow = True
        except OSError:
            pass

    def _read_commands(self, master: int | None, now: float) -> None:
        if master is None:
            return
        try:
            data = os.read(master, 4096)
        except (BlockingIOError, OSError):
            return
        for cmd in self.decoder.feed(data):
            self._motor_dac = cmd.motor_speed_dac
            self._dist_dac = cmd.disturbance_dac
            self._enable = bool(cmd.flags & fr.CMD_FLAG_MOTOR_ENABLE) and not (cmd.flags & fr.CMD_FLAG_STOP)
            self._last_cmd_time = now
            self.stats.commands_applied += 1
            self.stats.last_motor_dac = cmd.motor_speed_dac
            self.stats.last_disturbance_dac = cmd.disturbance_dac
            self.stats.last_command_flags = cmd.flags
            self.stats.last_command_sequence = cmd.sequence
            if self.on_command is not None:
                self.on_command(cmd, time.time_ns())


def default_config_path() -> Path:
    return config_dir("ahis_rig_bridge") / "rig_bridge.yaml"


def _plant_sensors_file() -> str | None:
    path = config_dir("ahis_plant_sim") / "sensors.yaml"
    return str(path) if path.is_file() else None


def main(argv: list[str] | None = None) -> int:
    from ahis_common.paramfile import ParameterFileError
    from ahis_rig_bridge.config import load_bridge_config

    p = argparse.ArgumentParser(prog="fake_device", description=__doc__.split("\n\n")[0])
    p.add_argument("--link", required=True, help="symlink path the bridge opens (re-pointed on each re-plug)")
    p.add_argument("--config", default=None, help="rig_bridge.yaml for the amplifier scaling [installed one]")
    p.add_argument("--rate", type=float, default=1000.0, help="frames per second [1000]")
    p.add_argument("--channels", type=int, default=4, help="ADC channels per frame, 4..8 [4]")
    p.add_argument("--watchdog", type=float, default=fr.DEVICE_WATCHDOG_S,
                   help=f"device command watchdog [s] [{fr.DEVICE_WATCHDOG_S}]")
    p.add_argument("--model", choices=("identified", "physical"), default="identified",
                   help="emulated rig: the plant core's identified twin or physical model [identified]")
    p.add_argument("--seed", type=int, default=0, help="noise seed [0]")
    p.add_argument("--no-noise", action="store_true", help="switch the sensor noise off")
    p.add_argument("--sensors", default=None, help="the plant's sensors.yaml [the plant's installed one, if any]")
    p.add_argument("--control", default=None,
                   help="also take commands from this named pipe (created), e.g. echo unplug > PATH")
    p.add_argument("--stats", default=None, help="write the device statistics as JSON to this file every 0.1 s")
    p.add_argument("--lockstep", type=float, default=0.0, metavar="TIMEOUT_S",
                   help="emulated time: after frame k wait up to TIMEOUT_S for the command answering k "
                        "(like the plant's lockstep mode; for tests on a loaded machine) [0 = realtime]")
    p.add_argument("--timing", default=None,
                   help="record (sequence, wall ns) of every frame sent and command decoded; "
                        "written as .npz at exit (benchmarks)")
    args = p.parse_args(argv)
    try:
        cfg = load_bridge_config(args.config or default_config_path())
    except ParameterFileError as exc:
        print(f"fake_device: configuration error: {exc}", file=sys.stderr)
        return 2
    import json
    import signal

    from ahis_rig_bridge.core.model import make_model
    sensors = args.sensors or _plant_sensors_file()
    try:
        model = make_model(args.model, dt=1.0 / args.rate, seed=args.seed,
                           noise=False if args.no_noise else None, sensors_file=sensors)
    except (ParameterFileError, ValueError, ImportError) as exc:
        print(f"fake_device: cannot build the {args.model} model: {exc}", file=sys.stderr)
        return 2
    dev = FakeDevice(args.link, cfg.scaling, model,
                     rate_hz=args.rate, n_channels=args.channels, watchdog_s=args.watchdog,
                     lockstep_timeout_s=args.lockstep)
    done = threading.Event()

    def _term(_sig, _frm):
        done.set()

    signal.signal(signal.SIGTERM, _term)
    signal.signal(signal.SIGINT, _term)

    def handle(line: str) -> None:
        words = line.split()
        if not words:
            return
        cmd, n = words[0], int(words[1]) if len(words) > 1 and words[1].isdigit() else 1
        actions = {"corrupt": lambda: dev.inject_corrupt(n), "partial": lambda: dev.inject_partial(n),
                   "gap": lambda: dev.inject_gap(n), "unplug": lambda: dev.unplug(close=True),
                   "mute": lambda: dev.unplug(close=False), "replug": dev.replug, "stats": lambda: None,
                   "quit": done.set}
        if cmd not in actions:
            print(f"unknown command {cmd!r} ({', '.join(actions)})", flush=True)
            return
        actions[cmd]()
        print(f"ok {line.strip()}: {json.dumps(dev.stats.as_dict())}", flush=True)

    def read_lines(stream) -> None:
        for line in stream:
            handle(line)
            if done.is_set():
                return

    if args.control:
        ctl = Path(args.control)
        ctl.unlink(missing_ok=True)
        os.mkfifo(ctl)
        fd = os.open(ctl, os.O_RDWR)      # RDWR: no EOF when a writer closes
        threading.Thread(target=read_lines, args=(os.fdopen(fd, "r"),), daemon=True).start()
    threading.Thread(target=read_lines, args=(sys.stdin,), daemon=True).start()  # ends at once on /dev/null
    sent: list[tuple[int, int]] = []
    cmds: list[tuple[int, int]] = []
    if args.timing:
        dev.on_sent = lambda seq, t: sent.append((seq, t))
        dev.on_command = lambda cmd, t: cmds.append((cmd.sequence, t))
    dev.start()
    print(f"fake_device: streaming {args.rate:g} frames/s on {dev.slave_path} via {args.link}", flush=True)
    try:
        while not done.wait(0.1):
            if args.stats:
                tmp = Path(args.stats + ".tmp")
                tmp.write_text(json.dumps(dev.stats.as_dict()))
                os.replace(tmp, args.stats)
    finally:
        dev.stop()
        if args.control:
            Path(args.control).unlink(missing_ok=True)
        if args.timing:
            import numpy as np
            np.savez(args.timing, sent=np.array(sent, dtype=np.int64).reshape(-1, 2),
                     commands=np.array(cmds, dtype=np.int64).reshape(-1, 2))
    return 0

if __name__ == "__main__":
    sys.exit(main())
