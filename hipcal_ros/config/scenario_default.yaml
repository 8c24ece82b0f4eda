# hipcal simulator scenario: the default mission model.
# Every value carries its unit (in the key or the comment) and its source: "seed" = chapter 8
# of the Hipparcos calibration report (../shared/seed), "design" = DESIGN.md's mission model,
# "assumption" = chosen here where the seed is silent, with the reason.
# A --scenario FILE is merged over this one key by key; every section has "enabled".
# Mission days count from 1989-01-01T00:00 UTC (day 0; seed: day 450 is then the March 1990
# equinox with its long eclipses, day 545 the gyro 4->5 switch, day 900 the tank change). The
# orbit, the scanning law's phase, period decay and thruster drifts follow the mission date, so
# a run started on any date reproduces that date; keys named day_offset count from the run's
# start instead.

start: "1991-03-05"            # default --start (UTC); near Table 8.4's reference day 800 (seed)
block_s: 320.0                 # length of one raw telemetry block, s (assumption: transport choice, 150 frames)
ephemeris_block_s: 3600.0      # length of one ephemeris block, s (assumption)
chunk_s: 21600.0               # simulation chunk: memory is bounded by one chunk, s (assumption)
truth_series: true             # write truth/series/*.npz (~7 MB a day); false keeps only the tables
mission_start_utc: "1989-08-08"  # launch: orbit numbers count apogees from here (assumption: launch date of Hipparcos)

orbit:
  enabled: true
  elements_epoch: "1989-01-01" # UTC at which the elements below hold: mission day 0 (convention above)
  period_s: 38345.5            # s at the epoch: gives 38343 s at the start of the observations (seed Table 8.2:
                               # 10.650 h) and 38327 s near day 1030 (seed 8.1) with the decay below
  period_decay_s_per_year: 5.0 # s/yr at the mean perigee height (assumption, fitted to the two seed periods)
  decay_scale_height_m: 60000.0  # assumption: decay 3-4x the average at the lowest perigees (seed 8.1)
  perigee_height_m: 526000.0   # design: mean perigee height
  perigee_height_swing_m: 80000.0  # assumption: lowest near local noon (seed Fig. 8.2 shape)
  inclination_deg: 6.8         # design
  raan_deg: 45.0               # deg at the epoch (assumption). Whatever the node, the Sun crosses the orbital
                               # plane during each eclipse season, so the longest eclipses (days ~440-465) reach
                               # ~130 min at this apogee (seed: "almost 90 minutes", Fig. 8.3; DESIGN ~100 min)
  arg_perigee_deg: 147.0       # deg at the epoch: perigee passes local noon (lowest perigee) near mission
                               # days 447 and 1032 (seed Fig. 8.2: ~441 and ~1030)
  mean_anomaly_deg: 120.0      # deg at the epoch (assumption)
  perigee_longitude_rate_deg_day: 0.3741  # seed: 588.7 d between Sun conjunctions = 0.9856 - 360/588.7
  ephemeris_step_s: 60.0       # design: 60 s ephemeris samples
  ephemeris_error:             # the published ephemeris is ESOC's orbit determination, not the truth
    enabled: true              # (issue 23.4); its velocities are the exact derivative of its positions
    rtn_rms_m: [2.0, 6.0, 1.5] # rms radial / along-track / cross-track, m (assumption: "positions off by
                               # metres", issue 23.4; once- and twice-per-rev element-error patterns,
                               # Montenbruck & Gill, Satellite Orbits, 2000, sec. 8)
    variation_days: [1.0, 5.0] # the pattern's amplitudes change over these periods, days (assumption: a new
                               # determination every few days)

