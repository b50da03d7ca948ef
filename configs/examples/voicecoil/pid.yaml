# PID for the voice-coil stage, 80 Hz crossover: the lead centred on crossover (f_d = f_c/3,
# f_t = 3 f_c), integrator at f_c/10, low-pass at 10 f_c.
name: VC PID
plant: plant.yaml
controller:
  kp: auto
  crossover_hz: 80
  blocks:
    - type: pi
      f_i_hz: 8
    - type: lead_lag
      f_d_hz: 26.67
      f_t_hz: 240
    - type: lowpass1
      f_hz: 800
