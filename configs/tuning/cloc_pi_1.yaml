# Tuning of CLOC-1 (paper Section III-B / IV): order -0.5 + 0.9475j (-10 dB/dec, 125 deg/dec)
# over two decades, N = 3. The filter (Table I pole/zero lists, band [11.2415, 1124.29] Hz,
# non-reset poles 10 f_h) is the CLOC block of the paper controller; Table I's a_rho
# diag(0.21, -0.22, 0.1) there is evaluated as the reference. tuned.yaml is that controller
# with the tuned a_rho. step 0.05 here (make paper); --step 0.01 gives the paper's grid.
kind: cloc
name: cloc_pi_1
description: CLOC-1 A_rho tuning, order -0.5 + 0.9475j over two decades (Table I filter)
controller: ../controllers/cloc_pi_1.yaml
step: 0.05
points: 21
top: 5