shadow:                         # the truth's Earth shadow (sim/shadow.py): the world's, richer than the orbit
                                # node's and the torque fit's model (mission/eclipse.py: spherical Earth of the
                                # equatorial radius, no atmosphere, geometric Sun, uniform disc; issue 23.4).
                                # Nothing here is drawn: no random stream.
  enabled: true
  sun_light_time: true          # the Sun where the light reaching the satellite left it, ~499 s earlier: in the
                                # geocentric frame the annual aberration, 20.5" behind the geometric Sun
                                # (IAU constant of aberration 20.49552"; Explanatory Supplement to the
                                # Astronomical Almanac, 1992, sec. 3.25); ~4 km on the shadow at apogee
  limb_darkening: 0.6           # u of the linear limb-darkening law I(mu)/I(1) = 1 - u (1 - mu) of the solar
                                # disc in total light: the grey-atmosphere (Eddington) law (2 + 3 mu)/5, close
                                # to the Sun's (Allen's Astrophysical Quantities, 4th ed., 2000, sec. 14.7);
                                # 0: a uniform disc
  oblate_earth: true            # the Earth a WGS-84 spheroid (flattening 1/298.257): its silhouette along the
                                # Sun's rays an ellipse, up to 21 km smaller towards the poles (Espenak & Meeus,
                                # Five Millennium Canon of Lunar Eclipses, NASA TP-2009-214172, on the shadow's
                                # oblateness; the orbit node's docstring: < 10 s at a GTO edge)
  atmosphere:                   # grazing refraction and extinction (sim/shadow.py): the shadow is wider and
                                # softer than the bare Earth's; its half-light edge ~25-30 km above the surface
                                # at apogee (lunar eclipses: the umbra is enlarged as by a layer of ~1/85 of the
                                # Earth's radius, Danjon 1951, the rule of Espenak & Meeus 2009)
    enabled: true
    refractivity: 2.93e-4       # n - 1 of air at the surface (visible; Edlen 1966): with the grazing path
                                # sqrt(2 pi R / H) a ray at the surface is bent by 71', twice the horizontal
                                # refraction of 35' (Baum & Code 1953, AJ 58, 108: bending and defocusing of
                                # rays by an exponential atmosphere; Elliot & Olkin 1996, Annu. Rev. Earth
                                # Planet. Sci. 24, 89, on stellar occultations)
    scale_height_m: 7000.0      # density scale height of the stratosphere, 20-50 km, where the edge's rays
                                # pass (US Standard Atmosphere 1976: 6.3-7.6 km there)
    vertical_optical_depth: 0.29  # broadband extinction of the solar flux at the zenith: ~75 % of it reaches sea
                                  # level on a clear day (e.g. Liou, An Introduction to Atmospheric Radiation,
                                  # 2002, ch. 3); x the grazing air mass: opaque below ~20 km tangent height

thermal:                        # one lumped temperature, 1 = steady full sunlight at 1 AU
  enabled: true
  time_constant_s: 5400.0      # assumption: cools visibly within a 90-min eclipse (seed Fig. 8.6)
  perigee_heating: 3.0         # assumption: heating input at 500 km altitude (drag, Earth IR), relative to sunlight
  perigee_heating_scale_height_m: 50000.0  # assumption: atmospheric scale height near 500 km
  perigee_longitude_modulation: 0.6   # assumption: atmospheric density differs with longitude (seed Fig. 8.7)
  spin_modulation: 0.03        # assumption: local exposure over the 2.13 h rotation (seed Fig. 8.7)

clock:
  enabled: true
  obt_start_ticks: 1000000000000  # OBT counter at the start epoch (assumption)
  rate_offset: 1.0e-6          # mean d(OBT-UTC)/dt (assumption: max drift ~0.07 s/orbit, seed 8.2)
  rate_per_temperature: -1.4e-6  # d rate / d temperature: faster when cold (seed Fig. 8.5, 8.6); magnitude
                                 # assumption: a 90-min eclipse changes the rate by ~1e-6 (seed 8.2)
  heater_anomalies: []         # list of {day: mission day | day_offset: days after the start, size_s: s,
                               # reported: true|false (default true)}: near-discrete shifts of OBT-UTC (seed 8.2)
  heater_shift_duration_s: 60.0  # assumption: "almost discrete" = over one minute
  heater_anomaly_rate_per_year: 1.5   # random heater anomalies besides the listed ones (seed 8.2 gives no count:
                                      # assumption, a few over the mission's ~3.4 years)
  heater_anomaly_unreported_fraction: 0.25  # random anomalies no operations report mentions (assumption,
                                            # issue 23.4: "now and then"; the clock must find them itself)
  heater_anomaly_size_s: [0.001, 0.010]  # magnitude of a random shift, uniform, either sign (assumption: ms level,
                                         # "almost discrete shifts", seed 8.2)
  rate_flicker_sigma: 1.0e-8   # oscillator rate noise besides the thermal law (no exact smooth model fits it):
                               # stationary std of each of the Markov components below, dimensionless (assumption:
                               # a few % of the 2-5e-7 thermal swings per orbit, seed 8.2)
  rate_flicker_time_constants_s: [1000.0, 10000.0, 100000.0]  # flicker-like (1/f) as Markov processes a decade
                                                              # apart (assumption)
  rate_random_walk_per_sqrt_s: 1.0e-12  # random walk of the rate, 1/sqrt(s) (assumption: ~1e-8 over the mission)

