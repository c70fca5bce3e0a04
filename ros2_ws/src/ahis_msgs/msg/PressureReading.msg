# Calibrated HIS circuit pressures (RIG.md §9, AST4100 calibrations).
std_msgs/Header header        # stamp copied from the AdcFrame
uint64 sequence               # AdcFrame sequence
float64 left_pa               # left circuit gauge pressure [Pa]
float64 right_pa              # right circuit gauge pressure [Pa]
float64 differential_pa       # left - right [Pa] (the quantity limited to 28 bar, RIG.md §6)
bool valid
