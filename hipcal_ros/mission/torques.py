"""Torque models shared by the simulator and the torque calibration (seed 8.5, Table 8.4).

Names of harmonic terms follow TorqueCalibration: ``<axis>:<sin|cos><k>`` (e.g. ``x:sin1``,
``z:sin3``), plus ``<axis>:const`` and ``<axis>:mag``. Spin phase Omega is the azimuth of the
Sun in the satellite's xy plane (mission.geometry.spin_phase_rad).
"""
from __future__ import annotations

import numpy as np

from .constants import EARTH_DIPOLE_AM2, MU0_OVER_4PI, MU_EARTH_M3_S2
from .geometry import celestial_to_terrestrial, rotate_into_body

AXES = "xyz"

#: Seed Table 8.4: solar-radiation terms of the accelerations at 1 AU, coefficient at the
#: reference day (mas/s^2) and derivative (mas/s^2 per year), with their formal errors.
TABLE_8_4_REFERENCE_DAY = 800.0
TABLE_8_4: dict[str, tuple[float, float, float, float]] = {
    "x:sin1": (-2.28005, 0.00031, -0.00980, 0.00042),
    "x:sin2": (0.59429, 0.00012, -0.00895, 0.00016),
    "x:sin4": (-0.20310, 0.00008, -0.00028, 0.00010),
    "x:sin5": (0.09826, 0.00008, -0.00230, 0.00011),
    "x:sin7": (-0.01112, 0.00009, 0.00039, 0.00012),
    "x:sin8": (0.00375, 0.00009, -0.00025, 0.00012),
    "x:sin10": (0.01143, 0.00009, 0.00218, 0.00012),
    "x:sin11": (0.00271, 0.00009, 0.00074, 0.00012),
    "y:cos1": (-2.16908, 0.00024, 0.01662, 0.00032),
    "y:cos2": (-0.64572, 0.00011, -0.00968, 0.00015),
    "y:cos4": (-0.17513, 0.00008, 0.00319, 0.00011),
    "y:cos5": (-0.09407, 0.00010, -0.00099, 0.00013),
    "y:cos7": (0.00948, 0.00011, 0.00152, 0.00014),
    "y:cos8": (-0.00562, 0.00010, 0.00000, 0.00013),
    "y:cos10": (0.01117, 0.00009, 0.00020, 0.00011),
    "y:cos11": (0.00205, 0.00008, 0.00036, 0.00011),
    "z:sin3": (-0.77013, 0.00022, 0.00261, 0.00029),
    "z:sin6": (-0.12250, 0.00008, 0.00337, 0.00011),
    "z:sin9": (-0.02593, 0.00006, 0.00049, 0.00008),
    "z:sin12": (-0.01035, 0.00006, 0.00106, 0.00007),
}


def parse_term(term: str) -> tuple[int, str, int]:
    """``'y:cos2'`` -> (axis index 1, 'cos', 2). ``const``/``mag`` terms give k = 0."""
    axis, name = term.split(":")
    if name in ("const", "mag"):
        return AXES.index(axis), name, 0
    if name[:3] not in ("sin", "cos") or not name[3:].isdigit():
        raise ValueError(f"torque term '{term}': expected <axis>:<sin|cos><k>, const or mag")
    return AXES.index(axis), name[:3], int(name[3:])


def harmonic_basis(term: str, spin_phase_rad):
    """Basis function of a Table 8.4 harmonic term at spin phase Omega (seed 8.5).

    Parameters
    ----------
    term : str
        ``<axis>:<sin|cos><k>``, e.g. ``'x:sin1'``.
    spin_phase_rad : array_like
        Omega, rad.

    Returns
    -------
    axis : int
        0, 1, 2 for x, y, z.
    values : ndarray
        sin(k Omega) or cos(k Omega), the shape of ``spin_phase_rad``.
    """
    axis, kind, k = parse_term(term)
    if k == 0:
        raise ValueError(f"'{term}' is not a harmonic term")
    return axis, (np.sin if kind == "sin" else np.cos)(k * np.asarray(spin_phase_rad, float))


