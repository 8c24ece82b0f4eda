# Parameters of the orbit node (hipcal-orbit --ros-args --params-file FILE).
orbit:
  ros__parameters:
    first_orbit: 1              # orbit number of the first apogee seen (earlier events: minus one)
    output_window: 64           # events a flow-controlled consumer may have outstanding
    expect_consumers: [""]      # consumers to wait for before publishing (reprocess sets it)
    consumer_timeout: 60.0      # publish anyway after this long without them, s
    diagnostics_period_s: 1.0   # wall-clock period of /diagnostics, s
