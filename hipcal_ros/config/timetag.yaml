# Parameters of the timetag node (hipcal-timetag --ros-args --params-file FILE).
# Written by `hipcal params timetag` from what the node declares; do not edit: change
# the declaration (a stage's config dataclass) and run `hipcal params --write`.
# Time tags -> corrected emission times and station delays.
timetag:
  ros__parameters:
    # Station table, one row per station: 'CODE lat_deg lon_deg height_m valid_from valid_to' (WGS84
    # geodetic, east positive; ISO UTC). A tag from a station not in it, or outside its validity, is
    # rejected [str[]]
    stations:
      - ODW 49.712 8.972 400.0 1989-08-08T00:00:00 1993-08-15T00:00:00
      - PER -31.806 115.888 20.0 1989-08-08T00:00:00 1993-08-15T00:00:00
      - KRU 5.251 -52.805 15.0 1989-08-08T00:00:00 1993-08-15T00:00:00
      - GDS 35.342 -116.874 944.0 1990-03-15T00:00:00 1993-08-15T00:00:00
    # Stations whose reported delays are taken as correct; the others are re-calibrated against them
    # at hand-overs [str[]]
    reference_stations: [ODW, PER]
    # A-priori error of each reference station's delay (one per reference_stations entry, in order),
    # s: their delays are taken as correct, yet their timings are only 'much more reliable' (seed
    # 8.2), not exact; the node cannot see the error (no hand-over between two references shows
    # which is off), only its size is assumed (tens of us, the simulator's
    # ground.reference_delay_error_s, issue 23.4). It is published as those formats' delay_sigma_s,
    # one error per pass, and carried into every delay tied through them [float[]]
    reference_delay_sigma_s: [2.0e-05, 3.0e-05]
    # Stations whose delay may change between any two passes (seed: Goldstone's configuration
    # changes): each pass is a delay epoch of its own in the hand-over network; the others keep
    # their delay across gaps until a change of it is found [str[]]
    reconfigured_stations: [GDS]
    # Hold a time tag until the ephemeris reaches this far past it (or ends), s [float; 0..]
    ephemeris_lead_s: 180.0
    # Ephemeris samples further apart than this are a gap: tags in it are rejected, s [float; 1..]
    ephemeris_max_gap_s: 180.0
    # Span of corrected emission TT - OBT in the running model the lock-ins are found against, s
    # [float; 60..]
    lockin_model_span_s: 7200.0
    # Largest distance from a whole second taken as a lock-in; further is an outlier (flagged), s
    # [float; 0.01..0.49]
    lockin_tolerance_s: 0.2
    # Largest gap between two stations' formats taken as a hand-over, s [float; 0..]
    handover_max_gap_s: 120.0
    # Stretch of each station's formats fitted at a hand-over, s [float; 60..]
    handover_span_s: 1800.0
    # Degree of the polynomial in OBT shared by both stations at a hand-over (seed: second order),
    # the lowest tried [int; 0..4]
    handover_degree: 2
    # Highest degree tried at a hand-over: the one of least Bayesian information score is used, as
    # the clock's bending over the stretch needs [int; 0..6]
    handover_max_degree: 6
    # Fewest formats of each station for a hand-over solution [int; 3..]
    handover_min_formats: 12
    # Smallest sudden change of a station's delay (format to format, or between hand-overs), s
    # [float; 0.0005..]
    delay_jump_threshold_s: 0.005
    # Smallest clock shift cut out of a hand-over stretch, s [float; 0.0002..]
    clock_step_threshold_s: 0.002
    # Formats averaged on each side when looking for clock shifts in a hand-over stretch [int; 2..]
    clock_step_window: 6
    # A format further than this many noise sigmas from its two neighbours' mean, which agree, is an
    # outlier (flagged, counted, not used) [float; 3..]
    spike_sigma: 6.0
    # Smallest departure from its neighbours taken as an outlier, s [float; 0..]
    spike_floor_s: 0.0005
    # How long corrected blocks are kept for revision by a later hand-over, s [float; 3600..]
    revision_horizon_s: 86400.0
    # /diagnostics WARN when the formal error of the last relative delay solved at a hand-over is
    # above this, s [float; 0..]
    diag_max_handover_sigma_s: 0.0005
    # /diagnostics WARN when more than this share of hand-overs had too few formats to solve
    # [float; 0..1]
    diag_max_unsolved_fraction: 0.5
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
