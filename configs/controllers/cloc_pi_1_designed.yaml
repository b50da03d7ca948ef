# Designed by `cloc tune` (realisability-constrained design, docs/tune.md) on configs/experiments/spyder.yaml:
# REALISABLE on 17 plants (nominal + 16 perturbed) x 4 Table II runs: peak |u| 9.829 of 10, clipped 0 % of samples.
# DF: phase slope 56.73 deg/dec at 150 Hz (target 90.0), PM 43.37 deg, GM 19.99 dB, |L1| 47.36 dB at 10 Hz; K_p 0.755023 per output unit.
# Cost: 5,267,712 DF evaluations, 1196 closed-loop simulations.
name: CLOC-PI 1 designed
description: CLOC-PI 1 designed for the +-10 V testbed (order -0.5 + 0.9475j, 150 Hz); designed by cloc
  tune for configs/experiments/spyder.yaml
plant: ../plant/spyder.yaml
controller:
  kp: auto
  crossover_hz: 150.0
  blocks:
  - type: cloc
    poles_hz: [65.51215509483534, 147.76935861934976, 333.3088846667391]
    zeros_hz: [98.39049313899785, 221.92980896971653, 500.58535675550036]
    nonreset_poles_hz: [846.8221304841902, 846.8221304841902, 846.8221304841902]
    a_rho: [-0.9, -0.9, 0.8999999999999995]
    alpha: -0.5
    beta: 0.9475
    band_hz: [53.45720656888211, 613.4706176184621]
  - {type: pi, f_i_hz: 15.0}
  - {type: lowpass1, f_hz: 1996.191548637485}
