# CLOC-PI for the voice-coil stage, 80 Hz crossover: a CLOC filter of order -0.5 (N = 3) over two
# decades centred on crossover (8-800 Hz), Table I's A_rho, then a PI and a
# low-pass at 10 f_c. Non-reset poles at 10 f_h by default: above this stage's 4 kHz Nyquist
# frequency, as for the Spyder's CLOC-PI (what the design issue is about).
name: VC CLOC-PI
plant: plant.yaml
controller:
  kp: auto
  crossover_hz: 80
  blocks:
    - type: cloc
      alpha: -0.5
      n: 3
      band_hz: [8, 800]
      a_rho: [0.21, -0.22, 0.1]
    - type: pi
      f_i_hz: 8
    - type: lowpass1
      f_hz: 800
