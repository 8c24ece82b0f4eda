# Parameters of the gyro node (hipcal-gyro --ros-args --params-file FILE).
# Written by `hipcal params gyro` from what the node declares; do not edit: change
# the declaration (a stage's config dataclass) and run `hipcal params --write`.
# Gyro readings, reconstructed attitude, orbit and operations events -> calibrations.
gyro:
  ros__parameters:
    # readings and attitude of each neighbouring orbit taken into an orbit's window (the de-storage
    # search sees a whole test that starts in the orbit), s [float; 0..]
    overlap_s: 7200.0
    # how far past the window's reach the gyro and attitude data must be before the orbit is solved,
    # s [float; 0..]
    margin_s: 600.0
    # how long a solved orbit stays open to revision by late data, s [float; 0..]
    revision_horizon_s: 86400.0
    # spacing of the drift's knots within an orbit (temperature changes in eclipses), s; 0: one
    # constant drift per orbit as the seed [float; 0..]
    drift_knot_s: 3600.0
    # readings this close to a spin interval are excluded too (the reconstructed attitude cannot
    # follow the ramp), s [float; 0..]
    destorage_margin_s: 120.0
    # fewer usable readings in an orbit: QUALITY_FEW_READINGS (fewer than 50: no fit,
    # QUALITY_NO_DATA) [int; 50..]
    min_readings: 500
    # share of an orbit's readings excluded (bursts, spin intervals) above which QUALITY_EXCLUDED is
    # set [float; 0..1]
    max_excluded_fraction: 0.2
    # orbits of noise levels the failing-gyro trend is fitted over [int; 4..]
    trend_orbits: 12
    # relative rise of the noise per orbit above which a significant trend flags the gyro failing
    # [float; 0..]
    trend_min_rise_per_orbit: 0.02
    # frames per /hipcal/gyro/rates block (a fixed OBT grid) [int; 1..]
    rate_block_frames: 256
    # a gyro whose readings lag the others' by more than this is left out of the calibrated rates, s
    # [float; 0..]
    rate_lag_s: 1800.0
    # a gyro's latest calibration is used for the rates of at most this many orbits after the usual
    # two [int; 0..]
    calibration_max_age_orbits: 3
    # an orbit whose readings span longer than this (apogees missing: orbit events without OBT) is
    # not fitted: its calibrations go out empty, the readings counted as rejected (orbit_too_long),
    # s [float; 1..]
    max_orbit_s: 120000.0
    # /diagnostics WARN when the last orbit's rms of calibrated minus reconstructed rates (worst
    # axis) is above this, rad/s (~100 mas/s: the sample bag gives 42 mas/s on x, mostly the
    # reconstruction's own smooth errors) [float; 0..]
    diag_max_rate_rms_rad_s: 5.0e-07
    # /diagnostics WARN when more gyros than this are flagged failing [int; 0..]
    diag_max_failing_gyros: 0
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
