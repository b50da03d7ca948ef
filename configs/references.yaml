# References of the paper's experiments (Section V), used by `cloc simulate` and `cloc table2`.
# Keys are the names given to --reference (quote them: YAML reads a bare 1 as a number).
#
# Scans: fourth-order (snap-limited) moves after Lambrechts, Boerlage and Steinbuch (2005).
#   The paper gives only the range (100 um) and the time of one scan 0 -> 100 um (397, 235 and
#   93 ms). The bounds (velocity, acceleration, jerk, snap) are solved by cloc for that scan
#   time (cloc_cli.trajectory.solve_bounds) with a fixed profile shape, the relative segment
#   durations t_s : t_j : t_a : t_v (project choice: 1 : 1 : 2 : 16, half the scan at constant
#   velocity; the three references are then time-scaled copies of each other).
#   One run = lead-in at 0, then `cycles` x (scan up, dwell, scan down, dwell).
#   RMS and max |e| are taken from the start of the first scan to the end of the run.
references:
  "1":
    type: scan
    description: reference 1, one scan 0 -> 100 um in 397 ms (paper, Section V)
    distance_um: 100
    scan_time_ms: 397
    shape: [1, 1, 2, 16]
    cycles: 1
    lead_in_ms: 20
    dwell_ms: 100
  "2":
    type: scan
    description: reference 2, one scan 0 -> 100 um in 235 ms (paper, Section V)
    distance_um: 100
    scan_time_ms: 235
    shape: [1, 1, 2, 16]
    cycles: 1
    lead_in_ms: 20
    dwell_ms: 100
  "3":
    type: scan
    description: reference 3, one scan 0 -> 100 um in 93 ms (paper, Section V)
    distance_um: 100
    scan_time_ms: 93
    shape: [1, 1, 2, 16]
    cycles: 1
    lead_in_ms: 20
    dwell_ms: 100
  step:
    type: step
    description: 3 um step, unfiltered (paper Fig. 8)
    amplitude_um: 3
    at_ms: 5
  steady:
    type: constant
    description: steady state at 0 with sensor noise on (paper, Table II last column)
    value_um: 0
  sine:
    type: sine
    description: 10 um sine at 20 Hz, 20 periods (a periodic reference, as cloc predict uses)
    amplitude_um: 10
    frequency_hz: 20
    cycles: 20
