"""The simulated analog front end of the host-built firmware: the emulated rig behind the board's converters.

The firmware's host build (``firmware/``, executable ``ahis_fw_host``) runs the
real firmware core on a pty; everything physical around the microcontroller is
simulated here, with the fake device's rig (:mod:`ahis_rig_bridge.core.model`,
the plant core's emulator and §9 sensor chain) and the bridge's amplifier
scaling (``rig_bridge.yaml``):

- ADC: per sample, the four transducer voltages at t_k through the input
  amplifiers to 12-bit counts (spare channels 4..7 read mid-scale), converted
  ``oversample`` times (the same voltage: the emulator has one value per tick);
- DACs: the two codes the firmware wrote at tick k, through the output amplifiers
  to a motor speed and a roll moment, held over [t_k, t_k+1) while the rig steps.

Only the hardware is here; sampling, framing, decoding, the command gate, the
watchdog and the limits are the firmware core's (C++), which is the point.
This process starts the firmware and talks to it over its stdin/stdout (the
link is described at the top of ``firmware/host/fw_host.cpp``)::

    python -m ahis_rig_bridge.analog_front_end --firmware firmware/build/host/ahis_fw_host \\
        --seed 5 -- --link /tmp/ahis_rig_tty [--lockstep 0.5] [--log fw.jsonl] [--stats fw.json]

then ``bin/ahis up --graph real -p rig_bridge.device=/tmp/ahis_rig_tty``.
"""
from __future__ import annotations

import argparse
import os
import signal
import struct
import subprocess
import sys
from pathlib import Path

from ahis_rig_bridge.core import framing as fr
from ahis_rig_bridge.core.scaling import RigScaling

SPARE_CHANNEL_COUNTS = 2048
"""Spare inputs (channels 4..7) read mid-scale, as the fake device sends them."""


class FrontEndError(RuntimeError):
    """The firmware process broke the front-end link (wrong message, early exit)."""


class AnalogFrontEnd:
    """Converters, amplifiers, drive and servo around the firmware, on the emulated rig.

    Parameters
    ----------
    scaling : RigScaling
        The conditioning amplifiers (rig_bridge.yaml), the same the bridge uses.
    model
        The rig: ``sample()`` → four transducer voltages [V] at t_k;
        ``advance(motor_speed_rad_s, roll_moment_nm)`` steps it over [t_k, t_k+1).
    """

    def __init__(self, scaling: RigScaling, model):
        self.scaling = scaling
        self.model = model
        self.n_channels = fr.MIN_CHANNELS
        self.oversample = 1
        self.period_us = 1000
        self.samples = 0
        self.motor_dac: int | None = None
        self.disturbance_dac: int | None = None
        self.motor_speed_rad_s = 0.0
        self.roll_moment_nm = 0.0

    def configure(self, n_channels: int, oversample: int, period_us: int) -> None:
        if not fr.MIN_CHANNELS <= n_channels <= fr.MAX_CHANNELS or not 1 <= oversample <= 16 or period_us <= 0:
            raise FrontEndError(f"firmware asked for {n_channels} channels × {oversample} conversions "
                                f"every {period_us} µs; the front end serves 4..8 × 1..16, period > 0")
        self.n_channels, self.oversample, self.period_us = n_channels, oversample, period_us

    def conversions(self) -> list[int]:
        """Converter words of one sample, sequence by sequence (``oversample`` × ``n_channels``)."""
        counts, _sat = self.scaling.inputs.to_counts(self.model.sample())
        counts += [SPARE_CHANNEL_COUNTS] * (self.n_channels - len(counts))
        self.samples += 1
        return counts * self.oversample

    def apply_dac(self, motor_dac: int, disturbance_dac: int) -> None:
        """The DAC codes of this tick → drive speed and roll moment, held while the rig steps one period."""
        md, dist = self.scaling.motor_drive, self.scaling.disturbance
        motor, moment = md.to_si(motor_dac), dist.to_si(disturbance_dac)
        # The drive's and the servo's offset trims: the zero code's half-count residue
        # (2048 vs 2047.5 counts) reads as zero, as the fake device assumes.
        if abs(motor) < md.si_per_count / 2:
            motor = 0.0
        if abs(moment) < dist.si_per_count / 2:
            moment = 0.0
        self.motor_dac, self.disturbance_dac = motor_dac, disturbance_dac
        self.motor_speed_rad_s, self.roll_moment_nm = motor, moment
        self.model.advance(motor, moment)


