# Parameters of the thruster node (hipcal-thruster --ros-args --params-file FILE).
# Written by `hipcal params thruster` from what the node declares; do not edit: change
# the declaration (a stage's config dataclass) and run `hipcal params --write`.
# Firings, attitude, orbit events, ops reports, de-storages -> thruster calibrations.
thruster:
  ros__parameters:
    # orbits per rolling window (5 x 10.7 h = 2.2 days; seed 8.4: on average two days), stepped per
    # orbit [int; 1..]
    window_orbits: 5
    # the operations reports (gas-tank changes, de-storage days) of a time are taken as in once the
    # telemetry is this far past it, s (a report later than that is counted late_cut) [float; 0..]
    ops_lag_s: 21600.0
    # a window closes once every input has passed its end by this much data time, s [float; 0..]
    margin_s: 600.0
    # how long behind the data a solved window stays open to a revised de-storage, s [float; 0..]
    revision_horizon_s: 172800.0
    # fewest firings (on-time > 0) of a thruster in a window; fewer: published undetermined (NaN,
    # QUALITY_FEW_FIRINGS) [int; 2..]
    min_firings: 6
    # longest on-time accepted, units of 1/75 s (seed: 42, longer near perigee) [int; 1..]
    max_units: 200
    # attitude samples fitted on each side of a firing [int; 4..]
    fit_samples: 30
    # fewest attitude samples a side needs [int; 3..]
    min_fit_samples: 8
    # longest on-time counted as a minimum-length firing of an out-of-margin recovery, units
    # [int; 1..]
    recovery_max_units: 8
    # fewest consecutive frames of alternating firings of an out-of-margin recovery [int; 2..]
    recovery_min_run: 8
    # a-priori inertia tensor, xx, kg m^2 (the torques of Fig. 8.9; the torque node calibrates
    # ratios only) [float]
    inertia_xx_kg_m2: 534.0
    # a-priori inertia tensor, yy, kg m^2 [float]
    inertia_yy_kg_m2: 590.0
    # a-priori inertia tensor, zz, kg m^2 [float]
    inertia_zz_kg_m2: 495.0
    # a-priori inertia tensor, xy, kg m^2 [float]
    inertia_xy_kg_m2: -5.3
    # a-priori inertia tensor, xz, kg m^2 [float]
    inertia_xz_kg_m2: 4.6
    # a-priori inertia tensor, yz, kg m^2 [float]
    inertia_yz_kg_m2: 5.9
    # mass centre's offset from the z thrusters' plane the report predicts the cross-coupling from
    # (Fig. 8.10), m [float]
    mass_centre_offset_m: 0.72
    # /diagnostics WARN when the last window's rms of measured - predicted change (worst axis) is
    # above this, rad/s [float; 0..]
    diag_max_prediction_rms_rad_s: 2.0e-07
    # /diagnostics WARN when the last window's rms of (measured - predicted) / sigma (worst axis) is
    # above this [float; 0..]
    diag_max_prediction_z: 3.0
    # Inputs no node of the run publishes (set by hipcal reprocess; of: /hipcal/gyro/destorage): not
    # subscribed, taken as ended [str[]]
    absent_inputs: ['']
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
