# Identified model of the Spyder stage, actuator 1A to the position of mass 3 (paper eq. 13).
#   G(s) = 1.429e8 / (175.9 s^2 + 7738 s + 1.361e6)
# Output unit: um (the natural reading of the model: ~105 um per command unit at DC, a 100 um
# scan range). cloc converts it to metres internally, so controller gains are per metre.
# Check values (REFERENCE.md): at 150 Hz -0.709 dB, -177.30 deg; resonance near 14 Hz.
# Note the exponent form 1.429e+8: plain YAML 1.1 would read 1.429e8 as a string (cloc's loader
# accepts both).
name: spyder
description: Spyder planar stage, actuator 1A -> mass 3, identified second-order model
plant:
  type: transfer_function
  num: [1.429e+8]
  den: [175.9, 7738, 1.361e+6]
  output_unit: um
  input_unit: command
