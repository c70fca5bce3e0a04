# Command to the roll-disturbance actuator: the roll moment it should apply.
std_msgs/Header header
uint64 sequence               # sequence of the AdcFrame (tick) this command is for
float64 roll_moment_nm        # commanded roll moment [N·m]; + rolls the body to the right (φ_s > 0)
string profile                # name of the active profile (none, sine, step, drop, chirp, multisine, file)
