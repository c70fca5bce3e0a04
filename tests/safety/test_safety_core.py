"""Safety monitor core: thresholds, prediction, latch, reset policy, watchdogs (no ROS)."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from ahis_common import limits as L
from ahis_common.topics import TICK_PERIOD_S
from ahis_common.model_units import DRIVE_POLE_RAD_S
from ahis_safety.core.monitor import (LEVEL_OK, LEVEL_TRIP, LEVEL_WARN, SafetyConfigError, SafetyMonitor,
                                      installed_config)

TS = TICK_PERIOD_S
FLOW_SPEED = L.LIMIT_BY_NAME["volumetric_flow"].limit / L.ACTUATOR_AREA_M2   # binding actuator speed, m/s
FLOW_MOTOR = L.motor_speed_from_actuator_speed(FLOW_SPEED)                  # rad/s


def feed(mon: SafetyMonitor, commands, dp=None, t0: float = 0.0, seq0: int = 0):
    """Feed one command (and pressure) per tick; return the index of the first trip or None."""
    first = None
    for k, u in enumerate(commands):
        now = t0 + k * TS
        if dp is not None:
            if mon.on_pressure(float(dp[k]), now) is not None and first is None:
                first = k
        mon.on_lvdt(0.0, 0.0, 0.0, now)
        if mon.on_motor_command(float(u), seq0 + k, now) is not None and first is None:
            first = k
    return first


class TestThresholds:
    def test_command_below_warning_is_ok(self):
        mon = SafetyMonitor()
        assert feed(mon, [0.7 * FLOW_MOTOR] * 10) is None
        assert mon.snapshot().level == LEVEL_OK

    def test_command_between_warning_and_trip_warns_without_tripping(self):
        mon = SafetyMonitor()
        assert feed(mon, [0.85 * FLOW_MOTOR] * 10) is None
        snap = mon.snapshot()
        assert snap.level == LEVEL_WARN and "volumetric_flow" in snap.warnings

    def test_a_saturated_compensator_warns_and_does_not_trip(self):
        """The compensator core's clamp sits between the warning and the trip level."""
        from ahis_lqg.core import compensator as comp_core
        comp = comp_core.build({"bumpless_s": 0.0}, TS, comp_core.lqg_law_for("aggressive", TS)[0])
        comp.set_mode("lqg")
        comp.arm(True)
        commands = [comp.tick_si(sign * 0.5).motor_speed_rad_s for sign in (1, -1) for _ in range(40)]
        assert comp.saturation_count > 0
        mon = SafetyMonitor()
        assert feed(mon, commands) is None, mon.trip
        assert mon.snapshot().level == LEVEL_WARN and "volumetric_flow" in mon.snapshot().warnings

    def test_command_above_trip_fraction_trips_on_the_flow_limit_at_once(self):
        mon = SafetyMonitor()
        assert feed(mon, [0.5 * FLOW_MOTOR] * 5 + [0.95 * FLOW_MOTOR]) == 5
        assert mon.tripped and mon.trip.quantity == "volumetric_flow"
        assert "volumetric flow" in mon.trip.reason and "90%" in mon.trip.reason

    def test_negative_commands_are_checked_by_magnitude(self):
        mon = SafetyMonitor()
        assert feed(mon, [-0.95 * FLOW_MOTOR]) == 0

    def test_pressure_above_trip_level_trips_on_differential_pressure(self):
        mon = SafetyMonitor()
        lim = L.LIMIT_BY_NAME["differential_pressure"].limit
        dp = [-0.5 * lim] * 25 + [-0.92 * lim]
        assert feed(mon, [0.0] * len(dp), dp=dp) == 25
        assert mon.trip.quantity == "differential_pressure"


