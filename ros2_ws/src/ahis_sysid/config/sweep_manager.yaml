# Sweep manager (ahis_sysid.nodes.sweep_manager): forced-vibration experiments.
sweep_manager:
  ros__parameters:
    # Disturbance channel (roll moment w): plans stay below this and below
    # ahis_common.limits.MAX_ROLL_MOMENT_NM (the roll actuator's limit; it refuses more).
    disturbance_max_nm: 500.0
    disturbance_default_nm: 50.0
    # Motor-speed channel: the limit is ahis_common.limits.MAX_CONTROLLER_MOTOR_SPEED_RAD_S (the compensator's clamp; never above).
    motor_speed_default_rad_s: 20.0
    min_samples_per_period: 20   # highest frequency = 1000 Hz / 20 = 50 Hz
    max_snap_error: 0.01         # a frequency may move at most 1 % to fit whole periods in whole samples
    ramp_time_s: 0.5             # cosine fade-in of each step (at most half the settle time)
    start_lead_s: 0.2            # a profile starts this long after it is requested (experiment time)
    post_roll_s: 0.2             # recorded after the excitation ends
    record_stop_wait_s: 5.0      # after a completed run, the recorder records until every stream reaches its last tick
    adc_timeout_s: 3.0           # wall time without AdcFrames -> run aborted (the loaded test machines stall ~1 s)
    service_timeout_s: 5.0
    progress_rate_hz: 10.0
