"""Gyro de-storages found in the data (seed 8.3).

"A gyro de-storage was not recorded in the telemetry and only the day at which it took place
was recorded in the two-weekly operations reports. The examination of the gyro data allowed for
an accurate reconstruction of the start of the spin-up, end of spin-up, start of spin-down and
end of spin-down times."

What the ground has: while the idle gyro's rotor spins up (about a minute), its reaction torque
-dh/dt turns the satellite at a constant acceleration, so the inertial rate - which the running
gyros read - ramps by I^-1 h, and back when it spins down. A thruster firing instead steps the
rate within one frame. So the running gyros' readings are searched for sustained slopes (the
median of nine successive frame-to-frame differences ignores a single step), and each ramp is
then fitted to all running gyros at once: per gyro a level, a background slope, the ramp
(continuous piecewise-linear rate between t_start and t_end, averaged exactly over each
reading's interval), its gyroscopic companion (the running rotor's -w x h grows with the rotor
speed: the integral of the ramp) and a step at each firing in the stretch. The two times are
found by minimising the residual sum of squares over them (the rest is linear), their formal
errors from its curvature.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import median_filter
from scipy.optimize import minimize

from ...mission.constants import FRAME_TICKS, OBT_TICK_HZ

#: a sustained slope: the 9-frame median of the differences beyond this many of its sigmas
SLOPE_SIGMAS = 6.0
#: ... for at least this many frames
MIN_RAMP_FRAMES = 8
#: a frame-to-frame difference this many sigmas from the local slope is a step (firing)
STEP_SIGMAS = 8.0
#: ramps kept in a fit_ramp memo (a window sees at most a few de-storages)
RAMP_MEMO = 16


@dataclass(frozen=True)
class Ramp:
    """One spin-up or spin-down: start and end (OBT ticks, fractional) with formal errors (s),
    the frames holding them (OBT ticks of the frame starts), the rate change each gyro saw
    (rad/s, by gyro id) and the fit's reduced chi^2."""
    start_obt_ticks: float
    end_obt_ticks: float
    start_err_s: float
    end_err_s: float
    start_frame_obt_ticks: int
    end_frame_obt_ticks: int
    rate_change_rad_s: dict
    chi2_dof: float


@dataclass(frozen=True)
class DestorageTimes:
    """The four times of one de-storage (seed 8.3): spin-up and spin-down ramps; the running
    interval lies between ``spin_up.end`` and ``spin_down.start``."""
    gyro_id: int
    spin_up: Ramp
    spin_down: Ramp

    def intervals_obt_ticks(self):
        """The two spin intervals to exclude from calibrations, [start, end] in OBT ticks,
        widened to whole frames."""
        out = []
        for r in (self.spin_up, self.spin_down):
            out.append((int(r.start_frame_obt_ticks), int(r.end_frame_obt_ticks) + FRAME_TICKS))
        return out


def _antiderivatives(t, t1, t2):
    """Q(t) = integral of the unit ramp clip((t - t1)/(t2 - t1), 0, 1) and G(t) = integral of Q
    (t1, t2 scalars, or columns (m, 1) for m ramps at once)."""
    dur = np.maximum(t2 - t1, 1e-6)
    x = np.clip(t - t1, 0.0, dur)
    after = np.maximum(t - t2, 0.0)
    q = x * x / (2 * dur) + after
    g = x ** 3 / (6 * dur) + (dur / 2) * after + 0.5 * after ** 2
    return q, g


def ramp_regressors(a_s, b_s, t1, t2):
    """Means over each reading [a, b] of the unit ramp between t1 and t2 and of its integral
    (exact: differences of the antiderivatives); t1, t2 columns (m, 1): (m, n) each."""
    qa, ga = _antiderivatives(a_s, t1, t2)
    qb, gb = _antiderivatives(b_s, t1, t2)
    width = b_s - a_s
    return (qb - qa) / width, (gb - ga) / width


