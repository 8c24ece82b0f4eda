"""Synthetic orbits for the torque calibration's unit tests: rates integrated from known
torques with the mission's forward models (mission.torques, sim.attitude.propagate_segment
on the revolving scanning law and the simulator's orbit), impulsive firings, noise."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hipcal_ros.mission.constants import (
    ARCSEC_RAD,
    DAY_S,
    FRAME_TICKS,
    MAS_RAD,
    MISSION_DAY0_UTC_S,
    OBT_TICK_HZ,
)
from hipcal_ros.mission.eclipse import sunlit_fraction
from hipcal_ros.mission.geometry import rotate_into_body, spin_phase_rad, sun_geocentric_m
from hipcal_ros.mission.torques import (
    dipole_field_t,
    gravity_gradient_torque_nm,
    magnetic_torque_nm,
)
from hipcal_ros.sim.attitude import nominal_attitude, propagate_segment
from hipcal_ros.sim.orbit import TruthOrbit
from hipcal_ros.sim.scenario import load

FRAME_S = FRAME_TICKS / OBT_TICK_HZ
SUB = 4
TENSOR = np.array([[534.0, -5.3, 4.6], [-5.3, 590.0, 5.9], [4.6, 5.9, 495.0]])
SOLAR_MAS = {"x:sin1": -2.28005, "x:sin2": 0.59429, "x:sin4": -0.20310, "x:sin5": 0.09826,
             "x:sin7": -0.01112, "x:sin8": 0.00375, "x:sin10": 0.01143, "x:sin11": 0.00271,
             "y:cos1": -2.16908, "y:cos2": -0.64572, "y:cos4": -0.17513, "y:cos5": -0.09407,
             "y:cos7": 0.00948, "y:cos8": -0.00562, "y:cos10": 0.01117, "y:cos11": 0.00205,
             "z:sin3": -0.77013, "z:sin6": -0.12250, "z:sin9": -0.02593, "z:sin12": -0.01035}
OTHER_MAS = {"z:cos1": 0.030, "z:sin1": -0.020, "z:cos2": 0.040, "z:sin2": 0.015}
CONST_MAS = {"x:const": 0.05, "y:const": 0.55, "z:const": 0.01}
POLE = (78.9, -71.1)


@dataclass
class SynthOrbit:
    utc_s: np.ndarray
    w: np.ndarray             # noisy rates at frame middles
    w_true: np.ndarray
    q: np.ndarray
    pos_m: np.ndarray
    sunlit: np.ndarray
    firing_utc_s: np.ndarray
    truth: dict               # term -> rad/s^2 (solar at 1 AU)
    tensor: np.ndarray
    moment_am2: np.ndarray
    eclipse_moment_z_am2: float
    gyro_intervals: list = field(default_factory=list)
    gyro_offsets: list = field(default_factory=list)
    torque_nm: np.ndarray = None      # true torque at the frame middles (N m)
    firing_dw_rad_s: np.ndarray = None  # (m, 3) the true velocity change of each firing


def _basis(term, omega):
    name = term.split(":")[1]
    k = int(name[3:])
    return (np.sin if name.startswith("sin") else np.cos)(k * omega)


def _controlled_rates(grid, q0, spin, torque, rotor, tensor, rng, firing_every_frames,
                      hit_k=-1, hit_rad_s=None):
    """The rates on the sub-frame grid under the torques and a deadband-like controller's
    firings (their instants and changes), with an impulsive hit at grid index ``hit_k``."""
    n = grid.size
    inv = np.linalg.inv(tensor)
    w_grid = np.empty((n, 3))
    w0 = np.array([0.0, 0.0, spin])
    qcur = q0
    j = 0
    firings, changes = [], []
    while j < n - 1:
        step = int(rng.integers(*firing_every_frames)) * SUB
        j_end = min(j + step, n - 1)
        w_seg, _ = propagate_segment(qcur, w0, np.diff(grid[j:j_end + 1]), torque[j:j_end + 1],
                                     rotor[j:j_end + 1], tensor, inv)
        # a deadband-like controller: fire at the first frame start where the rates are off
        off = (np.abs(w_seg[:, :2]).max(axis=1) > 1.5e-5) | (np.abs(w_seg[:, 2] - spin) > 6e-6)
        off[:SUB * 20] = False
        hit_now = j < hit_k <= j_end and not (off.any() and j + int(np.argmax(off)) < hit_k)
        if hit_now:
            j_end = hit_k
        elif off.any():
            j_end = j + (int(np.argmax(off)) // SUB) * SUB
        if hit_now or off.any():
            w_seg, _ = propagate_segment(qcur, w0, np.diff(grid[j:j_end + 1]),
                                         torque[j:j_end + 1], rotor[j:j_end + 1], tensor, inv)
        w_grid[j:j_end + 1] = w_seg
        w0 = w_seg[-1].copy()
        if hit_now:
            w0 = w0 + np.asarray(hit_rad_s, float)
            w_grid[j_end] = w0
            j = j_end
            continue
        if j_end < n - 1:
            dw = np.array([-w0[0] + rng.normal(0, 6e-6), -w0[1] + rng.normal(0, 6e-6),
                           spin - w0[2] + rng.normal(0, 2e-6)])
            w0 = w0 + dw
            w_grid[j_end] = w0
            firings.append(grid[j_end])
            changes.append(dw)
        j = j_end
    return w_grid, firings, changes


def synth_orbit(seed=1, day=793.0, hours=10.65, noise_rad_s=2e-9, tensor=TENSOR,
                moment=(0.0, -2.7, 0.3), eclipse_moment=-2.2, gyro_interval_h=None,
                gyro_h_nms=(-0.011540, 0.006966, 0.0), firing_every_frames=(150, 400),
                spin_up_h=None, hit_at_h=None, hit_rad_s=None, eclipse_h=None,
                windmill_mas=None, windmill_decay_s=14400.0):
    """One orbit of frames from mission ``day``: true torques of Table 8.4 and the scenario's
    other terms, magnetic moment (extra z in eclipse), gravity gradient; firings that keep the
    rates near nominal; rate noise white (``noise_rad_s``) plus a part correlated over ~60 s.
    ``gyro_interval_h`` = (start, end) hours: an additional rotor of ``gyro_h_nms`` runs;
    ``eclipse_h`` = (start, end) hours: the Earth's shadow there whatever the geometry (a
    long eclipse: no solar torque, the eclipse moment on). ``windmill_mas`` = (before,
    after): a y torque decaying by exp(-t / windmill_decay_s) from the grid's start (the
    previous perigee's tail) until the perigee (the grid's lowest point) and from the
    perigee's level ``after`` on (seed Fig. 8.16); the y constant's truth is then the orbit's
    mean."""
    rng = np.random.default_rng(seed)
    sc = load()
    t0 = MISSION_DAY0_UTC_S + day * DAY_S
    n_frames = int(hours * 3600 / FRAME_S)
    n = n_frames * SUB + 1
    grid = t0 + np.arange(n) * (FRAME_S / SUB)
    orbit = TruthOrbit(sc["orbit"], t0 - DAY_S, t0 + 2 * DAY_S, MISSION_DAY0_UTC_S + 219 * DAY_S)
    pos, _ = orbit.state(grid)
    sun, d_au = sun_geocentric_m(grid)
    sunlit = sunlit_fraction(pos, sun)
    if eclipse_h is not None:
        sunlit[(grid >= t0 + eclipse_h[0] * 3600) & (grid <= t0 + eclipse_h[1] * 3600)] = 0.0
    q = nominal_attitude(grid, sun, sc["attitude"], MISSION_DAY0_UTC_S)
    omega = spin_phase_rad(q, sun)
    diag = np.diag(tensor)
    torque = np.zeros((n, 3))
    scale = sunlit / d_au**2
    for term, c in SOLAR_MAS.items():
        torque[:, "xyz".index(term[0])] += c * MAS_RAD * diag["xyz".index(term[0])] * _basis(term, omega) * scale
    for term, c in OTHER_MAS.items():
        torque[:, 2] += c * MAS_RAD * diag[2] * _basis(term, omega)
    for k, a in enumerate("xyz"):
        torque[:, k] += CONST_MAS[f"{a}:const"] * MAS_RAD * diag[k]
    b_body = rotate_into_body(q, dipole_field_t(pos, pole_lat_deg=POLE[0], pole_lon_deg=POLE[1], utc_s=grid))
    m = np.broadcast_to(np.asarray(moment, float), (n, 3)).copy()
    m[:, 2] += np.where(sunlit > 0.5, 0.0, eclipse_moment)
    torque += magnetic_torque_nm(m, b_body)
    torque += gravity_gradient_torque_nm(q, pos, tensor)
    windmill_mean = 0.0
    if windmill_mas is not None:
        t_p = grid[int(np.argmin(np.linalg.norm(pos, axis=1)))]
        level = np.where(grid < t_p, windmill_mas[0] * np.exp(-(grid - grid[0]) / windmill_decay_s),
                         windmill_mas[1] * np.exp(-(grid - t_p) / windmill_decay_s))
        torque[:, 1] += level * MAS_RAD * diag[1]
        windmill_mean = float(np.mean(level[SUB // 2:n - 1:SUB])) * MAS_RAD
    rotor = np.zeros((n, 3))
    intervals, offsets = [], []
    spin = sc["attitude"]["spin_rate_arcsec_s"] * ARCSEC_RAD
    if gyro_interval_h is not None:
        lo, hi = t0 + gyro_interval_h[0] * 3600, t0 + gyro_interval_h[1] * 3600
        rotor[(grid >= lo) & (grid <= hi)] = gyro_h_nms
        intervals.append((lo, hi))
        h = np.asarray(gyro_h_nms)
        offsets.append(np.array([spin * h[1] / diag[0], -spin * h[0] / diag[1]]))
    if spin_up_h is not None:   # a rotor spinning up: an uncalibrated torque for a minute
        lo = t0 + spin_up_h * 3600
        torque[(grid >= lo) & (grid <= lo + 60)] += np.array([3e-4, -2e-4, 1e-4])
    # an impulsive hit: a jump of the rates at that instant, the dynamics going on from the
    # new rates (the controller's next firing takes it out)
    hit_k = int(hit_at_h * 3600 / FRAME_S) * SUB if hit_at_h is not None else -1
    w_grid, firings, changes = _controlled_rates(grid, q[0], spin, torque, rotor, tensor, rng,
                                                 firing_every_frames, hit_k, hit_rad_s)
    mid = np.arange(SUB // 2, n - 1, SUB)
    w_true = w_grid[mid]
    white = rng.normal(0, noise_rad_s, (n_frames, 3))
    slow = rng.normal(0, noise_rad_s, (n_frames + 28, 3))
    kernel = np.ones(28) / np.sqrt(28)
    corr = np.stack([np.convolve(slow[:, a], kernel, "valid")[:n_frames] for a in range(3)], 1)
    w_noisy = w_true + white + 0.5 * corr
    truth = {t: c * MAS_RAD for t, c in SOLAR_MAS.items()}
    truth.update({t: c * MAS_RAD for t, c in OTHER_MAS.items()})
    truth.update({t: c * MAS_RAD for t, c in CONST_MAS.items()})
    truth["y:const"] += windmill_mean
    return SynthOrbit(utc_s=grid[mid], w=w_noisy, w_true=w_true, q=q[mid], pos_m=pos[mid],
                      sunlit=sunlit[mid], firing_utc_s=np.array(firings), truth=truth,
                      tensor=np.asarray(tensor, float), moment_am2=np.asarray(moment, float),
                      eclipse_moment_z_am2=eclipse_moment, gyro_intervals=intervals,
                      gyro_offsets=offsets, torque_nm=torque[mid],
                      firing_dw_rad_s=np.array(changes).reshape(-1, 3))
