# The realistic testbed of the paper's Section V (the default of `cloc simulate`, `cloc table2`
# and `cloc campaign`): the loop runs on a higher-order surrogate of the stage while design and
# feedforward keep the identified model, and the command is limited as the FPGA's analog output
# limits it. The exact-model loop (model = plant, no limits) is spyder_exact.yaml.
# Units as the keys say; cloc works in SI inside. Provenance of every value is in the comments.
name: spyder-testbed
description: Spyder testbed, surrogate stage, +-10 V FPGA output, 10 kHz loop, 100 nm encoder
references: ../references.yaml
plant:
  truth: ../plant/spyder_surrogate.yaml  # simulated: two-mass + drive, first mode of eq. (13)
  model: ../plant/spyder.yaml            # design (kp: auto) and feedforward: eq. (13)
sample_rate_hz: 10000            # paper: 10 kHz FPGA (NI CompactRIO)
encoder_resolution_nm: 100       # paper: Mercury M2000 encoder, 100 nm (0 disables quantisation)
sensor_noise:                    # added to the encoder signal in runs with sensor_noise: true
  distribution: uniform          # project reading of "white noise of amplitude 2 um":
  amplitude_um: 2.0              #   uniform in [-2, 2] um (gaussian: std = amplitude)
controller_discretisation: tustin # the usual digital controller; zoh: exact for a held error but
                                 #   u[k] cannot see e[k] (about one sample of loop delay)
computation_delay_samples: 0.2   # assumption (no source): 20 us from the encoder read to the
                                 #   DAC update (FPGA computation + conversion); the ZOH hold
                                 #   itself is simulated exactly. Campaigns vary it in [0, 1].
saturation:                      # the FPGA's analog output range (NI C-series AO: +-10 V)
  min: -10
  max: 10
  anti_windup: none              # the paper describes none: the DAC clips, the states run on
  blocks_reset: false            # resets follow the error's sign alone (paper's reset law)
feedforward:
  type: filtered_inverse         # the model (not the truth) inverted, made strictly proper
  poles_hz: [1500, 1500, 1500]   # (1 + s/w_f)^-3, w_f = 10 w_c: G^-1 has relative degree -2
seed: 0                          # sensor-noise seed (overridden by --seed)
divergence:                      # a run is diverged (reported, not written) when a quantity leaves
                                 #   its own scale (docs/simulate.md "Divergence"):
  error_factor: 10               # |r - y_q| > 10 x (peak |r|, encoder step, noise amplitude)
  command_factor: 1.0e+4         # |feedback command| > 1e4 x the actuator range (else the
                                 #   feedforward peak / error scale x controller gain)
  state_factor: 1.0e+6           # loop state > 1e6 in reachability coordinates (units-free)
runs:                            # per reference; duration_s defaults to the trajectory's length
  "1": {feedforward: true, sensor_noise: false}
  "2": {feedforward: true, sensor_noise: false}
  "3": {feedforward: true, sensor_noise: false}
  step: {duration_s: 0.08, feedforward: false, sensor_noise: false}
  steady: {duration_s: 2.0, feedforward: false, sensor_noise: true}
