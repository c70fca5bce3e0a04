"""rig_bridge: the physical rig's stand-in for the plant node, over the microcontroller's serial link.

Topic contract = the plant's (ARCHITECTURE.md): publishes ``adc`` (AdcFrame,
one per device frame, ``sequence`` = the device's sample counter, stamp = the
device's sample time on the host clock); consumes ``motor_command`` and
``disturbance_command`` and writes command frames; obeys a tripped
``safety_status`` and a command watchdog by writing zero motor speed.

Link loss (no valid frame for ``link_timeout_s``, EOF/EIO, or the tty node
disappears) → zero outputs, latched, an ERROR on ``/diagnostics`` and in the
log with the reason. The bridge keeps trying to reopen the tty; when frames
come back, AdcFrames flow again, but the motor stays at zero until a deliberate
reset: ``/rig_bridge/reset_link_stop`` (std_srvs/Trigger) or the operator's
safety reset (SafetyStatus tripped → not tripped after the loss). The bridge
never re-arms anything.

Parameters: :data:`PARAMETERS`, declared (``ros2 param describe /rig_bridge NAME``); the installed
rig_bridge.yaml holds their defaults, a ``--params-file`` or ``-p`` sets them.
"""
from __future__ import annotations

import threading
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

from ahis_common.paramfile import Field
from ahis_common.paths import config_dir
from ahis_common.ros import (publisher, run_node, service_server, set_loop_process_priority,
                              set_loop_thread_priority, stamp_from_ns, subscription)
from ahis_common.ros_parameters import load_node_configuration
from ahis_common.scheduling import PRIORITY_BOUNDS, quick_gil_handover
from ahis_common.topics import topic

from ahis_rig_bridge.config import SCHEMA, SECTION, bridge_config
from ahis_rig_bridge.core import framing as fr
from ahis_rig_bridge.core.clock import DeviceClock
from ahis_rig_bridge.core.gate import CommandGate
from ahis_rig_bridge.core.link import LinkLost, SerialLink

READ_TIMEOUT_S = 0.005
PRESENCE_CHECK_S = 0.05
KEEPALIVE_S = 0.01
"""Without new commands, the gate's output is rewritten this often: keeps the device's 50 ms
watchdog fed and carries the host's own watchdog/trip/latch decisions to the device."""

PARAMETERS = {
    **SCHEMA,
    "stamp_source": Field("str", required=False, default="host", choices=("host", "device"),
                          doc="AdcFrame stamps: host = the device's sample time on the host clock; "
                              "device = the device's own time since its start (a lockstep device's k*Ts)"),
    "pair_commands": Field("bool", required=False, default=False,
                           doc="a command frame carries the older of the motor and roll-moment commands' sequences "
                               "(for a lockstep device: both commands of a sample applied together; real time: off)"),
    "tick_priority": Field("int", required=False, default=50, bounds=PRIORITY_BOUNDS,
                           doc="composed layout: SCHED_FIFO priority of the I/O thread, which runs the loop (the "
                               "executor thread gets one less, DDS's threads five less; above the safety monitor's); 0 = normal scheduling"),
}
"""The bridge's parameters: rig_bridge.yaml's and three of the node's own (ahis_common.ros_parameters:
typed, read-only)."""