def _read_exact(fd: int, n: int) -> bytes:
    out = b""
    while len(out) < n:
        chunk = os.read(fd, n - len(out))
        if not chunk:
            raise EOFError
        out += chunk
    return out


def serve(front_end: AnalogFrontEnd, from_fw: int, to_fw: int) -> None:
    """Answer the firmware's messages until it closes the link (EOF).

    After the hello and after each tick's DAC codes the front end sends the next
    sample's converter words at once, so they wait in the pipe for the next tick.
    """
    def send_sample() -> None:
        words = front_end.conversions()
        os.write(to_fw, struct.pack(f"<{len(words)}H", *words))

    while True:
        try:
            op = _read_exact(from_fw, 1)
            if op == b"D":
                motor, dist = struct.unpack("<HH", _read_exact(from_fw, 4))
                front_end.apply_dac(motor, dist)
                send_sample()
            elif op == b"H":
                n, os_, period = struct.unpack("<BBI", _read_exact(from_fw, 6))
                front_end.configure(n, os_, period)
                os.write(to_fw, b"h")
                send_sample()
            else:
                raise FrontEndError(f"unknown message {op!r} from the firmware")
        except (EOFError, BrokenPipeError):
            return


def default_firmware_path() -> Path:
    """``$AHIS_FIRMWARE_HOST``, else the source tree's CMake build (firmware/build/host/ahis_fw_host)."""
    env = os.environ.get("AHIS_FIRMWARE_HOST")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[4] / "firmware" / "build" / "host" / "ahis_fw_host"


def main(argv: list[str] | None = None) -> int:
    from ahis_common.paramfile import ParameterFileError
    from ahis_rig_bridge.config import load_bridge_config
    from ahis_rig_bridge.core.model import make_model
    from ahis_rig_bridge.fake_device import _plant_sensors_file, default_config_path

    argv = list(sys.argv[1:] if argv is None else argv)
    fw_args: list[str] = []
    if "--" in argv:
        i = argv.index("--")
        argv, fw_args = argv[:i], argv[i + 1:]
    p = argparse.ArgumentParser(prog="analog_front_end", description=__doc__.split("\n\n")[0],
                                epilog="Arguments after -- go to the firmware (ahis_fw_host --link PATH ...).")
    p.add_argument("--firmware", type=Path, default=None,
                   help="the host-built firmware [$AHIS_FIRMWARE_HOST or firmware/build/host/ahis_fw_host]")
    p.add_argument("--config", default=None, help="rig_bridge.yaml for the amplifier scaling [installed one]")
    p.add_argument("--model", choices=("identified", "physical"), default="identified",
                   help="emulated rig: the plant core's identified twin or physical model [identified]")
    p.add_argument("--seed", type=int, default=0, help="noise seed [0]")
    p.add_argument("--no-noise", action="store_true", help="switch the sensor noise off")
    p.add_argument("--sensors", default=None, help="the plant's sensors.yaml [the plant's installed one, if any]")
    args = p.parse_args(argv)
    firmware = args.firmware or default_firmware_path()
    if not os.access(firmware, os.X_OK):
        print(f"analog_front_end: firmware {firmware} not found or not executable; build it with "
              f"'cmake -S firmware -B firmware/build/host && cmake --build firmware/build/host'", file=sys.stderr)
        return 2
    try:
        cfg = load_bridge_config(args.config or default_config_path())
        model = make_model(args.model, seed=args.seed, noise=False if args.no_noise else None,
                           sensors_file=args.sensors or _plant_sensors_file())
    except (ParameterFileError, ValueError, ImportError) as exc:
        print(f"analog_front_end: {exc}", file=sys.stderr)
        return 2
    front_end = AnalogFrontEnd(cfg.scaling, model)
    proc = subprocess.Popen([str(firmware), *fw_args], stdin=subprocess.PIPE, stdout=subprocess.PIPE, bufsize=0)

    def _stop(_sig, _frm):
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)   # the firmware removes its link and closes the front-end pipe

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    try:
        serve(front_end, proc.stdout.fileno(), proc.stdin.fileno())
    except FrontEndError as exc:
        print(f"analog_front_end: {exc}", file=sys.stderr)
        proc.terminate()
    finally:
        try:
            rc = proc.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            rc = proc.wait()
    return 0 if rc in (0, -signal.SIGTERM) else rc


if __name__ == "__main__":
    sys.exit(main())
