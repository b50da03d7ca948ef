# Diagnostic variant of spyder.yaml: the controller discretised by ZOH instead of Tustin (see
# docs/simulate.md: the ZOH equivalent of a strictly proper controller adds about one sample of
# loop delay, and both CLOC-PI loops then diverge at 10 kHz).
name: spyder-10khz-zoh
description: Spyder stage model, 10 kHz loop with a ZOH-discretised controller (diagnostic)
references: ../references.yaml
sample_rate_hz: 10000            # paper: 10 kHz FPGA
encoder_resolution_nm: 100       # paper: Mercury M2000 encoder, 100 nm (0 disables quantisation)
sensor_noise:                    # added to the encoder signal in runs with sensor_noise: true
  distribution: uniform          # project reading of "white noise of amplitude 2 um":
  amplitude_um: 2.0              #   uniform in [-2, 2] um (gaussian: std = amplitude)
controller_discretisation: zoh   # the point of this variant
computation_delay_samples: 0     # FPGA computes within the sample; 1 = one-sample delay
saturation: null                 # or {min: -10, max: 10} (command units); paper gives none
feedforward:
  type: filtered_inverse         # plant model inverted, made strictly proper (paper)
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
