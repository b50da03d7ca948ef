# CgLp-PI's GSORE CgLp (Table I: w_r = 78.9 Hz, w_ralpha = 68.6138 Hz): gamma from the corner
# correction (w_r / w_ralpha)^2 = M(gamma) (cloc_cli/cglp.py), damping 1 (REFERENCE.md default),
# lead roll-off 10 w_c = 1500 Hz.
kind: cglp
name: cglp_pi_gsore
description: GSORE CgLp of CgLp-PI, gamma from Table I's corner frequencies
order: 2
f_r_hz: 78.9
f_ralpha_hz: 68.6138
damping: 1.0
f_f_hz: 1500
at_hz: 150