class RampChi2:
    """The weighted residual sum of squares of the ramp model over the running gyros (module
    docstring) as a function of the ramp's two times, by variable projection: the columns that
    do not depend on the times (level, slope, steps) are the same for every gyro (a gyro's
    weight scales its rows, not the column space), so they are projected out of the readings
    once; per pair of times only the two ramp columns are projected out and orthogonalised,
    and the readings' remainder taken. The same minimum as a least-squares solve of every
    gyro at every pair of times (equal to rounding) at a fraction of the cost, and for many
    pairs at once (the starting grid, the curvature's stencil)."""

    def __init__(self, a_s, b_s, fixed, ys, weights):
        self.n = len(a_s)
        self.ends = np.r_[a_s, b_s]                             # both ends of every reading
        self.width = b_s - a_s
        u, s, _ = np.linalg.svd(fixed, full_matrices=False)
        # the rank lstsq would see (its rcond=None cut)
        rank = int(np.sum(s > np.finfo(float).eps * max(fixed.shape) * s[0]))
        self.u = u[:, :rank]                                    # (n, k) orthonormal
        y = np.stack(ys)                                        # (g, n)
        self.y = y - (y @ self.u) @ self.u.T                    # readings less fixed columns
        self.w2 = np.asarray(weights, float) ** 2

    def one(self, t1: float, t2: float) -> float:
        """chi^2 at one pair of times (the simplex's calls: :meth:`__call__`'s arithmetic on
        vectors, without its batch overhead)."""
        if not t2 > t1 + 1.0:
            return 1e30
        q, g = _antiderivatives(self.ends, t1, t2)
        n = self.n
        r = (q[n:] - q[:n]) / self.width
        s = (g[n:] - g[:n]) / self.width
        size = np.sqrt(r @ r + s @ s)
        r = r - (r @ self.u) @ self.u.T
        s = s - (s @ self.u) @ self.u.T
        e1 = _unit_rows(r[None], size)[0]
        e2 = _unit_rows((s - (e1 @ s) * e1)[None], size)[0]
        e = self.y - np.outer(self.y @ e1, e1) - np.outer(self.y @ e2, e2)
        return float(np.einsum("gn,gn->g", e, e) @ self.w2)

    def __call__(self, t1, t2):
        """chi^2 at each pair of times (arrays of one shape; 1e30 where t2 <= t1 + 1 s)."""
        t1, t2 = np.broadcast_arrays(np.asarray(t1, float), np.asarray(t2, float))
        shape = t1.shape
        t1, t2 = t1.reshape(-1, 1), t2.reshape(-1, 1)
        q, g = _antiderivatives(self.ends, t1, t2)              # (m, 2n): ramp_regressors
        n = self.n
        rq = np.stack([(q[:, n:] - q[:, :n]) / self.width, (g[:, n:] - g[:, :n]) / self.width])
        size = np.sqrt(np.sum(rq * rq, axis=(0, 2)))
        rq -= (rq @ self.u) @ self.u.T                          # the fixed columns out
        # Gram-Schmidt of the two ramp columns; one that vanishes (a ramp outside the span is
        # collinear with level and slope) is left out, as lstsq's rank cut leaves it
        e1 = _unit_rows(rq[0], size)
        e2 = _unit_rows(rq[1] - np.sum(e1 * rq[1], axis=1)[:, None] * e1, size)
        # the remainder's sum of squares itself (|y|^2 - c1^2 - c2^2 would cancel)
        e = (self.y[None] - (e1 @ self.y.T)[:, :, None] * e1[:, None]
             - (e2 @ self.y.T)[:, :, None] * e2[:, None])     # (m, g, n)
        out = np.sum(e * e, axis=2) @ self.w2
        out[~(t2[:, 0] > t1[:, 0] + 1.0)] = 1e30
        return out.reshape(shape)


def _unit_rows(x, size, cut: float = 1e-10):
    """Rows of x scaled to unit length; rows shorter than ``cut`` x ``size`` (nothing left but
    rounding) set to zero."""
    norm = np.sqrt(np.sum(x * x, axis=1))
    keep = norm > cut * size
    return x * np.where(keep, 1.0 / np.where(keep, norm, 1.0), 0.0)[:, None]


