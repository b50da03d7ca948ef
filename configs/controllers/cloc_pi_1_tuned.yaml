# CLOC-PI 1, tuned variant: identical to cloc_pi_1.yaml except a_rho.
# Provenance: `cloc tune configs/tuning/cloc_pi_1.yaml --step 0.01` (201^3 grid, 21 band
# frequencies, L-BFGS-B refinement from the 5 best grid points); a_rho = the best refined point
# copied from results/tune/cloc_pi_1/best.csv. Objective J (docs/tune.md, normalised RMS slope
# deviation over the band) = 0.342541; Table I's a_rho gives 0.414854 on the same objective.
#
# CLOC-PI 1: complex-order filter of order -0.5 + 0.9475j over two decades centred on w_c, N = 3.
# Table I: w_p,m = [16.5, 76.6, 355.5] Hz, w_z,m = [35.55, 165.0, 766.0] Hz,
#          A_rho = diag(0.21, -0.22, 0.1), w_i = 15 Hz.
# Derived: band [11.2415, 1124.29] Hz reproduces these lists by the CRONE formula with alpha = -0.5
#          (REFERENCE.md, < 3e-4 relative); it sets the non-reset poles w~_p,m = 10 f_h = 11242.9 Hz
#          (REFERENCE.md default "well above w_h").
# Defaults: low-pass 1500 Hz (10 w_c); K_p for 150 Hz crossover.
name: CLOC-PI 1 (tuned)
description: CLOC-PI 1, order -0.5 + 0.9475j, two decades (Table I filter, tuned A_rho)
plant: ../plant/spyder.yaml
controller:
  kp: auto
  crossover_hz: 150
  blocks:
    - type: cloc
      poles_hz: [16.5, 76.6, 355.5]     # Table I
      zeros_hz: [35.55, 165.0, 766.0]   # Table I
      a_rho: [-0.043284764895962606, 0.05452623116047154, -0.06841919448226802]  # tuned (see header)
      alpha: -0.5                       # paper, Section IV
      beta: 0.9475                      # paper, Section IV
      band_hz: [11.2415, 1124.29]       # derived (REFERENCE.md), sets w~_p = 10 f_h
    - type: pi
      f_i_hz: 15                        # Table I caption
    - type: lowpass1
      f_hz: 1500                        # default 10 w_c (REFERENCE.md)
