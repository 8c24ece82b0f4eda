"""The simulator's truth beside the bag: documented tables and series (see TRUTH_README).
Only tests, benchmarks and reports read it."""
from __future__ import annotations

import csv
import pathlib

import numpy as np
import yaml

from .. import __version__
from ..mission.constants import ARCSEC_RAD, MAS_RAD, OBT_TICK_HZ
from ..mission.eclipse import eclipse_intervals
from ..mission.geometry import sun_geocentric_m
from ..mission.orbit import exposure_factor
from ..mission.timescales import mission_day
from ..mission.torques import inertia_ratios
from .shadow import TruthShadow

TRUTH_README = """# Truth of a simulated mission (hipcal simulate)

Written beside the raw bag; read only by tests, benchmarks and reports, never by the pipeline.
Times are UTC POSIX s unless a name says otherwise; OBT in ticks of 1/230400 s.

- `scenario.yaml`: the full scenario used (default merged with --scenario), with seed and span.
- `constants.yaml`: derived constants: inertia tensor, gyro response vectors, thruster gains
  (rad/s per 1/75 s) and zero points (units) at the start and after the tank change.
- `orbits.csv`: one row per orbit (apogee to apogee): orbit, apogee_utc_s, perigee_utc_s,
  next_apogee_utc_s, period_s, perigee_height_m, eclipse_s, sun_distance_au, exposure_factor
  (eq. 8.1), mean_temperature, clock_rate_mean/min/max (d(OBT-UTC)/dt).
- `eclipses.csv`: entry_utc_s, exit_utc_s, duration_s (half the Sun's flux hidden; an eclipse
  spanning an apogee is one row). Edges root-found on the truth's shadow model (sim/shadow.py:
  the Sun's light time, limb darkening, oblate Earth, the atmosphere's refraction and extinction,
  per the scenario's `shadow` section; richer than the orbit node's), to ~1 us, printed to the ms, and
  orbits.csv's eclipse_s is the time in shadow between the orbit's apogees from them.
- `passes.csv`: station, pass, start_utc_s, end_utc_s, lockin_s and delay_correction_s at
  acquisition, n_tags, n_relocks (lock-ins and Goldstone changes inside a pass: tag_segments.csv),
  tag_noise_s (the pass's white tag noise level), n_outliers (tags with an outlier error).
- `firings.csv`: frame_obt_ticks, utc_s, thruster (0 +x .. 5 -z), units, dwx/dwy/dwz_rad_s
  (true velocity change of the firing).
- `hits.csv`: kind (forced|major|minor), utc_s (the frame start at which the true rates
  stepped), frame_obt_ticks, planned_utc_s (the instant drawn or forced), dwx/dwy/dwz_rad_s:
  impulsive hits by external objects (seed 8.6); in no message and no operations report.
- `events.csv`: kind, utc_s, gyro_id, detail: every operations event at its true time
  (de-storages with their true spin-up start), bursts and recovery stretches (detail "until
  END"), heater anomalies, ground updates of the on-board attitude.
- `series/chunk_NNNNN.npz`: per chunk of frames, arrays named
  `frame_obt_ticks` (frame starts), `mid_utc_s`, `w_true_rad_s` (N,3), `q_true` (N,4),
  `torque_<part>_nm` (N,3: gravity_gradient, solar, other_harmonics, constant, magnetic,
  gyro_spin_up_down), `rotor_momentum_nms`, `spin_phase_rad`, `sunlit`, `sun_distance_au`,
  `error_rad` (attitude error at frame starts), `covered` (telemetry received; `sunlit`: at
  least half the Sun's flux reaching the satellite in the world's shadow, sim/shadow.py),
  `gyro<i>_true_rate_rad_s`, `gyro<i>_drift_rad_s`, `gyro<i>_noise_scale`, `gyro<i>_active`,
  `format_counter`, `format_utc_emit_s`, `format_tagged`, `tag_light_time_s`,
  `tag_delay_correction_s`, `tag_lockin_s`, `tag_outlier_s` (a tag's outlier error, 0 for
  most), `clock_utc_s`, `clock_temperature`, `clock_rate`,
  `clock_utc_minus_obt_s` (UTC - OBT on a 10 s grid; steps by -1 s at a leap second),
  `clock_tt_minus_obt_s` (TT s since J2000 - OBT s, the ClockSolution offset; no leap steps).

In the estimators' terms (read them with `hipcal_ros.sim.truth.load_truth(DIR)`):
- `tag_segments.csv`: station, first_format, last_format, delay_correction_s, lockin_s,
  start/end_utc_emit_s: stretches of tagged formats with one station, true delay correction
  and lock-in error.
- `orbit_events.csv`: orbit, kind (apogee|perigee|eclipse_entry|eclipse_exit), utc_s, obt_ticks.
- `clock_breaks.csv`: utc_s, obt_s (middle of the shift), size_s (TT - OBT after - before),
  duration_s, kind (`heater_anomaly`, or `heater_anomaly_unreported` for one no operations
  event announces).
- `gyro_orbits.csv`: orbit, gyro_id, response_x/y/z, drift_rad_s (orbit mean), noise_rad_s and
  lag1_correlation (effective: readout + reset + quantisation), active_fraction,
  nominal_noise_fraction.
- `thrusters_daily.csv`: mission_day, thruster, gain_rad_s_per_unit, zero_point_units,
  torque_nm, noise_rad_s.
- `torque_orbits.csv`: orbit, term (TorqueCalibration names), value_rad_s2 (solar terms at 1 AU;
  constants include the running gyros' -w x h, the orbit's mean with the true rates).
"""


