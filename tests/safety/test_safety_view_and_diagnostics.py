"""The monitor's text frame and the /diagnostics content (pure)."""
from __future__ import annotations

from ahis_common import limits as L
from ahis_safety.core.diagnostics import DIAG_ERROR, DIAG_OK, DIAG_WARN, diagnostic_entries
from ahis_safety.core.monitor import SafetyMonitor
from ahis_safety.core.view import RigView, bar, render

FLOW_MOTOR = L.motor_speed_from_actuator_speed(L.LIMIT_BY_NAME["volumetric_flow"].limit / L.ACTUATOR_AREA_M2)


def test_bar_fills_in_proportion_and_marks_the_warning_level():
    assert bar(0.5, 10) == "[#####...|.]"
    assert bar(2.0, 4) == "[####]"
    assert bar(float("nan"), 3) == "[???]"


def test_frame_shows_every_section_and_each_limit():
    snap = SafetyMonitor().snapshot()
    view = RigView(roll_angle_rad=0.0123, differential_pa=3e5, pressure_left_pa=1e6, pressure_right_pa=7e5,
                   motor_command_rad_s=10.0, controller_mode="lqg", armed=True, tripped=True,
                   trip_reason="volumetric_flow predicted ...", sweep_state="recording", sweep_run="s1",
                   sweep_percent=42.0, sweep_step="3/10", names=snap.names, values=snap.values,
                   peaks=snap.peaks, limits=snap.limits, sequence=99)
    text = render(view, width=100)
    for needle in ("12.30 mrad", "3.00 bar", "lqg", "ARMED", "TRIPPED: volumetric_flow", "recording", "42.0 %",
                   "tick 99"):
        assert needle in text, needle
    for lim in L.LIMITS:
        assert lim.name[:22] in text


def test_frame_before_any_data_says_so():
    text = render(RigView())
    assert "no /safety/status" in text and "no experiment" in text and "(no ticks yet)" in text


def test_diagnostics_levels_follow_the_monitor():
    mon = SafetyMonitor()
    assert [e.level for e in diagnostic_entries(mon.snapshot())][:2] == [DIAG_OK, DIAG_OK]
    mon.on_motor_command(0.85 * FLOW_MOTOR, 0, 0.0)
    assert diagnostic_entries(mon.snapshot())[1].level == DIAG_WARN
    mon.on_motor_command(0.95 * FLOW_MOTOR, 1, 0.001)
    latch = diagnostic_entries(mon.snapshot())[0]
    assert latch.level == DIAG_ERROR and latch.message.startswith("TRIPPED") and ("tripped", "true") in latch.values
    keys = [k for k, _v in diagnostic_entries(mon.snapshot())[1].values]
    assert "volumetric_flow peak [m³/s]" in keys
