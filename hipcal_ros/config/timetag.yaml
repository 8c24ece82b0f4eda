# Parameters of the timetag node (hipcal-timetag --ros-args --params-file FILE): seed 8.2,
# ground-station time tagging. Times in s, UTC POSIX unless said otherwise.
timetag:
  ros__parameters:
    # Station table, one row per station: CODE lat_deg lon_deg height_m valid_from valid_to
    # (WGS84 geodetic, east longitude positive, height above the ellipsoid; validity in UTC).
    # A tag from a station not listed, or outside its validity, is rejected and counted.
    stations:
      - "ODW 49.712 8.972 400.0 1989-08-08T00:00:00 1993-08-15T00:00:00"    # Odenwald
      - "PER -31.806 115.888 20.0 1989-08-08T00:00:00 1993-08-15T00:00:00"  # Perth
      - "KRU 5.251 -52.805 15.0 1989-08-08T00:00:00 1993-08-15T00:00:00"    # Kourou
      - "GDS 35.342 -116.874 944.0 1990-03-15T00:00:00 1993-08-15T00:00:00" # Goldstone (DSS-16)
    reference_stations: [ODW, PER]  # stations whose reported delays are taken as correct; the others are re-calibrated against them
    reconfigured_stations: [GDS]    # stations whose delay may change between any two passes (Goldstone): each pass its own epoch in the hand-over network
    ephemeris_lead_s: 180.0         # a tag is held until the ephemeris reaches this far past it (or ends)
    ephemeris_max_gap_s: 180.0      # ephemeris samples further apart are a gap: tags in it are rejected
    lockin_model_span_s: 7200.0     # span of corrected emission TT - OBT in the running model lock-ins are found against
    lockin_tolerance_s: 0.2         # largest distance from a whole second taken as a lock-in; further: outlier (flag bit 1)
    handover_max_gap_s: 120.0       # largest gap between two stations' formats taken as a hand-over
    handover_span_s: 1800.0         # stretch of each station's formats fitted at a hand-over
    handover_degree: 2              # degree of the OBT polynomial both stations share at a hand-over (seed: second order), the lowest tried
    handover_max_degree: 6          # the highest tried: the degree of least Bayesian information score is used
    handover_min_formats: 12        # fewest formats of each station for a hand-over solution
    delay_jump_threshold_s: 0.005   # smallest sudden change of a station's delay (format to format, or between hand-overs)
    clock_step_threshold_s: 0.002   # smallest clock shift (heater anomaly) cut out of a hand-over stretch
    clock_step_window: 6            # formats averaged on each side when sizing a delay jump or finding a clock shift
    revision_horizon_s: 86400.0     # how long corrected blocks are kept for revision by a later hand-over
    # /diagnostics thresholds (the level and reason each node publishes; see README "Diagnostics")
    diag_max_handover_sigma_s: 0.0005  # WARN when the last relative delay's formal error is above this, s
    diag_max_unsolved_fraction: 0.5    # WARN when more than this share of hand-overs had too few formats
    diag_max_rejected_fraction: 0.1    # ERROR above this share of input messages rejected (any rejection: WARN)
    diag_stale_data_s: 86400.0         # WARN when the inputs' data time is this far past the last solution published, s (0: off)
    output_window: 64               # blocks a flow-controlled consumer may have outstanding
    expect_consumers: [""]          # consumers to wait for before publishing (reprocess sets it)
    consumer_timeout: 60.0          # publish anyway after this long without them, s
    diagnostics_period_s: 1.0       # wall-clock period of /diagnostics, s
