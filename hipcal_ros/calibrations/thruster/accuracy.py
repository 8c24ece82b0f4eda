"""The thruster node's accuracy check of :mod:`hipcal_ros.accuracy` (``hipcal demo``, bench,
reports): the latest revision of each nominal window (quality 0: full length, every thruster
determined) against the simulator's daily thruster truth averaged over the window's days, and
the firings' measured changes against the changes predicted for them. Never used by the
pipeline itself."""
from __future__ import annotations

import numpy as np

from ...accuracy import check
from ...mission.timescales import mission_day
from ...topics import THRUSTER_CALIBRATION, THRUSTER_FIRINGS
from .report import latest, stamp_s
from .stage import ThrusterConfig

#: an orbit, days (for the window's start from its end and its number of orbits)
ORBIT_DAYS = 0.444


def truth_over(t, lo_day: float, hi_day: float) -> dict:
    """The truth's daily rows over [lo_day, hi_day] averaged (the calibration drifts
    slowly: 5 % of a unit in zero point over months)."""
    sel = (t.mission_day >= np.floor(lo_day)) & (t.mission_day <= np.floor(hi_day))
    if not sel.any():
        sel = np.zeros(len(t.mission_day), bool)
        sel[int(np.clip(np.searchsorted(t.mission_day, np.floor(hi_day)), 0,
                        len(t.mission_day) - 1))] = True
    return {"zero_point_units": t.zero_point_units[sel].mean(axis=0),
            "gain_rad_s_per_unit": t.gain_rad_s_per_unit[sel].mean(axis=0),
            "noise_rad_s": float(np.mean(t.noise_rad_s[sel]))}


def window_errors(cals, t) -> dict[str, np.ndarray]:
    """Per nominal window: zero point error (units) and in sigmas, gain relative error,
    cross-coupling error (4 per window), (6,) each row."""
    out: dict[str, list] = {"dzp": [], "zzp": [], "dgain": [], "zgain": [], "dcc": []}
    for c in cals:
        if int(c.quality) != 0:
            continue
        end = float(mission_day(stamp_s(c)))
        lo = end - (int(c.last_orbit) - int(c.first_orbit) + 1) * ORBIT_DAYS
        tr = truth_over(t, lo, end)
        zp = np.asarray(c.zero_point_units, float)
        g = np.asarray(c.gain_rad_s_per_unit, float)
        out["dzp"].append(zp - tr["zero_point_units"])
        out["zzp"].append((zp - tr["zero_point_units"]) / np.asarray(c.sigma_zero_point_units))
        out["dgain"].append(g / tr["gain_rad_s_per_unit"] - 1)
        out["zgain"].append((g - tr["gain_rad_s_per_unit"])
                            / np.asarray(c.sigma_gain_rad_s_per_unit))
        out["dcc"].append(np.r_[np.asarray(c.cross_coupling_plus_z) - t.cross_coupling_plus_z,
                                np.asarray(c.cross_coupling_minus_z) - t.cross_coupling_minus_z])
    return {k: np.array(v) for k, v in out.items()}


def prediction_rms(firings) -> tuple[float, int, float]:
    """Over usable firings, measured - predicted change on the thruster's own axis: its rms,
    rad/s, the number of firings and the rms of it normalised by
    sqrt(sigma_measured^2 + sigma_predicted^2) (1 for honest errors; NaN where no firing
    carries a prediction sigma)."""
    from .inputs import THRUSTER_AXIS
    d, z = [], []
    for b in firings:
        thr = np.asarray(b.thruster, int)
        ok = (np.asarray(b.flags) == 0) & (np.asarray(b.on_time_units) > 0) & (thr < 6)
        if not ok.any():
            continue
        m = np.column_stack([b.dwx_rad_s, b.dwy_rad_s, b.dwz_rad_s])[ok]
        p = np.column_stack([b.predicted_dwx_rad_s, b.predicted_dwy_rad_s,
                             b.predicted_dwz_rad_s])[ok]
        i, a = np.arange(ok.sum()), THRUSTER_AXIS[thr[ok]]
        sm = np.asarray(b.sigma_dw_rad_s, float).reshape(-1, 3)[ok][i, a]
        sp = np.asarray(b.sigma_predicted_dw_rad_s, float).reshape(-1, 3)[ok][i, a]
        d.append(m[i, a] - p[i, a])
        z.append(np.where(sp > 0, d[-1] / np.sqrt(sm**2 + sp**2), np.nan))
    v = np.concatenate(d) if d else np.zeros(0)
    zz = np.concatenate(z) if z else np.zeros(0)
    fin = np.isfinite(v)
    v, zz = v[fin], zz[fin]
    zz = zz[np.isfinite(zz)]
    return ((float(np.sqrt(np.mean(v**2))) if v.size else float("nan")), int(v.size),
            float(np.sqrt(np.mean(zz**2))) if zz.size else float("nan"))


