"""The torque node's table (per orbit: the main coefficients of Table 8.4 with their errors,
the moments, the rms residual, quality; with the truth the worst and rms error/sigma over the
determined terms), a figure of the main coefficients per orbit, and the mission trends:
Table 8.4 over the run (per term the weighted mean with its error, the line of
:func:`.effects.fit_trends` with day 800 as reference, the seed's value and, with the truth,
the simulator's mean over the same orbits), Figures 8.11-8.16 (solar terms as observed and
at 1 AU, magnetic moments, the remaining z terms with the x constant, the y constant over the
run and by alternate orbits), each with its formal error bars, from /hipcal/torque/calibration
(latest revisions), and the additional gyros' offsets of the constants with their induced
torques (section 8.6)."""
from __future__ import annotations

import numpy as np

from ...mission.constants import ARCSEC_RAD, MAS_RAD
from ...mission.geometry import sun_geocentric_m
from ...mission.torques import inertia_from_ratios
from ...report.registry import Skip, Table, figure, table
from ...report.style import day, day_axis, legend, new_axes
from ...topics import ORBIT_EVENTS, TORQUE_CALIBRATION
from ..gyro.accuracy import latest, truth_orbits
from .effects import fit_trends, gyro_induced_torque_unm
from .fit import EXTRA_Z_TERMS, SOLAR_TERMS, TorqueConfig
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


#: seed Table 8.4: coefficient at day 800 (mas/s^2) and derivative (mas/s^2/yr)
SEED_TABLE_8_4 = {
    "x:sin1": (-2.28005, -0.00980), "x:sin2": (0.59429, -0.00895), "x:sin4": (-0.20310, -0.00028),
    "x:sin5": (0.09826, -0.00230), "x:sin7": (-0.01112, 0.00039), "x:sin8": (0.00375, -0.00025),
    "x:sin10": (0.01143, 0.00218), "x:sin11": (0.00271, 0.00074),
    "y:cos1": (-2.16908, 0.01662), "y:cos2": (-0.64572, -0.00968), "y:cos4": (-0.17513, 0.00319),
    "y:cos5": (-0.09407, -0.00099), "y:cos7": (0.00948, 0.00152), "y:cos8": (-0.00562, 0.0),
    "y:cos10": (0.01117, 0.00020), "y:cos11": (0.00205, 0.00036),
    "z:sin3": (-0.77013, 0.00261), "z:sin6": (-0.12250, 0.00337), "z:sin9": (-0.02593, 0.00049),
    "z:sin12": (-0.01035, 0.00106)}
TREND_TERMS = tuple(SOLAR_TERMS) + ("x:const", "y:const", "z:const") + tuple(EXTRA_Z_TERMS)


def term_series(cals, term: str) -> tuple[np.ndarray, np.ndarray]:
    """(values, sigmas) of one term over the calibrations, rad/s^2 (NaN where absent)."""
    v, e = [], []
    for c in cals:
        names = list(c.term)
        k = names.index(term) if term in names else None
        v.append(float(c.value_rad_s2[k]) if k is not None else np.nan)
        e.append(float(c.sigma_rad_s2[k]) if k is not None else np.nan)
    return np.array(v), np.array(e)


def weighted_mean(values, sigmas) -> tuple[float, float, float, int]:
    """Inverse-variance mean over the orbits of one coefficient, its formal error (scaled by
    sqrt(chi2/dof) when the orbits scatter more than their errors say) and chi2/dof, n."""
    v, s = np.asarray(values, float), np.asarray(sigmas, float)
    ok = np.isfinite(v) & np.isfinite(s) & (s > 0)
    n = int(ok.sum())
    if n == 0:
        return np.nan, np.nan, np.nan, 0
    w = 1.0 / s[ok] ** 2
    mean = float(np.sum(w * v[ok]) / np.sum(w))
    chi2 = float(np.sum(w * (v[ok] - mean) ** 2) / max(n - 1, 1)) if n > 1 else np.nan
    sigma = float(np.sqrt(1.0 / np.sum(w) * max(chi2 if np.isfinite(chi2) else 1.0, 1.0)))
    return mean, sigma, chi2, n


