# One sample of the rig's raw analog inputs, as the microcontroller's 12-bit ADC
# saw them, converted back to transducer volts (RIG.md §1, §9). Published by the
# plant (emulated rig) or the rig bridge (physical rig) once per tick (1 kHz).
std_msgs/Header header        # stamp: sample time (emulated time in lockstep)
uint64 sequence               # tick index k, +1 per sample; gaps mean lost samples
float64 lvdt_left_v           # left LVDT output [V] (about ±10 V range)
float64 lvdt_right_v          # right LVDT output [V]
float64 pressure_left_v       # left HIS circuit transducer [V] (1-5 V = 0-100 bar)
float64 pressure_right_v      # right HIS circuit transducer [V]
uint32 saturated_channels     # bit i set: channel i (order above) clipped at the ADC range
