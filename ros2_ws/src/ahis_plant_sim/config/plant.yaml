# The emulated rig (plant node): its ROS parameters' defaults (a params file). A --params-file or
# -p key:=value sets them; relative file names are in this folder (the package's config/).
plant:
  ros__parameters:
    plant_model: identified        # identified (the RIG.md §8 digital twin) | physical (RIG.md §3-5)
    clock_mode: realtime           # realtime (1 kHz on the steady wall clock) | lockstep (publishes /clock)
    seed: 0                        # sensor-noise seed (numpy Generator); same seed -> same streams
    duration_s: 0.0                # emulated seconds to run, then exit; 0 = forever
    rig_parameters_file: rig_parameters.yaml
    sensors_file: sensors.yaml
    disturbance_servo_bandwidth_hz: 50.0   # roll-disturbance actuator, first order (assumed)
    command_watchdog_s: 0.1        # no motor command for this long (after the first) -> zero motor speed
    lockstep_wait_for: [motor_command, disturbance_command]   # topic keys awaited with sequence == k
    lockstep_timeout_s: 0.5        # wall time to wait for them; expiry = missed deadline, last value held
    lockstep_start_delay_s: 0.5    # settle time after the awaited publishers appear, before tick 0
    lockstep_min_subscribers: 0    # also wait for this many /rig/adc subscribers before tick 0
    # realtime, tick thread at SCHED_FIFO (composed layout): sleep until deadline - this, then spin on the
    # clock, holding the GIL; 0 = sleep only. The spin absorbs the wake-up latency (this VM: p50 ~45 µs,
    # p99 ~100 µs, benchmarks/wakeup_floor.py) and takes ~10 % of a core from the graph's readers; 300 µs
    # took so much that they lost samples (benchmarks/README.md, measurement history, issue-14 loop row).
    realtime_spin_s: 0.0001
    tick_priority: 50              # realtime, composed layout: SCHED_FIFO priority 1..99 of the tick thread (the executor thread gets one less, DDS's threads five less); refused without CAP_SYS_NICE: a warning, normal scheduling. 0 = normal scheduling. The separate layout always runs at normal priority
    timing_report_file: ""         # write timing statistics (JSON) here at exit (realtime: tick period error; lockstep: speed)
