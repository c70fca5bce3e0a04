# Emulator ground truth (no sensor noise): what the rig really did this tick.
# Only the emulated plant publishes it; tests and the safety benchmarks use it.
std_msgs/Header header
uint64 sequence
float64 roll_angle_rad
float64 bounce_m
float64 actuator_displacement_m       # Δx_a
float64 actuator_speed_m_s            # Δẋ_a
float64 motor_speed_rad_s             # applied (after drive filter and limits)
float64 motor_speed_command_rad_s     # as received (after NaN rejection, before limits)
float64 roll_moment_nm                # achieved roll moment (after the disturbance servo)
float64 differential_pressure_pa
uint32 limit_flags                    # bit per RIG.md §6 quantity currently held at its limit (ahis_common.limits order)
bool safety_stop                      # plant is forcing zero motor speed (safety stop or command watchdog)
string stop_reason
uint64 rejected_commands              # non-finite commands ignored so far
uint64 missed_deadlines               # lockstep steps taken after a command timeout
uint64 skipped_ticks                 # real time: frames not published so far (a tick more than
                                     # MAX_CATCH_UP_TICKS periods late; the sequence jumps), not lost ones
