# Clegg integrator 1/s, state reset to zero at every zero crossing of its input (paper Fig. 2).
# DF anchor: |G_1| w = 1.61899, phase -38.146 deg; odd harmonics 4/(n pi w) at phase 0.
name: clegg
controller:
  blocks:
    - type: clegg
      gamma: 0
