# Servomotor speed command to the active-HIS actuator drive (RIG.md §1).
# The drive takes a speed; actuator displacement is its integral through the
# 5 mm/rev ball screw.
std_msgs/Header header
uint64 sequence               # sequence of the AdcFrame this command answers (lockstep, latency)
float64 motor_speed_rad_s     # commanded motor shaft speed [rad/s]; + extends the actuator (after limits)
float64 excitation_rad_s      # part of the command that is experiment excitation (the FRF reference) [rad/s]