stations:                       # code: reported receiver delay (s) and its true correction (s, the truth)
  # Positions and validity come from the station table hipcal_ros/mission/stations.py (what the
  # ground knows); a station may be given lat_deg, lon_deg, height_m, available_from (and
  # available_to, default never) here to add one that is not in the table. A station receives
  # only inside its validity; a span past the last one's end is refused.
  ODW: {reported_delay_s: 0.0132, delay_correction_s: 0.0}      # assumption
  PER: {reported_delay_s: 0.0118, delay_correction_s: 0.0}      # a reference as ODW (seed 8.2: "the much more
                                                                 # reliable Odenwald and Perth timings"): their
                                                                 # reported delays define the ground time scale
  KRU: {reported_delay_s: 0.0125, delay_correction_s: -0.0004}  # assumption
  GDS: {reported_delay_s: 0.0140, delay_correction_s: 0.021}    # assumption (seed Fig. 8.4: tens of ms)

ground:
  enabled: true
  elevation_mask_deg: 5.0      # acquisition above this elevation (assumption)
  below_horizon_deg: 1.0       # tracking may continue this far below the horizon (seed 8.2 step 5)
  handover_gap_s: [15.0, 55.0] # gap at a hand-over, uniform (seed: usually less than a minute)
  handover_at_elevation_deg: 8.0  # hand over when the tracking station sinks below this and another is up (assumption)
  tag_noise_s: 0.0002          # white noise of a ground time tag, s (assumption)
  tag_noise_pass_spread: 0.3   # each pass's noise level is tag_noise_s x exp(N(0, this)): receiver and link
                               # differ from pass to pass (assumption, issue 23.4: "a per-pass level")
  tag_outlier_probability: 2.0e-4  # a tag now and then off by far more than the noise (a misread time code;
                                   # assumption, issue 23.4: ~1.5 a day)
  tag_outlier_size_s: [0.002, 0.020]  # its error, uniform, either sign, s (assumption: 10-100x the noise, up
                                      # to beyond the 5-ms delay-jump threshold)
  reference_delay_error_s: {ODW: 2.0e-5, PER: 3.0e-5}
                               # rms of a reference station's true delay error, drawn once per pass, s: the
                               # node takes ODW and PER as exact, no hand-over between them can show it
                               # (assumption, issue 23.4: "tens of microseconds"; seed 8.2 calls their
                               # timings "much more reliable", not perfect)
  drop_uncovered_telemetry: true  # no station, no telemetry (seed: contact > 60 % of the time)
  relock_rate_per_hour: 0.25   # re-locks on the 1-s block signal during a pass, per hour of tracking (assumption:
                               # a lock-in stretch lasts "from a (re)lock to the next re-lock", minutes to hours)
  lockin_probability_per_lock: {ODW: 0.0, PER: 0.00028, KRU: 0.0019, GDS: 0.0032}
                               # per (re)lock: seed 11 cases in the mission, 1 Perth, 4 Kourou, 6 Goldstone, over
                               # the locks a 9-day run makes (PER 3.9, KRU 2.3, GDS 2.4 a day) in ~920 days of
                               # observations (Goldstone ~790)
  lockin_two_second_fraction: 0.09  # seed: one of the 11 was 2 s
  lockin_events: []            # forced: list of {station: KRU, pass: n (n-th pass of that station in the run),
                               # seconds: 1, start_h: hours into the pass (0 = acquisition), duration_h: until a
                               # re-lock (absent: the next random re-lock)}
  goldstone_delay_states_s: [0.021, 0.048, -0.004, 0.067]
                               # true delay corrections of Goldstone's equipment configurations, s (seed Fig. 8.4:
                               # sudden changes of several tens of ms; values: assumption)
  goldstone_change_probability_per_pass: 0.08  # a change of configuration at a pass start (assumption)
  goldstone_change_rate_per_hour: 0.01         # a change inside a pass, per hour (assumption)
  goldstone_jumps: []          # forced: list of {pass: n, correction_s: c, at_h: hours into the pass (0 = start)}

