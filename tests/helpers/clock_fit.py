"""Clock solutions fitted honestly, for tests of what consumes them before the clock node
exists: per orbit (apogee to apogee of the orbit events), a least-squares cubic spline of
tt_s - obt_s over the calibrated formats of the timetag node's corrected time, knots at
data quantiles (every ~3 h), the noise level from the fit's own residuals, and the
covariance from the normal matrix (as tests/unit/test_clock_model.py builds one). Unlike
helpers/clock_solutions.py (synthetic offsets, uniform knots), it fits a bag's own corrected
time, whose station passes leave holes that uniform knots would fall into."""
import numpy as np
from scipy.interpolate import BSpline, make_lsq_spline

from helpers.clock_solutions import upper_band
from hipcal_ros.blocks import ClockSolution, stamp_ns
from hipcal_ros.clock_model import rate
from hipcal_ros.mission.constants import OBT_TICK_HZ

DEGREE = 3
KNOT_SPACING_S = 3 * 3600.0


def fit_orbit(orbit: int, obt_ticks: np.ndarray, tt_s: np.ndarray, utc_end_s: float,
              breaks=()):
    """One orbit's ClockSolution from (obt_ticks, tt_s) of its calibrated formats; a break
    (OBT s) is a knot of multiplicity degree + 1, its size the fit's step there."""
    order = np.argsort(obt_ticks)
    obt_ticks, tt_s = obt_ticks[order], tt_s[order]
    x = obt_ticks / OBT_TICK_HZ
    y = tt_s - x
    n_interior = max(0, int((x[-1] - x[0]) // KNOT_SPACING_S))
    interior = np.quantile(x, np.linspace(0, 1, n_interior + 2)[1:-1]) if n_interior else []
    breaks = np.asarray(breaks, float)
    if breaks.size:     # two cubics either side of the break (no knot crowding it)
        interior = []
    knots = np.r_[[x[0]] * (DEGREE + 1), np.sort(np.r_[interior, np.repeat(breaks, DEGREE + 1)]),
                  [x[-1]] * (DEGREE + 1)]
    spline = make_lsq_spline(x, y, knots, DEGREE)
    residual = y - spline(x)
    sigma = float(np.sqrt(np.sum(residual ** 2) / max(1, x.size - spline.c.size)))
    design = BSpline.design_matrix(x, knots, DEGREE).toarray()
    normal = design.T @ design / sigma ** 2
    sol = ClockSolution(
        stamp_utc_ns=stamp_ns(utc_end_s), orbit=orbit, obt_start_ticks=int(obt_ticks[0]),
        obt_end_ticks=int(obt_ticks[-1]), model="spline", degree=DEGREE, knots_obt_s=knots,
        coefficients=spline.c, coefficient_sigma_s=np.sqrt(np.diag(np.linalg.inv(normal))),
        information_band=upper_band(normal, DEGREE).ravel(), mean_rate=0.0, min_rate=0.0,
        max_rate=0.0, rms_residual_s=float(np.sqrt(np.mean(residual ** 2))), n_used=x.size,
        n_rejected=0, revision=0, break_obt_s=breaks,
        break_size_s=np.array([spline(b) - spline(np.nextafter(b, -np.inf)) for b in breaks]))
    r = rate(sol, np.linspace(x[0], x[-1], 500))
    import dataclasses
    return dataclasses.replace(sol, mean_rate=float(np.mean(r)), min_rate=float(r.min()),
                               max_rate=float(r.max()))


def fit_solutions(corrected_blocks, apogees, min_tags: int = 200, break_in_orbit=None):
    """ClockSolutions of every orbit between consecutive apogees ((orbit, utc_s) of the
    orbit events) with enough calibrated tags; ``break_in_orbit``: that orbit's fit gets a
    break at the median OBT of its tags."""
    fc = np.concatenate([b.format_counter for b in corrected_blocks])
    obt = np.concatenate([b.obt_ticks for b in corrected_blocks])
    tt = np.concatenate([b.tt_s for b in corrected_blocks])
    utc = np.concatenate([b.utc_emit_s for b in corrected_blocks])
    flags = np.concatenate([b.flags for b in corrected_blocks])
    _, first = np.unique(fc[::-1], return_index=True)     # latest copy of each format
    keep = (fc.size - 1 - first)
    obt, tt, utc, flags = obt[keep], tt[keep], utc[keep], flags[keep]
    good = flags == 0
    out = []
    apogees = sorted(apogees, key=lambda a: a[1])
    # the partial orbits before the first and after the last apogee count too
    apogees = ([(apogees[0][0] - 1, -np.inf)] + list(apogees) + [(0, np.inf)]) if apogees else []
    for (orbit, a), (_, b) in zip(apogees[:-1], apogees[1:]):
        m = good & (utc >= a) & (utc < b)
        if m.sum() >= min_tags:
            x = obt[m] / OBT_TICK_HZ
            brk = [float(np.median(x))] if orbit == break_in_orbit else []
            out.append(fit_orbit(int(orbit), obt[m], tt[m], min(b, utc[m].max()), brk))
    return out
