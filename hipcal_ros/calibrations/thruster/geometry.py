"""Torques of the thrusters from their calibrated gains, and the z thrusters' cross-coupling
predicted from the thrusters' geometry and the mass centre (seed 8.4, Figs. 8.9 and 8.10)."""
from __future__ import annotations

import numpy as np

from ...mission.constants import THRUSTER_UNIT_S
from .inputs import N_THRUSTERS, THRUSTER_AXIS, THRUSTER_SIGN


def response_vectors(gain_rad_s_per_unit, cross_coupling_plus_z, cross_coupling_minus_z):
    """Velocity change per unit of on-time beyond the zero point, satellite axes (6, 3): the
    gain on the thruster's own axis with its sign, plus the z thrusters' x and y changes per
    unit of |z change| (Fig. 8.10)."""
    g = np.asarray(gain_rad_s_per_unit, dtype=np.float64)
    out = np.zeros((N_THRUSTERS, 3))
    out[np.arange(N_THRUSTERS), THRUSTER_AXIS] = THRUSTER_SIGN * g
    out[4, :2] = np.asarray(cross_coupling_plus_z, float) * g[4]
    out[5, :2] = np.asarray(cross_coupling_minus_z, float) * g[5]
    return out


def thruster_torques_nm(gain_rad_s_per_unit, cross_coupling_plus_z, cross_coupling_minus_z,
                        inertia_kg_m2, sigma_gain_rad_s_per_unit=None):
    """Torque of each thruster while it fires (seed 8.4: "The linear relation between the
    change in rotation rate dv and the thrust t activated over an interval tau describes the
    acceleration caused by the thruster involved, which, using the arm-length of the thruster
    and the inertia tensor of the satellite, can be translated into a torque").

    The angular acceleration while on is the change per unit over one unit of on-time
    (1/75 s); the torque vector N = I dw/dt with the a-priori inertia tensor (Euler's
    equation, the gyroscopic term being 1e-4 of it over a firing).

    Parameters
    ----------
    gain_rad_s_per_unit : (6,)
    cross_coupling_plus_z, cross_coupling_minus_z : (2,)
    inertia_kg_m2 : (3, 3)
        A-priori inertia tensor (taken as exact: its errors are the torque node's business).
    sigma_gain_rad_s_per_unit : (6,), optional

    Returns
    -------
    torque_nm : (6,)
        Magnitude of the torque on the thruster's own axis (Fig. 8.9).
    torque_vector_nm : (6, 3)
    sigma_torque_nm : (6,)
        From the gain's sigma alone (NaN when not given).
    """
    inertia = np.asarray(inertia_kg_m2, dtype=np.float64)
    accel = response_vectors(gain_rad_s_per_unit, cross_coupling_plus_z,
                             cross_coupling_minus_z) / THRUSTER_UNIT_S
    vec = accel @ inertia.T
    own = THRUSTER_SIGN * vec[np.arange(N_THRUSTERS), THRUSTER_AXIS]
    g = np.asarray(gain_rad_s_per_unit, dtype=np.float64)
    if sigma_gain_rad_s_per_unit is None:
        sigma = np.full(N_THRUSTERS, np.nan)
    else:
        with np.errstate(invalid="ignore", divide="ignore"):
            sigma = np.abs(own) * np.asarray(sigma_gain_rad_s_per_unit, float) / np.abs(g)
    return own, vec, sigma


def predicted_cross_coupling(net_force_n, torque_z_nm, mass_centre_offset_m, inertia_kg_m2):
    """x and y velocity change per unit of |z change| of the two z thrusters predicted from
    their geometry (seed 8.4, Fig. 8.10: "the values predicted from the positions of the
    thrusters and the mass centre").

    The z thrusters fire in their own plane; about a mass centre in that plane they give a
    torque about z only. With the mass centre ``mass_centre_offset_m`` = d off the plane
    along +z (seed: 72 cm with a full apogee-boost tank) the arm of a thruster's net in-plane
    force F is r = (x, y, -d), so N = r x F = (d F_y, -d F_x, N_z). The changes are I^-1 N,
    normalised by |their z component|.

    Parameters
    ----------
    net_force_n : (2, 2)
        Net in-plane force (F_x, F_y) of the +z and the -z thruster, N, satellite axes.
    torque_z_nm : (2,)
        Their torques about z (signed: +z positive), N m.
    mass_centre_offset_m : float
    inertia_kg_m2 : (3, 3)

    Returns
    -------
    (2, 2): rows +z, -z; columns x, y.
    """
    f = np.asarray(net_force_n, dtype=np.float64).reshape(2, 2)
    d = float(mass_centre_offset_m)
    torque = np.column_stack([d * f[:, 1], -d * f[:, 0], np.asarray(torque_z_nm, float)])
    dw = torque @ np.linalg.inv(np.asarray(inertia_kg_m2, float)).T
    return dw[:, :2] / np.abs(dw[:, 2:3])


def mass_centre_offset_from_coupling(coupling, sigma_coupling, net_force_n, torque_z_nm,
                                     inertia_kg_m2):
    """The mass centre's offset from the z thrusters' plane that the calibrated couplings
    imply (seed 8.4: "The calibration values obtained for the z thrusters confirmed the
    estimate of the mass centre of the satellite by the manufacturer to within a few mm"):
    the predicted coupling is linear in the offset; weighted least squares over the four
    components. ``coupling``, ``sigma_coupling``: (2, 2) rows +z, -z. Returns (offset m,
    sigma m)."""
    y = np.asarray(coupling, float).ravel()
    w = 1.0 / np.asarray(sigma_coupling, float).ravel() ** 2
    ok = np.isfinite(y) & np.isfinite(w)
    if not ok.any():
        return np.nan, np.nan
    d, info = 0.7, np.nan
    for _ in range(8):   # Gauss-Newton: nearly linear in d (|dw_z| moves with d by 1e-4)
        c0 = predicted_cross_coupling(net_force_n, torque_z_nm, d, inertia_kg_m2).ravel()
        a = (predicted_cross_coupling(net_force_n, torque_z_nm, d + 1e-3, inertia_kg_m2).ravel()
             - c0) / 1e-3
        info = np.sum(w[ok] * a[ok] ** 2)
        step = np.sum(w[ok] * a[ok] * (y[ok] - c0[ok])) / info
        d += step
        if abs(step) < 1e-12:
            break
    return float(d), float(1.0 / np.sqrt(info))


def net_force_for_coupling(coupling, torque_z_nm, mass_centre_offset_m, inertia_kg_m2):
    """The net in-plane forces (2, 2) N of the z thrusters that give ``coupling`` (2, 2) at
    the offset: the inverse of :func:`predicted_cross_coupling`, to set up a geometry (the
    seed gives Fig. 8.10's nominal couplings and 72 cm, not the thrusters' positions)."""
    inertia = np.asarray(inertia_kg_m2, float)
    d = float(mass_centre_offset_m)
    tz = np.asarray(torque_z_nm, float)
    inv = np.linalg.inv(inertia)
    m = np.column_stack([-d * inv[:, 1], d * inv[:, 0]])   # dw from (F_x, F_y)
    out = np.zeros((2, 2))
    for j in range(2):
        b = inv[:, 2] * tz[j]
        c = np.asarray(coupling, float)[j]
        sgn = np.sign(tz[j])
        # (m F + b)_xy = c sgn (m F + b)_z: linear in F
        lhs = m[:2] - np.outer(c * sgn, m[2])
        out[j] = np.linalg.solve(lhs, c * sgn * b[2] - b[:2])
    return out
