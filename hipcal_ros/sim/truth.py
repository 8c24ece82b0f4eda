"""The simulator's truth beside the bag: documented tables and series (see TRUTH_README).
Only tests, benchmarks and reports read it."""
from __future__ import annotations

import csv
import pathlib

import numpy as np
import yaml

from .. import __version__
from ..mission.eclipse import eclipse_intervals, in_eclipse
from ..mission.geometry import sun_geocentric_m
from ..mission.orbit import exposure_factor
from ..mission.timescales import mission_day

TRUTH_README = """# Truth of a simulated mission (hipcal simulate)

Written beside the raw bag; read only by tests, benchmarks and reports, never by the pipeline.
Times are UTC POSIX s unless a name says otherwise; OBT in ticks of 1/230400 s.

- `scenario.yaml`: the full scenario used (default merged with --scenario), with seed and span.
- `constants.yaml`: derived constants: inertia tensor, gyro response vectors, thruster gains
  (rad/s per 1/75 s) and zero points (units) at the start and after the tank change.
- `orbits.csv`: one row per orbit (apogee to apogee): orbit, apogee_utc_s, perigee_utc_s,
  next_apogee_utc_s, period_s, perigee_height_m, eclipse_s, sun_distance_au, exposure_factor
  (eq. 8.1), mean_temperature, clock_rate_mean/min/max (d(OBT-UTC)/dt).
- `eclipses.csv`: entry_utc_s, exit_utc_s, duration_s (half the Sun hidden; an eclipse spanning an
  apogee is one row).
- `passes.csv`: station, pass, start_utc_s, end_utc_s, lockin_s, delay_correction_s, n_tags.
- `firings.csv`: frame_obt_ticks, utc_s, thruster (0 +x .. 5 -z), units, dwx/dwy/dwz_rad_s
  (true velocity change of the firing).
- `events.csv`: kind, utc_s, gyro_id, detail: every operations event at its true time
  (de-storages with their true spin-up start), bursts, heater anomalies.
- `series/chunk_NNNNN.npz`: per chunk of frames, arrays named
  `frame_obt_ticks` (frame starts), `mid_utc_s`, `w_true_rad_s` (N,3), `q_true` (N,4),
  `torque_<part>_nm` (N,3: gravity_gradient, solar, other_harmonics, constant, magnetic,
  gyro_spin_up_down), `rotor_momentum_nms`, `spin_phase_rad`, `sunlit`, `sun_distance_au`,
  `error_rad` (attitude error at frame starts), `covered` (telemetry received),
  `gyro<i>_true_rate_rad_s`, `gyro<i>_drift_rad_s`, `gyro<i>_noise_scale`, `gyro<i>_active`,
  `format_counter`, `format_utc_emit_s`, `format_tagged`, `tag_light_time_s`,
  `tag_delay_correction_s`, `tag_lockin_s`, `clock_utc_s`, `clock_temperature`, `clock_rate`,
  `clock_utc_minus_obt_s` (UTC - OBT on a 10 s grid; steps by -1 s at a leap second),
  `clock_tt_minus_obt_s` (TT s since J2000 - OBT s, the ClockSolution offset; no leap steps).
"""


