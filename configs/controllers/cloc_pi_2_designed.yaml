# Designed by `cloc tune` (realisability-constrained design, docs/tune.md) on configs/experiments/spyder.yaml:
# REALISABLE on 17 plants (nominal + 16 perturbed) x 4 Table II runs: peak |u| 9.708 of 10, clipped 0 % of samples.
# DF: phase slope 46.36 deg/dec at 150 Hz (target 90.0), PM 49.22 deg, GM 20.0 dB, |L1| 46.73 dB at 10 Hz; K_p 0.705045 per output unit.
# Cost: 5,267,712 DF evaluations, 1112 closed-loop simulations.
name: CLOC-PI 2 designed
description: CLOC-PI 2 designed for the +-10 V testbed (order -0.5 + 1.137j, 150 Hz); designed by cloc
  tune for configs/experiments/spyder.yaml
plant: ../plant/spyder.yaml
controller:
  kp: auto
  crossover_hz: 150.0
  blocks:
  - type: cloc
    poles_hz: [54.63947431592595, 122.71128235839461, 275.5893794104938]
    zeros_hz: [81.88333139715213, 183.89650935190656, 413.0013468527737]
    nonreset_poles_hz: [952.2577271098941, 952.2577271098941, 952.2577271098941]
    a_rho: [-0.8, -0.9, 0.8999999999999995]
    alpha: -0.5
    beta: 1.137
    band_hz: [44.63361025488494, 505.58707563511945]
  - {type: pi, f_i_hz: 15.0}
  - {type: lowpass1, f_hz: 775.8713952373498}
