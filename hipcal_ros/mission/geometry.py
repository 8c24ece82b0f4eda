"""Geometry over numpy arrays: quaternions (scalar last, rotating J2000 into satellite axes),
the Sun, the Earth's rotation, stations, shadow and elevation."""
from __future__ import annotations

import threading

import erfa
import numpy as np

from .constants import AU_M, R_EARTH_EQ_M
from .timescales import tt_jd, utc_jd

# -- quaternions (x, y, z, w); q rotates J2000 vectors into satellite axes ----------------


def quat_mul(a, b):
    """Hamilton product a*b of (..., 4) arrays, scalar last."""
    if type(a) is not np.ndarray or a.dtype != np.float64:
        a = np.asarray(a, dtype=float)
    if type(b) is not np.ndarray or b.dtype != np.float64:
        b = np.asarray(b, dtype=float)
    # plain indexing into one output: np.moveaxis and np.stack cost more than the arithmetic
    # on the simulator's segments (and so does np.broadcast_shapes of two equal shapes)
    ax, ay, az, aw = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bx, by, bz, bw = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    out = np.empty(a.shape if a.shape == b.shape else np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = aw * bx + ax * bw + ay * bz - az * by
    out[..., 1] = aw * by - ax * bz + ay * bw + az * bx
    out[..., 2] = aw * bz + ax * by - ay * bx + az * bw
    out[..., 3] = aw * bw - ax * bx - ay * by - az * bz
    return out


def quat_conj(q):
    q = np.asarray(q)
    return np.concatenate([-q[..., :3], q[..., 3:]], axis=-1)


def norm_last(v):
    """np.linalg.norm(v, axis=-1, keepdims=True) of a float array, the same bits (the same
    reduction, without the wrapper's checks: it is called on every short simulator segment)."""
    return np.sqrt(np.add.reduce(v * v, axis=-1, keepdims=True))


def quat_from_rotvec(v):
    """exp map: rotation vector (..., 3) -> unit quaternion (..., 4)."""
    v = np.asarray(v, dtype=float)
    angle = norm_last(v)
    half = 0.5 * angle
    # sin(x)/x with a series near 0 so tiny rotations stay exact
    with np.errstate(invalid="ignore", divide="ignore"):
        k = np.where(angle > 1e-8, np.sin(half) / np.where(angle > 0, angle, 1), 0.5 - angle**2 / 48)
    return np.concatenate([v * k, np.cos(half)], axis=-1)


def quat_to_rotvec(q):
    """log map: unit quaternion -> rotation vector (shortest rotation)."""
    q = np.asarray(q, dtype=float)
    q = np.where(q[..., 3:] < 0, -q, q)
    s = norm_last(q[..., :3])
    angle = 2 * np.arctan2(s, q[..., 3:])
    with np.errstate(invalid="ignore", divide="ignore"):
        k = np.where(s > 1e-12, angle / np.where(s > 0, s, 1), 2.0)
    return q[..., :3] * k


def quat_to_matrix(q):
    """Rotation matrices (..., 3, 3) with v_sat = M @ v_j2000."""
    x, y, z, w = np.moveaxis(np.asarray(q, dtype=float), -1, 0)
    # q rotates frames: v_sat = conj(q) * v * q (passive), i.e. M = R(q)^T
    r = np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], -2)
    return np.swapaxes(r, -1, -2)


def quat_from_matrix(m):
    """Inverse of :func:`quat_to_matrix` (w >= 0)."""
    r = np.swapaxes(np.asarray(m, dtype=float), -1, -2)  # active rotation matrix
    tr = r[..., 0, 0] + r[..., 1, 1] + r[..., 2, 2]
    cands = np.stack([
        np.stack([r[..., 2, 1] - r[..., 1, 2], r[..., 0, 2] - r[..., 2, 0],
                  r[..., 1, 0] - r[..., 0, 1], 1 + tr], -1),
        np.stack([1 + r[..., 0, 0] - r[..., 1, 1] - r[..., 2, 2], r[..., 0, 1] + r[..., 1, 0],
                  r[..., 0, 2] + r[..., 2, 0], r[..., 2, 1] - r[..., 1, 2]], -1),
        np.stack([r[..., 0, 1] + r[..., 1, 0], 1 + r[..., 1, 1] - r[..., 0, 0] - r[..., 2, 2],
                  r[..., 1, 2] + r[..., 2, 1], r[..., 0, 2] - r[..., 2, 0]], -1),
        np.stack([r[..., 0, 2] + r[..., 2, 0], r[..., 1, 2] + r[..., 2, 1],
                  1 + r[..., 2, 2] - r[..., 0, 0] - r[..., 1, 1], r[..., 1, 0] - r[..., 0, 1]], -1),
    ], -2)
    best = np.argmax(np.stack([tr, r[..., 0, 0], r[..., 1, 1], r[..., 2, 2]], -1), axis=-1)
    q = np.take_along_axis(cands, best[..., None, None], axis=-2)[..., 0, :]
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., 3:] < 0, -q, q)


def rotate_into_body(q, v):
    """Components in satellite axes of J2000 vectors v (..., 3)."""
    return np.einsum("...ij,...j->...i", quat_to_matrix(q), v)


