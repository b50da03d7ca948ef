# A voice-coil flexure stage that is not the Spyder: the plant every command is tried on.
# Built from stated physical values (no measurement; a test stage for cloc itself):
#   moving mass m = 1 kg on flexures, first mode 25 Hz (k = m (2 pi 25)^2 = 24674 N/m, zeta 0.02),
#   motor constant 10 N/A (command in A), collocated parasitic mode: antiresonance 800 Hz,
#   resonance 900 Hz (zeta 0.02 each); output in nm.
#   P(s) = 10e9 (s^2/wz^2 + 2 zz s/wz + 1) / ((m s^2 + c s + k)(s^2/wp^2 + 2 zp s/wp + 1))  [nm/A]
# Static gain 4.053e5 nm/A. tests/_voicecoil.py builds the same model and its FRF.
name: voicecoil
description: voice-coil flexure stage, 1 kg, 25 Hz first mode, 900 Hz parasitic mode, nm per A
plant:
  type: transfer_function
  num: [3.957859e+2, 7.957747e+4, 1.0e+10]
  den: [3.127197e-8, 7.270041e-6, 1.000816e+0, 6.457718e+0, 2.467401e+4]
  output_unit: nm
  input_unit: A
