# hipcal simulator: the hard cases packed into 3 days, for the estimators' tests.
#   hipcal simulate --days 3 --seed 1 --scenario hipcal_ros/config/scenario_stress.yaml --out OUT
# Merged over scenario_default.yaml (every other value, unit and source as documented there).
# Mission days count from 1989-01-01 (day 0). This file overrides the calendar to bring cases
# together that the mission had months apart (a leap second and a long eclipse season); each
# override says so. Times "day_offset" count from the start below; "start_h"/"at_h" are hours
# into the n-th pass (0-based) of that station in this run. The run's truth (load_truth) lists
# every case with its exact times, so tests need not rely on the hours given here.

start: "1989-12-31T06:00:00"   # mission day 364.25: the 1990-01-01 leap second falls 18 h into the run (case 1)

orbit:
  # case 2, a long eclipse season (calendar override): the orbit plane is tilted to 25 deg and
  # turned so that the Sun lies in it on 1990-01-01 with the perigee at local noon: every
  # apogee is eclipsed for ~134 min (the mission's longest, near day 450). Not the mission's
  # geometry; the default scenario has it.
  elements_epoch: "1990-01-01T12:00:00"
  inclination_deg: 25.0        # calendar override (mission: 6.8)
  raan_deg: 347.4              # deg at the epoch above: the Sun in the orbital plane (override)
  arg_perigee_deg: 292.5       # deg at the epoch: perigee towards the Sun (override)

stations:
  # Goldstone joined in mid-March 1990; it is brought forward so that its cases fit (override)
  GDS: {lat_deg: 35.342, lon_deg: -116.874, height_m: 944.0, available_from: "1989-08-08",
        reported_delay_s: 0.0140, delay_correction_s: 0.021}

clock:
  # case 3, a heater anomaly: OBT - UTC shifts by +8 ms within a minute, 1.3 days in
  heater_anomalies: [{day_offset: 1.3, size_s: 0.008}]
  heater_anomaly_rate_per_year: 0.0   # only the listed one (the random ones would blur the case)
  # case 4, the oscillator's own noise, 5x the default so that it is visible in 3 days
  rate_flicker_sigma: 5.0e-8

ground:
  # case 5, each lock-in size, as stretches from a (re)lock to a re-lock, not whole passes:
  lockin_events:
    - {station: PER, pass: 0, seconds: 1, start_h: 0.0, duration_h: 1.5}    # at acquisition, 1.5 h
    - {station: KRU, pass: 1, seconds: -1, start_h: 2.0, duration_h: 0.25}  # a re-lock inside the pass, 15 min
    - {station: GDS, pass: 0, seconds: 2, start_h: 0.5, duration_h: 2.0}    # the 2-s case, inside the pass
    - {station: PER, pass: 1, seconds: -2}                                  # at acquisition, to the next random re-lock
  lockin_probability_per_lock: {ODW: 0.0, PER: 0.0, KRU: 0.0, GDS: 0.0}    # only the listed ones
  # case 6, Goldstone equipment changes: inside a pass (the case that looks like a clock
  # break) and back again, and one at a pass start
  goldstone_jumps:
    - {pass: 0, at_h: 3.0, correction_s: 0.058}
    - {pass: 0, at_h: 4.5, correction_s: 0.021}   # returns to the first configuration
    - {pass: 1, at_h: 0.0, correction_s: -0.004}  # at acquisition
  goldstone_delay_states_s: [0.021, 0.058, -0.004, 0.048]
  goldstone_change_probability_per_pass: 0.0      # only the listed ones
  goldstone_change_rate_per_hour: 0.0

attitude:
  # case 7, sun-pointing mode (solar torques vanish; slews of 3 h each way)
  sun_pointing: [{day_offset: 2.3, duration_days: 0.5}]

thrusters:
  # case 8, the gas-tank change (zero points up, torques x1.04, firing noise doubled), 1.6 days in
  tank_change_day: 365.85      # mission day (override: the mission changed tanks on day 900)
  # case 11, an out-of-margin recovery: a ground update 2.0 days in reveals the on-board
  # attitude 14' off in y; minimum-length firings in every frame, alternating, for minutes
  attitude_updates: [{day_offset: 2.0, offset_arcmin: [0.0, 14.0, 0.0], drift_hours: 6.0}]

gyros:
  # case 9, a de-storage of each idle gyro (3 and 5 at this date) 0.4 days in, only its day reported
  destorage_first_day_offset: 0.4
  # case 10, noise bursts: the default rate (0.3 a day per gyro) gives a few on the running gyros