class TestPrediction:
    def test_pressure_ramp_trips_before_the_trip_level_is_reached(self):
        lim = L.LIMIT_BY_NAME["differential_pressure"].limit
        dp = np.linspace(0.0, lim, 1000)   # 28 bar in 1 s
        mon = SafetyMonitor()
        k = feed(mon, [0.0] * len(dp), dp=dp)
        assert k is not None
        assert dp[k] < 0.9 * lim, "the slope prediction should trip ahead of the measured crossing"

    def test_pressure_trips_at_the_first_tick_where_the_least_squares_prediction_reaches_the_level(self):
        """|ΔP| + max(0, slope)·h, the slope fitted by numpy over the last window of |ΔP|, on a
        noisy ramp with a reversal in it (which must not count), the motor at rest (no coast
        term). Tolerance: the first crossing is asserted exactly, except where the reference
        prediction lies within 1e-9 of the level (summation order)."""
        cfg = installed_config()
        lim = L.LIMIT_BY_NAME["differential_pressure"].limit
        level = cfg.trip_fraction * lim
        rng = np.random.default_rng(7)
        # up to 0.85 of the limit, a fall as steep as would trip if its slope counted, up again
        ramp = np.concatenate([np.linspace(0.3, 0.85, 400), np.linspace(0.85, 0.3, 15), np.linspace(0.3, 0.95, 400)])
        dp = -(ramp * lim + rng.normal(0.0, 2e3, ramp.size))   # negative: judged by magnitude
        w = cfg.pressure_slope_window
        predicted = []
        for k in range(dp.size):
            window = np.abs(dp[max(0, k - w + 1):k + 1])
            slope = np.polyfit(np.arange(window.size), window, 1)[0] / TS if window.size >= 2 else 0.0
            predicted.append(abs(dp[k]) + max(0.0, slope) * cfg.prediction_horizon_s)
        expected = next(k for k, p in enumerate(predicted) if p >= level)
        assert abs(predicted[expected] - level) > 1e-9 * level and abs(predicted[expected - 1] - level) > 1e-9 * level
        mon = SafetyMonitor(cfg)
        assert feed(mon, [0.0] * dp.size, dp=dp) == expected
        assert mon.trip.quantity == "differential_pressure"
        assert mon.trip.value == pytest.approx(predicted[expected], rel=1e-9)

    def test_displacement_trips_on_position_plus_speed_times_horizon(self):
        cfg = replace(installed_config(), prediction_horizon_s=0.05)
        mon = SafetyMonitor(cfg)
        v = 0.5 * FLOW_SPEED
        u = L.motor_speed_from_actuator_speed(v)
        k = feed(mon, [u] * 2000)
        assert k is not None and mon.trip.quantity == "actuator_displacement"
        x_at_trip = (k + 1) * v * TS
        # the trip comes when x + v*h reaches 90 % of 100 mm: one tick of resolution
        assert x_at_trip + v * cfg.prediction_horizon_s == pytest.approx(0.09, abs=v * TS * 1.01)


def simulate_plant(commands, tau_s: float, mon: SafetyMonitor, latency_ticks: int):
    """A first-order drive filter (the rig's drive, RIG.md §1) that stops the motor ``latency_ticks`` after a trip.

    Returns the peak true |displacement| and |speed| and the trip tick.
    """
    alpha = math.exp(-TS / tau_s)
    v_true = x_true = 0.0
    trip_k = None
    peak_x = peak_v = 0.0
    for k in range(len(commands)):
        u = commands[k]
        if mon.on_motor_command(u, k, k * TS) is not None:
            trip_k = k
        mon.on_lvdt(0.0, 0.0, 0.0, k * TS)
        v_cmd = 0.0 if (trip_k is not None and k >= trip_k + latency_ticks) else L.actuator_speed_from_motor_speed(u)
        v_cmd = max(-FLOW_SPEED * 1.2, min(FLOW_SPEED * 1.2, v_cmd))
        # exact zero-order-hold discretisation of the lag, x integrated with it
        v_new = alpha * v_true + (1 - alpha) * v_cmd
        x_true += v_cmd * TS + (v_true - v_cmd) * tau_s * (1 - alpha)
        v_true = v_new
        peak_x, peak_v = max(peak_x, abs(x_true)), max(peak_v, abs(v_true))
    return peak_x, peak_v, trip_k