def quat_cumprod(q):
    """Running products q0, q0*q1, q0*q1*q2, ... of (N, 4) quaternions (parallel scan)."""
    out = np.array(q, dtype=float, copy=True)
    shift = 1
    while shift < len(out):
        out[shift:] = quat_mul(out[:-shift], out[shift:])
        shift *= 2
    return out


# -- the Sun and the Earth's rotation ----------------------------------------------------

SUN_GRID_S = 600.0

#: the Sun (AU, geocentric) at each 600 s knot computed so far, by knot number
_SUN_KNOTS: dict[float, np.ndarray] = {}
_SUN_KNOTS_MAX = 8192      # ~57 days of knots; emptied when full
_SUN_KNOTS_LOCK = threading.Lock()   # the attitude worker's two threads both ask


def _sun_knots_au(knots: np.ndarray) -> np.ndarray:
    """The geocentric Sun (AU) at grid knots (distinct knot numbers, (n,) -> (n, 3)).

    Each knot's value is kept: the simulator asks for the same knots again and again (the
    chunk's grid, the light-time iterations, the eclipse edges' root finding, the truth), and
    epv00 was ~0.1 s CPU a simulated day. ERFA evaluates each element on its own (and so does
    tt_jd), so a knot computed alone or among others has the same bits."""
    keys = knots.tolist()
    with _SUN_KNOTS_LOCK:
        missing = [k for k in keys if k not in _SUN_KNOTS]
        if missing:
            if len(_SUN_KNOTS) + len(missing) > _SUN_KNOTS_MAX:
                _SUN_KNOTS.clear()
                missing = keys
            tt1, tt2 = tt_jd(np.asarray(missing, dtype=float) * SUN_GRID_S)
            pvh, _ = erfa.epv00(tt1, tt2)
            for key, value in zip(missing, -np.asarray(pvh["p"])):
                _SUN_KNOTS[key] = value
        return np.array([_SUN_KNOTS[k] for k in keys]).reshape(len(keys), 3)


def sun_geocentric_m(utc_s):
    """Geocentric Sun position, J2000/BCRS axes, m, and Earth-Sun distance in AU.

    ERFA's epv00 (40 us a call) is evaluated on a 600 s grid and interpolated linearly:
    the Sun moves 1e-4 rad in 600 s, so the interpolation error is below 1e-8 rad.
    Each instant's value is computed on its own (from its two grid knots), so a subset of
    the instants gives the same bits. Only the knots are kept between calls
    (:func:`_sun_knots_au`); a caller that needs the same frames' Sun twice passes it on
    (the torque stage to its core).
    """
    utc_s = np.asarray(utc_s, dtype=float)
    cell = np.floor(utc_s / SUN_GRID_S)
    first = float(cell.min()) if cell.size else 0.0
    span = float(cell.max()) - first + 2.0 if cell.size else 0.0
    if cell.size and np.isfinite(span) and span <= 2 * cell.size + 16:
        # the instants cover a few grid cells (an orbit's frames: 65 knots): every knot of
        # their range, indexed by arithmetic (np.unique's sort of 2n cells was 2-4 ms); the
        # knots are the same integers, so the same bits
        knots = first + np.arange(int(span), dtype=float)
        lo_k = (cell.ravel() - first).astype(np.intp)
        hi_k = lo_k + 1
    else:
        knots, inverse = np.unique(np.concatenate([cell.ravel(), cell.ravel() + 1]),
                                   return_inverse=True)
        lo_k, hi_k = inverse[:cell.size], inverse[cell.size:]
    sun_knots = _sun_knots_au(knots)   # TDB ~ TT to 1.7 ms: irrelevant here
    lo = sun_knots[lo_k].reshape(cell.shape + (3,))
    hi = sun_knots[hi_k].reshape(cell.shape + (3,))
    frac = (utc_s / SUN_GRID_S - cell)[..., None]
    sun_au = lo + (hi - lo) * frac
    return sun_au * AU_M, np.linalg.norm(sun_au, axis=-1)


#: the hourly terms of :func:`celestial_to_terrestrial` computed so far, by hour (UTC POSIX s)
_HOURLY: dict[float, tuple[np.ndarray, float]] = {}
_HOURLY_MAX = 4096      # ~6 months of hours; emptied when full


