# A FORE-based CgLp around 150 Hz (paper Fig. 3): reset lag at w_ralpha, lead at w_r = 150 Hz.
# gamma = 0 here; w_ralpha follows from the GFORE corner correction (w_ralpha = w_r/sqrt(1+theta^2)).
name: cglp-fore-example
controller:
  blocks:
    - type: cglp
      order: 1
      f_r_hz: 150
      gamma: 0.0
      f_f_hz: 15000
