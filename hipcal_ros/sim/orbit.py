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

    def element_rates(self, t):
        """(da/dt m/s, de/dt 1/s, dM/dt rad/s) at UTC t: the slopes of the daily grid's
        interpolants (period and perigee height linear in a cell, mean anomaly quadratic)."""
        t, k, tau = self._cell(t)
        period_rate = (self.period_grid[k + 1] - self.period_grid[k]) / GRID_S
        hp_rate = (self.hp_grid[k + 1] - self.hp_grid[k]) / GRID_S
        a, e, *_ = self.elements(t)
        a_rate = 2.0 / 3.0 * a / self.period_s(t) * period_rate     # Kepler: a ~ P^(2/3)
        # e = 1 - (R + hp) / a
        e_rate = -hp_rate / a + (R_EARTH_EQ_M + self.perigee_height_m(t)) / a**2 * a_rate
        n0, n1 = self.n_grid[k], self.n_grid[k + 1]
        return a_rate, e_rate, n0 + (n1 - n0) / GRID_S * tau

    def state(self, t, velocity: bool = True):
        """Geocentric position (m) and velocity (m/s), J2000 axes, at UTC t (..., 3). The
        velocity is the time derivative of the position, the element rates included (the
        decaying period and the swinging perigee height add ~1 cm/s radially; without them
        the largest |r| fell 53 ms off the apogee at r.v = 0, issue 23.4). ``velocity``
        False: (position, None), the same position for less (the simulator's grids)."""
        t = np.asarray(t, dtype=float)
        a, e, inc, raan, argp = self.elements(t)
        ecc = solve_kepler(self.mean_anomaly(t), e)
        cos_e, sin_e = np.cos(ecc), np.sin(ecc)
        root = np.sqrt(1 - e**2)
        b = a * root
        r_pf = np.stack([a * (cos_e - e), b * sin_e, np.zeros_like(a)], -1)
        rot = perifocal_to_j2000(raan, inc, argp)
        r = np.einsum("...ij,...j->...i", rot, r_pf)
        if not velocity:
            return r, None
        a_rate, e_rate, m_rate = self.element_rates(t)
        # M = E - e sin E: dE/dt = (dM/dt + de/dt sin E) / (1 - e cos E)
        edot = (m_rate + e_rate * sin_e) / (1 - e * cos_e)
        b_rate = a_rate * root - a * e * e_rate / root
        v_pf = np.stack([-a * sin_e * edot + a_rate * (cos_e - e) - a * e_rate,
                         b * cos_e * edot + b_rate * sin_e, np.zeros_like(a)], -1)
        # the turning orbit (node and perigee rates) adds omega x r to the Keplerian velocity
        turn = self.raan_rate * np.array([0.0, 0.0, 1.0]) + self.argp_rate * rot[..., :, 2]
        v = np.einsum("...ij,...j->...i", rot, v_pf) + np.cross(turn, r)
        return r, v

    def _apsis_shift_s(self, t, apogee: bool):
        """Time from M = pi (apogee) or M = 0 (perigee) to the extreme of |r| (r.v = 0), s:
        the element rates tilt r(t) by w = d/dt of r at fixed E, and near the apsis
        r'' = -/+ a e Edot^2, so the extreme moves by w / |r''| (to first order)."""
        a, e, *_ = self.elements(t)
        a_rate, e_rate, m_rate = self.element_rates(t)
        sign = 1.0 if apogee else -1.0         # cos E at the apsis
        w = a_rate * (1 + sign * e) + sign * a * e_rate    # r = a (1 - e cos E)
        edot = m_rate / (1 + sign * e)
        return sign * w / (a * e * edot**2)

    # -- events ------------------------------------------------------------------------
    # -- events ------------------------------------------------------------------------
    def orbit_number(self, t):
        """Apogee-to-apogee orbit number at UTC t (increments at each apogee, r.v = 0)."""
        t = np.asarray(t, dtype=float)
        shift = self._apsis_shift_s(t, True)
        return (self._orbit_base
                + np.floor((self.mean_anomaly(t - shift) - np.pi) / TWO_PI).astype(np.int64))

    def times_of_mean_anomaly(self, phase: float, t_start: float, t_end: float):
        """UTC instants in [t_start, t_end) where the mean anomaly is phase mod 2 pi."""
        m0, m1 = self.mean_anomaly(np.array([t_start, t_end]))
        k = np.arange(np.ceil((m0 - phase) / TWO_PI), np.ceil((m1 - phase) / TWO_PI))
        targets = phase + k * TWO_PI
        t = np.interp(targets, self.m_grid, self.grid)
        for _ in range(3):  # Newton on the quadratic cell model
            t = t - (self.mean_anomaly(t) - targets) / self._interp(self.n_grid, t)
        return t[(t >= t_start) & (t < t_end)]

    def _apsides(self, phase: float, t_start: float, t_end: float):
        """Extremes of |r| near M = phase: r.v = 0 by Newton from the mean-anomaly instant
        (d(r.v)/dt = v.v - mu / |r| for the Keplerian acceleration)."""
        t = self.times_of_mean_anomaly(phase, t_start - 3600.0, t_end + 3600.0)
        for _ in range(3):
            r, v = self.state(t)
            rv = np.sum(r * v, -1)
            t = t - rv / (np.sum(v * v, -1) - MU_EARTH_M3_S2 / np.linalg.norm(r, axis=-1))
        return t[(t >= t_start) & (t < t_end)]

    def apogees(self, t_start, t_end):
        return self._apsides(np.pi, t_start, t_end)

    def perigees(self, t_start, t_end):
        return self._apsides(0.0, t_start, t_end)


