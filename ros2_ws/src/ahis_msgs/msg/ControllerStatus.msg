# Compensator state, published at a reduced rate (and on every mode change).
std_msgs/Header header
string mode                           # passive | lqg | pid | integral
string preset                         # lqg preset or parameter-file name; "" otherwise
bool armed                            # false: command forced to zero, estimator keeps tracking
float64[] state_estimate              # x̂ (compensator model units, see the parameter file)
float64 motor_speed_command_rad_s     # last command sent (after limits)
float64 unsaturated_command_rad_s     # what the control law asked for
bool saturated                        # last command was limited
uint64 saturation_count
float64 compute_time_s                # last tick: estimator update + control law
float64 compute_time_max_s            # since the last status message
float64 latency_s                     # last measurement stamp -> command publish (wall clock)
uint64 missed_samples                 # gaps in the measurement sequence
uint64 backlog_readings               # readings queued behind a newer one: taken by the estimator, not answered
uint64 nan_measurements               # non-finite measurements answered with a zero command
bool stale_measurement                # no measurement within the watchdog time
uint64 last_sequence
float64 safety_status_age_s           # since the last /safety/status [s]; -1: none yet (arming is refused while over safety_timeout_s)
string message