def _hourly_terms(hours: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Precession-nutation matrices (n, 3, 3) and equations of the equinoxes (n,) at the
    given whole hours. Each hour's are kept: the time tagging asks for the same one or two
    hours block after block (ERFA's pnm06a and gst06a took a fifth of its light time). ERFA
    evaluates each element on its own, so an hour computed alone or among others is the same
    to the bit."""
    wanted = hours.tolist()
    known = {h: _HOURLY[h] for h in wanted if h in _HOURLY}    # (a copy: threads may share)
    missing = np.array([h for h in wanted if h not in known], float)
    if missing.size:
        tt1h, tt2h = tt_jd(missing)
        u1h, u2h = utc_jd(missing)
        npb = erfa.pnm06a(tt1h, tt2h)
        eqeq = erfa.gst06a(u1h, u2h, tt1h, tt2h) - erfa.gmst06(u1h, u2h, tt1h, tt2h)
        if len(_HOURLY) + missing.size > _HOURLY_MAX:
            _HOURLY.clear()
        for h, m, e in zip(missing.tolist(), npb, eqeq.tolist()):
            known[h] = _HOURLY[h] = (m, e)
    terms = [known[h] for h in wanted]
    return (np.array([m for m, _ in terms]).reshape(len(terms), 3, 3),
            np.array([e for _, e in terms], float))


def celestial_to_terrestrial(utc_s):
    """Matrices (..., 3, 3) taking J2000 (GCRS) vectors to the Earth-fixed frame: R3(GAST) N P B.

    UT1 is taken equal to UTC (|UT1-UTC| < 0.9 s: < 0.5 km on a station, < 2 us of light
    time) and polar motion is neglected. The slowly varying precession-nutation matrix and
    equation of the equinoxes are evaluated once per hour and held (error < 0.01 mas).
    """
    utc_s = np.asarray(utc_s, dtype=float)
    hours = np.floor(utc_s / 3600.0) * 3600.0
    if hours.size and bool((hours == hours.flat[0]).all()):
        # one hour (a block of time tags mostly is): np.unique's sort and inverse skipped
        uniq, inverse = hours.reshape(-1)[:1], np.zeros(hours.shape, np.intp)
    else:
        uniq, inverse = np.unique(hours, return_inverse=True)
    npb, eqeq = _hourly_terms(uniq)
    u1, u2 = utc_jd(utc_s)
    tt1, tt2 = tt_jd(utc_s)
    gast = erfa.gmst06(u1, u2, tt1, tt2) + eqeq[inverse]
    c, s = np.cos(gast), np.sin(gast)
    r3 = np.zeros(c.shape + (3, 3))     # R3(GAST): the rows (c, s, 0), (-s, c, 0), (0, 0, 1)
    r3[..., 0, 0] = c
    r3[..., 0, 1] = s
    r3[..., 1, 0] = -s
    r3[..., 1, 1] = c
    r3[..., 2, 2] = 1.0
    flat_inv = inverse.reshape(-1)
    starts = np.flatnonzero(np.r_[True, flat_inv[1:] != flat_inv[:-1]]) if flat_inv.size \
        else np.zeros(0, np.intp)
    if starts.size > max(flat_inv.size // 16, 1):
        return r3 @ npb[inverse]       # hours interleaved: a 3x3 product per instant
    # per run of instants in one hour one product (3m x 3) @ (3 x 3), not m of 3 x 3 (numpy
    # calls the BLAS once a matrix: 8 ms of an orbit's 18 000 frames): each element the
    # same length-3 dot product, the same bits (checked against the stacked product)
    out = np.empty(r3.shape)
    rows, out_rows = r3.reshape(-1, 3, 3), out.reshape(-1, 3, 3)
    for lo, hi in zip(starts.tolist(), np.r_[starts[1:], flat_inv.size].tolist()):
        np.matmul(rows[lo:hi].reshape(-1, 3), npb[flat_inv[lo]],
                  out=out_rows[lo:hi].reshape(-1, 3))
    return out


def station_itrs_m(lat_deg, lon_deg, height_m):
    """Earth-fixed position of a station from WGS84 geodetic coordinates, m."""
    return erfa.gd2gc(1, np.radians(lon_deg), np.radians(lat_deg), height_m)


def station_gcrs_m(station_itrs, utc_s, c2t=None):
    """Station position in J2000 axes at UTC instants, m (seed 8.2 steps 1-2)."""
    if c2t is None:
        c2t = celestial_to_terrestrial(utc_s)
    return np.einsum("...ji,j->...i", c2t, np.asarray(station_itrs, dtype=float))


def elevation_rad(sat_m, station_m):
    """Elevation of the satellite above the station's geocentric horizon (seed step 5)."""
    e = sat_m - station_m
    up = station_m / np.linalg.norm(station_m, axis=-1, keepdims=True)
    return np.arcsin(np.clip(np.sum(e * up, -1) / np.linalg.norm(e, axis=-1), -1, 1))


def in_earth_shadow(sat_m, sun_m):
    """True where the satellite is in the Earth's (cylindrical) shadow."""
    s_hat = sun_m / np.linalg.norm(sun_m, axis=-1, keepdims=True)
    along = np.sum(sat_m * s_hat, -1)
    perp = np.linalg.norm(sat_m - along[..., None] * s_hat, axis=-1)
    return (along < 0) & (perp < R_EARTH_EQ_M)


def spin_phase_rad(q, sun_m, sun_body=None):
    """Spin phase Omega: azimuth of the Sun in the satellite's xy plane, from +x towards +y.

    The torque harmonics of Table 8.4 are functions of this angle. ``sun_body``: the Sun's
    unit vector already rotated into satellite axes by q, if the caller has it.
    """
    s_body = (rotate_into_body(q, sun_m / np.linalg.norm(sun_m, axis=-1, keepdims=True))
              if sun_body is None else sun_body)
    return np.arctan2(s_body[..., 1], s_body[..., 0])
