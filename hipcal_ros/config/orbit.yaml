# Parameters of the orbit node (hipcal-orbit --ros-args --params-file FILE).
orbit:
  ros__parameters:
    first_orbit: 1              # orbit number of the first apogee seen (earlier events: minus one)
    # OBT of each event (obt_ticks) from /hipcal/time/corrected: a line through the formats around it
    obt_window_s: 300.0         # span of the line on each side of the event, s
    obt_max_gap_s: 60.0         # widest spacing of formats still taken as no gap (a hand-over's), s
    obt_reach_s: 43200.0        # how far from the event formats are looked for (its longest wait in data time), s
    obt_curvature_per_s: 3.0e-10      # stated bend of OBT - TT for events in gaps or beyond the tags, 1/s
    uncalibrated_delay_sigma_s: 0.03  # error assumed for a station delay not calibrated yet, s
    # /diagnostics thresholds (the level and reason each node publishes; see README "Diagnostics")
    diag_min_period_s: 36000.0      # WARN when an orbit (apogee to apogee) is shorter, s
    diag_max_period_s: 40000.0      # WARN when an orbit is longer, s (a missed apogee doubles it)
    diag_max_rejected_fraction: 0.1 # ERROR above this share of input messages rejected (any rejection: WARN)
    diag_stale_data_s: 86400.0      # WARN when the input's data time is this far past the last event published, s (0: off)
    output_window: 64           # events a flow-controlled consumer may have outstanding
    expect_consumers: [""]      # consumers to wait for before publishing (reprocess sets it)
    consumer_timeout: 60.0      # publish anyway after this long without them, s
    diagnostics_period_s: 1.0   # wall-clock period of /diagnostics, s