class TestConservativeAgainstALaggingDrive:
    @pytest.mark.parametrize("tau_s", [0.002, 0.01, 0.05])
    @pytest.mark.parametrize("freq_hz", [0.2, 2.3, 8.0])
    def test_growing_sine_command_trips_before_the_true_state_reaches_a_limit(self, tau_s, freq_hz):
        t = np.arange(0, 20.0, TS)
        amp = np.minimum(t / 20.0 * 3.0, 3.0) * FLOW_MOTOR      # grows past the limits
        commands = amp * np.sin(2 * np.pi * freq_hz * t)
        mon = SafetyMonitor()
        peak_x, peak_v, trip_k = simulate_plant(commands, tau_s, mon, latency_ticks=5)
        assert trip_k is not None
        assert peak_x < L.LIMIT_BY_NAME["actuator_displacement"].limit
        assert peak_v < FLOW_SPEED, "true speed must stay below the flow-binding speed"

    def test_commanded_ramp_in_displacement_stops_short_of_the_travel_limit(self):
        v = 0.8 * FLOW_SPEED
        commands = [L.motor_speed_from_actuator_speed(v)] * 3000
        mon = SafetyMonitor()
        peak_x, _peak_v, trip_k = simulate_plant(commands, 0.05, mon, latency_ticks=10)
        assert trip_k is not None
        assert peak_x < L.LIMIT_BY_NAME["actuator_displacement"].limit


class TestLatchAndReset:
    def _tripped_by_pressure(self):
        mon = SafetyMonitor()
        lim = L.LIMIT_BY_NAME["differential_pressure"].limit
        feed(mon, [0.0], dp=[0.95 * lim])
        assert mon.tripped
        return mon, lim

    def test_trip_stays_latched_when_the_quantity_returns_to_normal(self):
        mon, _lim = self._tripped_by_pressure()
        feed(mon, [0.0] * 50, dp=[0.0] * 50, t0=0.01, seq0=1)
        assert mon.tripped and mon.snapshot().level == LEVEL_TRIP

    def test_reset_refused_while_the_pressure_is_still_beyond_its_trip_level(self):
        mon, lim = self._tripped_by_pressure()
        answer = mon.reset(now_s=0.0)
        assert not answer.success and "differential_pressure" in answer.message and mon.tripped

    def test_reset_refused_while_the_motor_is_commanded(self):
        mon, _lim = self._tripped_by_pressure()
        feed(mon, [100.0], dp=[0.0], t0=0.002, seq0=1)
        answer = mon.reset(now_s=0.002)
        assert not answer.success and "disarm" in answer.message

    def test_reset_accepted_once_safe_and_peaks_and_displacement_zeroed(self):
        mon, _lim = self._tripped_by_pressure()
        feed(mon, [0.0] * 3, dp=[0.0] * 3, t0=0.002, seq0=1)
        answer = mon.reset(now_s=0.004)
        assert answer.success, answer.message
        snap = mon.snapshot()
        assert not snap.tripped and max(snap.peaks) == 0.0 and snap.displacement_m == 0.0

    def test_displacement_does_not_integrate_while_tripped(self):
        mon = SafetyMonitor()
        feed(mon, [0.95 * FLOW_MOTOR])
        x = mon.snapshot().displacement_m
        feed(mon, [0.5 * FLOW_MOTOR] * 100, t0=0.001, seq0=1)
        assert mon.snapshot().displacement_m == x

    def test_peaks_track_the_largest_value_and_restart_with_a_run(self):
        mon = SafetyMonitor()
        feed(mon, [0.3 * FLOW_MOTOR, 0.6 * FLOW_MOTOR, 0.1 * FLOW_MOTOR])
        snap = mon.snapshot()
        i = snap.names.index("motor_speed")
        assert snap.peaks[i] == pytest.approx(0.6 * FLOW_MOTOR) and snap.values[i] == pytest.approx(0.1 * FLOW_MOTOR)
        mon.start_run("run2")
        # the new run's peak starts from the value in force now
        assert mon.snapshot().peaks[i] == pytest.approx(0.1 * FLOW_MOTOR) and mon.snapshot().displacement_m == 0.0


