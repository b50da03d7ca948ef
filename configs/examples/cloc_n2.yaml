# A CLOC filter with N = 2 (paper Fig. 4: "N = 2 ... heuristically chosen alpha and A_rho").
# alpha = -0.5 over one decade around 150 Hz; the A_rho entries are a heuristic choice of ours.
name: cloc-n2-example
controller:
  blocks:
    - type: cloc
      alpha: -0.5
      beta: 0.9475
      n: 2
      centre_hz: 150
      decades: 2
      a_rho: [0.3, -0.2]
