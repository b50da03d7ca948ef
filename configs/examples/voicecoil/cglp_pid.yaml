# CgLp-PID for the voice-coil stage, 80 Hz crossover: a first-order CgLp (GFORE + lead) in front
# of the PID of pid.yaml.
name: VC CgLp-PID
plant: plant.yaml
controller:
  kp: auto
  crossover_hz: 80
  blocks:
    - type: cglp
      order: 1
      f_r_hz: 50
      gamma: 0.2
      f_f_hz: 800
    - type: pi
      f_i_hz: 8
    - type: lead_lag
      f_d_hz: 26.67
      f_t_hz: 240
    - type: lowpass1
      f_hz: 800
