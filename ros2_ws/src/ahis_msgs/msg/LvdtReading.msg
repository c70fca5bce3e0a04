# Calibrated body displacements from the two LVDTs (RIG.md §9, table 6.1).
std_msgs/Header header        # stamp copied from the AdcFrame
uint64 sequence               # AdcFrame sequence
float64 left_displacement_m   # left body displacement about the static position [m]
float64 right_displacement_m  # right body displacement about the static position [m]
float64 roll_angle_rad        # φ_s = (x4 - x3) / (2 b) [rad] (RIG.md §3)
float64 bounce_m              # x_s = (x3 + x4) / 2 [m]
bool valid                    # false when a channel was saturated or non-finite
