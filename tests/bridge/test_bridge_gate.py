"""Pure tests of the command gate: trip, watchdog, link-loss latch, limits, bad input."""
from __future__ import annotations

import math

from ahis_common.limits import MAX_MOTOR_SPEED_RAD_S, MAX_ROLL_MOMENT_NM
from ahis_rig_bridge.core.gate import CommandGate


def armed_gate() -> CommandGate:
    g = CommandGate(command_timeout_s=0.05)
    g.link_restored()
    g.motor_command(50.0, 7, now=0.0)
    g.disturbance_command(300.0, now=0.0)
    return g


def test_follows_commands_when_link_up_and_not_tripped():
    out = armed_gate().output(now=0.01)
    assert out.motor_enabled and out.motor_speed_rad_s == 50.0 and out.roll_moment_nm == 300.0
    assert out.sequence == 7 and not out.stop


def test_tripped_safety_status_zeros_the_motor_only():
    g = armed_gate()
    g.safety_status(True, "differential_pressure 29 bar > 28 bar")
    out = g.output(now=0.01)
    assert out.motor_speed_rad_s == 0.0 and out.stop and "differential_pressure" in out.reasons[0]
    assert out.roll_moment_nm == 300.0


def test_command_watchdog_zeros_the_motor_when_commands_stop():
    g = armed_gate()
    assert g.output(now=0.04).motor_speed_rad_s == 50.0
    out = g.output(now=0.06)
    assert out.motor_speed_rad_s == 0.0 and out.roll_moment_nm == 0.0
    assert any("watchdog" in r for r in out.reasons)


def test_motor_commands_are_clamped_to_the_rig_limit():
    g = armed_gate()
    g.motor_command(1e6, 8, now=0.0)
    assert g.output(now=0.0).motor_speed_rad_s == MAX_MOTOR_SPEED_RAD_S
    assert g.clamped_commands == 1


def test_roll_moment_commands_are_clamped_to_the_actuator_limit():
    g = armed_gate()
    g.disturbance_command(-1e6, now=0.0)
    assert g.output(now=0.0).roll_moment_nm == -MAX_ROLL_MOMENT_NM
    assert g.clamped_commands == 1


def test_non_finite_commands_are_rejected_and_do_not_renew_the_watchdog():
    g = armed_gate()
    assert "not finite" in g.motor_command(math.nan, 9, now=0.04)
    assert g.output(now=0.06).motor_speed_rad_s == 0.0
    assert g.rejected_commands == 1


def test_link_loss_latches_a_stop_that_reconnecting_does_not_clear():
    g = armed_gate()
    g.link_lost("no valid frame for 0.1 s")
    g.link_restored()
    g.motor_command(50.0, 10, now=1.0)
    out = g.output(now=1.0)
    assert out.motor_speed_rad_s == 0.0 and out.roll_moment_nm == 0.0
    assert any("link stop latched" in r for r in out.reasons)


def test_reset_is_refused_while_the_link_is_down_and_clears_the_latch_once_up():
    g = armed_gate()
    g.link_lost("tty disappeared")
    ok, text = g.reset_link_stop()
    assert not ok and "still down" in text
    g.link_restored()
    ok, _ = g.reset_link_stop()
    g.motor_command(50.0, 11, now=2.0)
    assert ok and g.output(now=2.0).motor_speed_rad_s == 50.0


def test_operator_safety_reset_after_the_loss_clears_the_latch():
    g = armed_gate()
    g.link_lost("no frames")
    g.safety_status(True, "watchdog: no pressure readings")
    g.link_restored()
    assert g.safety_status(False) is True
    g.motor_command(20.0, 12, now=3.0)
    assert g.output(now=3.0).motor_speed_rad_s == 20.0


def test_an_untripped_status_without_a_trip_does_not_clear_the_latch():
    g = armed_gate()
    g.link_lost("no frames")
    g.link_restored()
    assert g.safety_status(False) is False
    assert g.link_stop_latched


def test_paired_commands_carry_the_older_sequence_while_the_disturbance_stream_is_live():
    g = CommandGate(command_timeout_s=0.05, pair_commands=True)
    g.link_restored()
    g.motor_command(10.0, 7, now=0.0)
    assert g.output(now=0.0).sequence == 7            # no roll-moment stream yet: the motor's own
    g.disturbance_command(300.0, now=0.0, sequence=7)
    g.motor_command(11.0, 8, now=0.001)
    assert g.output(now=0.001).sequence == 7          # sample 8's roll moment has not come
    g.disturbance_command(310.0, now=0.001, sequence=8)
    out = g.output(now=0.001)
    assert out.sequence == 8 and (out.motor_speed_rad_s, out.roll_moment_nm) == (11.0, 310.0)
    g.motor_command(12.0, 9, now=0.1)                 # the roll-moment stream stopped: the motor's own again
    assert g.output(now=0.1).sequence == 9


def test_unpaired_commands_carry_the_motor_sequence_whatever_the_disturbance_stream_does():
    g = CommandGate(command_timeout_s=0.05)
    g.link_restored()
    g.disturbance_command(300.0, now=0.0, sequence=3)
    g.motor_command(10.0, 9, now=0.0)
    assert g.output(now=0.0).sequence == 9