def harmonic_design(terms, spin_phase_rad, scale=1.0):
    """Design matrix of harmonic terms: column j = basis of ``terms[j]`` times ``scale``.

    ``scale`` is e.g. sunlit / d^2 for solar terms normalised to 1 AU. Returns
    (axes (m,) int, matrix (n, m)).
    """
    cols = [harmonic_basis(t, spin_phase_rad) for t in terms]
    axes = np.array([a for a, _ in cols], dtype=int)
    matrix = np.stack([v * scale for _, v in cols], axis=-1) if cols else np.zeros(
        np.shape(spin_phase_rad) + (0,))
    return axes, matrix


def solar_coefficients_mas_s2(mission_day, table=None, reference_day=TABLE_8_4_REFERENCE_DAY):
    """Table 8.4 coefficients at a mission day: coefficient + derivative x years since the
    reference day (day 800), mas/s^2 at 1 AU.

    ``table`` maps term -> (coefficient, derivative) or Table 8.4's 4-tuples; default Table 8.4.
    Mission days count from 1989-01-01 (day 0).
    """
    table = TABLE_8_4 if table is None else table
    years = (np.asarray(mission_day, float) - reference_day) / 365.25
    out = {}
    for term, row in table.items():
        c0, c1 = (row[0], row[2]) if len(row) == 4 else (row[0], row[1])
        out[term] = c0 + c1 * years
    return out


def gravity_gradient_torque_nm(q, pos_m, inertia_kg_m2, nadir_body=None):
    """Gravity-gradient torque N_G = 3 mu / r^3 (n x I n) (seed eq. 8.8, its Eq. 7.6).

    Parameters
    ----------
    q : ndarray, shape (n, 4)
        Attitude quaternions, scalar last, J2000 -> satellite axes.
    pos_m : ndarray, shape (n, 3)
        Geocentric satellite position, J2000 axes, m.
    inertia_kg_m2 : ndarray, shape (3, 3)
        Inertia tensor, satellite axes.
    nadir_body : ndarray, shape (n, 3), optional
        pos_m / |pos_m| already rotated into satellite axes by q (a caller that has it
        saves the rotation).

    Returns
    -------
    ndarray, shape (n, 3)
        Torque in satellite axes, N m.
    """
    r = np.linalg.norm(pos_m, axis=-1, keepdims=True)
    n = rotate_into_body(q, pos_m / r) if nadir_body is None else nadir_body
    return 3 * MU_EARTH_M3_S2 / r**3 * np.cross(n, n @ np.asarray(inertia_kg_m2).T)


def geomagnetic_pole_itrs(pole_lat_deg: float, pole_lon_deg: float) -> np.ndarray:
    """Unit vector (Earth-fixed) of the geomagnetic north pole at the given geocentric lat/lon."""
    lat, lon = np.radians(pole_lat_deg), np.radians(pole_lon_deg)
    return np.array([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)])


def dipole_field_t(pos_m, moment_am2=EARTH_DIPOLE_AM2, pole_lat_deg=90.0, pole_lon_deg=0.0,
                   utc_s=None):
    """The Earth's magnetic field as a centred dipole, J2000 axes, T (seed 8.5, magnetic
    moments; "a description of the deformation of the Earth's magnetic field" is beyond it).

    B = mu0/4pi (3 (m . r_hat) r_hat - m) / r^3, with the dipole moment m pointing to the
    geomagnetic *south* pole (the field lines leave the southern hemisphere).

    Parameters
    ----------
    pos_m : ndarray, shape (n, 3)
        Geocentric position, J2000 axes, m.
    moment_am2 : float
        Dipole moment magnitude, A m^2 (IGRF 1990: ~7.84e22).
    pole_lat_deg, pole_lon_deg : float
        Geomagnetic north pole, geocentric, degrees (IGRF 1990: 78.9 N, 71.1 W). The default
        90/0 is an axial dipole, for which ``utc_s`` is not needed.
    utc_s : array_like, shape (n,), optional
        Instants, UTC POSIX s: needed for a tilted dipole (the pole turns with the Earth).

    Returns
    -------
    ndarray, shape (n, 3)
    """
    pos_m = np.asarray(pos_m, dtype=float)
    r = np.linalg.norm(pos_m, axis=-1, keepdims=True)
    r_hat = pos_m / r
    pole = geomagnetic_pole_itrs(pole_lat_deg, pole_lon_deg)
    if pole_lat_deg == 90.0:
        north = np.broadcast_to(pole, pos_m.shape)
    else:
        if utc_s is None:
            raise ValueError("dipole_field_t: a tilted dipole needs utc_s")
        north = np.einsum("...ji,j->...i", celestial_to_terrestrial(utc_s), pole)
    moment = -moment_am2 * north
    m_dot_r = np.sum(moment * r_hat, axis=-1, keepdims=True)
    return MU0_OVER_4PI * (3 * m_dot_r * r_hat - moment) / r**3


