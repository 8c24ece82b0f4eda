"""Attitude truth: the revolving scanning law, the torques, rigid-body dynamics (seed eq. 8.3)
and the on-board deadband controller that fires the cold-gas thrusters.

Between firings the motion is smooth, so each segment is integrated in one vectorised pass on
a grid of quarter frames (Picard iteration of Euler's equation, trapezoidal quadrature; the
attitude as a running quaternion product), and the controller's test is vectorised over the
segment's frames: the first frame that needs a firing ends the segment (DESIGN.md, simulator
speed). Firings are impulsive at the start of their observational frame.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..mission.constants import (
    ARCSEC_RAD,
    DEG_RAD,
    MAS_RAD,
    MU_EARTH_M3_S2,
    THRUSTER_UNIT_S,
    YEAR_S,
)
from ..mission.geometry import (
    norm_last,
    quat_conj,
    quat_cumprod,
    quat_from_matrix,
    quat_from_rotvec,
    quat_mul,
    quat_to_matrix,
    quat_to_rotvec,
    spin_phase_rad,
)
from ..mission.torques import (
    dipole_field_t,
    gravity_gradient_torque_nm,
    magnetic_torque_nm,
    parse_term,
    solar_coefficients_mas_s2,
)

OBLIQUITY_RAD = 23.4392911 * DEG_RAD
ECLIPTIC_POLE = np.array([0.0, -np.sin(OBLIQUITY_RAD), np.cos(OBLIQUITY_RAD)])
AXES = "xyz"
SUBSTEPS = 4  # grid points per observational frame


# -- nominal attitude --------------------------------------------------------------------

def nominal_attitude(t, sun_m, cfg, t_ref, sun_angle_rad=None):
    """Revolving scanning law: z at ``sun_angle`` from the Sun, precessing about it at
    ``precession_rev_per_year``; spin about z at ``spin_rate_arcsec_s``. Returns q (N, 4)."""
    t = np.asarray(t, dtype=float)
    s = sun_m / np.linalg.norm(sun_m, axis=-1, keepdims=True)
    u = np.cross(ECLIPTIC_POLE, s)
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    v = np.cross(s, u)
    xi = (cfg["sun_angle_deg"] * DEG_RAD if sun_angle_rad is None else sun_angle_rad)
    xi = np.broadcast_to(xi, t.shape)[..., None]
    nu = (2 * np.pi * cfg["precession_rev_per_year"] * (t - t_ref) / YEAR_S)[..., None]
    z = np.cos(xi) * s + np.sin(xi) * (np.cos(nu) * u + np.sin(nu) * v)
    ref = np.where(xi > 1e-3, s, u)  # in sun-pointing the Sun lies on z: use u as reference
    r1 = ref - np.sum(ref * z, -1, keepdims=True) * z
    r1 /= np.linalg.norm(r1, axis=-1, keepdims=True)
    r2 = np.cross(z, r1)
    psi = (cfg["spin_rate_arcsec_s"] * ARCSEC_RAD * (t - t_ref))[..., None]
    x = np.cos(psi) * r1 + np.sin(psi) * r2
    y = np.cross(z, x)
    return quat_from_matrix(np.stack([x, y, z], axis=-2))


# -- torques ---

def solar_coefficients(cfg, mission_day):
    """The scenario's Table 8.4 (``torques.solar_harmonics``) at a mission day, mas/s^2 at 1 AU."""
    return solar_coefficients_mas_s2(mission_day, cfg["solar_harmonics"],
                                     cfg["solar_reference_day"])


# -- torques used by the simulator -----------------------------------------------------------------------------