class TestWatchdogsAndNonFinite:
    def test_armed_without_pressure_readings_trips_as_stale(self):
        mon = SafetyMonitor(replace(installed_config(), stale_timeout_s=0.1))
        mon.on_controller(armed=True)
        mon.on_pressure(0.0, 0.0)
        mon.on_lvdt(0.0, 0.0, 0.0, 0.0)
        trip = None
        for k in range(1, 16):            # the watchdog runs every 10 ms
            mon.on_lvdt(0.0, 0.0, 0.0, k * 0.01)
            trip = trip or mon.check_watchdogs(k * 0.01)
            if k * 0.01 <= 0.1:
                assert trip is None
        assert trip is not None and "/sensors/pressure" in trip.reason

    def test_a_stream_not_yet_heard_from_is_stale_only_a_timeout_after_the_monitor_started(self):
        # discovery is per participant: the monitor can match a sensor stream after a test (or an
        # operator) saw it and armed; silence since the start counts, not since arming
        mon = SafetyMonitor(replace(installed_config(), stale_timeout_s=0.1), started_s=0.0)
        mon.on_lvdt(0.0, 0.0, 0.0, 0.05)
        mon.on_controller(armed=True)
        for k in range(5, 11):             # 50..100 ms after the start, no pressure reading yet
            mon.on_lvdt(0.0, 0.0, 0.0, k * 0.01)
            assert mon.check_watchdogs(k * 0.01) is None, k
        mon.on_lvdt(0.0, 0.0, 0.0, 0.11)
        trip = mon.check_watchdogs(0.11)
        assert trip is not None and "/sensors/pressure" in trip.reason

    def test_a_late_check_after_the_monitor_itself_stalled_only_rearms(self):
        mon = SafetyMonitor(replace(installed_config(), stale_timeout_s=0.1))
        mon.on_controller(armed=True)
        mon.on_pressure(0.0, 0.0)
        mon.on_lvdt(0.0, 0.0, 0.0, 0.0)
        assert mon.check_watchdogs(0.01) is None
        assert mon.check_watchdogs(0.3) is None, "a 290 ms gap between checks is the monitor's own stall"
        assert mon.check_watchdogs(0.31) is not None, "still silent at the next regular check: stale"

    def test_disarmed_and_idle_silence_is_not_a_trip(self):
        mon = SafetyMonitor(replace(installed_config(), stale_timeout_s=0.1))
        assert mon.check_watchdogs(10.0) is None

    def test_commanding_without_lvdt_trips_even_when_disarmed(self):
        mon = SafetyMonitor(replace(installed_config(), stale_timeout_s=0.1))
        mon.on_pressure(0.0, 0.0)
        mon.on_motor_command(10.0, 0, 0.0)
        mon.on_pressure(0.0, 0.19)
        trip = mon.check_watchdogs(0.195) or mon.check_watchdogs(0.2)
        assert trip is not None and "/sensors/lvdt" in trip.reason

    def test_command_stream_stopping_while_armed_and_ticking_trips(self):
        mon = SafetyMonitor(replace(installed_config(), stale_timeout_s=0.1))
        mon.on_controller(armed=True)
        mon.on_motor_command(0.0, 0, 0.0)
        trip = None
        for k in range(300):
            mon.on_pressure(0.0, k * TS)
            mon.on_lvdt(0.0, 0.0, 0.0, k * TS)
            if k % 10 == 0:
                trip = trip or mon.check_watchdogs(k * TS)
        assert trip is not None and "motor_speed_command" in trip.reason

    @pytest.mark.parametrize("invalid", ["pressure", "lvdt"])
    def test_a_transducer_out_of_range_while_armed_trips_as_stale_and_says_so(self, invalid):
        # a clipped channel is a reading the rig cannot trust: it is counted, it is not liveness
        mon = SafetyMonitor(replace(installed_config(), stale_timeout_s=0.1), started_s=0.0)
        mon.on_controller(armed=True)
        trip = None
        for k in range(16):               # 1 kHz readings, the watchdog every 10 ms
            for j in range(10):
                t = k * 0.01 + j * TS
                mon.on_pressure(0.0, t, valid=invalid != "pressure")
                mon.on_lvdt(0.0, 0.0, 0.0, t, valid=invalid != "lvdt")
            trip = trip or mon.check_watchdogs(k * 0.01 + 0.0099)
            if k * 0.01 + 0.0099 <= 0.1:
                assert trip is None, k
        assert trip is not None and f"/sensors/{invalid}" in trip.reason
        assert "invalid (clipped) readings" in trip.reason

    def test_an_invalid_pressure_reading_is_still_checked_against_the_trip_level(self):
        mon = SafetyMonitor()
        lim = L.LIMIT_BY_NAME["differential_pressure"].limit
        assert mon.on_pressure(1.2 * lim, 0.0, valid=False) is not None
        assert mon.trip.quantity == "differential_pressure"

    def test_invalid_readings_while_disarmed_and_idle_are_not_a_trip(self):
        mon = SafetyMonitor(replace(installed_config(), stale_timeout_s=0.1), started_s=0.0)
        for k in range(300):
            mon.on_pressure(0.0, k * TS, valid=False)
            mon.on_lvdt(0.0, 0.0, 0.0, k * TS, valid=False)
            if k % 10 == 9:
                assert mon.check_watchdogs(k * TS) is None

    @pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
    def test_non_finite_command_trips(self, bad):
        mon = SafetyMonitor()
        assert mon.on_motor_command(bad, 0, 0.0) is not None and "non-finite" in mon.trip.reason

    @pytest.mark.parametrize("bad", [math.nan, math.inf])
    def test_non_finite_pressure_and_lvdt_trip(self, bad):
        mon = SafetyMonitor()
        assert mon.on_pressure(bad, 0.0) is not None
        mon2 = SafetyMonitor()
        assert mon2.on_lvdt(bad, 0.0, 0.0, 0.0) is not None and "LVDT" in mon2.trip.reason