class TruthWriter:
    def __init__(self, root: pathlib.Path):
        self.root = root
        (root / "series").mkdir(parents=True, exist_ok=True)
        (root / "README.md").write_text(TRUTH_README)
        self.firings = self._csv("firings.csv", ["frame_obt_ticks", "utc_s", "thruster", "units",
                                                  "dwx_rad_s", "dwy_rad_s", "dwz_rad_s"])
        self.hits = self._csv("hits.csv", ["kind", "utc_s", "frame_obt_ticks", "planned_utc_s",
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

    #: a member whose first bytes deflate to more than this fraction is stored as it is
    STORE_ABOVE = 0.9
    SAMPLE_BYTES = 16384

    def series(self, **arrays):
        """One chunk's arrays as an .npz (np.load reads it), deflated at level 1: as small
        within 10 % as numpy's default level and 3x faster to write, which the simulator's
        speed budget notices. Arrays of noise-like doubles (rates, attitude, errors: their
        first 16 kB deflate to > 90 %) are stored undeflated: half the deflating time (7 % of
        the simulator's CPU) for ~5 % more bytes."""
        import io
        import zipfile
        import zlib
        path = self.root / "series" / f"chunk_{self.chunk:05d}.npz"
        with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED, compresslevel=1) as archive:
            for name, value in arrays.items():
                buffer = io.BytesIO()
                np.lib.format.write_array(buffer, np.asanyarray(value), allow_pickle=False)
                data = buffer.getbuffer()
                sample = data[:self.SAMPLE_BYTES]
                store = (len(data) > self.SAMPLE_BYTES
                         and len(zlib.compress(sample, 1)) > self.STORE_ABOVE * len(sample))
                info = zipfile.ZipInfo(name + ".npy", date_time=(1980, 1, 1, 0, 0, 0))
                info.compress_type = zipfile.ZIP_STORED if store else zipfile.ZIP_DEFLATED
                archive.writestr(info, data, compresslevel=1)
        self.chunk += 1

    def close(self):
        self.firings[0].close()
        self.hits[0].close()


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


def _half_sun_margin(orbit, t, shadow):
    """The truth's sunlit fraction (``shadow``: a :class:`~hipcal_ros.sim.shadow.TruthShadow`)
    less one half at UTC ``t`` (the truth's eclipse edge, half the Sun's flux hidden, is its
    root; continuous and monotonic across a penumbra)."""
    t = np.atleast_1d(np.asarray(t, float))
    pos, _ = orbit.state(t, velocity=False)
    return shadow.sunlit_fraction(t, pos) - 0.5


def exact_eclipse_edges(orbit, lo_s, hi_s, shadow, step_s=10.0, xtol_s=1e-6):
    """Eclipse edges in [lo_s, hi_s) from the truth's own shadow model (``shadow``, a
    :class:`~hipcal_ros.sim.shadow.TruthShadow`), exact to ``xtol_s``.

    The shadow state is scanned on a ``step_s`` grid from ``lo_s`` (an eclipse shorter than a
    step between two samples is not seen: at GTO apogee the shortest ones last minutes) and
    each change of state is root-found (``scipy.optimize.brentq``) on the sunlit fraction
    less one half (:func:`~hipcal_ros.mission.eclipse.in_eclipse` is where it is < 0), so
    that an edge and an eclipse's length are no longer quantised by the grid (issue 23 item
    5: a 10 s grid was coarser than the orbit node's estimate, 2-3e-4 in E_x).

    Returns
    -------
    entry_utc_s, exit_utc_s : ndarray
        Edges as :func:`~hipcal_ros.mission.eclipse.eclipse_intervals` gives them (NaN where
        the eclipse began before ``lo_s`` or lasts past ``hi_s``), but exact.
    eclipse_s : float
        Time in shadow within [lo_s, hi_s), s.
    shadowed_at_end : bool
        In shadow at ``hi_s`` (an eclipse continuing into the next interval).
    """
    from scipy.optimize import brentq
    t = np.arange(lo_s, hi_s, step_s)
    margin = _half_sun_margin(orbit, t, shadow)
    dark = margin < 0
    entries, exits = eclipse_intervals(t, dark)
    # each edge lies between the sample before it and the one at it
    refined = []
    for edges in (entries, exits):
        out = np.array(edges, float)
        for i, at in enumerate(edges):
            if np.isnan(at):
                continue
            k = int(np.searchsorted(t, at))
            out[i] = brentq(lambda x: float(_half_sun_margin(orbit, x, shadow)[0]), t[k - 1], t[k],
                            xtol=xtol_s, rtol=4 * np.finfo(float).eps)
        refined.append(out)
    entries, exits = refined
    # the last sample's state holds up to hi_s unless an edge lies after it: find that too
    if not t.size:
        return np.zeros(0), np.zeros(0), 0.0, False
    end_margin = float(_half_sun_margin(orbit, float(hi_s), shadow)[0])
    shadowed_at_end = end_margin < 0
    if shadowed_at_end != dark[-1]:
        edge = brentq(lambda x: float(_half_sun_margin(orbit, x, shadow)[0]), t[-1], float(hi_s),
                      xtol=xtol_s, rtol=4 * np.finfo(float).eps)
        if dark[-1]:
            exits = np.r_[exits[:-1], edge]          # its NaN exit (still under way at t[-1])
        else:
            entries, exits = np.r_[entries, edge], np.r_[exits, np.nan]
    starts = np.where(np.isnan(entries), lo_s, entries)
    ends = np.where(np.isnan(exits), hi_s, exits)
    eclipse_s = float(np.sum(np.clip(ends, lo_s, hi_s) - np.clip(starts, lo_s, hi_s)))
    return entries, exits, eclipse_s, shadowed_at_end


def write_truth_tables(truth, scenario, seed, start, days, orbit, clock_stats, ground, events,
                        readouts, attitude, t_start, t_end, tables=None):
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
        "inertia_ratio": inertia_ratios(attitude.inertia).tolist(),
        "cross_coupling_plus_z": list(scenario["thrusters"]["cross_coupling_plus_z"]),
        "cross_coupling_minus_z": list(scenario["thrusters"]["cross_coupling_minus_z"]),
    }
    (truth.root / "constants.yaml").write_text(yaml.safe_dump(constants, sort_keys=False))
    truth.write_rows("passes.csv", ["station", "pass", "start_utc_s", "end_utc_s", "lockin_s",
                                    "delay_correction_s", "n_tags", "n_relocks", "tag_noise_s",
                                    "n_outliers"],
                     [[p.station, p.index, f"{p.start_utc:.3f}", f"{p.end_utc:.3f}", p.lockin_s,
                       f"{p.delay_correction_s:.9f}", p.n_tags, p.n_relocks,
                       f"{p.tag_noise_s:.7f}", p.n_outliers] for p in ground.passes])
    rows = [[e.kind, f"{e.true_utc_s:.3f}", e.gyro_id, e.detail] for e in events]
    for gid, r in readouts.items():
        rows += [["noise_burst", f"{lo:.3f}", gid, f"until {hi:.3f}"] for lo, hi in r.bursts]
    rows += [["recovery", f"{lo:.3f}", 0, f"until {hi:.3f}"] for lo, hi in attitude.recoveries]
    rows += [["attitude_update", f"{t:.3f}", 0, "ground update of the on-board attitude"]
             for t, _, _ in attitude.updates]
    truth.write_rows("events.csv", ["kind", "utc_s", "gyro_id", "detail"], rows)
    # orbits and eclipses orbit by orbit (bounded memory): the edges exactly (root-found on the
    # truth's own shadow model), not on the 10 s scanning grid
    apogees = orbit.apogees(t_start - orbit.period_s(t_start), t_end + orbit.period_s(t_end))
    shadow = TruthShadow(scenario.get("shadow"))
    orbit_rows, eclipse_rows = [], []
    open_entry = None   # an eclipse still under way at the end of the previous orbit
    for a, b in zip(apogees[:-1], apogees[1:]):
        t = np.arange(a, b, 10.0)
        _, d_au = sun_geocentric_m(t)
        entries, exits, eclipse_s, last_shadowed = exact_eclipse_edges(orbit, a, b, shadow)
        # an eclipse spanning the apogee is one eclipse: join its two parts
        for entry, exit_ in zip(entries, exits):
            if np.isnan(entry):
                entry, open_entry = open_entry, None
                if entry is None:
                    continue   # began before the first orbit scanned
            if np.isnan(exit_):
                open_entry = entry
                continue
            eclipse_rows.append([f"{entry:.3f}", f"{exit_:.3f}", f"{exit_ - entry:.3f}"])
        if not last_shadowed:
            open_entry = None
        perigee = orbit.perigees(a, b)
        number = int(orbit.orbit_number(np.array([a + 1.0]))[0])
        n, rate_sum, rate_min, rate_max, temp_sum = clock_stats.get(
            number, [0, np.nan, np.nan, np.nan, np.nan])
        d_mean = float(np.mean(d_au))
        orbit_rows.append([number, f"{a:.3f}",
                           f"{perigee[0]:.3f}" if perigee.size else "", f"{b:.3f}",
                           f"{b - a:.3f}", f"{orbit.perigee_height_m(a):.1f}", f"{eclipse_s:.3f}",
                           f"{d_mean:.6f}", f"{exposure_factor(b - a, eclipse_s, d_mean):.9f}",
                           f"{temp_sum / max(n, 1):.5f}", f"{rate_sum / max(n, 1):.4e}",
                           f"{rate_min:.4e}", f"{rate_max:.4e}"])
    truth.write_rows("orbits.csv", ["orbit", "apogee_utc_s", "perigee_utc_s", "next_apogee_utc_s",
                                    "period_s", "perigee_height_m", "eclipse_s", "sun_distance_au",
                                    "exposure_factor", "mean_temperature", "clock_rate_mean",
                                    "clock_rate_min", "clock_rate_max"], orbit_rows)
    truth.write_rows("eclipses.csv", ["entry_utc_s", "exit_utc_s", "duration_s"], eclipse_rows)
    if tables is not None:
        _write_estimator_tables(truth, scenario, orbit, readouts, attitude, t_start, t_end,
                                orbit_rows, tables)


