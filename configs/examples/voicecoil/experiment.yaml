# The voice-coil stage of plant.yaml in a sampled loop: 8 kHz, +-3 A current limit, one sample of
# computation delay (with the ZOH's half sample, the 1.5 samples of the FRF in tests/_voicecoil.py),
# 1 nm encoder. The truth is the model here (no surrogate): a stage for trying cloc, not a testbed.
name: voicecoil-8khz
description: voice-coil stage, 8 kHz, +-3 A, 1 sample delay, 1 nm encoder
references: ../../references.yaml
plant:
  truth: plant.yaml
  model: plant.yaml
sample_rate_hz: 8000
encoder_resolution_nm: 1
sensor_noise:
  distribution: uniform
  amplitude_um: 0.01
controller_discretisation: tustin
computation_delay_samples: 1.0
saturation:
  min: -3
  max: 3
  anti_windup: none
  blocks_reset: false
feedforward:
  type: filtered_inverse
  poles_hz: [800, 800, 800]
seed: 0
runs:
  "1": {feedforward: true, sensor_noise: false}
  "2": {feedforward: true, sensor_noise: false}
  "3": {feedforward: true, sensor_noise: false}
  step: {duration_s: 0.08, feedforward: false, sensor_noise: false}
  steady: {duration_s: 2.0, feedforward: false, sensor_noise: true}
