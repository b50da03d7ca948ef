# Realisability-constrained design of CLOC-PI 2 (issue 20; docs/tune.md "Designing for the
# stage"): the paper's CLOC-2 order -0.5 + 1.137j (N = 3, 150 Hz crossover, PI at 15 Hz and a
# low-pass, plant eq. 13) designed for the +-10 V testbed (configs/experiments/spyder.yaml).
# Decision variables: A_rho and the structure (CRONE band centre and width, non-reset poles as a
# multiple of f_h, the low-pass corner), each over a stated range. Constraints: DF phase margin
# >= 30 deg (the paper's design value), DF validity margin >= 0.05, and every Table II run on the
# nominal testbed and 16 perturbed stages converging with |u| <= 10 V and no clipping. Target:
# DF phase slope at 150 Hz >= 90 deg/dec (the paper asks 150 deg/dec of CLOC-2). The plant family
# is table2_robustness.yaml's perturbations (stated assumptions there, never fitted).
kind: cloc
name: cloc_pi_2_designed
description: CLOC-PI 2 designed for the +-10 V testbed (order -0.5 + 1.137j, 150 Hz)
controller: ../controllers/cloc_pi_2.yaml
experiment: ../experiments/spyder.yaml
design:
  variables:
    centre_hz: [40, 400]
    decades: [0.6, 2.0]   # around the paper's 1.5 decades
    nonreset_factor: [0.3, 4]
    lowpass_hz: [300, 2000]
  constraints:
    phase_margin_deg: 30
    phase_slope_deg_per_dec: 90
    validity_margin: 0.05
    clip_fraction: 0.0
  objective: phase_slope
  low_frequency_hz: 10
  structures: 128
  a_rho_step: 0.1
  candidates: 96
  plants: 17
  seed: 0
  perturbations:   # = configs/campaigns/table2_robustness.yaml (its comments give the sources)
    mass: {distribution: uniform, low: 0.8, high: 1.2}
    stiffness: {distribution: uniform, low: 0.8, high: 1.2}
    damping: {distribution: loguniform, low: 0.5, high: 2.0}
    gain: {distribution: uniform, low: 0.85, high: 1.15}
    second_mode_stiffness: {distribution: loguniform, low: 0.5, high: 2.0}
    amplifier_bandwidth: {distribution: loguniform, low: 0.4, high: 2.5}
    delay_samples: {distribution: uniform, low: 0.0, high: 1.0}
    extra_resonance:
      probability: 0.5
      frequency_hz: {distribution: loguniform, low: 300, high: 3000}
      damping: {distribution: loguniform, low: 0.005, high: 0.05}
      relative_gain: {distribution: uniform, low: -0.2, high: 0.2}