def _truth_series(data, truth, cals, term) -> np.ndarray | None:
    if truth is None or truth.torques is None or term not in truth.torques.term:
        return None
    numbers = truth_orbits(data.get(ORBIT_EVENTS, []), truth)
    orbits = list(truth.torques.orbit)
    return np.array([truth.torques.value(numbers[int(c.orbit)], term)
                     if numbers.get(int(c.orbit)) in orbits else np.nan for c in cals])


@table("torque_trends", topics=[TORQUE_CALIBRATION], optional=[ORBIT_EVENTS],
       title="Torque terms over the run, the layout of Table 8.4 (mas/s², solar terms at 1 AU)")
def torque_trends(data, truth) -> Table:
    """Per term of Table 8.4 (and the constants and the remaining z terms): the weighted mean
    over the run's orbits ± its error (scaled by √(χ²/dof) when above 1) and χ²/dof; the
    line through the orbits with day 800 as reference (seed: "fitted to a linear function of
    time with day 800 as reference point") — value and derivative per year, meaningful only
    over a run of months; the seed's Table 8.4 value; with the truth the simulator's mean
    over the same orbits and (mean − truth)/σ."""
    cals = calibrations(data)
    days = day(np.array([c.stamp_utc_s for c in cals]))
    rows: list[tuple[str, ...]] = []
    values: list[tuple] = []
    for term in TREND_TERMS:
        v, e = term_series(cals, term)
        mean, sigma, chi2, n = weighted_mean(v, e)
        line = fit_trends(days, v[:, None], e[:, None], [term])[0]
        tr = _truth_series(data, truth, cals, term)
        ok = np.isfinite(v) & np.isfinite(e)
        t_mean = float(np.nanmean(tr[ok])) if tr is not None and ok.any() else np.nan
        z = (mean - t_mean) / sigma if np.isfinite(t_mean) and sigma > 0 else np.nan
        seed = SEED_TABLE_8_4.get(term, (np.nan, np.nan))
        m = 1.0 / MAS_RAD
        values.append((term, mean * m, sigma * m, chi2, n, line.value * m, line.sigma_value * m,
                       line.derivative_per_year * m, line.sigma_derivative_per_year * m,
                       seed[0], seed[1], t_mean * m, z))
        rows.append((term, f"{mean * m:.5f} ± {sigma * m:.5f}", f"{chi2:.2f}", str(n),
                     f"{line.value * m:.4f} ± {line.sigma_value * m:.4f}",
                     f"{line.derivative_per_year * m:.4f} ± "
                     f"{line.sigma_derivative_per_year * m:.4f}",
                     f"{seed[0]:.5f}" if np.isfinite(seed[0]) else "",
                     f"{t_mean * m:.5f}" if np.isfinite(t_mean) else "",
                     f"{z:.2f}" if np.isfinite(z) else ""))
    return Table(("term", "mean ± σ", "χ²/dof", "orbits", "day 800", "per year",
                  "seed Table 8.4", "truth mean", "z"), rows, values,
                 note="the line's derivative needs a run of months (Table 8.4: the mission); "
                 "over days it extrapolates to day 800 with errors to match")


def _errorbars(ax, x, cals, term, scale=None, label=None, truth_values=None, **kw):
    v, e = term_series(cals, term)
    if scale is not None:
        v, e = v * scale, e * scale
    ok = np.isfinite(v)
    ax.errorbar(x[ok], v[ok] / MAS_RAD, yerr=e[ok] / MAS_RAD, fmt=kw.pop("fmt", "o"), ms=3,
                lw=1, capsize=2, label=label or term, **kw)
    if truth_values is not None:
        t = truth_values * (scale if scale is not None else 1.0)
        ax.plot(x[ok], t[ok] / MAS_RAD, "x", color="0.25")
    return int(ok.sum())


def _sun_distance_au(cals) -> np.ndarray:
    """Earth-Sun distance at each calibration's stamp (its last frame), AU."""
    _, d = sun_geocentric_m(np.array([c.stamp_utc_s for c in cals]))
    return np.asarray(d, float)


