# Parameters of the orbit node (hipcal-orbit --ros-args --params-file FILE).
# Written by `hipcal params orbit` from what the node declares; do not edit: change
# the declaration (a stage's config dataclass) and run `hipcal params --write`.
# Apogee/perigee events and orbit numbers from the ephemeris.
orbit:
  ros__parameters:
    # Orbit number of the first apogee seen (events before it get this number minus one); 0: the
    # mission's number of that apogee, apogees since launch 1989-08-08 from its UTC
    # (mission.orbit.mission_orbit_number), so that orbit N is the mission's orbit N
    # [int; 0..4294967295]
    first_orbit: 0
    # OBT of an event: span of the line through the corrected times on each side of it, s
    # [float; 30..7200]
    obt_window_s: 300.0
    # OBT of an event: the widest spacing of formats around it still taken as no gap (a
    # hand-over's), s [float; 11..]
    obt_max_gap_s: 60.0
    # OBT of an event: how far from it formats are looked for (an event waits at most this long in
    # data time for the corrected times after it), s [float; 600..]
    obt_reach_s: 43200.0
    # OBT of an event in a gap or beyond the tags: the stated bend of OBT - TT (its rate changes by
    # up to ~1e-6 in an hour), 1/s [float; 0..]
    obt_curvature_per_s: 3.0e-10
    # OBT of an event: the error assumed for a station delay no hand-over has calibrated yet
    # (Goldstone's configurations differ by tens of ms), s [float; 0..]
    uncalibrated_delay_sigma_s: 0.03
    # /diagnostics WARN when an orbit (apogee to apogee) is shorter than this, s [float; 0..]
    diag_min_period_s: 36000.0
    # /diagnostics WARN when an orbit (apogee to apogee) is longer than this, s (a missed apogee
    # doubles it) [float; 0..]
    diag_max_period_s: 40000.0
    # Messages a flow-controlled consumer may have outstanding per output topic [int; 1..100000]
    output_window: 64
    # Fully qualified names of flow-controlled consumers to wait for before publishing [str[]]
    expect_consumers: ['']
    # Stop waiting for expect_consumers after this long and publish anyway, s [float; 0..]
    consumer_timeout: 60.0
    # /diagnostics ERROR when more than this share of input messages is rejected (any rejection is a
    # WARN) [float; 0..1]
    diag_max_rejected_fraction: 0.1
    # /diagnostics WARN when the inputs' data time is this far past the last solution published, s
    # (0: no check) [float; 0..]
    diag_stale_data_s: 86400.0
    # Wall-clock period of this node's /diagnostics status, s [float; 0.05..60; read-only]
    diagnostics_period_s: 1.0