def magnetic_torque_nm(moment_body_am2, field_body_t):
    """Torque of the satellite's magnetic moment in the field, N = m x B, satellite axes, N m."""
    return np.cross(moment_body_am2, field_body_t)


def inertia_ratios(inertia_kg_m2) -> np.ndarray:
    """The six inertia ratios of seed eq. 8.7, in TorqueCalibration's order:
    (Izz-Iyy)/Ixx, Ixy/Ixx, (Ixx-Izz)/Iyy, Ixy/Iyy, Iyz/Izz, Ixz/Izz.

    ``inertia_kg_m2``: (3, 3) tensor with the products of inertia as its off-diagonal
    elements (I = [[Ixx, Ixy, Ixz], ...], the convention of eq. 8.5). Dimensionless, (6,).
    """
    i = np.asarray(inertia_kg_m2, dtype=float)
    ixx, iyy, izz = i[0, 0], i[1, 1], i[2, 2]
    ixy, ixz, iyz = i[0, 1], i[0, 2], i[1, 2]
    return np.array([(izz - iyy) / ixx, ixy / ixx, (ixx - izz) / iyy, ixy / iyy,
                     iyz / izz, ixz / izz])


def euler_accelerations_rad_s2(w_rad_s, torque_nm, inertia_kg_m2, rotor_momentum_nms=None):
    """dw/dt from Euler's equation I dw/dt = N - w x (I w + h) (seed eq. 8.3, with running gyro
    rotors' angular momentum h). Shapes (n, 3); rad/s^2."""
    i = np.asarray(inertia_kg_m2, dtype=float)
    h = 0.0 if rotor_momentum_nms is None else rotor_momentum_nms
    rhs = torque_nm - np.cross(w_rad_s, w_rad_s @ i.T + h)
    return np.linalg.solve(i, rhs.T).T


def gyroscopic_term_nm(w_rad_s, inertia_kg_m2, rotor_momentum_nms=None):
    """The gyroscopic term w x (I w + h) of Euler's equation (seed eq. 8.3; its x component
    developed in eq. 8.5), satellite axes, N m. ``w_rad_s``: (n, 3); ``h``: running rotors."""
    i = np.asarray(inertia_kg_m2, dtype=float)
    w = np.asarray(w_rad_s, dtype=float)
    h = 0.0 if rotor_momentum_nms is None else rotor_momentum_nms
    return np.cross(w, w @ i.T + h)


def inertia_from_ratios(ratios, ixx_kg_m2, ixy_from="xx"):
    """The tensor of the six ratios of :func:`inertia_ratios` scaled to a fixed Ixx (seed 8.5:
    "only the ratios ... can be calibrated ... scaled to a fixed value for Ixx").

    Iyy = Ixx (1 - r0) / (1 + r2) and Izz = Iyy + r0 Ixx from the two diagonal differences,
    Iyz = r4 Izz, Ixz = r5 Izz; Ixy = r1 Ixx (``ixy_from='xx'``) or r3 Iyy (``'yy'``): the
    ratios hold Ixy twice. Returns (3, 3), kg m^2.
    """
    r = np.asarray(ratios, dtype=float)
    ixx = float(ixx_kg_m2)
    iyy = ixx * (1 - r[0]) / (1 + r[2])
    izz = iyy + r[0] * ixx
    ixy = r[1] * ixx if ixy_from == "xx" else r[3] * iyy
    ixz, iyz = r[5] * izz, r[4] * izz
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