attitude:
  enabled: true
  spin_rate_arcsec_s: 168.75   # seed / design: 2.1333 h rotation period
  sun_angle_deg: 43.0          # design: revolving scanning law
  precession_rev_per_year: 6.4 # design
  inertia_kg_m2: [[534.0, -5.3, 4.6], [-5.3, 590.0, 5.9], [4.6, 5.9, 495.0]]
                               # design (A: diagonal from the seed's gyro-4 figures); off-diagonals ~1/100: assumption
  sun_pointing: []             # list of {day | day_offset, duration_days: n}: z axis on the Sun (seed 8.5)
  # the ground's attitude reconstruction (sim/reconstruction.py): star transits fitted by a B-spline
  reconstruction_transits_per_s: [0.125, 0.125, 0.25]  # x, y (inclined slits), z (vertical slits), per s (seed 8.3:
                               # one every 8 s vertical, 16 s inclined, per field of view; two fields)
  reconstruction_transit_noise_arcsec: 0.05  # error of one transit, arcsec (seed 8.3: "typical error ... 0.05 arcsec")
  reconstruction_star_density_modulation: 0.6  # transit rate x (1 + m cos 2 psi): galactic plane crossed twice a
                               # rotation (assumption)
  reconstruction_knot_spacing_s: 60.0  # B-spline knot spacing, s (assumption)
  reconstruction_firing_rate_error_arcsec_s: 0.01  # error of the calibrated velocity change the fit removes at
                               # each firing, per axis, arcsec/s (seed 8.4: 0.01-0.02 arcsec/s after a firing)
  reconstruction_bent_ramps: false  # true: the ramp removed at a firing bends with the spin of the nominal frame
                               # (the error's curvature jumps by -w_nom x dw there); false: a straight ramp, whose
                               # missing bend the spline smooths into rate errors of ~4e-3 dw across x/y for a
                               # minute or two (x/y rate errors' rms about doubled; not the torque ratios' bias, issue 22)
  reconstruction_firing_knots: false  # true: a double knot at each firing (seed 8.4: the pieces joined by boundary
                               # conditions only, so the curvature is free to jump there; issue 22)

torques:
  gravity_gradient: true       # seed eq. 8.8 (Eq. 7.6)
  on_true_attitude: true       # torques act on the true attitude (up to 10' off the nominal): spin-phase harmonics
                               # to first order in the error, gravity gradient and magnetic exactly (issue 9)
  solar: true                  # seed Table 8.4: coefficient at day 800 (mas/s^2), derivative (mas/s^2/yr), at 1 AU
  solar_reference_day: 800.0
  solar_sun_pointing_factor: 0.02  # seed: "virtually disappeared" in sun-pointing mode (assumption: 2 %)
  solar_harmonics:
    x:sin1: [-2.28005, -0.00980]
    x:sin2: [0.59429, -0.00895]
    x:sin4: [-0.20310, -0.00028]
    x:sin5: [0.09826, -0.00230]
    x:sin7: [-0.01112, 0.00039]
    x:sin8: [0.00375, -0.00025]
    x:sin10: [0.01143, 0.00218]
    x:sin11: [0.00271, 0.00074]
    y:cos1: [-2.16908, 0.01662]
    y:cos2: [-0.64572, -0.00968]
    y:cos4: [-0.17513, 0.00319]
    y:cos5: [-0.09407, -0.00099]
    y:cos7: [0.00948, 0.00152]
    y:cos8: [-0.00562, 0.00000]
    y:cos10: [0.01117, 0.00020]
    y:cos11: [0.00205, 0.00036]
    z:sin3: [-0.77013, 0.00261]
    z:sin6: [-0.12250, 0.00337]
    z:sin9: [-0.02593, 0.00049]
    z:sin12: [-0.01035, 0.00106]
  other_harmonics:             # seed 8.5 "remaining coefficients" of z, not solar: values assumption, mas/s^2
    z:cos1: 0.030
    z:sin1: -0.020
    z:cos2: 0.040
    z:sin2: 0.015
  magnetic: true               # seed 8.5: moments on the satellite axes, A m^2
  magnetic_moment_am2: [0.0, -2.7, 0.3]
  eclipse_magnetic_moment_z_am2: -2.2
  constants_mas_s2: {x: 0.05, y: 0.55, z: 0.0}  # seed Fig. 8.15 (y constant ~0.5): assumption
  constant_y_modulation: {amplitude_mas_s2: 0.08, period_days: 57.07, phase_deg: 0.0}
                               # seed Fig. 8.15: 57-day modulation of the y constant (the spin axis's period,
                               # 365.25/6.4 d; amplitude, phase: assumption), a sine of mission day
  perigee_windmill: {amplitude_mas_s2: 0.15, decay_s: 14400.0}
                               # seed Fig. 8.16: y torque after a perigee passage, scaled by the thermal model's
                               # perigee heating (1 at 500 km), decaying with decay_s (values: assumption)
  earth_dipole_pole_lat_deg: 78.9   # geomagnetic north pole of a centred tilted dipole, geocentric (IGRF 1990)
  earth_dipole_pole_lon_deg: -71.1
  gyro_induced: true           # seed 8.6: offsets of an additional running gyro