class _Harmonics:
    """sin(k Omega) and cos(k Omega) of one spin-phase array, each order computed once: the
    basis of a harmonic term and its derivative by Omega share them (the 24 terms need 12
    orders, and the trigonometry was a tenth of the simulator). Same expressions as
    :func:`harmonic_basis`, so the same bits."""

    def __init__(self, omega):
        self.omega = np.asarray(omega, float)
        self._sin: dict[int, np.ndarray] = {}
        self._cos: dict[int, np.ndarray] = {}

    def sin(self, k):
        if k not in self._sin:
            self._sin[k] = np.sin(k * self.omega)
        return self._sin[k]

    def cos(self, k):
        if k not in self._cos:
            self._cos[k] = np.cos(k * self.omega)
        return self._cos[k]

    def basis(self, term):
        """(axis, basis) as :func:`harmonic_basis` gives them."""
        axis, kind, k = parse_term(term)
        if k == 0:
            raise ValueError(f"'{term}' is not a harmonic term")
        return axis, (self.sin(k) if kind == "sin" else self.cos(k))

    def derivative(self, term):
        """d/dOmega of a harmonic term's basis."""
        _, kind, k = parse_term(term)
        return k * (self.cos(k) if kind == "sin" else -self.sin(k))



def external_torques(q, pos_m, sun_m, d_au, sunlit, sun_pointing, mission_day, inertia, cfg,
                     utc_s=None):
    """Torques (N, 3) in satellite axes, without those that depend on the rates (gyro rotors),
    a dict of their parts (N m) for the truth, the spin phase, and what
    :func:`true_attitude_corrections` needs to move them onto an attitude a little off q."""
    n = len(q)
    diag = np.diag(inertia)
    parts = {}
    zero = np.zeros((n, 3))
    # one rotation matrix for every body vector below (each was rotated with its own)
    to_body = quat_to_matrix(q)

    def into_body(v):
        return np.einsum("...ij,...j->...i", to_body, v)
    r = np.linalg.norm(pos_m, axis=-1, keepdims=True)
    nadir_body = into_body(pos_m / r)
    parts["gravity_gradient"] = (gravity_gradient_torque_nm(q, pos_m, inertia, nadir_body)
                                 if cfg["gravity_gradient"] else zero)
    sun_body = into_body(sun_m / np.linalg.norm(sun_m, axis=-1, keepdims=True))
    omega = spin_phase_rad(q, sun_m, sun_body)
    harmonics = _Harmonics(omega)
    solar = np.zeros((n, 3))
    d_solar = np.zeros((n, 3))    # derivatives by the spin phase, for torques on the true attitude
    if cfg["solar"]:
        scale = sunlit / d_au**2 * np.where(sun_pointing, cfg["solar_sun_pointing_factor"], 1.0)
        for term, coeff in solar_coefficients(cfg, mission_day).items():
            axis, basis = harmonics.basis(term)
            solar[:, axis] += coeff * basis * scale
            d_solar[:, axis] += coeff * harmonics.derivative(term) * scale
    other = np.zeros((n, 3))
    d_other = np.zeros((n, 3))
    for term, coeff in cfg["other_harmonics"].items():
        axis, basis = harmonics.basis(term)
        other[:, axis] += coeff * basis
        d_other[:, axis] += coeff * harmonics.derivative(term)
    constants = np.array([cfg["constants_mas_s2"][a] for a in AXES])
    parts["solar"] = solar * MAS_RAD * diag
    parts["other_harmonics"] = other * MAS_RAD * diag
    parts["constant"] = np.broadcast_to(constants * MAS_RAD * diag, (n, 3)).copy()
    mod = cfg.get("constant_y_modulation")
    if mod:   # seed Fig. 8.15: the y constant's modulation with the 57-day spin-axis period
        phase = 2 * np.pi * np.asarray(mission_day) / mod["period_days"] + np.radians(mod["phase_deg"])
        parts["constant"][:, 1] += mod["amplitude_mas_s2"] * np.sin(phase) * MAS_RAD * diag[1]
    if cfg["magnetic"]:
        moment = np.broadcast_to(np.asarray(cfg["magnetic_moment_am2"], float), (n, 3)).copy()
        moment[:, 2] += np.where(sunlit > 0.5, 0.0, cfg["eclipse_magnetic_moment_z_am2"])
        b_body = into_body(dipole_field_t(
            pos_m, pole_lat_deg=cfg["earth_dipole_pole_lat_deg"],
            pole_lon_deg=cfg["earth_dipole_pole_lon_deg"], utc_s=utc_s))
        parts["magnetic"] = magnetic_torque_nm(moment, b_body)
    else:
        parts["magnetic"] = zero
        moment, b_body = zero, zero
    lin = {"sun_body": sun_body,
           "d_solar": d_solar * MAS_RAD * diag, "d_other": d_other * MAS_RAD * diag,
           "nadir_body": nadir_body,
           "gg_scale": (3 * MU_EARTH_M3_S2 / r**3) if cfg["gravity_gradient"] else np.zeros((n, 1)),
           "moment": moment, "b_body": b_body}
    total = sum(parts.values())
    return total, parts, omega, lin


