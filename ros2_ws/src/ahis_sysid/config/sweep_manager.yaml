# Sweep manager (ahis_sysid.nodes.sweep_manager): forced-vibration experiments.
sweep_manager:
  # Disturbance channel (roll moment w). RIG.md gives no limit for the roll-disturbance
  # actuator; 500 N·m is defined here (at the passive resonance, eq 8.x model w -> y
  # gives about 0.5 mrad per N·m, so 500 N·m is ~0.26 rad, far past any useful test).
  # Keep it equal to the roll actuator's own limit (ahis_plant_sim roll_actuator.yaml).
  disturbance_max_nm: 500.0
  disturbance_default_nm: 50.0
  # Motor-speed channel: the limit is ahis_common.limits.MAX_MOTOR_SPEED_RAD_S (never above).
  motor_speed_default_rad_s: 20.0
  min_samples_per_period: 20   # highest frequency = 1000 Hz / 20 = 50 Hz
  max_snap_error: 0.01         # a frequency may move at most 1 % to fit whole periods in whole samples
  ramp_time_s: 0.5             # cosine fade-in of each step (at most half the settle time)
  start_lead_s: 0.2            # a profile starts this long after it is requested (experiment time)
  post_roll_s: 0.2             # recorded after the excitation ends
  adc_timeout_s: 2.0           # wall time without AdcFrames -> run aborted
  service_timeout_s: 5.0
  progress_rate_hz: 10.0
