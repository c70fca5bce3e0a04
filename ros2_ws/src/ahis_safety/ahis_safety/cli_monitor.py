"""``ahis monitor``: live terminal view of the rig (plain ANSI redraw, works over SSH).

Shows roll angle, pressures, motor command, each RIG.md §6 limit as a bar with
its run peak, controller mode and armed state, sweep progress, and the trip
state with its reason. ``--once`` prints a single frame (for scripts and tests).
"""
from __future__ import annotations

import argparse
import shutil
import sys
import time

from ahis_safety.core.view import RigView, render

CLEAR = "\x1b[H\x1b[2J"


def register(subparsers) -> None:
    p = subparsers.add_parser("monitor", help="live terminal view of the rig",
                              description=__doc__.splitlines()[0])
    p.add_argument("--once", action="store_true", help="print one frame after --wait seconds and exit")
    p.add_argument("--wait", type=float, default=2.0,
                   help="seconds to collect messages before the --once frame (default 2.0)")
    p.add_argument("--rate", type=float, default=5.0, help="redraws per second (default 5)")
    p.add_argument("--width", type=int, default=0, help="frame width (default: the terminal's)")
    p.add_argument("--no-colour", dest="colour", action="store_false", help="no ANSI colours")
    p.add_argument("--duration", type=float, default=0.0, help="stop after this many seconds (0 = until Ctrl-C)")
    from ahis_common.cli import add_namespace_argument
    add_namespace_argument(p)
    p.set_defaults(func=run)


class _Collector:
    """Subscribes to the rig topics and keeps the latest values in a RigView."""

    def __init__(self, node) -> None:
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        from ahis_common.ros import subscription
        from ahis_common.topics import topic
        self.view = RigView()
        self.count = 0
        # 1 kHz streams: best effort, depth 1 (compatible with the reliable publishers, and a
        # viewer over a slow SSH link never makes the rig's writers keep samples for it)
        light = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
        for key, cb in (("lvdt", self._lvdt), ("pressure", self._pressure), ("motor_command", self._command)):
            t = topic(key)
            node.create_subscription(t.msg_class, t.ros_name, cb, light)
        subscription(node, "controller_status", self._controller)
        subscription(node, "sweep_progress", self._progress)
        subscription(node, "safety_status", self._safety)

    def _lvdt(self, m) -> None:
        self.count += 1
        self.view.roll_angle_rad, self.view.bounce_m, self.view.sequence = m.roll_angle_rad, m.bounce_m, m.sequence

    def _pressure(self, m) -> None:
        self.count += 1
        v = self.view
        v.pressure_left_pa, v.pressure_right_pa, v.differential_pa = m.left_pa, m.right_pa, m.differential_pa

    def _command(self, m) -> None:
        self.count += 1
        self.view.motor_command_rad_s, self.view.excitation_rad_s = m.motor_speed_rad_s, m.excitation_rad_s

    def _controller(self, m) -> None:
        self.count += 1
        v = self.view
        v.controller_mode, v.controller_preset, v.armed = m.mode, m.preset, m.armed
        v.stale_measurement, v.saturated = m.stale_measurement, m.saturated

    def _progress(self, m) -> None:
        self.count += 1
        v = self.view
        v.sweep_state, v.sweep_run, v.sweep_percent = m.state, m.run_name, m.percent
        v.sweep_step = f"{m.step_index + 1}/{m.step_count}" if m.step_count else ""
        v.sweep_frequency_hz, v.sweep_message = m.frequency_hz, m.message

    def _safety(self, m) -> None:
        self.count += 1
        v = self.view
        v.safety_level, v.tripped, v.trip_reason = m.level, m.tripped, m.trip_reason
        v.names, v.values, v.peaks = list(m.names), list(m.values), list(m.peaks)
        v.warn_levels, v.limits = list(m.warn_levels), list(m.limits)


def run(args: argparse.Namespace) -> int:
    import rclpy
    from ahis_common.cli import namespace_of
    from ahis_common.ros import client_node
    namespace = namespace_of(args)
    rclpy.init(args=[])
    node = client_node("ahis_monitor", namespace)
    try:
        col = _Collector(node)
        width = args.width or shutil.get_terminal_size((100, 24)).columns
        colour = args.colour and sys.stdout.isatty() and not args.once
        if args.once:
            deadline = time.monotonic() + args.wait
            while time.monotonic() < deadline:
                rclpy.spin_once(node, timeout_sec=0.05)
            print(render(col.view, width=width, colour=False))
            return 0
        period = 1.0 / max(args.rate, 0.1)
        end = time.monotonic() + args.duration if args.duration > 0 else float("inf")
        next_frame = time.monotonic()
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.02)
            if time.monotonic() >= next_frame:
                width = args.width or shutil.get_terminal_size((100, 24)).columns
                sys.stdout.write(CLEAR + render(col.view, width=width, colour=colour) + "\n")
                sys.stdout.flush()
                next_frame += period
        return 0
    except KeyboardInterrupt:
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
