"""Eq. 8.7 per orbit as one weighted linear least-squares problem, in the two passes of
eq. 8.8 (seed 8.5), and its result in TorqueCalibration's terms.

Signs. Eq. 8.7 as printed gives the gyroscopic terms the signs opposite to eq. 8.3 and 8.8
(N = I dw/dt + w x I w); this module follows eq. 8.3. With the products of inertia as the
tensor's off-diagonal elements (I = [[Ixx, Ixy, Ixz], ...]) the rows of eq. 8.8 are

    N_a / I_aa = (I dw/dt)_a / I_aa + (w x I w)_a / I_aa - N_G,a / I_aa

and, developing w x I w in full (eq. 8.5 and its y and z analogues),

    (w x I w)_x / Ixx = r0 wy wz - r1 wx wz + (Izz/Ixx) [r5 wx wy + r4 (wy^2 - wz^2)]
    (w x I w)_y / Iyy = r2 wx wz + r3 wy wz + (Izz/Iyy) [r5 (wz^2 - wx^2) - r4 wx wy]
    (w x I w)_z / Izz = r4 wx wz - r5 wy wz - (r0 Ixx + r2 Iyy)/Izz wx wy + Ixy/Izz (wx^2 - wy^2)

with r = (Izz-Iyy)/Ixx, Ixy/Ixx, (Ixx-Izz)/Iyy, Ixy/Iyy, Iyz/Izz, Ixz/Izz
(mission.torques.inertia_ratios, TorqueCalibration's order). The seed keeps the first terms
of each row (eq. 8.6) and lets the w_z^2 ones go into the constants; here every term of a
ratio is a column of that ratio, the diagonal ratios (Izz/Ixx ...) and the left side's
off-diagonal terms (I dw/dt)_a - I_aa dw_a/dt taken from the tensor of the previous pass
(eq. 8.4's "first approximation", refined in the second pass), so that the constants are the
torques' own and the ratios are the tensor's.

Unknowns (N/I, rad/s^2, per row): the solar harmonics of Table 8.4 (x sin k, y cos k,
k = 1 2 4 5 7 8 10 11; z sin 3k, k = 1..4) times sunlit fraction / d^2 (reduced in
sun-pointing mode), so normalised to 1 AU; a constant per axis; the four z terms cos 1,
sin 1, cos 2, sin 2; the six ratios; the magnetic moment (A m^2) in m x B / I_aa with B a
tilted dipole rotated into satellite axes, and its extra z component in eclipse; the offsets
of the x and y constants while an additional gyro runs (section 8.6).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.ndimage import maximum_filter1d, minimum_filter1d

from ...estimators.base import option
from ...mission.constants import MAS_RAD, MU_EARTH_M3_S2
from ...mission.geometry import quat_to_matrix, spin_phase_rad, sun_geocentric_m
from ...mission.torques import (
    dipole_field_t,
    inertia_from_ratios,
)
from .accelerations import Accelerations, in_intervals

SOLAR_TERMS = ([f"x:sin{k}" for k in (1, 2, 4, 5, 7, 8, 10, 11)]
               + [f"y:cos{k}" for k in (1, 2, 4, 5, 7, 8, 10, 11)]
               + [f"z:sin{3 * k}" for k in (1, 2, 3, 4)])
EXTRA_Z_TERMS = ["z:cos1", "z:sin1", "z:cos2", "z:sin2"]
CONSTANT_TERMS = ["x:const", "y:const", "z:const"]
#: TorqueCalibration's ``term`` list, in this order.
TERMS = SOLAR_TERMS + CONSTANT_TERMS + EXTRA_Z_TERMS
#: the fit's y windmill columns (not published: folded into the y constant, :func:`windmill_columns`)
WINDMILL_TERMS = ["y:windmill_before", "y:windmill_after"]
RATIO_NAMES = ["(Izz-Iyy)/Ixx", "Ixy/Ixx", "(Ixx-Izz)/Iyy", "Ixy/Iyy", "Iyz/Izz", "Ixz/Izz"]

# quality bits (TorqueCalibration.quality; 0 = nominal)
Q_TOO_LITTLE_DATA = 1        # no numbers published
Q_UNDETERMINED = 2           # some coefficients published as undetermined (NaN)
Q_ECLIPSE_MOMENT_FIXED = 4   # eclipse moment not determined: fixed at its a-priori value
Q_SUN_POINTING = 8           # sun-pointing mode in the orbit
Q_ILL_CONDITIONED = 16       # condition number beyond max_condition
Q_NAN_RATES = 32             # rates with NaN were dropped
Q_COARSE_TIME = 64           # OBT -> UTC from the orbit events (set by the stage)
Q_CUT_SHORT = 128            # window cut short (set by the stage)
Q_HITS = 256                 # impulsive hits found and excluded


@dataclass
class TorqueConfig:
    """Parameters of the torque calibration (names as the stage's ROS parameters)."""
    ixx_kg_m2: float = option(534.0, "fixed Ixx the ratios are scaled to (seed Table 7.1)",
                              min_value=1.0)
    apriori_inertia_kg_m2: list = option(
        [534.0, 590.0, 495.0, -5.0, 4.0, 6.0],
        "a-priori tensor Ixx Iyy Izz Ixy Ixz Iyz, kg m^2 (seed: correct to a few per cent)")
    derivative_half_width: int = option(15, "local polynomial half window, frames", min_value=2)
    derivative_degree: int = option(3, "local polynomial degree", min_value=1, max_value=6)
    sun_pointing_factor: float = option(0.02, "solar torques' scale in sun-pointing mode",
                                        min_value=0.0, max_value=1.0)
    dipole_pole_lat_deg: float = option(78.9, "geomagnetic north pole latitude (IGRF 1990)")
    dipole_pole_lon_deg: float = option(-71.1, "geomagnetic north pole longitude (IGRF 1990)")
    eclipse_moment_prior_am2: float = option(
        -2.2, "eclipse z moment used when an orbit cannot determine it (seed 8.5)")
    min_eclipse_s: float = option(300.0, "eclipse data needed to solve the eclipse moment, s",
                                  min_value=0.0)
    min_sunlit_revolutions: float = option(
        2.0, "sunlit spin revolutions needed beside an eclipse (seed 8.5)", min_value=0.0)
    spin_period_s: float = option(7680.0, "spin period, s (2.1333 h)", min_value=1.0)
    min_frames: int = option(3000, "usable frames needed for a solution", min_value=100)
    max_vif: float = option(300.0, "a coefficient whose variance inflation (normalised "
                            "design) exceeds this is published as undetermined", min_value=1.0)
    max_moment_sigma_am2: float = option(
        0.05, "a magnetic moment with a larger formal error is published as undetermined",
        min_value=0.0)
    max_condition: float = option(1e4, "condition number flagged as ill-conditioned")
    block_s: float = option(300.0, "block length of the errors' correlated-noise estimate, s",
                            min_value=10.0)
    # shrunk: every group within 68 +- 7 % over 50 kept seeds and the unit tests' few-block
    # terms honest; pairs: the harmonics honest but a 1-h gyro interval's sigma 0.3x (bench/README)
    covariance: str = option("shrunk", "the errors' estimate: the block jackknife (jackknife), "
                             "with the adjacent blocks' cross terms (pairs), or with each "
                             "coefficient's negative cross term shrunk by the blocks holding "
                             "its information (shrunk)",
                             choices=("jackknife", "pairs", "shrunk"))
    cross_term_blocks: float = option(
        8.0, "covariance shrunk: a coefficient whose information sits in n effective blocks "
        "takes the share 1 - this / n of its cross term (none below this)", min_value=0.0)
    min_radius_m: float = option(0.0, "frames nearer the Earth's centre are not used, m",
                                 min_value=0.0)
    noise_bins_s: list = option([40.0, 60.0, 90.0, 120.0, 200.0],
                                "edges of the distance to the nearest firing (s) within which the "
                                "accelerations' noise is estimated apart (the weights)")
    windmill_decay_s: float = option(
        14400.0, "decay of the y torque after a perigee (seed Fig. 8.16), s: fitted as two "
        "exponentials (the previous perigee's tail, this perigee's), the y constant published "
        "as the orbit's mean; 0: not modelled", min_value=0.0)
    min_edge_distance_s: float = option(
        0.0, "frames nearer a firing (a stretch's end) than this are not used, s", min_value=0.0)
    passes: int = option(3, "passes of eq. 8.8, each with the previous pass's tensor (seed: 2)",
                         min_value=2, max_value=8)
    outlier_sigma: float = option(5.0, "residuals beyond this many sigma are rejected",
                                  min_value=2.0)


def apriori_tensor(config: TorqueConfig) -> np.ndarray:
    ixx, iyy, izz, ixy, ixz, iyz = (float(v) for v in config.apriori_inertia_kg_m2)
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


@dataclass
class OrbitGeometry:
    """What the fit needs besides the rates, at the frames: spin phase, Sun distance, sunlit
    fraction, sun-pointing mask, position, field and nadir in satellite axes, attitude."""
    spin_phase_rad: np.ndarray
    sun_distance_au: np.ndarray
    sunlit: np.ndarray
    sun_pointing: np.ndarray
    pos_m: np.ndarray
    field_body_t: np.ndarray
    q: np.ndarray
    nadir_body: np.ndarray


def spin_phase(utc_s, q):
    """Spin phase Omega at each frame (CONTRACT.md): the Sun's J2000 direction (ERFA's
    geocentric Sun) rotated into satellite axes by q (scalar last, J2000 -> satellite), its
    azimuth from +x towards +y. Returns (Omega rad (n,), Sun distance AU (n,), Sun m (n, 3))."""
    sun_m, d_au = sun_geocentric_m(np.asarray(utc_s, float))
    return spin_phase_rad(q, sun_m), d_au, sun_m


def orbit_geometry(utc_s, q, pos_m, sunlit, sun_pointing=None, config: TorqueConfig | None = None,
                   sun=None):
    """The frames' geometry: spin phase (:func:`spin_phase`), Sun distance, field (tilted
    dipole, satellite axes), the nadir in satellite axes; one rotation matrix per frame.
    ``sun``: (Sun m (n, 3), distance AU (n,)) of ``utc_s`` from
    :func:`~hipcal_ros.mission.geometry.sun_geocentric_m` where the caller has it (the stage
    computed it for the sunlit fraction), else computed here."""
    config = config or TorqueConfig()
    utc_s = np.asarray(utc_s, float)
    pos_m = np.asarray(pos_m, float)
    rot = quat_to_matrix(q)
    if sun is None:
        sun_m, d_au = sun_geocentric_m(utc_s)
    else:
        sun_m, d_au = (np.asarray(v, float) for v in sun)
        if sun_m.shape != (utc_s.size, 3) or d_au.shape != (utc_s.size,):
            raise ValueError(f"orbit_geometry: sun has shapes {sun_m.shape}, {d_au.shape}; "
                             f"({utc_s.size}, 3), ({utc_s.size},) expected")
    sun_body = np.einsum("nij,nj->ni", rot, sun_m)
    omega = np.arctan2(sun_body[:, 1], sun_body[:, 0])   # as mission.geometry.spin_phase_rad
    b = dipole_field_t(pos_m, pole_lat_deg=config.dipole_pole_lat_deg,
                       pole_lon_deg=config.dipole_pole_lon_deg, utc_s=utc_s)
    r = np.linalg.norm(pos_m, axis=1, keepdims=True)
    n = len(omega)
    sp = np.zeros(n, bool) if sun_pointing is None else np.asarray(sun_pointing, bool)
    return OrbitGeometry(spin_phase_rad=omega, sun_distance_au=d_au,
                         sunlit=np.clip(np.asarray(sunlit, float), 0.0, 1.0), sun_pointing=sp,
                         pos_m=pos_m, field_body_t=np.einsum("nij,nj->ni", rot, b),
                         q=np.asarray(q, float),
                         nadir_body=np.einsum("nij,nj->ni", rot, pos_m / r))


def gyroscopic_columns(w, tensor, remainder: bool = True):
    """Columns of the six ratios in each row of (w x I w)_a / I_aa, and the remainder no ratio
    holds directly (the z row's Ixy term), given the tensor of the previous pass for the
    diagonal ratios (module docstring). Returns ({axis: {ratio index: (n,)}}, remainder (n, 3)).
    Sum_k r_k col[a][k] + remainder[:, a] = (w x I w)_a / I_aa exactly for that tensor.
    ``remainder=False``: the remainder not computed (None), as :func:`tensor_columns` needs."""
    wx, wy, wz = w[:, 0], w[:, 1], w[:, 2]
    t = np.asarray(tensor, float)
    txx, tyy, tzz = t[0, 0], t[1, 1], t[2, 2]
    cols = {
        0: {0: wy * wz, 1: -wx * wz, 5: (tzz / txx) * wx * wy, 4: (tzz / txx) * (wy**2 - wz**2)},
        1: {2: wx * wz, 3: wy * wz, 5: (tzz / tyy) * (wz**2 - wx**2), 4: -(tzz / tyy) * wx * wy},
        2: {4: wx * wz, 5: -wy * wz, 0: -(txx / tzz) * wx * wy, 2: -(tyy / tzz) * wx * wy},
    }
    if not remainder:
        return cols, None
    rest = np.zeros_like(w)
    rest[:, 2] = t[0, 1] / tzz * (wx**2 - wy**2)
    return cols, rest


def tensor_columns(w, dw, nadir, gg_scale, tensor):
    """Every term of eq. 8.8's rows that holds an element of the tensor, as columns of the six
    ratios (the diagonal ratios between rows, Izz/Ixx ..., from ``tensor``):

        (I dw/dt)_a / I_aa - dw_a/dt + (w x I w)_a / I_aa - N_G,a / I_aa = sum_k r_k col[a][k]

    with N_G = 3 mu / r^3 n x I n (eq. 7.6; ``gg_scale`` = 3 mu / r^3, ``nadir`` n in
    satellite axes): gravity gradient has the gyroscopic term's form with w -> n, so it is
    subtracted with the tensor being solved for (the fixed point of eq. 8.8's passes; with an
    a-priori tensor a few per cent off it would leave ~1 mas/s^2 at perigee); the left side's
    off-diagonal terms (eq. 8.4's "first approximation" drops them) are columns too.
    Returns {axis: {ratio index: (n,)}}."""
    t = np.asarray(tensor, float)
    txx, tyy, tzz = t[0, 0], t[1, 1], t[2, 2]
    gyro, _ = gyroscopic_columns(w, t, remainder=False)
    grav, _ = gyroscopic_columns(nadir, t, remainder=False)
    cols = {a: {k: gyro[a][k] - gg_scale * grav[a][k] for k in gyro[a]} for a in gyro}
    # the z row's Ixy/Izz = r1 Ixx/Izz terms
    ixy_z = (w[:, 0] ** 2 - w[:, 1] ** 2) - gg_scale * (nadir[:, 0] ** 2 - nadir[:, 1] ** 2)
    cols[2][1] = cols[2].get(1, 0.0) + (txx / tzz) * ixy_z
    # (I dw/dt)_a / I_aa - dw_a/dt: x: r1 dwy + r5 Izz/Ixx dwz; y: r3 dwx + r4 Izz/Iyy dwz;
    # z: r5 dwx + r4 dwy
    cols[0][1] = cols[0][1] + dw[:, 1]
    cols[0][5] = cols[0][5] + (tzz / txx) * dw[:, 2]
    cols[1][3] = cols[1][3] + dw[:, 0]
    cols[1][4] = cols[1][4] + (tzz / tyy) * dw[:, 2]
    cols[2][5] = cols[2][5] + dw[:, 0]
    cols[2][4] = cols[2][4] + dw[:, 1]
    return cols


@dataclass
class TorqueSolution:
    """One orbit's torque calibration (CONTRACT.md TorqueCalibration, plus diagnostics).

    ``term``/``value_rad_s2``/``sigma_rad_s2``: :data:`TERMS` (solar terms at 1 AU), NaN
    where ``determined`` is False. ``inertia_ratio`` (6,): :data:`RATIO_NAMES` order.
    ``magnetic_moment_am2`` (3,), ``eclipse_magnetic_moment_z_am2``: A m^2, NaN if not
    determined. ``gyro_offsets``: per additional-gyro interval given, the rotor's momentum
    (hx, hy) N m s and the x and y constants' offsets it makes (rad/s^2), with errors
    (section 8.6). ``inertia_kg_m2``: the tensor of the ratios
    scaled to Ixx. ``covariance``/``parameters``: of every unknown of the final pass (in the
    fit's units: rad/s^2, dimensionless, A m^2)."""
    orbit: int
    term: list
    value_rad_s2: np.ndarray
    sigma_rad_s2: np.ndarray
    determined: np.ndarray
    inertia_ratio: np.ndarray
    inertia_ratio_sigma: np.ndarray
    magnetic_moment_am2: np.ndarray
    magnetic_moment_sigma_am2: np.ndarray
    eclipse_magnetic_moment_z_am2: float
    eclipse_magnetic_moment_z_sigma_am2: float
    rms_residual_rad_s2: float
    n_used: int
    n_rejected: int = 0
    quality: int = 0
    condition_number: float = float("nan")
    inertia_kg_m2: np.ndarray = field(default_factory=lambda: np.full((3, 3), np.nan))
    gyro_offsets: list = field(default_factory=list)
    hits: list = field(default_factory=list)
    undetermined: list = field(default_factory=list)
    reason: str = ""
    parameters: list = field(default_factory=list)
    estimate: np.ndarray = field(default_factory=lambda: np.zeros(0))
    covariance: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    residual_frames: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    residual_rad_s2: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    # coefficients whose variance with the adjacent blocks' cross term was not positive,
    # given the plain jackknife's (fit._pairs_minus_singles, fit._shrunk_cross_term)
    n_cov_fallback: int = 0

    def value(self, term: str) -> float:
        return float(self.value_rad_s2[self.term.index(term)])

    def contract_fields(self) -> dict:
        """CONTRACT.md TorqueCalibration's fields (plus ``quality``; ``revision`` is the
        stage's): NaN where undetermined, ``inertia_ratio`` in :data:`RATIO_NAMES` order."""
        return {"orbit": int(self.orbit), "term": list(self.term),
                "value_rad_s2": [float(v) for v in self.value_rad_s2],
                "sigma_rad_s2": [float(v) for v in self.sigma_rad_s2],
                "inertia_ratio": [float(v) for v in self.inertia_ratio],
                "magnetic_moment_am2": [float(v) for v in self.magnetic_moment_am2],
                "eclipse_magnetic_moment_z_am2": float(self.eclipse_magnetic_moment_z_am2),
                "rms_residual_rad_s2": float(self.rms_residual_rad_s2),
                "n_used": int(self.n_used), "quality": int(self.quality)}

    def sigma(self, term: str) -> float:
        return float(self.sigma_rad_s2[self.term.index(term)])


def empty_solution(orbit: int, reason: str, quality: int = Q_TOO_LITTLE_DATA, n_used: int = 0):
    """An orbit with no numbers (too little data ...): every value NaN, the reason said."""
    nan3 = np.full(3, np.nan)
    return TorqueSolution(orbit=orbit, term=list(TERMS), value_rad_s2=np.full(len(TERMS), np.nan),
                          sigma_rad_s2=np.full(len(TERMS), np.nan),
                          determined=np.zeros(len(TERMS), bool),
                          inertia_ratio=np.full(6, np.nan), inertia_ratio_sigma=np.full(6, np.nan),
                          magnetic_moment_am2=nan3, magnetic_moment_sigma_am2=nan3.copy(),
                          eclipse_magnetic_moment_z_am2=float("nan"),
                          eclipse_magnetic_moment_z_sigma_am2=float("nan"),
                          rms_residual_rad_s2=float("nan"), n_used=n_used,
                          quality=quality | Q_TOO_LITTLE_DATA, reason=reason)


class _Design:
    """The per-axis design of one pass: for each row axis the parameter indices it touches
    and its (n, p_a) columns; the observation (n,) and its sigma."""

    def __init__(self, names):
        self.names = names
        self.index = {n: i for i, n in enumerate(names)}
        self.rows = {}

    def set_axis(self, axis, st: dict, columns: dict, y, sigma):
        """The axis's columns: the pass-independent ones of ``st`` (assembled once per
        orbit, first) and ``columns``, written in place into the orbit's matrix."""
        static_names, static_cols = st["static"][axis]
        names = static_names + list(columns)
        a = st["matrix"].get(axis)
        if a is None or a.shape[1] != len(names):
            a = np.empty((len(y), len(names)))
            for j, col in enumerate(static_cols):
                a[:, j] = col
            st["matrix"][axis] = a
        for j, col in enumerate(columns.values(), start=len(static_names)):
            a[:, j] = col
        idx = np.array([self.index[k] for k in names], dtype=int)
        self.rows[axis] = [idx, a, y, sigma, len(static_names)]


def _parameter_names(n_gyro_intervals):
    names = list(SOLAR_TERMS) + list(CONSTANT_TERMS) + list(EXTRA_Z_TERMS)
    names += [f"ratio{k}" for k in range(6)]
    names += ["m:x", "m:y", "m:z", "m:z_eclipse", "rotor:hx", "rotor:hy"]
    names += list(WINDMILL_TERMS)
    for i in range(n_gyro_intervals):
        names += [f"gyro{i}:hx", f"gyro{i}:hy"]
    return names


def windmill_columns(utc_s, perigee_utc_s, decay_s):
    """The y torque after a perigee passage (seed Fig. 8.16: one side heated at perigee, the
    heat lost over the following orbit), as a level decaying by exp(-t / decay_s) from each
    perigee, of unknown size per perigee: over an orbit (apogee to apogee) the previous
    perigee's tail before this one's passage and this one's after it, (n, 2). A constant alone
    leaves the decay in the y residuals (up to ~0.1 mas/s^2), and the y rates' slow mean, which
    the controller's limit cycle ties to the torque, carries it into the y row's ratios
    ((Ixx-Izz)/Iyy, Ixy/Iyy: ~2e-4, ~1 sigma, on the simulator's true rates too; issue 22)."""
    t = np.asarray(utc_s, float)
    out = np.zeros((t.size, 2))
    if not decay_s > 0 or not np.isfinite(perigee_utc_s) or t.size == 0:
        return out
    after = t >= perigee_utc_s
    out[~after, 0] = np.exp(-(t[~after] - t[0]) / decay_s)
    out[after, 1] = np.exp(-(t[after] - perigee_utc_s) / decay_s)
    return out


def _static(acc, w, geom: OrbitGeometry, sel, gyro_masks, sp_factor: float, windmill=None):
    """What the design needs that no pass changes: the harmonics (by powers of exp(i Omega),
    cheaper than a sine per term), the field, the nadir, the masks, on the frames ``sel``."""
    omega = geom.spin_phase_rad[sel]
    scale = geom.sunlit[sel] / geom.sun_distance_au[sel] ** 2
    scale = scale * np.where(geom.sun_pointing[sel], sp_factor, 1.0)
    powers = np.cumprod(np.broadcast_to(np.exp(1j * omega), (12, omega.size)), axis=0)
    harmonics: dict[int, dict[str, np.ndarray]] = {0: {}, 1: {}, 2: {}}
    for term in SOLAR_TERMS + EXTRA_Z_TERMS:
        k = int(term[5:])
        col = powers[k - 1].imag if term[2:5] == "sin" else powers[k - 1].real
        harmonics["xyz".index(term[0])][term] = col * scale if term in SOLAR_TERMS else col
    pos = geom.pos_m[sel]
    r = np.linalg.norm(pos, axis=1, keepdims=True)
    static = {}
    for axis, letter in enumerate("xyz"):
        cols = dict(harmonics[axis])
        cols[f"{letter}:const"] = np.ones(sel.size)
        if axis == 1 and windmill is not None:
            for j, name in enumerate(WINDMILL_TERMS):
                cols[name] = windmill[sel, j]
        static[axis] = (list(cols), list(cols.values()))
    ws = w[sel]
    return {"static": static, "matrix": {}, "gram": {}, "ws": ws, "a_obs": acc.acc_rad_s2[sel],
            "sigma": acc.sigma_rad_s2[sel], "b": geom.field_body_t[sel],
            "eclipse": (geom.sunlit[sel] < 0.5).astype(float),
            "nadir": geom.nadir_body[sel],
            "gg_scale": 3 * MU_EARTH_M3_S2 / r[:, 0] ** 3,
            "masks": [m[sel].astype(float) for m in gyro_masks], "n": sel.size,
            "dw_mean": ws - ws.mean(axis=0)}


def _build(st: dict, tensor, eclipse_free: bool, eclipse_prior: float):
    """One pass's design: per row axis its parameters' columns, the observed accelerations
    (less the eclipse moment when it is fixed) and their sigma."""
    design = _Design(_parameter_names(len(st["masks"])))
    t = np.asarray(tensor, float)
    diag = np.diag(t)
    ws, b, eclipse = st["ws"], st["b"], st["eclipse"]
    gyro = tensor_columns(ws, st["a_obs"], st["nadir"], st["gg_scale"], t)
    mag = {0: {"m:y": b[:, 2], "m:z": -b[:, 1], "m:z_eclipse": -b[:, 1] * eclipse},
           1: {"m:x": -b[:, 2], "m:z": b[:, 0], "m:z_eclipse": b[:, 0] * eclipse},
           2: {"m:x": b[:, 1], "m:y": -b[:, 0]}}
    for axis in range(3):
        cols = {}
        for k, col in gyro[axis].items():
            cols[f"ratio{k}"] = -col     # moved to the right: dw/dt = N/I - (w x Iw)/I
        yy = st["a_obs"][:, axis]
        for name, col in mag[axis].items():
            if name == "m:z_eclipse" and not eclipse_free:
                yy = yy - eclipse_prior * col / diag[axis]
                continue
            cols[name] = col / diag[axis]
        # the running gyros' rotors (h, satellite axes) add w x h to the gyroscopic term: its
        # orbit mean is in the constants (as TorqueCalibration's constants hold it, seed 8.6);
        # what the rates' changes make of it (a z firing moves wz by ~1 %, ~0.02 mas/s^2 of
        # the x and y constants, at the firings' ~7-per-revolution rhythm) is fitted here
        dw = st["dw_mean"]
        if axis == 0:
            cols["rotor:hy"] = dw[:, 2] / diag[0]
        elif axis == 1:
            cols["rotor:hx"] = -dw[:, 2] / diag[1]
        else:
            cols["rotor:hx"] = dw[:, 1] / diag[2]
            cols["rotor:hy"] = -dw[:, 0] / diag[2]
        # an additional rotor's momentum h adds w x h to the gyroscopic term (eq. 8.3 with
        # h): -(w x h)_a / I_aa, h = (hx, hy, 0) in satellite axes (seed 8.6: x and y offsets)
        for i, mask in enumerate(st["masks"]):
            on = mask / diag[axis]
            if axis == 0:
                cols[f"gyro{i}:hy"] = on * ws[:, 2]
            elif axis == 1:
                cols[f"gyro{i}:hx"] = -on * ws[:, 2]
            else:
                cols[f"gyro{i}:hx"] = on * ws[:, 1]
                cols[f"gyro{i}:hy"] = -on * ws[:, 0]
        design.set_axis(axis, st, cols, yy, st["sigma"][:, axis])
    return design


def _normal(design: _Design, keep, weights, cache=None, version=0):
    """Normal equations; the pass-independent columns' block is kept in ``cache`` for the
    weights of ``version`` (the passes after the first change only the tensor's columns)."""
    p = len(design.names)
    m = np.zeros((p, p))
    v = np.zeros(p)
    for axis, (idx, a, y, _sigma, ns) in design.rows.items():
        wt = weights[axis] * keep[axis]
        ad_w = a[:, ns:] * wt[:, None]
        key = (axis, version)
        if cache is not None and key in cache:
            g_ss = cache[key]
        else:
            g_ss = (a[:, :ns] * wt[:, None]).T @ a[:, :ns]
            if cache is not None:
                cache[key] = g_ss
        g_sd = a[:, :ns].T @ ad_w
        g_dd = a[:, ns:].T @ ad_w
        block = np.empty((idx.size, idx.size))      # np.block's copies, without its checks
        block[:ns, :ns], block[:ns, ns:] = g_ss, g_sd
        block[ns:, :ns], block[ns:, ns:] = g_sd.T, g_dd
        m[np.ix_(idx, idx)] += block
        v[idx] += a.T @ (wt * y)
    return m, v


def _solve(m, v, free):
    """Solution of the normal equations restricted to ``free`` parameters: (x, inverse of the
    normalised free block, scales, condition number)."""
    f = np.flatnonzero(free)
    mf = m[np.ix_(f, f)]
    d = 1.0 / np.sqrt(np.diag(mf))
    ms = mf * d[:, None] * d[None, :]
    evals, evecs = np.linalg.eigh(ms)
    cond = float(np.sqrt(evals[-1] / max(evals[0], 1e-300)))
    inv_s = (evecs / np.maximum(evals, evals[-1] * 1e-15)) @ evecs.T
    x = np.zeros(len(v))
    x[f] = d * (inv_s @ (d * v[f]))
    return x, inv_s, d, cond


def _residuals(design: _Design, x):
    return {axis: y - a @ x[idx] for axis, (idx, a, y, _s, _ns) in design.rows.items()}


def _block_sums(design, x_free_idx, res, keep, weights, t_sel, block_s):
    """Per time block b of ``block_s``: the summed score vector g_b = sum A^T W r over the
    block's rows and its normal matrix M_b = sum A^T W A, over the free parameters (nb, p) and
    (nb, p, p); rows are in time order."""
    pos = {k: i for i, k in enumerate(x_free_idx)}
    p = len(x_free_idx)
    block = np.floor((t_sel - t_sel[0]) / block_s).astype(int)
    nb = int(block.max()) + 1
    g = np.zeros((nb, p))
    mb = np.zeros((nb, p, p))
    starts = np.flatnonzero(np.r_[True, np.diff(block) != 0])
    ends = np.r_[starts[1:], len(block)]
    stack = np.empty((nb, 0, 0))
    # one buffer for every axis's A W r, then A W (fresh pages cost more than the arithmetic)
    buf = np.empty(len(block) * max(a.shape[1] for _i, a, *_r in design.rows.values()))
    for axis, (idx, a, _y, _s, _ns) in design.rows.items():
        wt = weights[axis] * keep[axis]
        cols = [j for j, k in enumerate(idx) if k in pos]
        target = np.array([pos[idx[j]] for j in cols], dtype=int)
        # the axis's columns as a view where all are free (a copy is ~1.7 MB of fresh pages)
        ac = a if len(cols) == a.shape[1] else a[:, cols]
        score = buf[:ac.size].reshape(ac.shape)
        np.multiply(ac, (wt * res[axis])[:, None], out=score)
        sums = np.zeros((nb, len(cols)))
        sums[block[starts]] = np.add.reduceat(score, starts, axis=0)
        g[:, target] += sums
        np.multiply(ac, wt[:, None], out=score)        # score's pages again, A W
        # each block's A^T W A into a stack, then one scatter into mb (mb is zero but for the
        # axes before: the same sums in the same order as one += per block)
        q = len(cols)
        if stack.shape[1] != q:
            stack = np.zeros((nb, q, q))
        else:
            stack[:] = 0.0
        for lo, hi in zip(starts, ends):
            np.matmul(score[lo:hi].T, ac[lo:hi], out=stack[block[lo]])
        mb[:, target[:, None], target[None, :]] += stack
    return g, mb


def _well_conditioned(rests, rcond=1e-10, chunk=16):
    """For a stack of symmetric positive semi-definite matrices (n, p, p): smallest
    eigenvalue > rcond x largest, each. First batched Cholesky factorisations of
    rest - rcond trace(rest) I (trace >= the largest eigenvalue, so where one succeeds the test
    holds; ~6x cheaper than the eigenvalues), by ``chunk`` matrices; a chunk where one fails
    is halved until the failing matrices are alone, and only those take the eigenvalues (one
    singular pair of blocks had made the whole stack's eigenvalues, ~12 ms of the orbit's
    ~45 ms covariance). The shift is applied to ``rests``' diagonal in place and undone
    (the diagonal kept: the same bits, no ~1.6 MB copy)."""
    n, p = rests.shape[:2]
    shift = rcond * np.trace(rests, axis1=1, axis2=2)
    diag = rests[:, np.arange(p), np.arange(p)]
    rests[:, np.arange(p), np.arange(p)] = diag - shift[:, None]
    failed: list[int] = []
    try:
        todo = [(lo, min(lo + chunk, n)) for lo in range(0, n, chunk)]
        while todo:
            lo, hi = todo.pop()
            try:
                np.linalg.cholesky(rests[lo:hi])
            except np.linalg.LinAlgError:
                if hi - lo == 1:
                    failed.append(lo)
                else:
                    mid = (lo + hi) // 2
                    todo += [(lo, mid), (mid, hi)]
    finally:
        rests[:, np.arange(p), np.arange(p)] = diag
    ok = np.ones(n, bool)
    if failed:
        evals = np.linalg.eigvalsh(rests[failed])
        ok[failed] = evals[:, 0] > rcond * evals[:, -1]
    return ok


def _leave_out_deltas(g, mb, m, m_inv, overwrite=False):
    """The change of the solution without each group of rows (a block, or two adjacent blocks):
    d = (M - M_b)^-1 g_b for every group at once (one batched LAPACK call, not ~120 per
    orbit), (ng, p). A group that holds (nearly) all of some parameter's data keeps M^-1 g_b
    (its rest is singular); groups without rows give 0. The solution by LU of the
    normalised rest (an eigen-decomposition per group for both costs as much as the rest of
    the orbit's fit), the test by :func:`_well_conditioned`. ``overwrite``: ``mb`` may be
    used for the rests (a temporary of the caller's: each (ng, p, p) array is ~1.6 MB of fresh
    pages, which cost more here than the arithmetic)."""
    d = 1.0 / np.sqrt(np.where(np.diag(m) > 0, np.diag(m), 1.0))
    deltas = g @ m_inv       # batch means' terms (m_inv symmetric)
    active = np.flatnonzero(g.any(axis=1))
    if active.size:
        # (M - M_b) d_i d_j, in place (the same operations in the same order)
        if active.size < len(mb):
            rests = mb[active]
        else:
            rests = mb if overwrite else mb.copy()
        np.subtract(m[None], rests, out=rests)
        rests *= d[None, :, None]
        rests *= d[None, None, :]
        ok = _well_conditioned(rests)
        if ok.any():
            # the singular rests (ours to overwrite) made the identity, their solutions
            # discarded: one solve of the whole stack, no copy of the well-conditioned ones
            # (each matrix's LU is its own: the same bits)
            rests[~ok] = np.eye(len(m))
            x = np.linalg.solve(rests, (d * g[active])[..., None])[..., 0]
            deltas[active[ok]] = d * x[ok]
    return deltas


def _pairs_minus_singles(single, pair):
    """Covariance from leave-one-block-out and leave-two-adjacent-blocks-out deltas, made
    positive semi-definite: (cov, number of coefficients given the jackknife's variance).

    ``single`` (nb, p): d_b; ``pair`` (nb - 1, p): d_(b,b+1), the change without blocks b and
    b + 1. The sandwich covariance of a least-squares fit with correlated noise is
    M^-1 (sum_b sum_c g_b g_c^T) M^-1 over time blocks; truncated at adjacent blocks (noise
    correlated over much less than a block) it is sum_b d_b d_b^T + sum_b (d_b d_(b+1)^T +
    d_(b+1) d_b^T). The block jackknife (sum_b d_b d_b^T, CR3) leaves the cross terms out: for
    the torque fit they are negative (the accelerations are a derivative of the smooth
    reconstruction's noise, which telescopes between neighbours: the residuals'
    autocorrelation 0.95 at lag 1, -0.67 at 25-30 frames), so the jackknife was ~20 % too
    cautious for the spin harmonics and remaining z terms (80 % within 1 sigma over 50
    simulated seeds, bench/README). The cross term with each pair's own leverage correction
    (what the fit absorbs of the two blocks together, as the jackknife corrects one block's):
    sum_b d_(b,b+1) d_(b,b+1)^T - sum_(interior b) d_b d_b^T, which is the block-jackknife
    estimate of the sandwich covariance including the adjacent-block cross terms (for
    d_(b,b+1) = d_b + d_(b+1) it is exactly the truncated sum above).

    It is not PSD by construction (a difference of two sums over ~120 blocks for ~40
    parameters: on the kept simulated orbits ~10 of 41 eigenvalues negative, and a few
    coefficients' variances). Made PSD keeping each coefficient's variance: a coefficient
    whose variance is not positive takes the jackknife's (counted), and the correlations are
    the nearest correlation matrix to the estimate's (Higham 2002, alternating projections
    with Dykstra's correction, at most 100 iterations, a last projection on the PSD cone).
    Zeroing the negative eigenvalues instead (nearest PSD matrix) put caution back: on 50 kept
    seeds remaining z 73.4 -> 76.8 %, moments 75.8 -> 78.5 % within 1 sigma. With fewer than
    two blocks it is the jackknife."""
    jack = single.T @ single
    if pair.shape[0] == 0:
        return jack, 0
    total = pair.T @ pair - single[1:-1].T @ single[1:-1]
    var = np.diag(total)
    fallback = ~(var > 0)
    var = np.where(fallback, np.diag(jack), var)
    scale = np.sqrt(np.where(var > 0, var, 1.0))
    return _nearest_correlation(total / scale[:, None] / scale[None, :]) * scale[:, None] \
        * scale[None, :], int(fallback.sum())


def _effective_blocks(mb, m_inv):
    """Per coefficient the effective number of blocks that hold its information, from the
    design alone: with s_bk = (M^-1 M_b M^-1)_kk the block's share of the coefficient's
    variance (sum_b s_bk = (M^-1)_kk), n_k = (sum_b s_bk)^2 / sum_b s_bk^2. On the unit tests'
    orbit (128 blocks) the harmonics have 57-116, the additional gyro's hour 15-19 (its
    offsets share the constants' information), the ratios 6-11, the moments 12-14."""
    p = m_inv.shape[0]
    # s_bk = sum_ij Minv_ki Minv_kj M_b,ij: one product with the p x p^2 matrix of the pairs
    # (~1.5 ms per orbit; ~8x cheaper than ~120 small products M_b M^-1)
    pairs = (m_inv[:, :, None] * m_inv[:, None, :]).reshape(p, p * p)
    share = mb.reshape(len(mb), p * p) @ pairs.T
    s2 = (share ** 2).sum(axis=0)
    return np.where(s2 > 0, share.sum(axis=0) ** 2 / np.where(s2 > 0, s2, 1.0), 0.0)


def _shrunk_cross_term(single, pair, n_blocks, min_blocks):
    """Covariance from the leave-one-block-out and leave-two-adjacent-blocks-out deltas: the
    jackknife's variances with each coefficient's adjacent-block cross term where it is
    negative, shrunk by the coefficient's effective number of blocks; the jackknife's
    correlations. Returns (cov, number of coefficients given the jackknife's variance).

    ``single`` (nb, p) d_b, ``pair`` (nb - 1, p) d_(b,b+1) as :func:`_pairs_minus_singles`;
    ``n_blocks`` (p,) :func:`_effective_blocks`. The cross term of coefficient k is
    C_k = sum_b (d_(b,b+1),k^2 - d_b,k^2 - d_(b+1),k^2) (the diagonal of pairs-minus-singles
    less the jackknife), and its variance

        v_k = J_kk + max(0, 1 - min_blocks / n_k) min(C_k, 0),     J = sum_b d_b d_b^T,

    (the jackknife's where v_k <= 0, counted); cov = D J D with D = diag(sqrt(v_k / J_kk)),
    PSD as J is.

    Why shrunk by n_k: the cross term is a sum of ~n_k products whose sign varies block to
    block; where a coefficient's information sits in a few blocks (an additional gyro's
    hour, the perigee) it is as large as the jackknife's variance by chance: the unit tests'
    one-hour gyro interval had its variance at 0.10 of the jackknife's with the full cross
    term, z 5.0 (1.6 with the jackknife; over eight synthetic orbits the jackknife's sigma
    matches the scatter); the harmonics, spread over the orbit, keep ~90 % of it (pooled over
    50 simulated seeds the full term had brought them from 80 to 69 % within 1 sigma).
    Why negative only: it is the derivative's telescoping noise the jackknife leaves out; a
    positive cross term (slow residuals correlated over blocks: an unmodelled signal such as a
    perigee windmill left out of the fit) would hide that misfit in the formal error, and on
    the simulated seeds the groups with positive terms (the constants, moments) were not
    optimistic with the jackknife. ``min_blocks`` 8 chosen on seeds 200-224 of the kept
    simulations (every group within 68 +- 7 % by >= 1 point, the unit tests' gyro hour within
    2.5 sigma), held out on 225-249 (bench/README "Torque formal errors: the cross term
    shrunk")."""
    jack = single.T @ single
    if pair.shape[0] == 0:
        return jack, 0
    cross = (pair ** 2 - single[:-1] ** 2 - single[1:] ** 2).sum(axis=0)
    share = np.clip(1.0 - min_blocks / np.maximum(n_blocks, 1e-300), 0.0, 1.0)
    vj = np.diag(jack)
    var = vj + share * np.minimum(cross, 0.0)
    fallback = ~(var > 0)
    var = np.where(fallback, vj, var)
    scale = np.sqrt(np.where(vj > 0, var / np.where(vj > 0, vj, 1.0), 1.0))
    return jack * scale[:, None] * scale[None, :], int(fallback.sum())


def _nearest_correlation(c, iterations=100, tol=1e-7):
    """The nearest correlation matrix (unit diagonal, PSD) to the symmetric ``c`` in the
    Frobenius norm (Higham 2002, IMA J. Numer. Anal. 22, 329: alternating projections on the
    PSD cone and the unit-diagonal set with Dykstra's correction); after ``iterations`` a
    last projection on the PSD cone (its diagonal then within the tolerance reached of 1)."""
    y = 0.5 * (c + c.T)
    np.fill_diagonal(y, 1.0)
    correction = np.zeros_like(y)
    for _ in range(iterations):
        r = y - correction
        lam, vec = np.linalg.eigh(r)
        if lam[0] >= 0.0:
            break
        x = (vec * np.maximum(lam, 0.0)) @ vec.T
        correction = x - r
        y_new = x.copy()
        np.fill_diagonal(y_new, 1.0)
        done = np.abs(y_new - y).max() < tol
        y = y_new
        if done:
            break
    lam, vec = np.linalg.eigh(y)
    return (vec * np.maximum(lam, 0.0)) @ vec.T


def _sandwich(design, x_free_idx, m_inv, res, keep, weights, t_sel, block_s,
              method="shrunk", min_blocks=8.0):
    """Covariance of the free parameters robust to correlated noise, and the number of
    coefficients given the plain jackknife's variance: ``method`` jackknife (leave one block
    out), pairs (:func:`_pairs_minus_singles`) or shrunk (:func:`_shrunk_cross_term`, the
    default; ``min_blocks`` its shrinkage): the block-jackknife estimate of the sandwich covariance including adjacent blocks' cross
    terms, from the leave-one-block-out deltas d_b = (M - M_b)^-1 g_b and the
    leave-two-adjacent-blocks-out ones (M_b and g_b the block's normal matrix and summed
    score vector, :func:`_leave_out_deltas`).

    Why the leave-out deltas, not batch means (M^-1 sum_b g_b g_b^T M^-1, the estimate
    before): the derivative's noise is correlated over its window and the reconstruction's
    knots, and the terms with slow columns (the constants, the ratios of the nearly constant
    w products, the moments of the perigee-peaked field and gravity gradient) take part of
    each block's error into the solution, so the fitted residuals' scores lack it (the
    blocks' leverage). On simulated days (seeds 210-213, errors against the same orbit's
    solution on the true rates) batch means gave rms z 1.4-2.2 for those terms, 1.0-1.5
    from the true errors' scores; the jackknife's (M - M_b)^-1 restores each block's share
    (rms z 0.7-1.7). Why the pairs: the single-block jackknife left out the adjacent blocks'
    negative covariance and was ~20 % cautious for the spin harmonics (CR3 by construction
    and the cross terms, bench/README "Torque formal errors"); why shrunk: the full cross
    term is noise where a coefficient's information sits in a few blocks."""
    g, mb = _block_sums(design, x_free_idx, res, keep, weights, t_sel, block_s)
    m = mb.sum(axis=0)
    single = _leave_out_deltas(g, mb, m, m_inv)
    if method == "jackknife":
        return single.T @ single, 0
    pair = _leave_out_deltas(g[:-1] + g[1:], mb[:-1] + mb[1:], m, m_inv, overwrite=True)
    if method == "shrunk":
        return _shrunk_cross_term(single, pair, _effective_blocks(mb, m_inv), min_blocks)
    return _pairs_minus_singles(single, pair)


def _fold_windmill(x, cov, index, free, windmill):
    """The y constant as the orbit's mean torque (as TorqueCalibration and the truth hold it):
    the fitted constant plus the windmill levels times their columns' means over the orbit's
    frames; the covariance transformed alike."""
    c = index["y:const"]
    jac = np.eye(len(x))
    for j, name in enumerate(WINDMILL_TERMS):
        k = index[name]
        if free[k] and free[c]:
            jac[c, k] = float(np.mean(windmill[:, j]))
    if np.all(jac == np.eye(len(x))):
        return x, cov
    fin = np.isfinite(np.diag(cov))
    out = np.full_like(cov, np.nan)
    out[np.ix_(fin, fin)] = jac[np.ix_(fin, fin)] @ cov[np.ix_(fin, fin)] @ jac[np.ix_(fin, fin)].T
    return jac @ x, out


def solve_orbit(orbit: int, utc_s, w_rad_s, acc: Accelerations, geom: OrbitGeometry,
                config: TorqueConfig | None = None, gyro_intervals=(), inertia_kg_m2=None):
    """Eq. 8.7/8.8 for one orbit.

    Parameters
    ----------
    orbit : int
    utc_s : ndarray, shape (n,)
        Frame middles, UTC POSIX s.
    w_rad_s : ndarray, shape (n, 3)
        Reconstructed rates (the gyroscopic columns).
    acc : Accelerations
        From :func:`.accelerations.accelerations` on the same frames.
    geom : OrbitGeometry
        From :func:`orbit_geometry`.
    gyro_intervals : sequence of (start_utc_s, end_utc_s)
        Where an additional gyro runs (between its spin-up end and spin-down start): the x and
        y constants get an offset there (section 8.6, :func:`.effects.gyro_induced_torque_unm`).
    inertia_kg_m2 : (3, 3), optional
        The tensor for the second pass (seed: "applying the full, calibrated inertia tensor");
        default the first pass's own ratios scaled to Ixx.

    Returns
    -------
    TorqueSolution
    """
    config = config or TorqueConfig()
    t_all = np.asarray(utc_s, float)
    w = np.asarray(w_rad_s, float)
    quality = 0
    if acc.n_excluded.get("nan_rates", 0):
        quality |= Q_NAN_RATES
    if acc.hits:
        quality |= Q_HITS
    usable = acc.valid & np.all(np.isfinite(w), axis=1) & np.all(np.isfinite(geom.field_body_t), axis=1)
    usable &= np.all(np.isfinite(acc.sigma_rad_s2), axis=1) & np.all(acc.sigma_rad_s2 > 0, axis=1)
    # where the sunlit fraction or the mode changes inside a frame's derivative window, the
    # derivative smooths a step of the solar (and eclipse magnetic) torque that the model
    # takes pointwise: those frames (the penumbra and ~30 s either side) are left out
    h = config.derivative_half_width
    for flag in (geom.sunlit, geom.sun_pointing.astype(float)):
        spread = maximum_filter1d(flag, 2 * h + 1) - minimum_filter1d(flag, 2 * h + 1)
        usable &= spread < 1e-3
    usable &= np.linalg.norm(geom.pos_m, axis=1) >= config.min_radius_m
    if acc.edge_distance_s.size and config.min_edge_distance_s > 0:
        usable &= acc.edge_distance_s >= config.min_edge_distance_s
    sel = np.flatnonzero(usable)
    if sel.size < config.min_frames:
        return empty_solution(orbit, f"{sel.size} usable frames, {config.min_frames} needed",
                              quality, int(sel.size))
    if geom.sun_pointing[sel].any():
        quality |= Q_SUN_POINTING
    frame_s = float(np.median(np.diff(t_all)))
    eclipse_s = float(np.sum(geom.sunlit[sel] < 0.5)) * frame_s
    sunlit_s = float(np.sum(geom.sunlit[sel] >= 0.5)) * frame_s
    eclipse_free = (eclipse_s >= config.min_eclipse_s
                    and sunlit_s >= config.min_sunlit_revolutions * config.spin_period_s)
    if not eclipse_free:
        quality |= Q_ECLIPSE_MOMENT_FIXED
    gyro_masks = [in_intervals(t_all, [iv]) for iv in gyro_intervals]
    tensor = apriori_tensor(config)
    edge = acc.edge_distance_s[sel] if acc.edge_distance_s.size else np.full(sel.size, np.inf)
    bins = np.searchsorted(np.asarray(config.noise_bins_s, float), edge)
    radius = np.linalg.norm(geom.pos_m, axis=1)
    perigee_utc_s = float(t_all[int(np.nanargmin(radius))]) if np.isfinite(radius).any() else np.nan
    windmill = windmill_columns(t_all, perigee_utc_s, config.windmill_decay_s)
    static = _static(acc, w, geom, sel, gyro_masks, config.sun_pointing_factor, windmill)
    keep = {a: np.ones(sel.size, bool) for a in range(3)}
    weights = {a: 1.0 / static["sigma"][:, a] ** 2 for a in range(3)}
    version = 0
    for pass_no in range(config.passes):
        design = _build(static, tensor, eclipse_free, config.eclipse_moment_prior_am2)
        m, v = _normal(design, keep, weights, static["gram"], version)
        # a parameter needs frames: an interval with no usable frame, no eclipse
        free = np.diag(m) > 0
        x, inv_s, d, cond = _solve(m, v, free)
        res = _residuals(design, x)
        if pass_no == config.passes - 1:
            break
        # reweight per axis by the residuals' scatter, apart by the distance to the nearest
        # firing (the reconstruction's errors grow there), reject outliers (again after the
        # second pass: the a-priori tensor's residuals at perigee are no outliers), and
        # solve the first pass again with those weights before its tensor is taken
        for axis in design.rows:
            sig = design.rows[axis][3]
            z = res[axis] / sig
            scale = np.ones(sel.size)
            for b in range(bins.max() + 1):
                inside = bins == b
                kept = inside & keep[axis]
                if kept.sum() >= 50:
                    scale[inside] = 1.4826 * np.median(np.abs(z[kept]))
            keep[axis] = np.abs(z) < config.outlier_sigma * scale
            weights[axis] = 1.0 / (sig * scale) ** 2
        version += 1
        if pass_no == 0:
            m, v = _normal(design, keep, weights, static["gram"], version)
            x, inv_s, d, cond = _solve(m, v, free)
        ratios = x[[design.index[f"ratio{k}"] for k in range(6)]]
        tensor = (np.asarray(inertia_kg_m2, float) if inertia_kg_m2 is not None
                  else inertia_from_ratios(ratios, config.ixx_kg_m2))
    vif = np.zeros(len(free))
    vif[np.flatnonzero(free)] = np.diag(inv_s)
    undetermined = free & (vif > config.max_vif)
    f = np.flatnonzero(free)
    m_inv = inv_s * d[:, None] * d[None, :]
    cov_f, n_fallback = _sandwich(design, f, m_inv, res, keep, weights, t_all[sel],
                                  config.block_s, config.covariance, config.cross_term_blocks)
    cov = np.full((len(x), len(x)), np.nan)
    cov[np.ix_(f, f)] = cov_f
    x, cov = _fold_windmill(x, cov, design.index, free, windmill)
    sigma = np.sqrt(np.diag(cov))
    determined = free & ~undetermined
    for name in ("m:x", "m:y", "m:z", "m:z_eclipse"):
        j = design.index[name]
        if not sigma[j] <= config.max_moment_sigma_am2:
            determined[j] = False
    if cond > config.max_condition:
        quality |= Q_ILL_CONDITIONED
    idx = design.index
    values = np.array([x[idx[t]] if determined[idx[t]] else np.nan for t in TERMS])
    sigmas = np.array([sigma[idx[t]] if determined[idx[t]] else np.nan for t in TERMS])
    det_terms = np.array([bool(determined[idx[t]]) for t in TERMS])
    undet_names = [n for n, ok in zip(design.names, determined) if not ok
                   and not (n == "m:z_eclipse" and not eclipse_free)]
    if "m:z_eclipse" in undet_names:
        quality |= Q_ECLIPSE_MOMENT_FIXED
    if undet_names:
        quality |= Q_UNDETERMINED
    r_idx = [idx[f"ratio{k}"] for k in range(6)]
    ratios = x[r_idx]
    m_idx = [idx["m:x"], idx["m:y"], idx["m:z"]]
    moments = np.where(determined[m_idx], x[m_idx], np.nan)
    moment_sig = np.where(determined[m_idx], sigma[m_idx], np.nan)
    e = idx["m:z_eclipse"]
    ecl = float(x[e]) if determined[e] else float("nan")
    ecl_sig = float(sigma[e]) if determined[e] else float("nan")
    offsets = []
    diag = np.diag(tensor)
    for i, iv in enumerate(gyro_intervals):
        j = [idx[f"gyro{i}:hx"], idx[f"gyro{i}:hy"]]
        ok = determined[j] & (gyro_masks[i][sel].sum() > 0)
        on = gyro_masks[i][sel]
        wz = float(np.mean(w[sel][on, 2])) if on.any() else float("nan")
        # the constants' offsets while it runs: -(w x h)/I ~ (wz hy / Ixx, -wz hx / Iyy)
        factor = np.array([wz / diag[0], -wz / diag[1]])
        offsets.append({"start_utc_s": float(iv[0]), "end_utc_s": float(iv[1]),
                        "rotor_momentum_nms": np.where(ok, x[j], np.nan),
                        "rotor_momentum_sigma_nms": np.where(ok, sigma[j], np.nan),
                        "offset_rad_s2": np.where(ok[::-1], factor * x[j][::-1], np.nan),
                        "sigma_rad_s2": np.where(ok[::-1], np.abs(factor) * sigma[j][::-1], np.nan),
                        "n_frames": int(on.sum())})
    all_res = np.concatenate([res[a][keep[a]] for a in res])
    n_rej = int(sum((~keep[a]).sum() for a in keep))
    return TorqueSolution(
        orbit=orbit, term=list(TERMS), value_rad_s2=values, sigma_rad_s2=sigmas,
        determined=det_terms, inertia_ratio=ratios, inertia_ratio_sigma=sigma[r_idx],
        magnetic_moment_am2=moments, magnetic_moment_sigma_am2=moment_sig,
        eclipse_magnetic_moment_z_am2=ecl, eclipse_magnetic_moment_z_sigma_am2=ecl_sig,
        rms_residual_rad_s2=float(np.sqrt(np.mean(all_res**2))), n_used=int(sel.size),
        n_rejected=n_rej, quality=quality, condition_number=cond,
        inertia_kg_m2=inertia_from_ratios(ratios, config.ixx_kg_m2), gyro_offsets=offsets,
        hits=list(acc.hits), undetermined=undet_names, parameters=list(design.names),
        estimate=x, covariance=cov, residual_frames=sel,
        residual_rad_s2=np.stack([np.where(keep[a], res[a], np.nan) for a in range(3)], axis=1),
        n_cov_fallback=n_fallback)


def calibrate_orbit(orbit: int, utc_s, w_rad_s, q, pos_m, sunlit, *, frame_s, firing_utc_s=(),
                    spin_intervals=(), gyro_intervals=(), sun_pointing=None, rate_variance=None,
                    config: TorqueConfig | None = None, inertia_kg_m2=None, sun=None,
                    **acc_kwargs):
    """The whole core for one orbit: accelerations (firings, de-storage spins and hits
    excluded), geometry, eq. 8.7/8.8. ``spin_intervals``: de-storage spin-up/down [start,
    end] UTC; ``sun``: the frames' (Sun m, distance AU) where the caller has them
    (:func:`orbit_geometry`); the other arguments as :func:`solve_orbit` and
    :func:`.accelerations.accelerations`. Bad input (too few frames) gives a solution with
    no numbers and its reason, never an exception."""
    from .accelerations import accelerations
    config = config or TorqueConfig()
    t = np.asarray(utc_s, float)
    n = t.size
    shapes = {"w_rad_s": (np.shape(w_rad_s), (n, 3)), "q": (np.shape(q), (n, 4)),
              "pos_m": (np.shape(pos_m), (n, 3)), "sunlit": (np.shape(sunlit), (n,))}
    if sun_pointing is not None:
        shapes["sun_pointing"] = (np.shape(sun_pointing), (n,))
    for name, (got, want) in shapes.items():
        if tuple(got) != want:
            raise ValueError(f"calibrate_orbit: {name} has shape {tuple(got)}, {want} expected "
                             f"for {n} frames")
    if n > 1 and not np.all(np.diff(t) > 0):
        raise ValueError("calibrate_orbit: utc_s must increase")
    if t.size < 2 * config.derivative_half_width + 2:
        return empty_solution(orbit, f"{t.size} frames")
    acc = accelerations(t, w_rad_s, frame_s, firing_utc_s=firing_utc_s,
                        excluded_intervals=spin_intervals, rate_variance=rate_variance,
                        half_width=config.derivative_half_width, degree=config.derivative_degree,
                        sunlit=sunlit, sun_pointing=sun_pointing, **acc_kwargs)
    geom = orbit_geometry(t, q, pos_m, sunlit, sun_pointing, config, sun=sun)
    return solve_orbit(orbit, t, w_rad_s, acc, geom, config, gyro_intervals, inertia_kg_m2)


def mas(value_rad_s2):
    """rad/s^2 -> mas/s^2 (for reports)."""
    return np.asarray(value_rad_s2) / MAS_RAD

