# Written into the bag once per recorded step: which window of the record
# belongs to which excitation (RIG.md §10). Times are the AdcFrame stamps.
std_msgs/Header header
string run_name
string kind                           # stepped_sine | multisine | drop_test
string channel                        # disturbance | motor_speed
uint32 step_index
float64 frequency_hz                  # excitation frequency (multisine: fundamental)
float64 amplitude                     # N·m (disturbance) or rad/s (motor speed)
uint32 periods                        # whole periods inside the window
builtin_interfaces/Time window_start  # first sample of the recorded window (inclusive)
builtin_interfaces/Time window_end    # last sample of the recorded window (exclusive)
uint64 first_sequence                 # AdcFrame sequence of window_start
uint64 sample_count                   # samples in the window
string controller_mode
float64[] frequencies_hz              # multisine: every excited line; else [frequency_hz]