def _candidate_ramps(ticks, series, sigmas, step_ticks):
    """Sustained slopes in the readings of the running gyros. Per gyro, runs of frames whose
    9-frame median difference is beyond ``SLOPE_SIGMAS`` and steady (the differences scatter
    about it as in normal data: a noise burst's medians are large too, and a ramp inside one
    gyro's burst is still seen, steady, in the others); the runs of all gyros merged. Each:
    (first difference index, stop, median slope per gyro with NaN for a gyro not steady
    there, strength)."""
    n = len(ticks) - 1
    slopes, diffs, scales, spans = [], [], [], []
    strength = np.zeros(n)
    for y, s in zip(series, sigmas):
        d = np.diff(y)
        d = np.where(np.diff(ticks) == step_ticks, d, 0.0)
        # quantised differences can have a zero MAD: then the gyro's noise as given
        sigma = 1.4826 * np.median(np.abs(d - np.median(d)))
        if not sigma > 0:
            sigma = np.sqrt(2.0) * s
        m = median_filter(d, size=9, mode="nearest")
        z2 = (m / (1.2533 * sigma / 3.0)) ** 2
        hot = z2 > SLOPE_SIGMAS ** 2
        edges = np.diff(np.r_[0, hot.astype(np.int8), 0])
        for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)):
            if b - a >= MIN_RAMP_FRAMES and _steady(d[a:b], sigma):
                spans.append((int(a), int(b)))
                strength[a:b] += z2[a:b]
        slopes.append(m)
        diffs.append(d)
        scales.append(sigma)
    spans.sort()
    merged: list[list[int]] = []
    for a, b in spans:
        if merged and a <= merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], b)
        else:
            merged.append([a, b])
    out = []
    for a, b in merged:
        vec = np.array([np.median(m[a:b]) if _steady(d[a:b], sg) else np.nan
                        for m, d, sg in zip(slopes, diffs, scales)])
        out.append((a, b, vec, float(strength[a:b].sum())))
    return out


def _steady(d, sigma):
    """Differences scattering about their median no more than normal data would."""
    return bool(1.4826 * np.median(np.abs(d - np.median(d))) < 3 * sigma)


def fit_ramp(ticks, series, sigmas, first, last, integration_s, *, margin=24,
             step_ticks=FRAME_TICKS, tick_hz=OBT_TICK_HZ, gyro_ids=None,
             memo: dict | None = None) -> Ramp:
    """Start and end of one rate ramp (a spin-up or spin-down, seed 8.3) fitted to the running
    gyros' readings around readings ``first``..``last`` (see the module docstring).

    ``memo``: ramps already fitted, by their inputs (the readings around the ramp, the noise
    levels, ...); the overlapping windows of a stream see the same de-storage two or three
    times, and a ramp fitted on the same numbers is the same ramp."""
    lo, hi = max(first - margin, 0), min(last + margin + 1, len(ticks))
    key = None
    if memo is not None:
        key = b"".join([np.asarray(ticks[lo:hi], np.int64).tobytes(),
                        *(np.asarray(y[lo:hi], float).tobytes() for y in series),
                        np.array([*sigmas, integration_s, tick_hz], float).tobytes(),
                        np.array([first - lo, last - lo, margin, step_ticks], np.int64).tobytes(),
                        repr(gyro_ids).encode()])
        if key in memo:
            return memo[key]
    ramp = _fit_ramp(ticks, series, sigmas, first, last, integration_s, lo, hi,
                     tick_hz=tick_hz, gyro_ids=gyro_ids)
    if memo is not None:
        memo[key] = ramp
        while len(memo) > RAMP_MEMO:
            memo.pop(next(iter(memo)))
    return ramp