def _term_panels(fig, data, truth, groups, scale_by_distance: bool = False) -> dict:
    """One panel per group of terms against day, each term per orbit ±1σ (mas/s²) with the
    truth's crosses; ``scale_by_distance``: the published 1-AU values times 1/d²."""
    cals = calibrations(data)
    x = day(np.array([c.stamp_utc_s for c in cals]))
    scale = 1.0 / _sun_distance_au(cals) ** 2 if scale_by_distance else None
    axes = new_axes(fig, len(groups))
    out = {}
    for ax, group in zip(axes, groups):
        for term in group:
            out[term] = _errorbars(ax, x, cals, term, scale,
                                   truth_values=_truth_series(data, truth, cals, term))
        ax.set_ylabel("mas/s²")
        legend(ax)
    day_axis(axes[-1])
    return out


def _solar(fig, data, truth, observed: bool):
    return _term_panels(fig, data, truth, (("x:sin1",), ("y:cos1",), ("z:sin3",)),
                        scale_by_distance=observed)


@figure("torque_solar_observed", topics=[TORQUE_CALIBRATION], optional=[ORBIT_EVENTS],
        title="Primary solar radiation torque terms as observed (seed Figure 8.11)",
        size_in=(10, 7.5))
def solar_observed(fig, data, truth):
    """x sin Ω, y cos Ω, z sin 3Ω per orbit as the accelerations show them, i.e. the
    published 1-AU values times 1/d² (d at the orbit's end), ±1σ; truth crosses."""
    return _solar(fig, data, truth, observed=True)


@figure("torque_solar_1au", topics=[TORQUE_CALIBRATION], optional=[ORBIT_EVENTS],
        title="Primary solar radiation torque terms at 1 AU (seed Figure 8.12)",
        size_in=(10, 7.5))
def solar_1au(fig, data, truth):
    """The same terms corrected for the Earth-Sun distance (as published), ±1σ."""
    return _solar(fig, data, truth, observed=False)


@figure("torque_magnetic_moments", topics=[TORQUE_CALIBRATION], optional=[ORBIT_EVENTS],
        title="Magnetic moments of the satellite (seed Figure 8.13)", size_in=(10, 7.5))
def magnetic_moments(fig, data, truth):
    """y and z magnetic moments and the extra z moment in eclipse per orbit (A m²), ±1σ;
    undetermined ones (the x moment; the eclipse moment without enough eclipse) left out;
    truth lines."""
    cals = calibrations(data)
    x = day(np.array([c.stamp_utc_s for c in cals]))
    axes = new_axes(fig, 3)
    series = {
        "m_y": ([c.magnetic_moment_am2[1] for c in cals],
                [c.sigma_magnetic_moment_am2[1] for c in cals]),
        "m_z": ([c.magnetic_moment_am2[2] for c in cals],
                [c.sigma_magnetic_moment_am2[2] for c in cals]),
        "m_z eclipse": ([c.eclipse_magnetic_moment_z_am2 for c in cals],
                        [c.sigma_eclipse_magnetic_moment_z_am2 for c in cals])}
    tr = None
    if truth is not None and truth.torques is not None:
        t = truth.torques
        tr = {"m_y": t.magnetic_moment_am2[1], "m_z": t.magnetic_moment_am2[2],
              "m_z eclipse": t.eclipse_magnetic_moment_z_am2}
    out = {}
    for ax, (name, (v_list, e_list)) in zip(axes, series.items()):
        v, e = np.array(v_list, float), np.array(e_list, float)
        ok = np.isfinite(v)
        ax.errorbar(x[ok], v[ok], yerr=e[ok], fmt="o", ms=3, lw=1, capsize=2, label=name)
        if tr is not None:
            ax.axhline(tr[name], color="0.25", lw=0.8, ls="--", label="truth")
        ax.set_ylabel("A m²")
        legend(ax)
        out[name] = int(ok.sum())
    day_axis(axes[-1])
    return out


