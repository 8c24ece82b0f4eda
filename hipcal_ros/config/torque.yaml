# Parameters of the torque node (hipcal-torque --ros-args --params-file FILE).
# Written by `hipcal params torque` from what the node declares; do not edit: change
# the declaration (a stage's config dataclass) and run `hipcal params --write`.
# Attitude, ephemeris, orbit events, clock solutions, firings, de-storages -> torques.
torque:
  ros__parameters:
    # fixed Ixx the ratios are scaled to (seed Table 7.1) [float; 1..]
    ixx_kg_m2: 534.0
    # a-priori tensor Ixx Iyy Izz Ixy Ixz Iyz, kg m^2 (seed: correct to a few per cent) [float[]]
    apriori_inertia_kg_m2: [534.0, 590.0, 495.0, -5.0, 4.0, 6.0]
    # local polynomial half window, frames [int; 2..]
    derivative_half_width: 15
    # local polynomial degree [int; 1..6]
    derivative_degree: 3
    # solar torques' scale in sun-pointing mode [float; 0..1]
    sun_pointing_factor: 0.02
    # geomagnetic north pole latitude (IGRF 1990) [float]
    dipole_pole_lat_deg: 78.9
    # geomagnetic north pole longitude (IGRF 1990) [float]
    dipole_pole_lon_deg: -71.1
    # eclipse z moment used when an orbit cannot determine it (seed 8.5) [float]
    eclipse_moment_prior_am2: -2.2
    # eclipse data needed to solve the eclipse moment, s [float; 0..]
    min_eclipse_s: 300.0
    # sunlit spin revolutions needed beside an eclipse (seed 8.5) [float; 0..]
    min_sunlit_revolutions: 2.0
    # spin period, s (2.1333 h) [float; 1..]
    spin_period_s: 7680.0
    # usable frames needed for a solution [int; 100..]
    min_frames: 3000
    # a coefficient whose variance inflation (normalised design) exceeds this is published as
    # undetermined [float; 1..]
    max_vif: 300.0
    # a magnetic moment with a larger formal error is published as undetermined [float; 0..]
    max_moment_sigma_am2: 0.05
    # condition number flagged as ill-conditioned [float]
    max_condition: 10000.0
    # block length of the errors' correlated-noise estimate, s [float; 10..]
    block_s: 300.0
    # the errors' estimate: the block jackknife (jackknife), with the adjacent blocks' cross terms
    # (pairs), or with each coefficient's negative cross term shrunk by the blocks holding its
    # information (shrunk) (one of: jackknife, pairs, shrunk) [str]
    covariance: shrunk
    # covariance shrunk: a coefficient whose information sits in n effective blocks takes the share
    # 1 - this / n of its cross term (none below this) [float; 0..]
    cross_term_blocks: 8.0
    # frames nearer the Earth's centre are not used, m [float; 0..]
    min_radius_m: 0.0
    # edges of the distance to the nearest firing (s) within which the accelerations' noise is
    # estimated apart (the weights) [float[]]
    noise_bins_s: [40.0, 60.0, 90.0, 120.0, 200.0]
    # decay of the y torque after a perigee (seed Fig. 8.16), s: fitted as two exponentials (the
    # previous perigee's tail, this perigee's), the y constant published as the orbit's mean; 0: not
    # modelled [float; 0..]
    windmill_decay_s: 14400.0
    # frames nearer a firing (a stretch's end) than this are not used, s [float; 0..]
    min_edge_distance_s: 0.0
    # passes of eq. 8.8, each with the previous pass's tensor (seed: 2) [int; 2..8]
    passes: 3
    # residuals beyond this many sigma are rejected [float; 2..]
    outlier_sigma: 5.0
    # how far past an orbit's end every input must be before the orbit is solved, s [float; 0..]
    margin_s: 600.0
    # how long a solved orbit stays open to revision by a revised clock solution or de-storage, s
    # [float; 0..]
    revision_horizon_s: 86400.0
    # a firing frame whose velocity change (measured and predicted, combined) is known to better
    # than this on every axis is modelled (the derivative goes on across it, the step taken out);
    # otherwise, and always at 0, it is excluded and cuts the stretch, rad/s [float; 0..]
    join_sigma_rad_s: 0.0
    # an orbit whose frames span longer than this (apogees missing: orbit events without OBT) is not
    # fitted: it goes out empty, its frames counted as rejected (orbit_too_long), s [float; 1..]
    max_orbit_s: 120000.0
    # frames this close to a de-storage spin-up or spin-down are excluded too, s [float; 0..]
    spin_margin_s: 120.0
    # look for impulsive hits in the reconstructed rates, report them and cut their zones from the
    # fit (seed 8.6); false: no search, no hits [bool]
    hit_search: true
    # knot spacing of the attitude reconstruction's spline, s: the shape a hit takes in the
    # reconstructed rates [float; 1..]
    hit_knot_s: 60.0
    # a hit's significance (root of the chi-square over the axes) at least this, whatever the
    # false-alarm rate gives (the errors' tails are not Gaussian) [float; 0..]
    hit_min_sigma: 12.0
    # a hit's rate change |J| at least this, rad/s (0.1 arcsec/s: the reconstruction's own error
    # steps next to firings reach 0.09) [float; 0..]
    hit_min_jump_rad_s: 4.84813681109536e-07
    # false hits per orbit the chi-square threshold allows (over the independent windows scanned)
    # [float; 1e-12..]
    hit_false_alarms: 0.01
    # no hit is looked for this near a de-storage spin, a sun-pointing interval or a firing whose
    # change is unknown, s (the reconstruction rings there) [float; 0..]
    hit_quiet_margin_s: 480.0
    # frames either side of a hit left out of the fit (its ringing: 4 knots of 60 s) [int; 0..]
    hit_zone_frames: 112
    # /diagnostics WARN when the last orbit's rms residual of the accelerations is above this,
    # rad/s^2 (~0.4 mas/s^2) [float; 0..]
    diag_max_rms_residual_rad_s2: 2.0e-09
    # /diagnostics WARN when the last orbit's condition number is above this [float; 1..]
    diag_max_condition: 1000000.0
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
