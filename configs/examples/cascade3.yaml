# A raw reset element (the issue's example): three cascaded lags with partial reset.
name: cascade3
controller:
  blocks:
    - type: reset_state_space
      A: [[-103.67, 0, 0], [481.29, -481.29, 0], [0, 2233.7, -2233.7]]
      B: [103.67, 0, 0]
      C: [0, 0, 1]
      D: 0
      a_rho: [0.21, -0.22, 0.1]   # diagonal of A_R, one entry per state; 1 = not reset