def rtn_axes(r, v):
    """Radial, along-track (transverse) and cross-track unit vectors (..., 3, 3) as columns."""
    radial = r / np.linalg.norm(r, axis=-1, keepdims=True)
    normal = np.cross(r, v)
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
    return np.stack([radial, np.cross(normal, radial), normal], -1)


class EphemerisError:
    """The orbit determination's error in the published ephemeris (issue 23.4: ESOC's orbit
    is not the true one). Element errors map into once- and twice-per-revolution patterns in
    radial / along-track / cross-track axes plus a constant (Montenbruck & Gill, Satellite
    Orbits, 2000, sec. 8): each axis is a sum over k = 0, 1, 2 of A cos(k M + phi), each
    amplitude varying smoothly over days (a new determination every few days), so the error is
    smooth; the published velocity carries the error's exact time derivative, so positions and
    velocities stay consistent. ``cfg``: ``rtn_rms_m`` (expected rms per axis) and
    ``variation_days`` (range of the amplitudes' periods)."""

    HARMONICS = (0, 1, 2)
    STEP_S = 1.0   # central difference of the error alone (metres: no rounding trouble)

    def __init__(self, cfg: dict, orbit: TruthOrbit, rng: np.random.Generator):
        self.orbit = orbit
        self.enabled = bool(cfg.get("enabled", False))
        rms = np.asarray(cfg.get("rtn_rms_m", [0.0, 0.0, 0.0]), float)
        shape = (3, len(self.HARMONICS))
        # E[A^2 cos^2] = 0.5 * 1.125 * sigma_a^2 per term, three terms per axis
        self.amplitude_m = rng.normal(0.0, 1.0, shape) * (rms / np.sqrt(1.6875))[:, None]
        self.phase = rng.uniform(0.0, TWO_PI, shape)
        lo, hi = cfg.get("variation_days", [1.0, 5.0])
        self.period_s = rng.uniform(lo, hi, shape) * DAY_S
        self.period_phase = rng.uniform(0.0, TWO_PI, shape)

    def _offset_m(self, t):
        """The error in J2000 axes at UTC t (..., 3)."""
        t = np.asarray(t, dtype=float)
        m = self.orbit.mean_anomaly(t)[..., None, None]
        k = np.asarray(self.HARMONICS, float)
        slow = 1.0 + 0.5 * np.sin(TWO_PI * t[..., None, None] / self.period_s + self.period_phase)
        rtn = np.sum(self.amplitude_m * slow * np.cos(k * m + self.phase), -1)
        r, v = self.orbit.state(t)
        return np.einsum("...ij,...j->...i", rtn_axes(r, v), rtn)

    def published(self, t):
        """The published ephemeris at UTC t: position (m) and velocity (m/s), J2000."""
        r, v = self.orbit.state(t)
        if not self.enabled:
            return r, v
        h = self.STEP_S
        dr = self._offset_m(t)
        dv = (self._offset_m(np.asarray(t, float) + h) - self._offset_m(np.asarray(t, float) - h)) / (2 * h)
        return r + dr, v + dv