class RigBridge(Node):
    def __init__(self, **node_options) -> None:
        """``node_options``: rclpy Node keywords (a container passes ``cli_args``, ``use_global_arguments``)."""
        super().__init__("rig_bridge", **node_options)
        quick_gil_handover()
        conf = load_node_configuration(self, PARAMETERS, config_dir("ahis_rig_bridge") / "rig_bridge.yaml", SECTION)
        params = conf.values
        self.cfg = bridge_config(params, conf.source)
        self.stamp_source = params["stamp_source"]
        self.tick_priority = params["tick_priority"]
        self.device = self.cfg.device
        self.scaling = self.cfg.scaling
        self.gate = CommandGate(self.cfg.command_timeout_s, pair_commands=params["pair_commands"])
        self.decoder = fr.StreamDecoder(expect=fr.ADC_FRAME)
        self.link = SerialLink(self.device, self.cfg.baud)
        self.clock = DeviceClock(self.cfg.stamp_resync_s)
        self._lock = threading.RLock()
        self.state = "disconnected"            # disconnected | connecting | up | lost
        self.state_reason = "not opened yet"
        self.link_losses = 0
        self.reconnects = 0
        self.commands_written = 0
        self.command_write_drops = 0
        self._last_write = 0.0
        self._written_seq = -1                 # the last command frame's sequence (pair_commands: write each once)
        self._last_frame_mono = 0.0
        self._seq_epoch = 0
        self._last_dev_seq: int | None = None
        self._last_open_error = ""
        self.device_flags = 0                  # the last ADC frame's flags (device watchdog, fault latched, ...)
        self._adc_msg = topic("adc").msg_class
        self._pub_adc = publisher(self, "adc")
        self._pub_diag = publisher(self, "diagnostics")
        subscription(self, "motor_command", self._on_motor)
        subscription(self, "disturbance_command", self._on_disturbance)
        subscription(self, "safety_status", self._on_safety)
        service_server(self, "bridge_reset", self._on_reset)
        self.create_timer(self.cfg.status_period_s, self._publish_status)
        self._running = True
        set_loop_process_priority(self, self.tick_priority)    # this (the executor's) thread and DDS's
        self._thread = threading.Thread(target=self._io_loop, name="rig_bridge_io", daemon=True)
        self._thread.start()
        self.get_logger().info(f"rig bridge on {self.device} ({self.cfg.baud} baud)")

    # --- command side ---------------------------------------------------------
    def _on_motor(self, msg) -> None:
        with self._lock:
            err = self.gate.motor_command(float(msg.motor_speed_rad_s), int(msg.sequence), time.monotonic())
            if err is None:
                self._write_command(new_only=self.gate.pair_commands)
        if err:
            self.get_logger().error(err, throttle_duration_sec=1.0)

    def _on_disturbance(self, msg) -> None:
        with self._lock:
            err = self.gate.disturbance_command(float(msg.roll_moment_nm), time.monotonic(), int(msg.sequence))
            if err is None:   # the roll moment reaches the device at its next tick too
                self._write_command(new_only=self.gate.pair_commands)
        if err:
            self.get_logger().error(err, throttle_duration_sec=1.0)

    def _on_safety(self, msg) -> None:
        with self._lock:
            was = self.gate.tripped
            cleared = self.gate.safety_status(bool(msg.tripped), str(msg.trip_reason))
            self._write_command()
        if msg.tripped and not was:
            self.get_logger().warn(f"safety tripped ({msg.trip_reason}): motor speed held at zero")
        if cleared:
            self.get_logger().warn("safety reset after the link loss: link stop cleared (motor follows commands again)")
            self._publish_status()

    def _on_reset(self, request, response):
        with self._lock:
            ok, text = self.gate.reset_link_stop()
        response.success, response.message = ok, text
        (self.get_logger().warn if ok else self.get_logger().error)(f"reset_link_stop: {text}")
        self._publish_status()
        return response

    def _write_command(self, new_only: bool = False) -> None:
        """Write the gate's output as a command frame (caller holds the lock); ``new_only``: only
        when its sequence is newer than the last frame's (paired commands: once both have come)."""
        if not self.link.is_open:
            return
        now = time.monotonic()
        out = self.gate.output(now)
        if new_only and out.sequence <= self._written_seq:
            return
        self._written_seq = out.sequence
        md, _ = self.scaling.motor_drive.to_counts(out.motor_speed_rad_s)
        dd, _ = self.scaling.disturbance.to_counts(out.roll_moment_nm)
        flags = (fr.CMD_FLAG_MOTOR_ENABLE if out.motor_enabled else 0) | (fr.CMD_FLAG_STOP if out.stop else 0)
        data = fr.encode_command_frame(fr.CommandFrameData(sequence=out.sequence, motor_speed_dac=md,
                                                           disturbance_dac=dd, flags=flags))
        try:
            if self.link.write(data):
                self.commands_written += 1
            else:
                self.command_write_drops += 1
        except LinkLost:
            pass  # the I/O loop sees it on its next read
        self._last_write = now

    # --- link side --------------------------------------------------------------
    def _io_loop(self) -> None:
        # each frame runs the composed loop (sensors, compensator, command write) in this thread
        set_loop_thread_priority(self, self.tick_priority)
        last_presence = 0.0
        while self._running:
            if not self.link.is_open:
                if not self._try_open():
                    self._sleep(self.cfg.reconnect_period_s)
                    continue
            try:
                data = self.link.read(READ_TIMEOUT_S)
                now = time.monotonic()
                if data:
                    frames = self.decoder.feed(data)
                    if frames:
                        self._on_frames(frames, now)
                if now - last_presence > PRESENCE_CHECK_S:
                    last_presence = now
                    self.link.check_present()
                if self.state == "up" and now - self._last_frame_mono > self.cfg.link_timeout_s:
                    raise LinkLost(f"no valid frame from {self.device} for "
                                   f"{now - self._last_frame_mono:.3f} s (timeout {self.cfg.link_timeout_s} s)")
                with self._lock:
                    # keep the device's watchdog fed and apply the host's watchdog/trip decisions
                    if now - self._last_write > KEEPALIVE_S:
                        self._write_command()
            except LinkLost as exc:
                self._on_link_lost(str(exc))
            except Exception as exc:  # noqa: BLE001 - the I/O thread must not die silently
                self.get_logger().error(f"rig bridge I/O error: {exc!r}", throttle_duration_sec=1.0)

    def _try_open(self) -> bool:
        try:
            with self._lock:
                self.link.open()
        except LinkLost as exc:
            text = str(exc)
            if text != self._last_open_error:
                self._last_open_error = text
                self.get_logger().error(f"link down: {text}; retrying every {self.cfg.reconnect_period_s} s")
                self.state_reason = text
                self._publish_status()
            return False
        self._last_open_error = ""
        self.decoder.flush()
        self.decoder.restart_sequence()
        self.clock.reset()
        self._written_seq = -1
        self._last_dev_seq = None
        self.state = "connecting"
        self.state_reason = f"{self.device} opened, waiting for frames"
        self.get_logger().info(self.state_reason)
        self._last_frame_mono = time.monotonic()
        return True

    def _on_frames(self, frames, now: float) -> None:
        if self.stamp_source == "device":
            stamps = [self.clock.device_ns(f.timestamp_us) for f in frames]
        else:
            stamps = self.clock.stamps_ns([f.timestamp_us for f in frames], time.time_ns())
        for f, stamp in zip(frames, stamps):
            msg = self._adc_msg()
            msg.header.stamp = stamp_from_ns(stamp)
            msg.header.frame_id = "rig"
            msg.sequence = self._unwrap_sequence(f.sequence)
            volts, sat = self.scaling.inputs.to_volts(f.counts)
            msg.lvdt_left_v, msg.lvdt_right_v, msg.pressure_left_v, msg.pressure_right_v = volts
            msg.saturated_channels = sat
            self._pub_adc.publish(msg)
        self._last_frame_mono = now
        fault_was = self.device_flags & fr.DEV_FLAG_FAULT_LATCHED
        self.device_flags = frames[-1].flags
        if self.device_flags & fr.DEV_FLAG_FAULT_LATCHED and not fault_was:
            self.get_logger().error("DEVICE FAULT LATCHED: the board's own limits stopped both outputs "
                                    "(its amplifier settings disagree with rig_bridge.yaml?); reset the board")
            self._publish_status()
        if self.state != "up":
            with self._lock:
                self.gate.link_restored()
                latched = self.gate.link_stop_latched
            was = self.state
            self.state = "up"
            if was in ("lost", "connecting") and latched:
                self.reconnects += 1
                self.state_reason = ("link restored; outputs held at zero until a deliberate reset "
                                     "(/rig_bridge/reset_link_stop or a safety reset)")
                self.get_logger().warn(f"{self.device}: {self.state_reason}")
            else:
                self.state_reason = "frames flowing"
                self.get_logger().info(f"{self.device}: link up, frames flowing")
            self._publish_status()

    def _unwrap_sequence(self, seq: int) -> int:
        last = self._last_dev_seq
        if last is not None and seq < last and last - seq > (1 << 31):
            self._seq_epoch += 1
        self._last_dev_seq = seq
        return self._seq_epoch * fr.SEQUENCE_MODULUS + seq

    def _on_link_lost(self, reason: str) -> None:
        with self._lock:
            was_up = self.state in ("up", "connecting")
            self.gate.link_lost(reason)
            self._write_command()          # best effort: zero speed + STOP (the device's own watchdog backs it)
            self.link.close()
        self.decoder.flush()
        self.link_losses += 1
        self.state = "lost"
        self.state_reason = f"LINK LOST: {reason}; motor speed and disturbance zeroed (safety stop)"
        if was_up:
            self.get_logger().error(self.state_reason)
        self._publish_status()

    def _sleep(self, s: float) -> None:
        end = time.monotonic() + s
        while self._running and time.monotonic() < end:
            time.sleep(0.02)

    # --- status -------------------------------------------------------------------
    def status(self) -> DiagnosticStatus:
        with self._lock:
            out = self.gate.output(time.monotonic())
            latched, gate = self.gate.link_stop_latched, self.gate
        st = DiagnosticStatus()
        st.name = "rig_bridge: link"
        st.hardware_id = self.device
        device_fault = bool(self.device_flags & fr.DEV_FLAG_FAULT_LATCHED)
        if self.state != "up" or latched or device_fault:
            st.level = DiagnosticStatus.ERROR
        elif out.reasons:
            st.level = DiagnosticStatus.WARN
        else:
            st.level = DiagnosticStatus.OK
        st.message = self.state_reason if self.state != "up" or latched else (
            "frames flowing; motor held at zero: " + "; ".join(out.reasons) if out.reasons else "frames flowing")
        if device_fault:
            st.message = "DEVICE FAULT LATCHED (board limits; outputs at zero until the board is reset); " + st.message
        values = {"state": self.state, "link_stop_latched": str(latched).lower(),
                  "link_stop_reason": gate.link_stop_reason, "motor_enabled": str(out.motor_enabled).lower(),
                  "hold_reasons": "; ".join(out.reasons), "link_losses": self.link_losses,
                  "reconnects": self.reconnects, "commands_written": self.commands_written,
                  "command_write_drops": self.command_write_drops, "rejected_commands": gate.rejected_commands,
                  "clamped_commands": gate.clamped_commands, "stamp_resyncs": self.clock.resyncs,
                  "device_flags": self.device_flags, "device_fault_latched": str(device_fault).lower(),
                  "device_watchdog": str(bool(self.device_flags & fr.DEV_FLAG_COMMAND_WATCHDOG)).lower(),
                  **{f"decoder_{k}": v for k, v in self.decoder.stats.as_dict().items()}}
        st.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        return st

    def _publish_status(self) -> None:
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [self.status()]
        self._pub_diag.publish(arr)

    def close(self) -> None:
        """Zero the outputs (STOP), stop the I/O thread, close the tty (ahis_common.ros.run_node
        calls this before the context goes, so the I/O thread may still publish until joined)."""
        with self._lock:
            self.gate.link_lost("bridge shutting down")
            self._write_command()
        self._running = False
        self._thread.join(timeout=2.0)
        self.link.close()


def main(args=None) -> int:
    return run_node(RigBridge, args=args)