def _write_estimator_tables(truth, scenario, orbit, readouts, attitude, t_start, t_end,
                            orbit_rows, tables):
    """The truth in the solution messages' terms (read back by truth_reader.load_truth)."""
    truth.write_rows("tag_segments.csv", TagSegments.HEADER, tables["tag_segments"].close())
    truth.write_rows("orbit_events.csv", ["orbit", "kind", "utc_s", "obt_ticks"],
                     tables["orbit_events"])
    truth.write_rows("clock_breaks.csv", ["utc_s", "obt_s", "size_s", "duration_s", "kind"],
                     tables["clock_breaks"])
    gcfg = scenario["gyros"]
    rows = []
    for (number, gid), (n, drift_sum, n_active, n_nominal) in sorted(tables["gyro_stats"].items()):
        r = readouts[gid]
        noise, lag1 = gyro_effective_noise(r.unit["noise_arcsec_s"] * ARCSEC_RAD,
                                           gcfg["quantum_rad"], gcfg["integration_s"])
        rows.append([number, gid, *(f"{v:.9f}" for v in r.response), f"{drift_sum / n:.6e}",
                     f"{noise:.6e}", f"{lag1:.4f}", f"{n_active / n:.4f}", f"{n_nominal / n:.4f}"])
    truth.write_rows("gyro_orbits.csv", ["orbit", "gyro_id", "response_x", "response_y",
                                         "response_z", "drift_rad_s", "noise_rad_s",
                                         "lag1_correlation", "active_fraction",
                                         "nominal_noise_fraction"], rows)
    thr = attitude.thrusters
    rows = []
    for day in np.arange(np.floor(mission_day(t_start)), np.ceil(mission_day(t_end)) + 1):
        gains, zps = thr.gain_rad_s_per_unit(day), thr.zero_point_units(day)
        torque = gains * np.repeat(np.diag(attitude.inertia), 2) / (1 / 75.0)
        rows += [[int(day), k, f"{gains[k]:.6e}", f"{zps[k]:.5f}", f"{torque[k]:.6e}",
                  f"{thr.noise_rad_s(day):.4e}"] for k in range(6)]
    truth.write_rows("thrusters_daily.csv", ["mission_day", "thruster", "gain_rad_s_per_unit",
                                             "zero_point_units", "torque_nm", "noise_rad_s"], rows)
    # torque coefficients per orbit (rad/s^2, solar terms at 1 AU), TorqueCalibration terms
    from .attitude import solar_coefficients
    tcfg = scenario["torques"]
    spin = scenario["attitude"]["spin_rate_arcsec_s"] * ARCSEC_RAD
    diag = np.diag(attitude.inertia)
    rows = []
    for row in orbit_rows:
        a, b = float(row[1]), float(row[3])
        mid = 0.5 * (a + b)
        terms = {}
        if tcfg["solar"]:
            terms.update(solar_coefficients(tcfg, float(mission_day(mid))))
        for term, value in tcfg["other_harmonics"].items():
            terms[term] = terms.get(term, 0.0) + value
        # constants: the scenario's plus the running gyros' -w x h (seed 8.6), the orbit's mean
        # with the true rates (TorqueCalibration's constants are the orbit's mean torques:
        # w_z off the nominal spin and the limit cycle's mean x/y rates move them by up to
        # ~0.002 mas/s^2, 0.2-0.6 sigma of an orbit's constants); without frames of the orbit
        # the rotors' momentum then with w ~ (0, 0, nominal spin)
        n, total, _rotor, w_cross_h = tables["constant_stats"].get(row[0], (0, None, None, None))
        if not tcfg["gyro_induced"]:
            induced = np.zeros(3)
        elif n:
            induced = -w_cross_h / n / diag
        else:
            h = attitude.schedule.rotor_momentum(np.array([mid]))[0]
            induced = np.array([spin * h[1], -spin * h[0], 0.0]) / diag
        # the constant torques as simulated, averaged over the orbit (with the 57-day
        # modulation and the perigee windmill), else the scenario's constants
        const = (total / n / diag / MAS_RAD if n else
                 np.array([tcfg["constants_mas_s2"][a] for a in "xyz"]))
        for k, axis in enumerate("xyz"):
            terms[f"{axis}:const"] = const[k] + induced[k] / MAS_RAD
        rows += [[row[0], term, f"{value * MAS_RAD:.6e}"] for term, value in terms.items()]
    truth.write_rows("torque_orbits.csv", ["orbit", "term", "value_rad_s2"], rows)


