# Safety monitor (ahis_safety/nodes/safety_monitor.py). Limits come from
# ahis_common.limits (RIG.md §6) only; this file sets the thresholds below them
# and the watchdog times.
safety_monitor:
  trip_fraction: 0.9          # trip at 90 % of each limit (warning at 80 %, ahis_common.limits.WARN_FRACTION)
  prediction_horizon_s: 0.02  # predictive check x + v*h, |dP| + slope*h: covers the trip -> plant-stop latency
  pressure_slope_window: 20   # samples (20 ms) in the least-squares slope of |dP|
  stale_timeout_s: 0.1        # no PressureReading / LvdtReading (or armed MotorSpeedCommand) this long -> trip
  watchdog_rate_hz: 100.0     # how often the stale-stream watchdog runs
  status_rate_hz: 20.0        # SafetyStatus (also published at once on every trip and reset)
  diagnostics_rate_hz: 2.0    # /diagnostics
