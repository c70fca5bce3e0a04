# Progress of the running experiment (sweep, multisine or drop test).
std_msgs/Header header
string run_name
string kind                           # stepped_sine | multisine | drop_test
string state                          # idle | starting | settling | recording | finishing | done | aborted | failed
string channel                        # disturbance | motor_speed
uint32 step_index                     # 0-based index of the current step
uint32 step_count
float64 frequency_hz                  # current excitation frequency (0 when not a sine)
float64 amplitude                     # current amplitude (N·m for disturbance, rad/s for motor speed)
float64 percent                       # 0-100 of the whole run (emulated time)
float64 elapsed_s                     # experiment time since start
float64 eta_s                         # estimated experiment time remaining
string bag_path
string message                        # why it ended, when it ended
