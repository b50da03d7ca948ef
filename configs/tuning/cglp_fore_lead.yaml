# A FORE CgLp with its lead at 50 Hz designed for a DF phase lead of 40 deg at the 150 Hz
# crossover (mode phase_lead): cloc finds gamma (and the corrected w_ralpha).
kind: cglp
name: cglp_fore_lead
description: FORE CgLp giving 40 deg of DF phase lead at 150 Hz
order: 1
f_r_hz: 50
phase_lead_deg: 40
at_hz: 150
crossover_hz: 150
