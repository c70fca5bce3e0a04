# Roll-disturbance actuator node: generates the roll-moment profile on each AdcFrame.
roll_actuator:
  ros__parameters:
    max_roll_moment_nm: 500.0      # amplitude limit: |offset| + peak of any profile [N·m]
                                   # (≈ 30 mrad of roll on the twin, inside the LVDTs' ±36 mm)