def _fit_ramp(ticks, series, sigmas, first, last, integration_s, lo, hi, *, tick_hz,
              gyro_ids) -> Ramp:
    """:func:`fit_ramp` on the readings [lo, hi)."""
    tk = ticks[lo:hi]
    ref = int(tk[0])
    a = (tk - ref) / tick_hz
    b = a + integration_s
    mid = a - a[0]
    gids = list(range(len(series))) if gyro_ids is None else list(gyro_ids)
    # steps: frame-to-frame differences far from the local slope, in any gyro
    step_at: set[int] = set()
    for y, s in zip(series, sigmas):
        d = np.diff(y[lo:hi])
        local = median_filter(d, size=9, mode="nearest")
        jump = np.flatnonzero(np.abs(d - local) > STEP_SIGMAS * np.sqrt(2) * s) + 1
        step_at.update(int(j) for j in jump)
    steps = np.asarray(sorted(step_at), dtype=np.int64)
    n = hi - lo
    H = (np.arange(n)[:, None] >= steps[None, :]).astype(float) if len(steps) else np.zeros((n, 0))
    ys = [np.asarray(y[lo:hi], float) for y in series]
    ws = [1.0 / s for s in sigmas]

    def fits_at(t1, t2):
        """Each gyro's least-squares fit at the ramp's times (once, at the minimum)."""
        r, q = ramp_regressors(a, b, t1, t2)
        X = np.column_stack([np.ones(n), mid, r, q, H])
        total, fits = 0.0, []
        for y, w in zip(ys, ws):
            p, *_ = np.linalg.lstsq(X * w, y * w, rcond=None)
            res = (y - X @ p) * w
            total += float(res @ res)
            fits.append(p)
        return total, fits
    chi2 = RampChi2(a, b, np.column_stack([np.ones(n), mid, H]), ys, ws)
    t_start0 = (ticks[first] - ref) / tick_hz + 0.5 * integration_s
    t_end0 = (ticks[last] - ref) / tick_hz + 1.5 * integration_s
    # coarse grid around the run's ends (its first minimum, every point at once), then a
    # simplex
    grid = np.arange(-3.0, 3.01, 0.5) * integration_s
    c = chi2((t_start0 + grid)[:, None], (t_end0 + grid)[None, :]).ravel()
    c = np.where(np.isnan(c), np.inf, c)
    k = int(np.argmin(c))
    best = (t_start0 + grid[k // len(grid)], t_end0 + grid[k % len(grid)]) if c[k] < np.inf \
        else (t_start0, t_end0)
    res = minimize(lambda x: chi2.one(float(x[0]), float(x[1])), np.array(best), method="Nelder-Mead",
                   options={"xatol": 1e-3, "fatol": 1e-6, "maxiter": 400})
    t1, t2 = res.x
    if not t2 > t1 + 1.0:
        raise ValueError(f"no ramp of a second or more near readings {first}..{last}")
    c0, fits = fits_at(t1, t2)
    dof = max(len(ys) * (n - 4 - H.shape[1]) - 2, 1)
    chi2_dof = c0 / dof
    cov = ramp_covariance(chi2, t1, t2, max(chi2_dof, 1.0))
    # no positive curvature at any step: chi^2 is flat or rough there, and the times are known
    # no better than the reading they fall in (a uniform spread over its integration)
    e1, e2 = (float(np.sqrt(cov[0, 0])), float(np.sqrt(cov[1, 1]))) if cov is not None \
        else (integration_s / np.sqrt(12.0),) * 2
    start_ticks = ref + t1 * tick_hz
    end_ticks = ref + t2 * tick_hz

    def frame_of(x):
        k = np.searchsorted(tk, x, side="right") - 1
        return int(tk[np.clip(k, 0, n - 1)])
    change = {gid: float(p[2]) for gid, p in zip(gids, fits)}
    return Ramp(float(start_ticks), float(end_ticks), e1, e2, frame_of(start_ticks),
                frame_of(end_ticks), change, float(chi2_dof))


def ramp_covariance(chi2, t1: float, t2: float, scale: float,
                    steps_s=(0.05, 0.2, 0.5)) -> np.ndarray | None:
    """Covariance of a ramp's two times (s^2) from chi^2's curvature at its minimum by central
    differences (the 16 points at once): cov = 2 H^-1, times ``scale`` (chi^2 per dof). The
    simplex stops within 1e-3 s, where a small step can see a rough or saddle-shaped
    surface, so the step widens until the curvature is positive definite; None when it
    never is (a negative variance was published as a zero sigma before)."""
    x0 = np.array([t1, t2])
    for h in steps_s:
        eye = np.eye(2) * h
        points = np.array([[x0 + eye[i] + eye[j], x0 + eye[i] - eye[j], x0 - eye[i] + eye[j],
                            x0 - eye[i] - eye[j]] for i in range(2) for j in range(2)])
        f = chi2(points[..., 0], points[..., 1])
        hess = ((f[:, 0] - f[:, 1] - f[:, 2] + f[:, 3]) / (4 * h * h)).reshape(2, 2)
        if np.all(np.isfinite(hess)) and np.all(np.linalg.eigvalsh(0.5 * (hess + hess.T)) > 0):
            return 2 * np.linalg.inv(hess) * scale
    return None


def find_destorages(gyro_ids, ticks, readings, sigmas, integration_s, *, running_ids=None,
                    max_run_s: float = 4 * 3600.0, step_ticks: int = FRAME_TICKS,
                    tick_hz: float = OBT_TICK_HZ, memo: dict | None = None):
    """The four times of each de-storage (seed 8.3) of the idle gyros ``gyro_ids`` that the
    operations reports name for the searched span, from the running gyros' readings.

    Each spin-up is a ramp of the rates; its spin-down the opposite ramp (the same rotor, the
    same momentum: the running gyros' rate changes are the negatives of the spin-up's). Ramps
    are paired in time order with the next ramp whose rate changes point the other way
    (cosine < -0.9) within ``max_run_s``; the pairs go to the reported gyros in increasing id,
    the order in which the tests were made one after the other (assumption, as the
    simulator's schedule); when fewer pairs than reports are found, the pairs are returned
    with gyro id 0 (unidentified).

    Parameters
    ----------
    gyro_ids : sequence of int
        The idle gyros tested in the span (operations reports).
    ticks : (n,) int
        Common reading starts (OBT) of the running gyros over the span.
    readings : sequence of (n,) arrays
        Each running gyro's readings as rates, rad/s.
    sigmas : sequence of float
        Their noise levels, rad/s.
    memo : dict, optional
        Ramps fitted before, by their inputs (:func:`fit_ramp`), kept by the caller.

    Returns
    -------
    list of DestorageTimes
        One per pair found (fewer than reported when a test is not in the data).
    """
    ticks = np.asarray(ticks, np.int64)
    series = [np.asarray(y, float) for y in readings]
    if len(ticks) < 4 * MIN_RAMP_FRAMES:
        return []
    cands = _candidate_ramps(ticks, series, sigmas, step_ticks)
    pairs = []
    used: set[int] = set()
    for i, (_a, b, v, _) in enumerate(cands):
        if i in used:
            continue
        for j in range(i + 1, len(cands)):
            a2, b2, v2, _ = cands[j]
            if j in used or (ticks[a2] - ticks[b]) / tick_hz > max_run_s:
                continue
            both = np.isfinite(v) & np.isfinite(v2)      # gyros steady in both ramps
            if not both.any():
                continue
            a_, b_ = v[both], v2[both]
            cos = float(a_ @ b_ / max(np.linalg.norm(a_) * np.linalg.norm(b_), 1e-300))
            if cos < -0.9:
                pairs.append((i, j))
                used.update((i, j))
                break
    # the pairs go to the reported gyros in order only when each report has its pair; else
    # they are de-storages of an unidentified gyro (0), their intervals excluded all the same
    ids = sorted(gyro_ids) if len(pairs) == len(gyro_ids) else [0] * len(pairs)
    out = []
    for gyro_id, (i, j) in zip(ids, pairs):
        ramps = [fit_ramp(ticks, series, sigmas, cands[k][0] + 1, cands[k][1], integration_s,
                          step_ticks=step_ticks, tick_hz=tick_hz, gyro_ids=running_ids,
                          memo=memo)
                 for k in (i, j)]
        out.append(DestorageTimes(int(gyro_id), ramps[0], ramps[1]))
    return out


def find_destorage(gyro_id: int, ticks, readings, sigmas, integration_s, **kw):
    """The de-storage of one idle gyro in the span (see :func:`find_destorages`), or None."""
    found = find_destorages([gyro_id], ticks, readings, sigmas, integration_s,
                            running_ids=kw.pop("gyro_ids", None), **kw)
    return found[0] if found else None