impulsive_hits:                # seed 8.6: hits of the satellite by external objects; each a step of the true rates
  enabled: true                # at a frame start, recorded only in the truth (truth/hits.csv), like an unrecorded firing
  mission_days: 1230.0         # span the seed's counts refer to: the observations, ~Nov 1989 to Mar 1993 (seed, ch. 8)
  major_per_mission: 2.0       # seed: "two fairly major ones"; a Poisson rate of 2 per mission_days
  major_jump_arcsec_s: [1.5, 2.5]   # size of a major hit, uniform: seed "of the order of 2 arcsec/s" (spread: assumption)
  minor_per_mission: 12.5      # seed: "10 to 15 smaller ones" (the middle, as a Poisson rate)
  minor_jump_arcsec_s: [0.05, 0.5]  # size of a smaller hit, uniform: assumption (the seed gives none; from the
                               # reconstruction's firing-change error, 0.01-0.02"/s, up to a quarter of a major one)
                               # directions of both kinds isotropic (assumption: no preferred side)
  forced: []                   # list of {day: mission day | day_offset: days after the start, jump_arcsec_s: [x, y, z]}
                               # (satellite axes): hits at given instants, e.g. for tests

thrusters:
  enabled: true
  deadband_rad: 0.0029089      # seed: pointing kept within 10 arcmin of the nominal attitude
  trigger_fraction: 0.92       # fire when the error passes this fraction of the deadband, outward (assumption)
  return_rate_rad_s: 1.0e-5    # rate the firing aims for, back across the deadband (assumption: x/y rates ~1/100 of z, design)
  min_units: 4                 # seed: 0.05 s at the start
  max_units: 42                # seed: 0.5 s at the start
  min_units_late: 2            # seed: later in the mission 2/75 s
  min_units_late_from_day: 1100.0  # assumption
  max_units_perigee: 84        # seed: "close to perigee longer on-times were allowed" (value: assumption, 1.12 s)
  perigee_altitude_m: 5000000.0  # below this altitude the perigee limit applies (assumption)
  all_thrusters_until_day: 420.0  # seed: "initially ... all thrusters were fired" when one axis reached its limit
                                  # (end: assumption)
  z_zero_length_from_day: 1100.0  # seed: later, z fired only if at least 8/75 s was needed, else a zero-length
                                  # firing is recorded (start: assumption, with min_units_late)
  z_min_units_late: 8          # seed: 8/75 s
  attitude_updates: []         # list of {day | day_offset, offset_arcmin: [x, y, z], drift_hours: h}: a ground
                               # update reveals that the on-board attitude had drifted by offset over h hours; beyond
                               # the 10' margin the controller fires minimum lengths every frame, alternating
                               # (seed 8.4, "a number of times during the mission")
  torque_nm: [0.0280, 0.0280, 0.0300, 0.0300, 0.0240, 0.0240]  # +x -x +y -y +z -z (assumption; seed Fig. 8.9 ~20 mN thrust)
  torque_drift_per_year: 0.02  # seed Fig. 8.9: slow increase as the tanks empty (rate: assumption)
  zero_point_units: [0.65, 0.90, 0.70, 0.90, 0.60, 0.70]  # seed Table 8.3
  zero_point_drift_per_year: 0.01  # seed: slow increases of the zero points (rate: assumption)
  cross_coupling_plus_z: [-0.028, 0.086]   # seed Fig. 8.10
  cross_coupling_minus_z: [-0.089, -0.019] # seed Fig. 8.10
  firing_noise_rad_s: [4.85e-8, 9.70e-8]   # seed: 0.01"/s tank 1, 0.02"/s tank 2
  tank_change_day: 900.0       # seed: change of gas tank at day 900
  drift_reference_day: 300.0   # mission day at which torque_nm and zero_point_units hold; the drifts count from
                               # it (assumption: start of the observations, Nov 1989)
  tank2_torque_factor: 1.04    # seed Fig. 8.9: discontinuity at the change (size: assumption)
  tank2_zero_point_increase_units: 0.03  # seed: "some increase coinciding with the gas-tank change-over"

