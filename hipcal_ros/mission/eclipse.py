"""Eclipses by the Earth: conical umbra and penumbra, the visible fraction of the solar disc,
and eclipse intervals from sampled shadow states (seed 8.1: T_ecl of eq. 8.1, Fig. 8.3).

The Earth is a sphere of its equatorial radius (oblateness moves an eclipse edge by < 10 s at
GTO apogee) without atmosphere; the Sun a disc of its photospheric radius. A cylindrical shadow
would make eclipses ~2 % long at apogee and ignore the ~2-minute penumbra.
"""
from __future__ import annotations

import numpy as np

from .constants import R_EARTH_EQ_M

R_SUN_M = 6.957e8  # IAU 2015 nominal solar radius


def _angles(sat_m, sun_m):
    """Apparent radii of the Sun and the Earth seen from the satellite and their separation."""
    to_sun = sun_m - sat_m
    d_sun = np.linalg.norm(to_sun, axis=-1)
    d_earth = np.linalg.norm(sat_m, axis=-1)
    a = np.arcsin(np.clip(R_SUN_M / d_sun, -1, 1))
    b = np.arcsin(np.clip(R_EARTH_EQ_M / d_earth, -1, 1))
    cos_c = np.sum(to_sun * -sat_m, axis=-1) / (d_sun * d_earth)
    c = np.arccos(np.clip(cos_c, -1, 1))
    return a, b, c


def sunlit_fraction(sat_m, sun_m):
    """Fraction of the solar disc visible from the satellite (1 sunlit, 0 umbra).

    Parameters
    ----------
    sat_m : ndarray, shape (n, 3)
        Geocentric satellite position, m.
    sun_m : ndarray, shape (n, 3)
        Geocentric Sun position, same axes, m.

    Returns
    -------
    ndarray, shape (n,)
        Area of the solar disc not hidden by the Earth's disc over the solar disc's area
        (flat discs, uniform brightness: limb darkening neglected).
    """
    a, b, c = _angles(np.asarray(sat_m, float), np.asarray(sun_m, float))
    frac = np.ones_like(c)
    full = c <= b - a                       # Sun entirely behind the Earth: umbra
    frac[full] = 0.0
    part = (c < a + b) & ~full
    annular = part & (c <= a - b)           # Earth inside the solar disc (not at GTO): antumbra
    frac[annular] = 1.0 - (b[annular] / a[annular]) ** 2
    lens = part & ~annular
    if lens.any():
        aa, bb, cc = a[lens], b[lens], c[lens]
        x = (cc**2 + aa**2 - bb**2) / (2 * cc * aa)
        y = (cc**2 + bb**2 - aa**2) / (2 * cc * bb)
        area = (aa**2 * np.arccos(np.clip(x, -1, 1)) + bb**2 * np.arccos(np.clip(y, -1, 1))
                - 0.5 * np.sqrt(np.clip((-cc + aa + bb) * (cc + aa - bb) * (cc - aa + bb)
                                        * (cc + aa + bb), 0, None)))
        frac[lens] = 1.0 - area / (np.pi * aa**2)
    return frac


def in_umbra(sat_m, sun_m):
    """True where no part of the Sun is visible."""
    a, b, c = _angles(np.asarray(sat_m, float), np.asarray(sun_m, float))
    return c <= b - a


def in_eclipse(sat_m, sun_m):
    """True where at least half of the solar disc is hidden: the eclipse of the truth tables and
    of OrbitEvent (entry/exit at the penumbra's middle)."""
    return sunlit_fraction(sat_m, sun_m) < 0.5


def eclipse_intervals(utc_s, eclipsed):
    """Eclipse intervals from sampled states.

    Parameters
    ----------
    utc_s : ndarray, shape (n,)
        Sample instants, increasing, UTC s.
    eclipsed : ndarray of bool, shape (n,)
        Shadow state at each instant.

    Returns
    -------
    entry_utc_s, exit_utc_s : ndarray
        Edges, each at the first sample of the new state; an eclipse already under way at the
        first sample has entry NaN, one not ended at the last sample exit NaN, so that a caller
        scanning piece by piece can join them.
    """
    e = np.asarray(eclipsed, dtype=bool)
    t = np.asarray(utc_s, dtype=float)
    if e.size == 0:
        return np.zeros(0), np.zeros(0)
    change = np.flatnonzero(np.diff(e.astype(np.int8))) + 1
    entries = list(t[change[e[change]]])
    exits = list(t[change[~e[change]]])
    if e[0]:
        entries.insert(0, np.nan)
    if e[-1]:
        exits.append(np.nan)
    return np.array(entries), np.array(exits)


def shadow_margins_rad(sat_m, sun_m):
    """How far the satellite is outside the Earth's penumbra and umbra, as angles.

    Parameters
    ----------
    sat_m, sun_m : ndarray, shape (n, 3)
        Geocentric satellite and Sun positions, same axes, m.

    Returns
    -------
    penumbra_rad, umbra_rad : ndarray, shape (n,)
        Separation of the Sun's and the Earth's discs minus the sum (penumbra) and the
        difference (umbra) of their apparent radii: positive outside, negative inside, smooth
        in time (so that an edge is the root of a smooth function).
    """
    a, b, c = _angles(np.asarray(sat_m, float), np.asarray(sun_m, float))
    return c - (a + b), c - (b - a)
