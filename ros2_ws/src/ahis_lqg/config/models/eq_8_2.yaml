# The chapter-8 design model, eq 8.2 of RIG.md §7 (the realisation the rig's controller used).
# Its own transfer function is −(73.42 s + 5842)/(s⁴ + 14.46 s³ + 197.3 s² + 2332 s):
# negative command sign, like the emulated twin (RIG.md §8 chain u̇→u→y) in research units.
description: "eq 8.2 (RIG.md §7): motor-speed command -> roll angle, as realised on the rig"
input_unit: command_unit
output_unit: mrad
ss:
  A: [[-14.46, -12.33, -9.11, -5.21e-11],
      [16.0, 0.0, 0.0, 0.0],
      [0.0, 16.0, 0.0, 0.0],
      [0.0, 0.0, 1.0, 0.0]]
  B: [[4.0], [0.0], [0.0], [0.0]]
  C: [[0.0, 0.0, -0.07, -5.70]]
  D: [[0.0]]
disturbance:   # RIG.md §8: roll-moment disturbance w [kN·m] -> roll [mrad]
  tf: {num: [-97.64, 1.063e4], den: [1.0, 1.547, 176.7]}