def true_attitude_corrections(lin, sl, error_rad, inertia):
    """Changes of the torque parts (N m) and of the spin phase (rad) when the attitude is
    q_nominal * exp(error) instead of q_nominal, to first order in the error for the
    spin-phase harmonics and exactly for gravity gradient and magnetic torques (their body
    vectors rotated by the error: v' = v - error x v). ``sl``: the grid slice of ``error``."""
    e = error_rad

    def rotated(v):
        return v - cross3(e, v)
    s = lin["sun_body"][sl]
    ds = -cross3(e, s)
    d_omega = (s[:, 0] * ds[:, 1] - s[:, 1] * ds[:, 0]) / np.maximum(s[:, 0]**2 + s[:, 1]**2, 1e-12)
    out = {"solar": lin["d_solar"][sl] * d_omega[:, None],
           "other_harmonics": lin["d_other"][sl] * d_omega[:, None]}
    n0, n1 = lin["nadir_body"][sl], rotated(lin["nadir_body"][sl])
    out["gravity_gradient"] = lin["gg_scale"][sl] * (cross3(n1, n1 @ inertia.T)
                                                     - cross3(n0, n0 @ inertia.T))
    out["magnetic"] = cross3(lin["moment"][sl], rotated(lin["b_body"][sl]) - lin["b_body"][sl])
    return out, d_omega


# -- thrusters and controller ------------------------------------------------------------

@dataclass
class ThrusterModel:
    """True thruster performance (seed 8.4, Table 8.3, Fig. 8.10) at a given mission day;
    ``start_day`` is the mission day from which the drifts count (drift_reference_day)."""
    cfg: dict
    inertia_diag: np.ndarray
    start_day: float

    def gain_rad_s_per_unit(self, day):
        c = self.cfg
        years = (day - self.start_day) / 365.25
        torque = np.asarray(c["torque_nm"]) * (1 + c["torque_drift_per_year"] * years)
        if day >= c["tank_change_day"]:
            torque = torque * c["tank2_torque_factor"]
        arm_inertia = np.repeat(self.inertia_diag, 2)
        return torque * THRUSTER_UNIT_S / arm_inertia

    def zero_point_units(self, day):
        c = self.cfg
        years = (day - self.start_day) / 365.25
        zp = np.asarray(c["zero_point_units"]) + c["zero_point_drift_per_year"] * years
        return zp + (c["tank2_zero_point_increase_units"] if day >= c["tank_change_day"] else 0.0)

    def noise_rad_s(self, day):
        return self.cfg["firing_noise_rad_s"][1 if day >= self.cfg["tank_change_day"] else 0]

    def min_units(self, day):
        return (self.cfg["min_units_late"] if day >= self.cfg["min_units_late_from_day"]
                else self.cfg["min_units"])

    def delta_omega(self, thruster: int, units: int, day: float, rng) -> np.ndarray:
        """Velocity change (rad/s, satellite axes) of one firing: gain (units - zero point)
        on the thruster's axis, z cross-coupling onto x and y, and firing noise."""
        axis, negative = divmod(thruster, 2)
        sign = -1.0 if negative else 1.0
        if units == 0:   # a zero-length firing: recorded, no valve opened (seed 8.4)
            return np.zeros(3)
        magnitude = self.gain_rad_s_per_unit(day)[thruster] * max(
            units - self.zero_point_units(day)[thruster], 0.0)
        dw = np.zeros(3)
        dw[axis] = sign * magnitude
        if axis == 2:
            coupling = self.cfg["cross_coupling_plus_z" if sign > 0 else "cross_coupling_minus_z"]
            dw[0] += coupling[0] * magnitude
            dw[1] += coupling[1] * magnitude
        return dw + rng.normal(0.0, self.noise_rad_s(day), 3)


