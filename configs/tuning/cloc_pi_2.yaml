# Tuning of CLOC-2: order -0.5 + 1.137j (-10 dB/dec, 150 deg/dec) over 1.5 decades, N = 3.
# Filter = the CLOC block of configs/controllers/cloc_pi_2.yaml (Table I lists, band
# [20.2437, 640.39] Hz); its a_rho diag(0.29, -0.26, 0.3) (Table I) is the reference.
kind: cloc
name: cloc_pi_2
description: CLOC-2 A_rho tuning, order -0.5 + 1.137j over 1.5 decades (Table I filter)
controller: ../controllers/cloc_pi_2.yaml
step: 0.05
points: 21
top: 5
