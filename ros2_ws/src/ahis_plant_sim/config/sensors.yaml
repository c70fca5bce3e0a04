# Sensor chain (RIG.md §1, §9), read by the plant (emulation direction) and by the
# lvdt_sensor and pressure_sensor nodes (calibration direction). Volts are transducer volts.
/**:
  ros__parameters:
    lvdt:
      static_voltage_v: 0.0     # LVDT output at the static body position [V] (D = 133.61 mm)
      half_spacing_m: 0.7       # each LVDT's lateral distance from the roll centre [m] (= b)
      range_low_v: -6.0         # conditioning amplifier maps ±6 V to the ADC's 0-5 V (RIG.md §1)
      range_high_v: 6.0
    pressure:
      offset_left_v: 1.036      # AST4100 measured offset voltages (RIG.md §9)
      offset_right_v: 0.940
      range_low_v: 0.0          # 1-5 V transducer straight into the 0-5 V ADC
      range_high_v: 5.0
    adc_bits: 12
    noise:
      enabled: true
      snr_db: 30.0              # measured on the rig (RIG.md §1)
      lvdt_reference_rms_v: 1.0     # SNR is that of a signal of this RMS (≈ 6 mm of body travel)
      pressure_reference_rms_v: 0.2 # ≈ 5 bar RMS