# -- tables in the estimators' terms, accumulated chunk by chunk (bounded memory) ----------

class TagSegments:
    """Stretches of consecutive tagged formats with one station, one true delay correction and
    one lock-in error: what the time tagging must find (truth/tag_segments.csv). A stretch
    ends where any of the three changes or a format goes untagged; it may span chunks."""

    HEADER = ["station", "first_format", "last_format", "delay_correction_s", "lockin_s",
              "start_utc_emit_s", "end_utc_emit_s"]

    def __init__(self):
        self.rows: list[list] = []
        self.open: list | None = None

    def add(self, format_counter, tagged, station, correction_s, lockin_s, utc_emit_s):
        """One chunk: per-format arrays (``station`` etc. only for tagged formats)."""
        counter = np.asarray(format_counter, dtype=np.int64)[tagged]
        emit = np.asarray(utc_emit_s)[tagged]
        for k in range(len(counter)):
            key = (station[k], float(correction_s[k]), int(lockin_s[k]))
            o = self.open
            if o is not None and (o[0], o[3], o[4]) == key and counter[k] == o[2] + 1:
                o[2] = int(counter[k])
                o[6] = float(emit[k])
                continue
            if o is not None:
                self.rows.append(o)
            self.open = [key[0], int(counter[k]), int(counter[k]), key[1], key[2],
                         float(emit[k]), float(emit[k])]

    def close(self):
        if self.open is not None:
            self.rows.append(self.open)
            self.open = None
        # to the ns: a reference's per-pass delay error is not a whole number of us
        return [[r[0], r[1], r[2], f"{r[3]:.9f}", r[4], f"{r[5]:.3f}", f"{r[6]:.3f}"]
                for r in self.rows]