@figure("torque_remaining_z", topics=[TORQUE_CALIBRATION], optional=[ORBIT_EVENTS],
        title="The remaining z coefficients and the x constant (seed Figure 8.14)",
        size_in=(10, 7.5))
def remaining_z(fig, data, truth):
    """z cos Ω, z sin Ω with the x constant (the seed's three: a magnetic-field
    distortion?), and z cos 2Ω, z sin 2Ω (the 28-day ones), mas/s², ±1σ; truth crosses."""
    return _term_panels(fig, data, truth,
                        (("z:cos1", "z:sin1"), ("x:const",), ("z:cos2", "z:sin2")))


@figure("torque_y_constant", topics=[TORQUE_CALIBRATION], optional=[ORBIT_EVENTS],
        title="The y constant over the run (seed Figure 8.15)", size_in=(10, 5))
def y_constant(fig, data, truth):
    """The y-axis constant per orbit (mas/s², ±1σ): the seed's exponential decrease and
    57-day modulation show over months; truth crosses."""
    return _term_panels(fig, data, truth, (("y:const",),))


@figure("torque_y_constant_alternate", topics=[TORQUE_CALIBRATION], optional=[ORBIT_EVENTS],
        title="The y constant by alternate orbits (seed Figure 8.16)", size_in=(10, 5))
def y_constant_alternate(fig, data, truth):
    """The y constant against orbit number, even orbits crosses and odd orbits open squares,
    each set connected (seed: alternate orbits, 40° apart in the longitude of perigee
    rather than 160°, are correlated when the perigee is low), ±1σ."""
    cals = calibrations(data)
    orbit = np.array([int(c.orbit) for c in cals])
    v, e = term_series(cals, "y:const")
    ax = new_axes(fig, 1)[0]
    out = {}
    for parity, fmt, name in ((0, "x-", "even orbits"), (1, "s-", "odd orbits")):
        sel = (orbit % 2 == parity) & np.isfinite(v)
        ax.errorbar(orbit[sel], v[sel] / MAS_RAD, yerr=e[sel] / MAS_RAD, fmt=fmt, ms=5, lw=1,
                    capsize=2, mfc="none" if parity else None, label=name)
        out[name] = int(sel.sum())
    ax.set_xlabel("orbit")
    ax.set_ylabel("mas/s²")
    legend(ax)
    return out


#: seed 8.6: gyro 4's offsets of the x and y constants (mas/s^2) and induced torque (uN m)
SEED_GYRO_4 = ((2.200, 3.305), (-5.70, -9.45))


@table("torque_gyro_induced", topics=[TORQUE_CALIBRATION],
       title="Additional gyros: offsets of the constants and induced torques (seed 8.6)")