def measurement_errors(firings, t) -> np.ndarray:
    """Rms per thruster (6,) of the measured - true change on its own axis over the usable
    firings of the solutions (true: the truth's firings of the frame summed), the 5-sigma
    outliers of the robust scatter left out as the fit leaves them out; NaN without firings."""
    from .inputs import THRUSTER_AXIS
    if not len(t.firing_obt_ticks):
        return np.full(6, np.nan)
    frames, inverse = np.unique(t.firing_obt_ticks, return_inverse=True)
    true = np.zeros((len(frames), 3))
    np.add.at(true, inverse, t.firing_dw_rad_s)
    err: list[list[float]] = [[] for _ in range(6)]
    for b in firings:
        thr = np.asarray(b.thruster, int)
        obt = np.asarray(b.obt_ticks, np.int64)
        k = np.clip(np.searchsorted(frames, obt), 0, len(frames) - 1)
        ok = ((np.asarray(b.flags) == 0) & (np.asarray(b.on_time_units) > 0) & (thr < 6)
              & (frames[k] == obt))
        m = np.column_stack([b.dwx_rad_s, b.dwy_rad_s, b.dwz_rad_s])
        for i in np.flatnonzero(ok):
            a = THRUSTER_AXIS[thr[i]]
            err[thr[i]].append(float(m[i, a] - true[k[i], a]))
    out = np.full(6, np.nan)
    for j, e in enumerate(err):
        v = np.asarray(e)
        if v.size > 2:
            robust = 1.4826 * np.median(np.abs(v - np.median(v)))
            v = v[np.abs(v - np.median(v)) <= 5 * robust]
            out[j] = float(np.sqrt(np.mean(v**2)))
    return out


def residual_ratios(cals, firings, t) -> tuple[np.ndarray, np.ndarray]:
    """Per nominal window and thruster: the residual noise over the firing noise alone and
    over what the truth says the residual must be, the firing noise and the measurements'
    own errors (``measurement_errors``) in quadrature (the seed's 0.01-0.02"/s were measured
    on reconstructed attitude too, so its figure holds both). Two (W, 6) arrays."""
    e = measurement_errors(firings, t)
    alone, expected = [], []
    for c in cals:
        if int(c.quality) != 0:
            continue
        end = float(mission_day(stamp_s(c)))
        lo = end - (int(c.last_orbit) - int(c.first_orbit) + 1) * ORBIT_DAYS
        noise = truth_over(t, lo, end)["noise_rad_s"]
        r = np.asarray(c.residual_rad_s, float)
        alone.append(r / noise)
        expected.append(r / np.sqrt(noise**2 + e**2))
    return np.array(alone).reshape(-1, 6), np.array(expected).reshape(-1, 6)


@check("thruster")
def thruster(solutions, truth) -> tuple[list[str], dict[str, float]]:
    cals = latest(solutions.get(THRUSTER_CALIBRATION, []))
    t = getattr(truth, "thrusters", None)
    if not cals:
        return ["no thruster calibration in the solutions"], {}
    if t is None:
        return ["no thruster truth"], {"windows": float(len(cals))}
    e = window_errors(cals, t)
    fig: dict[str, float] = {"windows": float(len(cals)), "nominal_windows": float(len(e["dzp"]))}
    lines = [f"{len(cals)} window(s), {len(e['dzp'])} nominal (full length, every thruster "
             f"determined; window_orbits {ThrusterConfig().window_orbits} by default)"]
    if len(e["dzp"]):
        fig.update(zero_point_max_error_units=float(np.nanmax(np.abs(e["dzp"]))),
                   zero_point_within_3_sigma=float(np.mean(np.abs(e["zzp"]) < 3)),
                   gain_max_rel_error=float(np.nanmax(np.abs(e["dgain"]))),
                   gain_within_3_sigma=float(np.mean(np.abs(e["zgain"]) < 3)),
                   coupling_max_error=float(np.nanmax(np.abs(e["dcc"]))))
        lines.append(f"zero points: max error {fig['zero_point_max_error_units']:.3f} units, "
                     f"{100 * fig['zero_point_within_3_sigma']:.0f} % within 3 sigma")
        lines.append(f"gains: max error {100 * fig['gain_max_rel_error']:.2f} %, "
                     f"{100 * fig['gain_within_3_sigma']:.0f} % within 3 sigma")
        lines.append(f"z cross-coupling: max error {fig['coupling_max_error']:.4f}")
        alone, expected = residual_ratios(cals, solutions.get(THRUSTER_FIRINGS, []), t)
        if np.isfinite(expected).any():
            fig.update(residual_over_firing_noise=float(np.nanmedian(alone)),
                       residual_over_expected=float(np.nanmedian(expected)),
                       residual_within_10_percent=float(np.mean(np.abs(expected - 1) <= 0.1)))
            lines.append(f"residual noise: median {fig['residual_over_firing_noise']:.2f} x the "
                         f"true firing noise, {fig['residual_over_expected']:.2f} x that and the "
                         f"measured - true changes' rms in quadrature "
                         f"({100 * fig['residual_within_10_percent']:.0f} % within 10 %)")
    rms, n, z = prediction_rms(solutions.get(THRUSTER_FIRINGS, []))
    noise = float(np.mean(t.noise_rad_s))
    fig.update(prediction_rms_rad_s=rms, prediction_n=float(n), prediction_z_rms=z,
               prediction_rms_over_noise=rms / noise if noise > 0 else float("nan"))
    lines.append(f"firings: measured - predicted on the own axis over {n}, rms "
                 f"{rms / 4.84813681e-6:.4f}\"/s = {fig['prediction_rms_over_noise']:.2f} x the "
                 f"true firing noise, {z:.2f} x its formal error (1: honest)")
    return lines, fig