def orbit_events_in(orbit, clock, t_lo, t_hi, shadow, step_s=10.0):
    """Apogees, perigees and eclipse entries/exits with UTC in [t_lo, t_hi), as rows (orbit,
    kind, utc_s, obt_ticks). Eclipse edges (half the Sun's flux hidden in the truth's
    ``shadow``, a :class:`~hipcal_ros.sim.shadow.TruthShadow`) are found on a global 10 s
    grid, each pair of samples belonging to the chunk of its later sample, and root-found
    there as in :func:`exact_eclipse_edges` (to 1 us; the table prints them to the ms)."""
    from scipy.optimize import brentq
    rows = []
    for kind, times in (("apogee", orbit.apogees(t_lo, t_hi)),
                        ("perigee", orbit.perigees(t_lo, t_hi))):
        rows += [(kind, float(t)) for t in times]
    right = step_s * np.arange(np.ceil(t_lo / step_s), np.ceil(t_hi / step_s))
    if right.size:
        grid = np.concatenate([[right[0] - step_s], right])
        state = _half_sun_margin(orbit, grid, shadow) < 0
        for k in np.flatnonzero(state[1:] != state[:-1]):
            edge = brentq(lambda x: float(_half_sun_margin(orbit, x, shadow)[0]), grid[k], grid[k + 1],
                          xtol=1e-6, rtol=4 * np.finfo(float).eps)
            rows.append(("eclipse_entry" if not state[k] else "eclipse_exit", float(edge)))
    out = []
    for kind, t in sorted(rows, key=lambda r: r[1]):
        # an apogee opens its orbit: number it by the instant just after
        number = int(orbit.orbit_number(np.array([t + (1.0 if kind == "apogee" else 0.0)]))[0])
        out.append([number, kind, f"{t:.3f}", int(round(float(clock.obt_s(t)) * OBT_TICK_HZ))])
    return out


