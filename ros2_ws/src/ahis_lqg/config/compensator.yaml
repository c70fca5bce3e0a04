# Compensator node configuration (ahis_lqg/nodes/compensator.py). Units: SI unless named.
compensator:
  ros__parameters:
    mode: passive            # start-up mode: passive | lqg | pid | integral (always starts disarmed)
    preset: moderate         # lqg law at start: moderate | aggressive, or a compensator parameter file path
    q33: 1.0                 # presets: 1 reproduces the gains that ran on the rig; 1e3 = printed Q (RIG.md §7)
    noise: sensor            # presets: sensor (30 dB SNR design) | printed (Qn = 1, Rn = 1e5)
    pid_kp: 1.0              # RIG.md §7 chapter-6 baseline gains (velocity form)
    pid_ki: 10.0
    pid_kd: 0.1
    integral_ki: 1.0         # integral mode (velocity-form Ki alone). The source's Ki = 10 (its units) is
                             # unstable on the twin in research units (command unit per mrad); 1 attenuates
    plant_sign: -1.0         # sign of the command -> roll model (eq 8.2 / twin: negative)
    bumpless_s: 0.1          # fade time of the command step at a mode change / arming [s]
    watchdog_s: 0.05         # no measurement for this long -> stale flag, zero command published
    status_rate_hz: 50.0
    safety_timeout_s: 0.5    # no /safety/status (the monitor sends 20 Hz) this long: the monitor is gone, so
                             # no arming or excitation, and an armed or exciting compensator trips [s]; 0 = none required
    max_motor_speed_rad_s: 0.0   # command clamp; 0 = ahis_common.limits.MAX_CONTROLLER_MOTOR_SPEED_RAD_S (85 % of the flow-limited speed, below the safety trip); above it is rejected
