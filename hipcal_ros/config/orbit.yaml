# Parameters of the orbit node (hipcal-orbit --ros-args --params-file FILE).
orbit:
  ros__parameters:
    first_orbit: 1              # orbit number of the first apogee seen (earlier events: minus one)
    # /diagnostics thresholds (the level and reason each node publishes; see README "Diagnostics")
    diag_min_period_s: 36000.0      # WARN when an orbit (apogee to apogee) is shorter, s
    diag_max_period_s: 40000.0      # WARN when an orbit is longer, s (a missed apogee doubles it)
    diag_max_rejected_fraction: 0.1 # ERROR above this share of input messages rejected (any rejection: WARN)
    diag_stale_data_s: 86400.0      # WARN when the input's data time is this far past the last event published, s (0: off)
    output_window: 64           # events a flow-controlled consumer may have outstanding
    expect_consumers: [""]      # consumers to wait for before publishing (reprocess sets it)
    consumer_timeout: 60.0      # publish anyway after this long without them, s
    diagnostics_period_s: 1.0   # wall-clock period of /diagnostics, s