def plan_firings(error, error_rate, thrusters: ThrusterModel, day, cfg, altitude_m=np.inf):
    """The on-board law at one frame: for each axis whose error has passed the trigger and
    moves outward, the thruster and on-time that reverse it at the return rate.
    Returns [(thruster index, units)].

    Seed 8.4's regimes: early in the mission (before ``all_thrusters_until_day``) an axis
    reaching its limit fired all thrusters, each axis towards its own nominal; near perigee
    (below ``perigee_altitude_m``) on-times up to ``max_units_perigee`` were allowed; later
    (from ``z_zero_length_from_day``) a z firing needing less than ``z_min_units_late`` units
    is recorded with zero length instead."""
    plan = []
    limit = cfg["trigger_fraction"] * cfg["deadband_rad"]
    gains = thrusters.gain_rad_s_per_unit(day)
    zero_points = np.asarray(cfg["zero_point_units"])  # the on-board table (seed Table 8.3)
    triggered = [abs(error[a]) >= limit and error[a] * error_rate[a] > 0 for a in range(3)]
    early = day < cfg["all_thrusters_until_day"]
    late_z = day >= cfg["z_zero_length_from_day"]
    max_units = cfg["max_units_perigee"] if altitude_m < cfg["perigee_altitude_m"] else cfg["max_units"]
    for axis in range(3):
        e, de = error[axis], error_rate[axis]
        # with any axis at its limit, the others are commanded too: all of them early in the
        # mission, z later (mostly below 8/75 s, so recorded with zero length)
        companion = any(triggered) and (early or (axis == 2 and late_z))
        if not (triggered[axis] or companion):
            continue
        if triggered[axis]:
            wanted = -np.sign(e) * cfg["return_rate_rad_s"] - de
        else:   # a companion axis: back towards nominal in proportion to its error
            wanted = -e / limit * cfg["return_rate_rad_s"]
        thruster = 2 * axis + (0 if wanted > 0 else 1)
        units = int(round(abs(wanted) / gains[thruster] + zero_points[thruster]))
        if axis == 2 and day >= cfg["z_zero_length_from_day"] and units < cfg["z_min_units_late"]:
            plan.append((thruster, 0))
            continue
        units = int(np.clip(units, thrusters.min_units(day), max_units))
        plan.append((thruster, units))
    return plan


# -- dynamics ----------------------------------------------------------------------------

def cross3(a, b):
    """a x b for (n, 3) arrays (np.cross's generality costs more than the arithmetic here)."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def propagate_segment(q0, w0, dt, torque, rotor_momentum, inertia, inertia_inv,
                      tol=1e-16, max_iter=12):
    """Rates and attitude over one smooth segment.

    Euler's equation I dw/dt = N - w x (I w + h) (seed eq. 8.3, with the angular momentum h of
    running gyro rotors) by Picard iteration with trapezoidal quadrature on the grid; the
    attitude as q0 * prod exp(w_mid dt). ``torque``, ``rotor_momentum``: (n, 3) on the grid
    points; ``dt``: (n-1,). Returns w (n, 3), q (n, 4).
    """
    n = len(torque)
    w = np.broadcast_to(w0, (n, 3)).copy()
    inertia_t, inertia_inv_t, dt_col = inertia.T, inertia_inv.T, dt[:, None]
    for _ in range(max_iter):
        accel = (torque - cross3(w, w @ inertia_t + rotor_momentum)) @ inertia_inv_t
        increments = 0.5 * (accel[1:] + accel[:-1]) * dt_col
        w_new = np.empty_like(w)
        w_new[0] = w0
        increments.cumsum(axis=0, out=w_new[1:])
        w_new[1:] += w0
        change = np.abs(w_new - w).max()
        w = w_new
        if change < tol:
            break
    steps = quat_from_rotvec(0.5 * (w[1:] + w[:-1]) * dt_col)
    q = quat_cumprod(np.vstack([q0[None, :], steps]))
    q /= norm_last(q)
    return w, q


def attitude_error(q, q_nominal):
    """Small rotation (satellite axes) from the nominal to the actual attitude, rad."""
    return quat_to_rotvec(quat_mul(quat_conj(q_nominal), q))
