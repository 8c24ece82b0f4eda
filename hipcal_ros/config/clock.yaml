# Parameters of the clock node (hipcal-clock --ros-args --params-file FILE).
# Written by `hipcal params clock` from what the node declares; do not edit: change
# the declaration (a stage's config dataclass) and run `hipcal params --write`.
# Tagged time -> per-orbit clock solutions and corrected time; OBT -> UTC on request.
clock:
  ros__parameters:
    # offset model per orbit: spline (knots from the data) or cubic (FAST: third-order polynomial
    # per orbit) (one of: spline, cubic) [str]
    model: spline
    # finest knot spacing tried by the cross-validation, s [float; 60..]
    min_knot_spacing_s: 900.0
    # coarsest knot spacing tried (beyond it: no interior knot), s [float; 60..]
    max_knot_spacing_s: 14400.0
    # data of each neighbouring orbit taken into an orbit's fit (continuity at the boundary), s
    # [float; 0..]
    overlap_s: 3600.0
    # widest overlap: a window that would end inside a stretch of uncalibrated delay is widened to
    # take ``overlap_s`` of calibrated formats beyond it, up to this, s [float; 0..]
    max_overlap_s: 28800.0
    # how far past the end of the fit window the corrected stream must be before an orbit closes, s
    # [float; 0..]
    margin_s: 600.0
    # residuals beyond this many robust sigmas are rejected [float; 2..]
    outlier_sigma: 5.0
    # fraction of an orbit's tags rejected above which the solution is flagged QUALITY_OUTLIERS
    # [float; 0..1]
    outlier_fraction: 0.05
    # formats on each side of a candidate step (step detection) [int; 3..]
    step_window: 12
    # step detection threshold in sigmas of the step statistic [float; 3..]
    step_sigma: 8.0
    # threshold near a reported heater anomaly, sigmas [float; 3..]
    heater_step_sigma: 5.0
    # how far from a reported heater anomaly the lower threshold applies (reports give the minute or
    # the day), s [float; 0..]
    heater_window_s: 3600.0
    # how close to its reported time a heater anomaly happened (reports give the minute): where no
    # format lies that close, the break is put in that gap of the data, s [float; 0..]
    heater_report_s: 60.0
    # smallest step taken as a discontinuity, s [float; 0..]
    min_break_s: 0.0005
    # formats this close to a break (the shift takes up to a minute) are left out of the fit, s
    # [float; 0..]
    break_guard_s: 40.0
    # longest half-width of a heater shift's transition estimated from the tags beside a break (the
    # shift takes about a minute): tags inside it are left out of the fit and the model's error
    # there covers the shift, s [float; 0..]
    transition_max_s: 90.0
    # gaps of the data longer than this put the unknown timing of the rate change inside them into
    # the errors (seed 8.2: perigee heating), s [float; 1..]
    gap_min_s: 120.0
    # a-priori level of the clock's wander in gaps of the data, counted as one gap in its estimate
    # from the window's gaps (integrated random walk: rate change d over T of variance q T; seed
    # 8.2: drift changes 'as much as 1e-6 over less than an hour', taken as 3 sigma over 3600 s),
    # 1/s [float; 0..]
    gap_wander_prior_per_s: 3.1e-17
    # the rate's step at each perigee passage (/hipcal/orbit/events) in the formal errors: it
    # changes there within minutes (seed 8.2, Figure 8.7: the spacecraft heats up during a perigee
    # passage), mostly in a gap of the data, where the smooth curve spreads it (kink_cover) [bool]
    perigee_kinks: true
    # prior on the rate's step at a perigee, in the fit with a kink there that sizes it (seed 8.2:
    # drift changes 'as much as 1e-6 over less than an hour', taken as 3 sigma): where one side's
    # level is free (a stretch of uncalibrated delay) the data hardly fix it [float; 1e-12..]
    perigee_kink_sigma: 3.3e-07
    # prior on the offset's second derivative (rate change per s; seed: 1e-6 in under an hour),
    # bridges gaps with honest errors, 1/s [float; 1e-15..]
    curvature_sigma_per_s: 3.0e-10
    # prior on the zero point of a stretch whose station delay is not calibrated yet (flag bit 2), s
    # [float; 1e-06..]
    uncalibrated_sigma_s: 0.1
    # /diagnostics WARN when the last orbit's spline residual rms is above this, s (a tag noise of
    # 0.2 ms fits to ~0.2 ms) [float; 0..]
    diag_max_rms_residual_s: 0.0005
    # fewest usable tags in an orbit before it is flagged QUALITY_FEW_TAGS [int; 1..]
    min_tags: 100
    # how long solved orbits stay open to revision by revised corrected times, s [float; 0..]
    revision_horizon_s: 86400.0
    # most discontinuities looked for in one orbit [int; 0..]
    max_breaks: 10
    # a stretch of uncalibrated delay whose fitted zero point is known to better than this is
    # published as a bridged station delay (/hipcal/clock/station_delays), s [float; 0..]
    bridge_max_sigma_s: 0.002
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
