# The identified motor-speed command -> roll model H(s) of RIG.md §7 (eq 8.1 with the s² term of
# identification report 7.5), as printed. NOTE (RIG.md §7 known inconsistencies): its sign is
# POSITIVE, opposite to eq 8.2 and to the emulated twin (RIG.md §8 chain, research units). A design
# on this file run against the twin has the wrong feedback sign: `ahis design lqg` predicts on the
# twin and reports the closed loop as unstable. Flip the numerator's sign to use it with the twin.
description: "H(s) of RIG.md §7 (eq 8.1 + s² term), printed sign"
input_unit: command_unit
output_unit: mrad
tf:
  num: [100.5, 6330.0]
  den: [1.0, 14.58, 190.3, 2280.0, 24.69]
disturbance:
  tf: {num: [-97.64, 1.063e4], den: [1.0, 1.547, 176.7]}