def gyro_induced(data, truth) -> Table:
    """Per orbit with an additional gyro's run (a de-storage found by the gyro node, or a gyro
    switched on or off by the operations reports): the x and y constants' offsets while it
    runs (terms ``x:gyroN``, ``y:gyroN``, mas/s² ± σ) and the induced torque
    -offset · I_aa (µN m, :func:`.effects.gyro_induced_torque_unm`) with the orbit's tensor
    (its published ratios scaled to the default fixed Ixx); per gyro the weighted mean over
    the orbits; the seed's gyro 4 (2.200, 3.305 mas/s² -> -5.70, -9.45 µN m) beside it; no rows (the
    note says so) when no additional gyro ran in an orbit with numbers. The torques' errors are the offsets' times I_aa (the ratios' share is below 1e-3 of it)."""
    ixx = float(TorqueConfig().ixx_kg_m2)
    per_gyro: dict[str, list] = {}
    rows: list[tuple[str, ...]] = []
    values: list[tuple] = []

    def add(label, gyro, off, s_off, tensor):
        torque = gyro_induced_torque_unm(off, tensor)
        s_torque = np.abs(gyro_induced_torque_unm(s_off, tensor))
        seed = SEED_GYRO_4 if gyro == "4" else ((np.nan, np.nan), (np.nan, np.nan))
        m = 1.0 / MAS_RAD
        values.append((label, gyro, *(off * m), *(s_off * m), *torque, *s_torque,
                       *seed[0], *seed[1]))
        rows.append((label, gyro, *[f"{a * m:.3f} ± {b * m:.3f}" for a, b in zip(off, s_off)],
                     *[f"{a:.2f} ± {b:.2f}" for a, b in zip(torque, s_torque)],
                     " / ".join(f"{v:.3f}" for v in seed[0]) if gyro == "4" else "",
                     " / ".join(f"{v:.2f}" for v in seed[1]) if gyro == "4" else ""))

    for c in calibrations(data):
        names = list(c.term)
        gyros = [t[6:] for t in names if t.startswith("x:gyro") and f"y:{t[2:]}" in names]
        if not gyros:
            continue
        tensor = inertia_from_ratios(np.asarray(c.inertia_ratio, float), ixx)
        if not np.all(np.isfinite(np.diag(tensor))):
            continue
        for g in gyros:
            k = [names.index(f"{a}:gyro{g}") for a in "xy"]
            off = np.asarray(c.value_rad_s2, float)[k]
            s_off = np.asarray(c.sigma_rad_s2, float)[k]
            if not np.all(np.isfinite(off)):
                continue
            per_gyro.setdefault(g, []).append((off, s_off, tensor))
            add(str(int(c.orbit)), g, off, s_off, tensor)
    for g, items in sorted(per_gyro.items()):
        off = np.array([i[0] for i in items])
        s_off = np.array([i[1] for i in items])
        mean = np.array([weighted_mean(off[:, a], s_off[:, a])[:2] for a in range(2)])
        tensor = np.mean([i[2] for i in items], axis=0)
        add(f"mean of {len(items)}", g, mean[:, 0], mean[:, 1], tensor)
    note = ("induced torque = -offset × I_aa (Ixx fixed at "
            f"{ixx:g} kg m², Iyy from the ratios); the seed's Table 7.2 nominal values "
            "for gyro 4 are -5.52 and -9.01 µN m")
    if not values:
        note = "no additional gyro ran in an orbit with numbers; " + note
    return Table(("orbit", "gyro", "x offset mas/s²", "y offset mas/s²", "x torque µN m",
                  "y torque µN m", "seed offsets", "seed torques"), rows, values, note=note)


@table("torque_hits", topics=[TORQUE_CALIBRATION],
       title="Impulsive hits found and cut from the fits (seed 8.6)")
def impulsive_hits(data, truth) -> Table:
    """Every impulsive hit of the orbits' latest calibrations (TorqueCalibration
    ``hit_utc_s``, ``hit_jump_rad_s``, ``sigma_hit_jump_rad_s``): orbit, mission day, the
    rate jump per axis and its size in arcsec/s with errors; the seed's two major hits were of
    ~2 arcsec/s, 10-15 smaller ones over the mission. No rows (the note says so) without one."""
    rows: list[tuple[str, ...]] = []
    values: list[tuple] = []
    for c in calibrations(data):
        t = np.asarray(c.hit_utc_s, float)
        jump = np.asarray(c.hit_jump_rad_s, float).reshape(-1, 3) / ARCSEC_RAD
        sigma = np.asarray(c.sigma_hit_jump_rad_s, float).reshape(-1, 3) / ARCSEC_RAD
        for k in range(t.size):
            size = float(np.linalg.norm(jump[k]))
            s_size = float(np.linalg.norm(jump[k] * sigma[k]) / size) if size > 0 else np.nan
            values.append((int(c.orbit), t[k], *jump[k], *sigma[k], size, s_size))
            rows.append((str(int(c.orbit)), f"{day(np.array([t[k]]))[0]:.4f}",
                         *[f"{a:+.3f} ± {b:.3f}" for a, b in zip(jump[k], sigma[k])],
                         f"{size:.3f} ± {s_size:.3f}"))
    note = "" if rows else "no impulsive hit found in the orbits with numbers"
    return Table(("orbit", "mission day", "x jump ″/s", "y jump ″/s", "z jump ″/s", "size ″/s"),
                 rows, values, note=note)
