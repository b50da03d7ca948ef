# Design from the target only: CRONE poles/zeros of s^alpha with N = 3 over the CLOC-1 band
# (REFERENCE.md: this band reproduces Table I's lists to < 3e-4), non-reset poles 10 f_h.
# tuned.yaml is a controller spec with just the tuned CLOC filter.
kind: cloc
name: cloc_1_from_target
description: CLOC filter of order -0.5 + 0.9475j, N = 3, designed from the target
alpha: -0.5
beta: 0.9475
n: 3
band_hz: [11.2415, 1124.29]
nonreset_factor: 10