def gyro_effective_noise(sigma_readout_rad_s, quantum_rad, integration_s):
    """Standard deviation and lag-1 correlation of a gyro's rate errors as observed: readout
    a_n plus reset b_n - b_{n-1} (sigma_b = sigma_a / sqrt(3)) plus quantisation with carry
    (variance q^2/6, lag-1 covariance -q^2/12, q = quantum / integration), seed 8.3."""
    q2 = (quantum_rad / integration_s) ** 2
    var = sigma_readout_rad_s**2 * (1 + 2 / 3) + q2 / 6
    cov1 = -sigma_readout_rad_s**2 / 3 - q2 / 12
    return np.sqrt(var), cov1 / var


def accumulate_orbit_gyros(stats, orbits, gyro_id, drift, active, scale):
    """Per (orbit, gyro): samples, drift sum, active samples, nominal-noise samples."""
    for number in np.unique(orbits):
        sel = orbits == number
        entry = stats.setdefault((int(number), gyro_id), [0, 0.0, 0, 0])
        entry[0] += int(sel.sum())
        entry[1] += float(drift[sel].astype(float).sum())
        entry[2] += int(active[sel].sum())
        entry[3] += int((scale[sel] == 1).sum())


from .truth_reader import load_truth  # noqa: E402,F401  (the reader of what this module writes)
