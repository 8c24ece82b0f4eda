# Parameters of the clock node (hipcal-clock --ros-args --params-file FILE): seed 8.2, on-board
# time drift. Times in s; OBT as obt_ticks / 230400.
clock:
  ros__parameters:
    model: spline                 # offset model per orbit: spline (knots from the data) or cubic (FAST: third-order polynomial per orbit)
    min_knot_spacing_s: 900.0     # finest knot spacing tried by the cross-validation, s
    max_knot_spacing_s: 14400.0   # coarsest knot spacing tried (beyond it: no interior knot), s
    overlap_s: 3600.0             # data of each neighbouring orbit taken into an orbit's fit (continuity at the boundary), s
    max_overlap_s: 28800.0        # widest overlap: a window ending inside a stretch of uncalibrated delay reaches overlap_s of calibrated formats past it, s
    margin_s: 600.0               # how far past the end of the fit window the corrected stream must be before an orbit closes, s
    outlier_sigma: 5.0            # residuals beyond this many robust sigmas are rejected
    outlier_fraction: 0.05        # fraction of an orbit's tags rejected above which the solution is flagged QUALITY_OUTLIERS
    step_window: 12               # formats on each side of a candidate step (step detection)
    step_sigma: 8.0               # step detection threshold in sigmas of the step statistic
    heater_step_sigma: 5.0        # threshold near a reported heater anomaly, sigmas
    heater_window_s: 3600.0       # how far from a reported heater anomaly the lower threshold applies, s
    heater_report_s: 60.0         # reports give the minute: no format that close to one, the break goes in that gap of the data, s
    min_break_s: 0.0005           # smallest step taken as a discontinuity, s
    break_guard_s: 40.0           # formats this close to a break (the shift takes up to a minute) are left out of the fit, s
    gap_min_s: 120.0              # gaps of the data longer than this put the unknown timing of the rate change inside them into the errors, s
    curvature_sigma_per_s: 3.0e-10  # prior on the offset's second derivative (bridges gaps with honest errors), 1/s
    uncalibrated_sigma_s: 0.1     # prior on the zero point of a stretch whose station delay is not calibrated yet (flag bit 2), s
    diag_max_rms_residual_s: 0.0005  # /diagnostics WARN when the last orbit's spline residual rms is above this, s
    min_tags: 100                 # fewest usable tags in an orbit before it is flagged QUALITY_FEW_TAGS
    revision_horizon_s: 86400.0   # how long solved orbits stay open to revision by revised corrected times, s
    max_breaks: 10                # most discontinuities looked for in one orbit
    diag_max_rejected_fraction: 0.1   # ERROR above this share of input messages rejected (any rejection: WARN)
    diag_stale_data_s: 86400.0        # WARN when the inputs' data time is this far past the last solution published, s (0: off)
    output_window: 64             # solutions a flow-controlled consumer may have outstanding
    expect_consumers: [""]        # consumers to wait for before publishing (reprocess sets it)
    consumer_timeout: 60.0        # publish anyway after this long without them, s
    diagnostics_period_s: 1.0     # wall-clock period of /diagnostics, s
