"""Section 8.6 (an additional gyro's induced torque) and the mission trends of Table 8.4."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def gyro_induced_torque_unm(offset_rad_s2, inertia_kg_m2):
    """The induced torque of an additional running gyro from the offsets of the x and y
    constants while it runs (seed 8.6: gyro 4, 2.200 and 3.305 mas/s^2 -> -5.70 and
    -9.45 uN m with the tensor of Table 7.1).

    A rotor of momentum h adds w x h to the gyroscopic term (eq. 8.3 with h), so the constants
    move by -(w x h)_a / I_aa; the seed's induced torque is that term itself (Table 7.2's
    sign), T_a = -offset_a I_aa.

    Parameters
    ----------
    offset_rad_s2 : array_like, shape (2,) or (3,)
        Offsets of the x, y (z) constants, rad/s^2.
    inertia_kg_m2 : (3, 3)

    Returns
    -------
    ndarray
        Induced torque per axis, micro N m.
    """
    off = np.asarray(offset_rad_s2, float)
    diag = np.diag(np.asarray(inertia_kg_m2, float))[:off.size]
    return -off * diag * 1e6


def rotor_momentum_from_offsets(offset_rad_s2, inertia_kg_m2, spin_rate_rad_s):
    """The rotor's momentum (hx, hy) in satellite axes, N m s, from the x, y offsets with
    w ~ (0, 0, w_z): offset_x = w_z hy / Ixx, offset_y = -w_z hx / Iyy (section 8.6)."""
    off = np.asarray(offset_rad_s2, float)
    diag = np.diag(np.asarray(inertia_kg_m2, float))
    return np.array([-off[1] * diag[1], off[0] * diag[0]]) / spin_rate_rad_s


@dataclass
class Trend:
    """One coefficient's line over the mission (Table 8.4's layout): value at the reference
    day and derivative per year, with formal errors (scaled by sqrt(chi2/dof) when > 1),
    the reduced chi2 and the orbits used."""
    term: str
    value: float
    sigma_value: float
    derivative_per_year: float
    sigma_derivative_per_year: float
    reduced_chi2: float
    n_orbits: int


def fit_trends(mission_day, values, sigmas, terms, reference_day=800.0):
    """A line per coefficient across orbits with ``reference_day`` as reference point (seed
    Table 8.4: "fitted to a linear function of time with day 800 as reference point").

    Parameters
    ----------
    mission_day : (n,)
        Each orbit's mission day (its middle).
    values, sigmas : (n, m)
        Each orbit's coefficients and formal errors (NaN: undetermined, skipped).
    terms : sequence of m names
    reference_day : float

    Returns
    -------
    list of Trend (NaN where fewer than two orbits determine a term)
    """
    years = (np.asarray(mission_day, float) - reference_day) / 365.25
    v = np.asarray(values, float).reshape(len(years), -1)
    s = np.asarray(sigmas, float).reshape(v.shape)
    out = []
    for j, term in enumerate(terms):
        ok = np.isfinite(v[:, j]) & np.isfinite(s[:, j]) & (s[:, j] > 0)
        if ok.sum() < 2 or np.ptp(years[ok]) == 0:
            out.append(Trend(term, np.nan, np.nan, np.nan, np.nan, np.nan, int(ok.sum())))
            continue
        wgt = 1.0 / s[ok, j] ** 2
        a = np.stack([np.ones(ok.sum()), years[ok]], axis=1)
        m = (a * wgt[:, None]).T @ a
        cov = np.linalg.inv(m)
        coef = cov @ ((a * wgt[:, None]).T @ v[ok, j])
        res = v[ok, j] - a @ coef
        dof = max(int(ok.sum()) - 2, 1)
        chi2 = float(np.sum(wgt * res**2) / dof)
        cov = cov * max(chi2, 1.0)
        out.append(Trend(term, float(coef[0]), float(np.sqrt(cov[0, 0])), float(coef[1]),
                         float(np.sqrt(cov[1, 1])), chi2, int(ok.sum())))
    return out
