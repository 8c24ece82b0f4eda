"""Thermal state and the on-board clock it drives (seed 8.2, Figs. 8.5-8.7).

One lumped temperature T relaxes (time constant tau) towards the heating input
  P = (1/d^2) * sunlit * (1 + m_spin sin(spin phase)) + perigee heating,
so it follows the exposure factor over months, drops in eclipses and rises after low
perigees. The oscillator runs faster when cold: d(OBT-UTC)/dt = r0 + k (T - 1) with k < 0.
Heater anomalies add near-discrete shifts of OBT-UTC. Everything lives on a 10 s grid that is
extended chunk by chunk (bounded memory); the first-order filter is exact per step.
"""
from __future__ import annotations

import numpy as np

from ..mission.constants import ARCSEC_RAD, DAY_S, MISSION_DAY0_UTC_S, OBT_TICK_HZ, R_EARTH_EQ_M
from ..mission.geometry import celestial_to_terrestrial, sun_geocentric_m
from ..mission.timescales import elapsed_s, tt_s_from_utc_s, utc_from_elapsed
from .shadow import TruthShadow

GRID_S = 10.0
REFERENCE_ALTITUDE_M = 500_000.0


def first_order_filter(x, a: float, gain: float, y_prev: float):
    """y_n = a y_(n-1) + gain x_n from y_(-1) = y_prev, exactly, in closed form per block
    (a^-k kept below 1e3, so no precision is lost). numpy only: scipy.signal, for lfilter
    alone, cost the simulator 0.6 s of start-up."""
    x = np.asarray(x, dtype=float)
    out = np.empty_like(x)
    block = len(x) if a >= 1.0 else max(1, min(len(x), int(np.log(1e3) / -np.log(a))))
    for lo in range(0, len(x), max(block, 1)):
        seg = x[lo:lo + block]
        powers = a ** np.arange(len(seg))
        out[lo:lo + len(seg)] = a * powers * y_prev + gain * powers * np.cumsum(seg / powers)
        y_prev = out[lo + len(seg) - 1]
    return out


def event_utc_s(entry: dict, t_start: float) -> float:
    """UTC of a scenario event given by ``day`` (mission day, day 0 = 1989-01-01) or by
    ``day_offset`` (days after the run's start)."""
    if "day" in entry:
        return MISSION_DAY0_UTC_S + float(entry["day"]) * DAY_S
    return t_start + float(entry["day_offset"]) * DAY_S


def perigee_heating_factor(altitude_m, geo_lon_rad, cfg):
    """Heating by the atmosphere relative to that at the reference altitude: denser lower down,
    and different with longitude (seed Fig. 8.7)."""
    return ((1 + cfg["perigee_longitude_modulation"] * np.cos(geo_lon_rad))
            * np.exp(-(altitude_m - REFERENCE_ALTITUDE_M) / cfg["perigee_heating_scale_height_m"]))


def heating_input(sunlit, sun_distance_au, spin_phase, altitude_m, geo_lon_rad, cfg):
    """Heating input relative to full sunlight at 1 AU (thermal model above)."""
    solar = sunlit / sun_distance_au**2 * (1 + cfg["spin_modulation"] * np.sin(spin_phase))
    return solar + cfg["perigee_heating"] * perigee_heating_factor(altitude_m, geo_lon_rad, cfg)


