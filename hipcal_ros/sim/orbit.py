"""Truth orbit: a Keplerian GTO whose elements evolve secularly (seed 8.1).

- the apsidal line turns at the scenario's rate (0.374 deg/day: 588.7 d between Sun
  conjunctions), split between node and perigee with the J2 node rate;
- the perigee height swings with the local solar time of perigee (lowest near noon);
- the period decays by drag, faster at low perigee.
Mean motion is integrated on a daily grid from the elements epoch (exact for a mean motion
linear in between).
"""
from __future__ import annotations

import numpy as np

from ..mission.constants import DAY_S, DEG_RAD, J2_EARTH, MU_EARTH_M3_S2, R_EARTH_EQ_M, YEAR_S
from ..mission.geometry import sun_geocentric_m
from ..mission.timescales import utc_s_from_iso

GRID_S = DAY_S  # the elements change over days: a daily grid anchored at the epoch
TWO_PI = 2.0 * np.pi


def semi_major_axis_m(period_s):
    """Kepler's third law."""
    return np.cbrt(MU_EARTH_M3_S2 * (np.asarray(period_s) / TWO_PI) ** 2)


def solve_kepler(mean_anomaly, e):
    """Eccentric anomaly E from M = E - e sin E (Newton, vectorised)."""
    m = np.mod(mean_anomaly, TWO_PI)
    ecc = m + e * np.sin(m) / (1 - np.sin(m + e) + np.sin(m))
    for _ in range(30):
        step = (ecc - e * np.sin(ecc) - m) / (1 - e * np.cos(ecc))
        ecc = ecc - step
        if np.all(np.abs(step) < 1e-14):
            break
    return ecc


def perifocal_to_j2000(raan, inc, argp):
    """Matrices (..., 3, 3) from perifocal (P, Q, W) to J2000 axes."""
    cO, sO, ci, si, cw, sw = (np.cos(raan), np.sin(raan), np.cos(inc), np.sin(inc),
                              np.cos(argp), np.sin(argp))
    p = np.stack([cO * cw - sO * sw * ci, sO * cw + cO * sw * ci, sw * si], -1)
    q = np.stack([-cO * sw - sO * cw * ci, -sO * sw + cO * cw * ci, cw * si], -1)
    w = np.stack([sO * si, -cO * si, np.broadcast_to(ci, np.shape(sO))], -1)
    return np.stack([p, q, w], -1)


