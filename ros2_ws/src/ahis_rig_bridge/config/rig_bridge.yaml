# Real-rig bridge (issue 9): the serial link to the rig microcontroller and the
# signal-conditioning amplifiers between its 12-bit converters and the rig
# (RIG.md §1, §9). Framing: docs/RIG_BRIDGE_PROTOCOL.md.
rig_bridge:
  ros__parameters:
    device: /dev/ttyACM0          # Arduino Due native USB port; override with -p rig_bridge.device=...
    baud: 921600                  # UART only (USB CDC ignores it); 24-byte frames at 1 kHz need >= 460800
    link_timeout_s: 0.1           # 100 missed ticks = link lost -> safety stop (latched)
    reconnect_period_s: 0.5
    command_timeout_s: 0.05       # command watchdog (50 ticks), as the device firmware's own
    status_period_s: 0.5          # /diagnostics period (and on every link state change)
    stamp_resync_s: 0.05          # device clock vs host clock drift allowed before re-anchoring
    adc_vref_v: 5.0               # 12-bit ADC over 0-5 V after the amplifiers (RIG.md §1, §9)
    dac_vref_v: 5.0
    # inputs: pin_V = offset_V + gain * transducer_V
    channels:
      lvdt_left:      {gain: 0.4166666666666667, offset_v: 2.5}   # +-6 V LVDT -> 0-5 V (RIG.md §1; gain 5/12)
      lvdt_right:     {gain: 0.4166666666666667, offset_v: 2.5}
      pressure_left:  {gain: 1.0,  offset_v: 0.0}   # AST4100 1-5 V straight to the ADC
      pressure_right: {gain: 1.0,  offset_v: 0.0}
    # outputs: DAC pin_V = offset_V + gain * command_V, command +-10 V
    motor_drive:
      gain: 0.25
      offset_v: 2.5
      rad_s_per_volt: 41.8879     # drive scaling: 10 V = 4000 rpm (rated speed, the motor-speed limit)
    disturbance:
      gain: 0.25
      offset_v: 2.5
      nm_per_volt: 200.0          # roll-disturbance servo: 10 V = 2 kN·m (set to the servo's calibration)