class ThermalClock:
    """Temperature and OBT from ``t_start`` on; :meth:`extend` before asking for later times."""

    def __init__(self, scenario: dict, orbit, t_start: float, rng=None, t_end: float | None = None):
        self.thermal_cfg = scenario["thermal"]
        self.clock_cfg = scenario["clock"]
        self.spin_rate = scenario["attitude"]["spin_rate_arcsec_s"] * ARCSEC_RAD
        self.orbit = orbit
        self.shadow = TruthShadow(scenario.get("shadow"))   # the world's shadow (sim/shadow.py)
        self.t_start = t_start
        self.obt0_s = self.clock_cfg["obt_start_ticks"] / OBT_TICK_HZ
        anomalies = self.clock_cfg.get("heater_anomalies") or []
        self.anomalies = [(event_utc_s(a, t_start), float(a["size_s"])) for a in anomalies]
        self.rng = rng if rng is not None else np.random.default_rng(0)
        c = self.clock_cfg
        if t_end is not None and c.get("heater_anomaly_rate_per_year", 0) > 0:
            n = self.rng.poisson(c["heater_anomaly_rate_per_year"] * (t_end - t_start) / (365.25 * DAY_S))
            times = np.sort(self.rng.uniform(t_start, t_end, n))
            lo, hi = c["heater_anomaly_size_s"]
            sizes = self.rng.uniform(lo, hi, n) * self.rng.choice([-1.0, 1.0], n)
            self.anomalies += [(float(t), float(v)) for t, v in zip(times, sizes)]
            self.anomalies.sort()
        self.flicker_tau = np.asarray(c.get("rate_flicker_time_constants_s") or [], float)
        self.flicker_sigma = float(c.get("rate_flicker_sigma", 0.0))
        self.rw_sigma = float(c.get("rate_random_walk_per_sqrt_s", 0.0))
        # the noise state carried from grid point to grid point (stationary start)
        self.flicker_state = self.rng.normal(0.0, self.flicker_sigma, len(self.flicker_tau))
        self.rw_state = 0.0
        self.noise = np.array([self.flicker_state.sum()])
        self.t = np.array([t_start])
        self.temperature = np.array([self._steady_temperature(t_start)])
        self.offset_s = np.array([0.0])   # OBT - UTC - const, s
        self.rate = self._rate(self.t, self.temperature) + self.noise

    def _inputs(self, t):
        pos, _ = self.orbit.state(t, velocity=False)
        _, d_au = sun_geocentric_m(t)
        sunlit = self.shadow.sunlit_fraction(t, pos)
        if not self.thermal_cfg["enabled"]:
            return np.ones_like(t), sunlit
        itrs = np.einsum("...ij,...j->...i", celestial_to_terrestrial(t), pos)
        altitude = np.linalg.norm(pos, axis=-1) - R_EARTH_EQ_M
        geo_lon = np.arctan2(itrs[..., 1], itrs[..., 0])
        spin_phase = self.spin_rate * (t - MISSION_DAY0_UTC_S)  # follows the date
        return heating_input(sunlit, d_au, spin_phase, altitude, geo_lon, self.thermal_cfg), sunlit

    def _steady_temperature(self, t):
        """Start from the mean input of the surrounding orbit (no start-up transient)."""
        period = self.orbit.period_s(t)
        grid = t - period + np.arange(0, period, 60.0)
        return float(np.mean(self._inputs(grid)[0]))

    def _rate(self, t, temperature):
        if not self.clock_cfg["enabled"]:
            return np.zeros_like(t)
        rate = self.clock_cfg["rate_offset"] + self.clock_cfg["rate_per_temperature"] * (
            temperature - 1.0)
        duration = self.clock_cfg["heater_shift_duration_s"]
        for t_anomaly, size in self.anomalies:
            rate = rate + np.where((t >= t_anomaly) & (t < t_anomaly + duration),
                                   size / duration, 0.0)
        return rate

    def _rate_noise(self, n: int):
        """The oscillator's own noise over the next ``n`` grid points: Markov (first-order)
        components a decade apart in time constant (a flicker-like spectrum) plus a random walk."""
        if not self.clock_cfg["enabled"]:
            return np.zeros(n)
        total = np.zeros(n)
        for k, tau in enumerate(self.flicker_tau):
            a = np.exp(-GRID_S / tau)
            drive = self.rng.normal(0.0, self.flicker_sigma * np.sqrt(1 - a * a), n)
            x = first_order_filter(drive, a, 1.0, self.flicker_state[k])
            self.flicker_state[k] = x[-1]
            total += x
        if self.rw_sigma > 0:
            walk = self.rw_state + np.cumsum(self.rng.normal(0.0, self.rw_sigma * np.sqrt(GRID_S), n))
            self.rw_state = walk[-1]
            total += walk
        return total

    def extend(self, t_end: float, keep_from: float | None = None) -> None:
        """Extend the grid to cover ``t_end``; drop points before ``keep_from``."""
        if t_end > self.t[-1]:
            n = int(np.ceil((t_end - self.t[-1]) / GRID_S)) + 1
            t_new = self.t[-1] + GRID_S * np.arange(1, n + 1)
            p, _ = self._inputs(t_new)
            a = np.exp(-GRID_S / self.thermal_cfg["time_constant_s"])
            if self.thermal_cfg["enabled"]:
                temp_new = first_order_filter(p, a, 1 - a, self.temperature[-1])
            else:
                temp_new = np.ones_like(t_new)
            rate_new = self._rate(t_new, temp_new) + self._rate_noise(n)
            rates = np.concatenate([self.rate[-1:], rate_new])
            off_new = self.offset_s[-1] + np.cumsum(0.5 * (rates[1:] + rates[:-1]) * GRID_S)
            self.t = np.concatenate([self.t, t_new])
            self.temperature = np.concatenate([self.temperature, temp_new])
            self.rate = np.concatenate([self.rate, rate_new])
            self.offset_s = np.concatenate([self.offset_s, off_new])
        if keep_from is not None:
            k = max(0, int(np.searchsorted(self.t, keep_from)) - 2)
            self.t, self.temperature = self.t[k:], self.temperature[k:]
            self.rate, self.offset_s = self.rate[k:], self.offset_s[k:]

    # -- queries -----------------------------------------------------------------------
    def obt_s(self, utc_s):
        """OBT in seconds at UTC instants. OBT counts physical time: the leap seconds that
        POSIX UTC leaves out are in it (UTC - OBT steps by -1 s at each, TT - OBT does not)."""
        utc_s = np.asarray(utc_s, dtype=float)
        return (self.obt0_s + elapsed_s(self.t_start, utc_s)
                + np.interp(utc_s, self.t, self.offset_s))

    def utc_s(self, obt_s):
        """UTC of OBT instants (inverse of obt_s). The offset changes by < 1e-4 s per s, so
        three fixed-point steps are exact to far below a ns; an OBT inside a leap second maps
        to the midnight that ends it (POSIX cannot name 23:59:60)."""
        obt_s = np.asarray(obt_s, dtype=float)
        elapsed = obt_s - self.obt0_s
        utc = self.t_start + elapsed
        for _ in range(3):
            utc = utc_from_elapsed(self.t_start, elapsed - np.interp(utc, self.t, self.offset_s))
        return utc.reshape(obt_s.shape)

    def physical_s(self, obt_s, utc_s):
        """Physical seconds since the start at OBT instants whose UTC is known: OBT less the
        oscillator's offset. The dynamics integrate over these, which a leap second (when
        POSIX UTC stands still) does not disturb."""
        return np.asarray(obt_s, float) - self.obt0_s - np.interp(utc_s, self.t, self.offset_s)

    def temperature_at(self, utc_s):
        return np.interp(utc_s, self.t, self.temperature)

    def rate_at(self, utc_s):
        return np.interp(utc_s, self.t, self.rate)

    def utc_minus_obt_s(self, utc_s):
        """UTC - OBT at UTC instants, s (steps by -1 s at a leap second)."""
        return np.asarray(utc_s, dtype=float) - self.obt_s(utc_s)

    def tt_minus_obt_s(self, utc_s):
        """TT - OBT at UTC instants, s (TT seconds since J2000; ClockSolution's offset(obt_s),
        continuous across leap seconds)."""
        return tt_s_from_utc_s(utc_s) - self.obt_s(utc_s)
