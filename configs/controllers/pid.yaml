# Benchmark PID of the paper, eq. (12):  K_p (s + w_i)/s * (1 + s/w_d)/(1 + s/w_t) * 1/(1 + s/w_f)
# Table I: w_i = 15 Hz (all controllers), w_d = 16.43 Hz, w_t = 1369.3 Hz.
# Derived/default: w_f = 10 w_c = 1500 Hz (REFERENCE.md decisions: the paper omits w_f).
#                  K_p solved so the DF open loop crosses 0 dB at w_c = 150 Hz (paper, Section IV).
name: PID
description: Linear PID benchmark (Table I)
plant: ../plant/spyder.yaml
controller:
  kp: auto
  crossover_hz: 150          # paper: all controllers cross over at 150 Hz
  blocks:
    - type: pi
      f_i_hz: 15             # Table I caption
    - type: lead_lag
      f_d_hz: 16.43          # Table I
      f_t_hz: 1369.3         # Table I
    - type: lowpass1
      f_hz: 1500             # default 10 w_c (REFERENCE.md)
