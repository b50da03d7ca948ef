# Realisability-constrained CLOC-PI design on the voice-coil flexure stage (issue 20 "the same
# flow on a non-Spyder stage"): configs/examples/voicecoil/ (1 kg, 25 Hz first mode, 900 Hz
# parasitic mode, nm per A), its 8 kHz +-3 A experiment, 80 Hz crossover; the CLOC-1 order
# -0.5 + 0.9475j (125 deg/dec asked, 90 deg/dec as the realisability target here as for the
# Spyder). The experiment's truth is a transfer-function model, so the family perturbs what such a
# model has: the drive gain (+-15 %, amplifier and motor constant) and the loop delay (0-1 sample).
kind: cloc
name: voicecoil_cloc_designed
description: CLOC-PI designed for the voice-coil stage at 8 kHz, +-3 A
controller: ../examples/voicecoil/cloc_pi.yaml
beta: 0.9475
experiment: ../examples/voicecoil/experiment.yaml
design:
  variables:
    centre_hz: [20, 250]
    decades: [0.7, 2.5]
    nonreset_factor: [0.3, 4]
    lowpass_hz: [200, 1500]
  constraints:
    phase_margin_deg: 30
    phase_slope_deg_per_dec: 90
    validity_margin: 0.05
    clip_fraction: 0.0
  objective: phase_slope
  low_frequency_hz: 5
  structures: 64
  a_rho_step: 0.1
  candidates: 48
  plants: 17
  seed: 0
  perturbations:
    gain: {distribution: uniform, low: 0.85, high: 1.15}
    delay_samples: {distribution: uniform, low: 0.0, high: 1.0}