class TestConfig:
    def test_the_installed_drive_time_constant_is_the_identified_drive_pole(self):
        # safety.yaml writes tau to 4 digits (0.0912 s); 1/DRIVE_POLE_RAD_S = 0.091241 s (RIG.md §8):
        # a 0.1 % tolerance accepts that rounding and fails on any other value
        assert installed_config().drive_time_constant_s == pytest.approx(1.0 / DRIVE_POLE_RAD_S, rel=1e-3)

    @pytest.mark.parametrize("kwargs,needle", [
        ({"trip_fraction": 0.7}, "trip_fraction"),
        ({"trip_fraction": L.CONTROLLER_COMMAND_FRACTION}, "command clamp"),
        ({"trip_fraction": 1.2}, "trip_fraction"),
        ({"prediction_horizon_s": -1.0}, "prediction_horizon_s"),
        ({"pressure_slope_window": 1}, "pressure_slope_window"),
        ({"stale_timeout_s": 0.0}, "stale_timeout_s"),
        ({"watchdog_period_s": 0.05}, "watchdog_rate_hz"),             # > 0.1 s / 4: would only re-arm
        ({"stale_timeout_s": 0.02, "watchdog_period_s": 0.01}, "watchdog_rate_hz"),
    ])
    def test_inconsistent_config_is_refused_naming_the_key(self, kwargs, needle):
        with pytest.raises(SafetyConfigError, match=needle):
            replace(installed_config(), **kwargs)
