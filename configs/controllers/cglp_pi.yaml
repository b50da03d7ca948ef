# CgLp-PI (GSORE): SORE-based CgLp providing all the phase lead; the linear lead is unused (a = 1).
# Table I: w_r = 78.9 Hz, w_ralpha = 68.6138 Hz, w_i = 15 Hz.
# Defaults: GSORE damping beta_r = 1 (not given in the paper, REFERENCE.md); lead roll-off second
#           order at 10 w_c = 1500 Hz with damping 1; low-pass 1500 Hz; K_p for 150 Hz crossover.
# Derived: gamma from (w_r, w_ralpha) by the GSORE corner correction (cloc_cli/cglp.py: the high-
#          frequency DF gain of the reset double integrator equals (w_r/w_ralpha)^2).
name: CgLp-PI (GSORE)
description: CgLp-PI with a GSORE-based CgLp (Table I)
plant: ../plant/spyder.yaml
controller:
  kp: auto
  crossover_hz: 150
  blocks:
    - type: cglp
      order: 2               # SORE
      f_r_hz: 78.9           # Table I
      f_ralpha_hz: 68.6138   # Table I
      damping: 1.0           # default beta_r = 1 (REFERENCE.md)
    - type: pi
      f_i_hz: 15             # Table I caption
    - type: lowpass1
      f_hz: 1500             # default 10 w_c (REFERENCE.md)
