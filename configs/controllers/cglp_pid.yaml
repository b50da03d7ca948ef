# CgLp-PID (GFORE): CgLp (FORE reset lag + linear lead) in the PID framework of eq. (12).
# The reset element comes first in the chain: it is fed by the tracking error e (REFERENCE.md).
# Table I: w_r = 50 Hz, w_ralpha = 35.7 Hz, w_d = 68.4 Hz, w_t = 328.8 Hz, w_i = 15 Hz.
# Derived: gamma from (w_r, w_ralpha) by the GFORE corner correction
#          w_r/w_ralpha = sqrt(1 + theta^2), theta = 4 (1 - gamma)/(pi (1 + gamma))  -> gamma = 0.1298
#          (computed by cloc, not written here, so Table I stays verbatim).
# Defaults: CgLp lead roll-off w_f = 10 w_c = 1500 Hz (first order); low-pass 1500 Hz;
#           K_p solved for 150 Hz crossover.
name: CgLp-PID (GFORE)
description: CgLp-PID with a GFORE-based CgLp (Table I)
plant: ../plant/spyder.yaml
controller:
  kp: auto
  crossover_hz: 150
  blocks:
    - type: cglp
      order: 1               # FORE
      f_r_hz: 50             # Table I
      f_ralpha_hz: 35.7      # Table I
      # f_f_hz defaults to 10 x crossover = 1500 Hz (REFERENCE.md)
    - type: pi
      f_i_hz: 15             # Table I caption
    - type: lead_lag
      f_d_hz: 68.4           # Table I
      f_t_hz: 328.8          # Table I
    - type: lowpass1
      f_hz: 1500             # default 10 w_c (REFERENCE.md)