gyros:
  enabled: true
  quantum_rad: 1.5707963267948966e-07  # seed: 9e-6 deg
  integration_s: 2.1333333333333333    # seed: two 16/15 s readouts summed per observational frame
  # Per gyro: input axis (satellite axes; 1, 2 in the xy plane, 3-5 tilted towards z: design/assumption),
  # scale, drift at the reference temperature (arcsec/s, seed 0.1-0.4), drift per unit temperature
  # (arcsec/s), white readout noise (arcsec/s; reset noise = readout/sqrt(3) gives lag-1 -0.2 before
  # quantisation, seed 8.3), angular momentum of the rotor in satellite axes (N m s; gyro 4 from the
  # seed's 2.200 / 3.305 mas/s^2 offsets), active intervals in mission days (seed 8.3, Fig. 8.8).
  units:
    1: {axis: [0.8660, 0.5000, 0.0010], scale: 1.00020, drift_arcsec_s: 0.21, drift_per_temperature_arcsec_s: 0.04,
        noise_arcsec_s: 0.012, angular_momentum_nms: [0.0, 0.0, 0.0], active: [[0, 1260], [1320, 1390]],
        failing: [[1260, 1320]]}
    2: {axis: [-0.5000, 0.8660, -0.0008], scale: 0.99985, drift_arcsec_s: -0.15, drift_per_temperature_arcsec_s: 0.03,
        noise_arcsec_s: 0.004, angular_momentum_nms: [0.0, 0.0, 0.0], active: [[0, 2000]]}
    3: {axis: [-0.4695, -0.2711, 0.8403], scale: 1.00030, drift_arcsec_s: 0.38, drift_per_temperature_arcsec_s: 0.20,
        noise_arcsec_s: 0.020, angular_momentum_nms: [0.0060, -0.0040, 0.0], active: [[1390, 2000]],
        heater: false, wave_arcsec_s: 0.025, wave_hz: 0.1488}
    4: {axis: [0.4695, -0.2711, 0.8403], scale: 0.99990, drift_arcsec_s: -0.27, drift_per_temperature_arcsec_s: 0.05,
        noise_arcsec_s: 0.015, angular_momentum_nms: [-0.011540, 0.006966, 0.0], active: [[0, 545], [740, 760]],
        momentum_variation: {days: [[505, 545]], amplitude: 0.04, period_h: 5.0}}
        # gyro 4 breaking down before the switch (seed 8.3): its momentum wobbling by 4 % (amplitude, period,
        # days: assumption; 4 % echoes the seed's 8.6 excess)
    5: {axis: [0.0, 0.5422, 0.8403], scale: 1.00010, drift_arcsec_s: 0.12, drift_per_temperature_arcsec_s: 0.05,
        noise_arcsec_s: 0.010, angular_momentum_nms: [0.0050, 0.0070, 0.0], active: [[545, 2000]]}
  failing_noise_factor: 8.0    # seed Fig. 8.8: gyro 1 breaking up (assumption: noise x8); a failing gyro is emitted
  drift_random_walk_arcsec_s_per_sqrt_day: 0.01  # random-walk part of every drift, arcsec/s per sqrt(day)
                                                 # (assumption: Fig. 8.8's slow wander, ~0.1"/s over 100 days)
  burst_rate_per_day: 0.3      # seed: noise bursts, erratic (rate: assumption)
  burst_duration_s: [300.0, 1800.0]
  burst_noise_factor: 10.0
  destorage: true              # seed: idle gyros tested once a month, only the day reported
  destorage_interval_days: 30.0
  destorage_first_day_offset: 0.6  # assumption: first test 0.6 d after the start (so that short runs show one)
  destorage_run_s: 3600.0      # assumption: running between end of spin-up and start of spin-down
  destorage_spin_s: 60.0       # seed: about 1 minute each