class TruthWriter:
    def __init__(self, root: pathlib.Path):
        self.root = root
        (root / "series").mkdir(parents=True, exist_ok=True)
        (root / "README.md").write_text(TRUTH_README)
        self.firings = self._csv("firings.csv", ["frame_obt_ticks", "utc_s", "thruster", "units",
                                                  "dwx_rad_s", "dwy_rad_s", "dwz_rad_s"])
        self.chunk = 0

    def _csv(self, name, header):
        handle = open(self.root / name, "w", newline="")
        writer = csv.writer(handle)
        writer.writerow(header)
        return handle, writer

    def write_rows(self, name, header, rows):
        with open(self.root / name, "w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(header)
            writer.writerows(rows)

    def series(self, **arrays):
        np.savez_compressed(self.root / "series" / f"chunk_{self.chunk:05d}.npz", **arrays)
        self.chunk += 1

    def close(self):
        self.firings[0].close()


def accumulate_orbit_clock(stats, orbits, rate, temperature):
    """Per-orbit sums, minima and maxima of the clock rate and temperature (bounded memory)."""
    for orbit_number in np.unique(orbits):
        sel = orbits == orbit_number
        entry = stats.setdefault(int(orbit_number), [0, 0.0, np.inf, -np.inf, 0.0])
        entry[0] += int(sel.sum())
        entry[1] += float(rate[sel].sum())
        entry[2] = min(entry[2], float(rate[sel].min()))
        entry[3] = max(entry[3], float(rate[sel].max()))
        entry[4] += float(temperature[sel].sum())


def write_truth_tables(truth, scenario, seed, start, days, orbit, clock_stats, ground, events,
                        readouts, attitude, t_start, t_end):
    (truth.root / "scenario.yaml").write_text(yaml.safe_dump(
        {"generator": f"hipcal_ros {__version__}", "seed": seed, "start": start, "days": days,
         "scenario": scenario}, sort_keys=False))
    thr = attitude.thrusters
    day0 = float(mission_day(t_start))
    tank = scenario["thrusters"]["tank_change_day"]
    constants = {
        "inertia_kg_m2": attitude.inertia.tolist(),
        "gyro_response": {gid: r.response.tolist() for gid, r in readouts.items()},
        "thruster_gain_rad_s_per_unit_at_start": thr.gain_rad_s_per_unit(day0).tolist(),
        "thruster_zero_point_units_at_start": thr.zero_point_units(day0).tolist(),
        "thruster_gain_rad_s_per_unit_tank2": thr.gain_rad_s_per_unit(max(day0, tank)).tolist(),
        "thruster_zero_point_units_tank2": thr.zero_point_units(max(day0, tank)).tolist(),
        "thruster_noise_rad_s_at_start": float(thr.noise_rad_s(day0)),
        "magnetic_moment_am2": list(scenario["torques"]["magnetic_moment_am2"]),
        "eclipse_magnetic_moment_z_am2": scenario["torques"]["eclipse_magnetic_moment_z_am2"],
        "first_orbit": int(orbit.orbit_number(np.array([t_start]))[0]),
    }
    (truth.root / "constants.yaml").write_text(yaml.safe_dump(constants, sort_keys=False))
    truth.write_rows("passes.csv", ["station", "pass", "start_utc_s", "end_utc_s", "lockin_s",
                                    "delay_correction_s", "n_tags"],
                     [[p.station, p.index, f"{p.start_utc:.3f}", f"{p.end_utc:.3f}", p.lockin_s,
                       f"{p.delay_correction_s:.6f}", p.n_tags] for p in ground.passes])
    rows = [[e.kind, f"{e.true_utc_s:.3f}", e.gyro_id, e.detail] for e in events]
    for gid, r in readouts.items():
        rows += [["noise_burst", f"{lo:.3f}", gid, f"until {hi:.3f}"] for lo, hi in r.bursts]
    truth.write_rows("events.csv", ["kind", "utc_s", "gyro_id", "detail"], rows)
    # orbits and eclipses on a 10 s grid of the whole run, orbit by orbit (bounded memory)
    apogees = orbit.apogees(t_start - orbit.period_s(t_start), t_end + orbit.period_s(t_end))
    orbit_rows, eclipse_rows = [], []
    open_entry = None   # an eclipse still under way at the end of the previous orbit
    for a, b in zip(apogees[:-1], apogees[1:]):
        t = np.arange(a, b, 10.0)
        pos, _ = orbit.state(t)
        sun, d_au = sun_geocentric_m(t)
        shadow = in_eclipse(pos, sun)
        entries, exits = eclipse_intervals(t, shadow)
        # an eclipse spanning the apogee is one eclipse: join its two parts
        for entry, exit_ in zip(entries, exits):
            if np.isnan(entry):
                entry, open_entry = open_entry, None
                if entry is None:
                    continue   # began before the first orbit scanned
            if np.isnan(exit_):
                open_entry = entry
                continue
            eclipse_rows.append([f"{entry:.1f}", f"{exit_:.1f}", f"{exit_ - entry:.1f}"])
        if not shadow[-1]:
            open_entry = None
        perigee = orbit.perigees(a, b)
        eclipse_s = float(shadow.sum() * 10.0)
        number = int(orbit.orbit_number(np.array([a + 1.0]))[0])
        n, rate_sum, rate_min, rate_max, temp_sum = clock_stats.get(
            number, [0, np.nan, np.nan, np.nan, np.nan])
        d_mean = float(np.mean(d_au))
        orbit_rows.append([number, f"{a:.3f}",
                           f"{perigee[0]:.3f}" if perigee.size else "", f"{b:.3f}",
                           f"{b - a:.3f}", f"{orbit.perigee_height_m(a):.1f}", f"{eclipse_s:.1f}",
                           f"{d_mean:.6f}", f"{exposure_factor(b - a, eclipse_s, d_mean):.6f}",
                           f"{temp_sum / max(n, 1):.5f}", f"{rate_sum / max(n, 1):.4e}",
                           f"{rate_min:.4e}", f"{rate_max:.4e}"])
    truth.write_rows("orbits.csv", ["orbit", "apogee_utc_s", "perigee_utc_s", "next_apogee_utc_s",
                                    "period_s", "perigee_height_m", "eclipse_s", "sun_distance_au",
                                    "exposure_factor", "mean_temperature", "clock_rate_mean",
                                    "clock_rate_min", "clock_rate_max"], orbit_rows)
    truth.write_rows("eclipses.csv", ["entry_utc_s", "exit_utc_s", "duration_s"], eclipse_rows)