class TruthOrbit:
    """The orbit over [t_start, t_end] (UTC POSIX s), with a day of margin either side.

    The elements are given at the elements epoch (``cfg['elements_epoch']``, mission day 0 =
    1989-01-01 by default) and evolve from there on a grid of whole days anchored at that
    epoch, so a run reproduces its date's geometry, period and orbit numbers whatever day it
    starts on (issue 9, "The mission's calendar").
    """

    def __init__(self, cfg: dict, t_start: float, t_end: float, mission_start_utc: float):
        self.cfg = cfg
        epoch = utc_s_from_iso(str(cfg.get("elements_epoch", "1989-01-01")))
        self.t0 = epoch
        first = epoch + np.floor((min(t_start, mission_start_utc) - DAY_S - epoch) / GRID_S) * GRID_S
        first = min(first, epoch)
        self.grid = np.arange(first, t_end + 3 * DAY_S, GRID_S)
        period0 = cfg["period_s"]
        a0 = semi_major_axis_m(period0)
        e0 = 1 - (R_EARTH_EQ_M + cfg["perigee_height_m"]) / a0
        n0 = TWO_PI / period0
        p0 = a0 * (1 - e0**2)
        inc = cfg["inclination_deg"] * DEG_RAD
        # J2 node regression; the perigee takes the rest of the apsidal-line rate
        self.raan_rate = -1.5 * n0 * J2_EARTH * (R_EARTH_EQ_M / p0) ** 2 * np.cos(inc)
        apsidal_rate = cfg["perigee_longitude_rate_deg_day"] * DEG_RAD / DAY_S
        self.argp_rate = apsidal_rate - self.raan_rate
        self.inc = inc
        dt = self.grid - epoch
        self.raan_grid = cfg["raan_deg"] * DEG_RAD + self.raan_rate * dt
        self.argp_grid = cfg["arg_perigee_deg"] * DEG_RAD + self.argp_rate * dt
        rot = perifocal_to_j2000(self.raan_grid, inc, self.argp_grid)
        perigee_dir = rot[..., :, 0]
        sun, _ = sun_geocentric_m(self.grid)
        cos_sun = np.sum(perigee_dir * sun, -1) / np.linalg.norm(sun, axis=-1)
        self.hp_grid = cfg["perigee_height_m"] - cfg["perigee_height_swing_m"] * cos_sun
        pdot = -(cfg["period_decay_s_per_year"] / YEAR_S) * np.exp(
            -(self.hp_grid - cfg["perigee_height_m"]) / cfg["decay_scale_height_m"])
        period = np.concatenate([[0.0], np.cumsum(0.5 * (pdot[1:] + pdot[:-1]) * GRID_S)])
        i0 = int(np.searchsorted(self.grid, epoch))
        self.period_grid = period0 + period - period[i0]
        self.n_grid = TWO_PI / self.period_grid
        m = np.concatenate([[0.0], np.cumsum(0.5 * (self.n_grid[1:] + self.n_grid[:-1]) * GRID_S)])
        self.m_grid = cfg["mean_anomaly_deg"] * DEG_RAD + m - m[i0]
        # orbit numbers: apogees since launch (the first apogee after launch is orbit 1)
        self._orbit_base = 0
        self._orbit_base = -int(self.orbit_number(np.array([mission_start_utc]))[0])

    # -- elements ----------------------------------------------------------------------
    def _cell(self, t):
        t = np.asarray(t, dtype=float)
        k = np.clip(((t - self.grid[0]) // GRID_S).astype(int), 0, len(self.grid) - 2)
        return t, k, t - self.grid[k]

    def mean_anomaly(self, t):
        """Cumulative mean anomaly (not wrapped), rad."""
        t, k, tau = self._cell(t)
        n0, n1 = self.n_grid[k], self.n_grid[k + 1]
        return self.m_grid[k] + n0 * tau + 0.5 * (n1 - n0) / GRID_S * tau**2

    def _interp(self, grid_values, t):
        return np.interp(t, self.grid, grid_values)

    def period_s(self, t):
        return self._interp(self.period_grid, t)

    def perigee_height_m(self, t):
        return self._interp(self.hp_grid, t)

    def elements(self, t):
        """(a, e, inc, raan, argp) at UTC t."""
        t = np.asarray(t, dtype=float)
        a = semi_major_axis_m(self.period_s(t))
        e = 1 - (R_EARTH_EQ_M + self.perigee_height_m(t)) / a
        raan = self.cfg["raan_deg"] * DEG_RAD + self.raan_rate * (t - self.t0)
        argp = self.cfg["arg_perigee_deg"] * DEG_RAD + self.argp_rate * (t - self.t0)
        return a, e, self.inc, raan, argp

    def state(self, t):
        """Geocentric position (m) and velocity (m/s), J2000 axes, at UTC t (..., 3)."""
        t = np.asarray(t, dtype=float)
        a, e, inc, raan, argp = self.elements(t)
        ecc = solve_kepler(self.mean_anomaly(t), e)
        n = TWO_PI / self.period_s(t)
        cos_e, sin_e = np.cos(ecc), np.sin(ecc)
        b = a * np.sqrt(1 - e**2)
        r_pf = np.stack([a * (cos_e - e), b * sin_e, np.zeros_like(a)], -1)
        edot = n / (1 - e * cos_e)
        v_pf = np.stack([-a * sin_e * edot, b * cos_e * edot, np.zeros_like(a)], -1)
        rot = perifocal_to_j2000(raan, inc, argp)
        r = np.einsum("...ij,...j->...i", rot, r_pf)
        # the turning orbit (node and perigee rates) adds omega x r to the Keplerian velocity
        turn = self.raan_rate * np.array([0.0, 0.0, 1.0]) + self.argp_rate * rot[..., :, 2]
        v = np.einsum("...ij,...j->...i", rot, v_pf) + np.cross(turn, r)
        return r, v

    # -- events ------------------------------------------------------------------------
    def orbit_number(self, t):
        """Apogee-to-apogee orbit number at UTC t (increments at each apogee)."""
        return (self._orbit_base
                + np.floor((self.mean_anomaly(t) - np.pi) / TWO_PI).astype(np.int64))

    def times_of_mean_anomaly(self, phase: float, t_start: float, t_end: float):
        """UTC instants in [t_start, t_end) where the mean anomaly is phase mod 2 pi."""
        m0, m1 = self.mean_anomaly(np.array([t_start, t_end]))
        k = np.arange(np.ceil((m0 - phase) / TWO_PI), np.ceil((m1 - phase) / TWO_PI))
        targets = phase + k * TWO_PI
        t = np.interp(targets, self.m_grid, self.grid)
        for _ in range(3):  # Newton on the quadratic cell model
            t = t - (self.mean_anomaly(t) - targets) / self._interp(self.n_grid, t)
        return t[(t >= t_start) & (t < t_end)]

    def apogees(self, t_start, t_end):
        return self.times_of_mean_anomaly(np.pi, t_start, t_end)

    def perigees(self, t_start, t_end):
        return self.times_of_mean_anomaly(0.0, t_start, t_end)
