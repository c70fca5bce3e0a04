# Safety monitor (ahis_safety/nodes/safety_monitor.py). Limits come from
# ahis_common.limits (RIG.md §6) only; this file sets the thresholds below them
# and the watchdog times.
safety_monitor:
  ros__parameters:
    trip_fraction: 0.9          # trip at 90 % of each limit (warning at 80 %, ahis_common.limits.WARN_FRACTION)
    prediction_horizon_s: 0.02  # predictive check x + v*h, |dP| + slope*h: covers the trip -> plant-stop latency
    pressure_slope_window: 20   # samples (20 ms) in the least-squares slope of |dP|
    drive_time_constant_s: 0.0912   # drive speed filter tau = 1/10.96 rad/s (RIG.md §8 identified pole)
    pressure_per_displacement_pa_per_m: 4.0e7   # >= quasi-static dP per actuator travel (identified 2.4e7, physical ~3.5e7)
    stale_timeout_s: 0.1        # no PressureReading / LvdtReading (or armed MotorSpeedCommand) this long -> trip
    watchdog_rate_hz: 100.0     # how often the stale-stream watchdog runs
    status_rate_hz: 20.0        # SafetyStatus (also published at once on every trip and reset)
    diagnostics_rate_hz: 2.0    # /diagnostics
    stream_period_s: 0.001      # the stream thread takes what arrived on the 1 kHz streams this often (adds up to this to a trip's latency); the lockstep demo uses 0.002
    scheduling_priority: 40     # SCHED_FIFO for the whole monitor process, below the rig loop's tick (50) and executor (49); 0 = normal scheduling
