"""The torque node's table (per orbit: the main coefficients of Table 8.4 with their errors,
the moments, the rms residual, quality; with the truth the worst and rms error/sigma over the
determined terms) and a figure of the main coefficients per orbit, from
/hipcal/torque/calibration (latest revisions). The mission trends of Table 8.4 (a line per
coefficient, day 800 as reference: :func:`.effects.fit_trends`) are not drawn yet."""
from __future__ import annotations

import numpy as np

from ...mission.constants import MAS_RAD
from ...report.registry import Skip, Table, figure, table
from ...report.style import day, day_axis, legend, new_axes
from ...topics import ORBIT_EVENTS, TORQUE_CALIBRATION
from ..gyro.accuracy import latest, truth_orbits
from .panels import quality_text

MAIN = ("x:sin1", "y:cos1", "z:sin3", "x:const", "y:const", "z:const")


def calibrations(data) -> list:
    """The latest revision per orbit of the calibrations with numbers."""
    best = latest(data[TORQUE_CALIBRATION], lambda m: m.orbit)
    out = [c for _, c in sorted(best.items()) if np.isfinite(np.asarray(c.value_rad_s2)).any()]
    if not out:
        raise Skip("no torque calibration with numbers (every orbit too short)")
    return out


def z_scores(data, truth, c) -> np.ndarray | None:
    """(estimate - truth) / sigma of each determined term the truth has (None: no truth)."""
    if truth is None or truth.torques is None:
        return None
    numbers = truth_orbits(data.get(ORBIT_EVENTS, []), truth)
    orbit = numbers.get(int(c.orbit))
    tr = truth.torques
    if orbit is None or orbit not in list(tr.orbit):
        return None
    z = []
    for t, v, s in zip(list(c.term), c.value_rad_s2, c.sigma_rad_s2):
        if t in tr.term and np.isfinite(v):
            z.append((v - tr.value(orbit, t)) / s)
    return np.array(z)


@table("torque_table", topics=[TORQUE_CALIBRATION], optional=[ORBIT_EVENTS],
       title="Torque calibrations per orbit (latest revision; mas/s², solar terms at 1 AU)")
def torque_table(data, truth) -> Table:
    """One row per orbit with numbers: the main Table 8.4 coefficients and their errors, the
    y and z magnetic moments, the rms residual, frames used, quality; with the truth the
    largest |error/sigma| and its rms over the determined terms."""
    rows: list[tuple[str, ...]] = []
    values: list[tuple] = []
    for c in calibrations(data):
        terms = list(c.term)
        main = [(float(c.value_rad_s2[terms.index(t)]) / MAS_RAD,
                 float(c.sigma_rad_s2[terms.index(t)]) / MAS_RAD) for t in MAIN]
        z = z_scores(data, truth, c)
        zmax = float(np.nanmax(np.abs(z))) if z is not None and z.size else np.nan
        zrms = float(np.sqrt(np.nanmean(z ** 2))) if z is not None and z.size else np.nan
        v = (int(c.orbit), *main, float(c.magnetic_moment_am2[1]), float(c.magnetic_moment_am2[2]),
             float(c.rms_residual_rad_s2) / MAS_RAD, int(c.n_used), zmax, zrms,
             quality_text(int(c.quality)))
        values.append(v)
        rows.append((str(v[0]), *[f"{a:.3f} ± {b:.3f}" for a, b in main], f"{v[7]:.3f}",
                     f"{v[8]:.3f}", f"{v[9]:.3f}", str(v[10]), f"{zmax:.2f}", f"{zrms:.2f}",
                     str(v[13])))
    return Table(("orbit", *MAIN, "m_y A m²", "m_z A m²", "rms res", "used", "max |z|",
                  "rms z", "quality"), rows, values)


@figure("torque_coefficients", topics=[TORQUE_CALIBRATION], optional=[ORBIT_EVENTS],
        title="Main torque coefficients per orbit (cf. seed Figures 8.11-8.12)",
        size_in=(10, 7.5))
def coefficients(fig, data, truth):
    """x sin Ω, y cos Ω, z sin 3Ω (at 1 AU) and the three constants (mas/s²) per orbit with
    ±1σ, at the end of each orbit; with the truth, the simulator's values (crosses)."""
    cals = calibrations(data)
    axes = new_axes(fig, 2)
    x = day(np.array([c.stamp_utc_s for c in cals]))
    numbers = truth_orbits(data.get(ORBIT_EVENTS, []), truth) if truth is not None else {}
    plotted = {}
    for ax, group in zip(axes, (MAIN[:3], MAIN[3:])):
        for t in group:
            k = [list(c.term).index(t) for c in cals]
            v = np.array([c.value_rad_s2[j] for c, j in zip(cals, k)]) / MAS_RAD
            e = np.array([c.sigma_rad_s2[j] for c, j in zip(cals, k)]) / MAS_RAD
            ax.errorbar(x, v, yerr=e, fmt="o-", ms=3, lw=1, label=t)
            if truth is not None and truth.torques is not None:
                tr = [truth.torques.value(numbers[int(c.orbit)], t)
                      if numbers.get(int(c.orbit)) in list(truth.torques.orbit) else np.nan
                      for c in cals]
                ax.plot(x, np.array(tr) / MAS_RAD, "x", color="0.25")
            plotted[t] = len(cals)
        ax.set_ylabel("mas/s²")
        legend(ax)
    day_axis(axes[-1])
    return plotted
