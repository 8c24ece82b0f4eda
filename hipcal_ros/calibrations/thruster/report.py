"""The thruster node's table and figures (seed 8.4: Table 8.3, Figures 8.9 and 8.10) from
/hipcal/thruster/calibration (the latest revision of each window) and the firings exchanged on
/hipcal/thruster/firings; with the truth, the simulator's daily thruster table beside them."""
from __future__ import annotations

import numpy as np

from ...blocks import ThrusterCalibration
from ...mission.constants import ARCSEC_RAD
from ...report.registry import Skip, Table, figure, table
from ...report.style import day, day_axis, legend, min_span, new_axes
from ...topics import THRUSTER_CALIBRATION, THRUSTER_FIRINGS
from .geometry import net_force_for_coupling, predicted_cross_coupling
from .inputs import THRUSTER_NAMES
from .stage import ThrusterConfig, inertia_tensor

CAL = THRUSTER_CALIBRATION
QUALITY_NAMES = {ThrusterCalibration.QUALITY_CUT_SHORT: "cut short",
                 ThrusterCalibration.QUALITY_FEW_FIRINGS: "few firings",
                 ThrusterCalibration.QUALITY_CUT_POINT: "at a tank change",
                 ThrusterCalibration.QUALITY_NO_DATA: "no data"}
#: the seed's cross-coupling of the z thrusters (Fig. 8.10) the report's geometry is set up
#: from (the seed gives these and the mass centre 72 cm off their plane, not the positions)
NOMINAL_COUPLING = np.array([[-0.028, 0.086], [-0.089, -0.019]])


def quality_text(bits: int) -> str:
    return ", ".join(n for b, n in QUALITY_NAMES.items() if bits & b) or "nominal"


def stamp_s(c) -> float:
    """Header stamp of a message, or of a block (the report reads blocks, the accuracy
    check messages), UTC POSIX s."""
    if hasattr(c, "stamp_utc_ns"):
        return c.stamp_utc_ns * 1e-9
    return c.header.stamp.sec + c.header.stamp.nanosec * 1e-9


def latest(calibrations) -> list:
    """The latest revision of each window (by first and last orbit), in window order."""
    best: dict = {}
    for c in calibrations:
        key = (int(c.first_orbit), int(c.last_orbit), round(stamp_s(c)))
        if key not in best or c.revision >= best[key].revision:
            best[key] = c
    return [best[k] for k in sorted(best, key=lambda k: (k[2], k[1]))]


def _day(c) -> float:
    return float(day(stamp_s(c)))


def _truth_on(truth, c):
    t = getattr(truth, "thrusters", None) if truth is not None else None
    return None if t is None else t.on_day(_day(c))


@table("thruster_table", topics=[CAL], title="Thruster calibration per window (Table 8.3; "
       "latest revision)")
def thruster_table(data, truth) -> Table:
    """One row per window and thruster: firings used, zero point (units of 1/75 s) and gain
    ("/s per unit) with their formal errors, residual noise ("/s), torque (mN m); with the
    truth, the true zero point and the error in sigmas."""
    cals = latest(data[CAL])
    if not cals:
        raise Skip("no thruster calibration")
    rows: list[tuple[str, ...]] = []
    values: list[tuple] = []
    for c in cals:
        tr = _truth_on(truth, c)
        for k, name in enumerate(THRUSTER_NAMES):
            zp, szp = float(c.zero_point_units[k]), float(c.sigma_zero_point_units[k])
            g = float(c.gain_rad_s_per_unit[k]) / ARCSEC_RAD
            sg = float(c.sigma_gain_rad_s_per_unit[k]) / ARCSEC_RAD
            v = [f"{c.first_orbit}-{c.last_orbit}", int(c.revision), name, int(c.n_firings[k]),
                 zp, szp, g, sg, float(c.residual_rad_s[k]) / ARCSEC_RAD,
                 float(c.torque_nm[k]) * 1e3, quality_text(int(c.quality))]
            cells = [v[0], str(v[1]), name, str(v[3]), f"{zp:.3f} ± {szp:.3f}",
                     f"{g:.5f} ± {sg:.5f}", f"{v[8]:.4f}", f"{v[9]:.2f}", v[10]]
            if tr is not None:
                true_zp = float(tr["zero_point_units"][k])
                v += [true_zp, (zp - true_zp) / szp if szp > 0 else np.nan]
                cells += [f"{true_zp:.3f}", f"{v[-1]:+.1f}"]
            rows.append(tuple("–" if str(c) == "nan ± nan" else str(c) for c in cells))
            values.append(tuple(v))
    columns: tuple[str, ...] = ("orbits", "rev", "thruster", "n", "zero point (units)", 'gain ("/s per unit)',
               'residual ("/s)', "torque (mN m)", "quality")
    if truth is not None and getattr(truth, "thrusters", None) is not None:
        columns += ("true zero point", "error (σ)")
    return Table(columns, rows, values, note="NaN (–): a thruster with too few firings in "
                 "the window (QUALITY_FEW_FIRINGS), never a number")


@figure("thruster_torques_span", topics=[CAL], title="Thruster torques over the span "
        "(Fig. 8.9)", size_in=(10.0, 6.0))
def torques_span(fig, data, truth):
    """Torque of each of the six thrusters per window (at the window's end) from the
    calibrated gain and the a-priori inertia tensor; the gas-tank change marked (windows at
    it flagged, and the truth's day); with the truth, its daily torques dashed."""
    cals = latest(data[CAL])
    if not cals:
        raise Skip("no thruster calibration")
    (ax,) = new_axes(fig, 1)
    x = np.array([_day(c) for c in cals])
    torque = np.array([np.asarray(c.torque_nm, float) for c in cals]) * 1e3
    colors = [f"C{k}" for k in range(6)]
    for k, name in enumerate(THRUSTER_NAMES):
        ax.plot(x, torque[:, k], "o-", ms=3, color=colors[k], label=name)
    t = getattr(truth, "thrusters", None) if truth is not None else None
    if t is not None:
        sel = (t.mission_day >= x.min() - 1) & (t.mission_day <= x.max() + 1)
        for k in range(6):
            ax.plot(t.mission_day[sel] + 0.5, t.torque_nm[sel, k] * 1e3, ls="--", lw=0.8,
                    color=colors[k], label="truth (daily)" if k == 0 else None)
        if x.min() - 1 <= t.tank_change_day <= x.max() + 1:
            ax.axvline(t.tank_change_day, color="k", lw=1.2, label="gas-tank change (truth)")
    cut = [xi for xi, c in zip(x, cals) if c.quality & ThrusterCalibration.QUALITY_CUT_POINT]
    for i, xi in enumerate(cut):
        ax.axvline(xi, color="tab:red", lw=0.8, ls=":",
                   label="window at a tank change" if i == 0 else None)
    ax.set_ylabel("torque (mN m)")
    day_axis(ax)
    min_span(ax, x)
    legend(ax)
    return {"windows": len(cals), "torques": int(np.isfinite(torque).sum())}


@figure("thruster_cross_coupling", topics=[CAL], title="Cross-coupling of the z thrusters "
        "(Fig. 8.10)", size_in=(10.0, 6.0))
def cross_coupling(fig, data, truth):
    """x and y velocity change per unit of |z change| of the +z and -z thrusters per window,
    against the values predicted from the thrusters' geometry with the mass centre
    ``mass_centre_offset_m`` (72 cm) off their plane (geometry set up from the seed's nominal
    couplings at 72 cm), and the predictions 1 cm either side."""
    cals = latest(data[CAL])
    if not cals:
        raise Skip("no thruster calibration")
    cfg = ThrusterConfig()
    inertia = inertia_tensor(cfg)
    torque_z = np.array([0.024, -0.024])
    force = net_force_for_coupling(NOMINAL_COUPLING, torque_z, 0.72, inertia)
    axes = new_axes(fig, 2)
    x = np.array([_day(c) for c in cals])
    for ax, field, name in ((axes[0], "cross_coupling_plus_z", "+z"),
                            (axes[1], "cross_coupling_minus_z", "-z")):
        j = 0 if name == "+z" else 1
        v = np.array([np.asarray(getattr(c, field), float) for c in cals])
        for a, axis in enumerate("xy"):
            ax.plot(x, v[:, a], "o-", ms=3, color=f"C{a}", label=f"{name}: {axis} / |z|")
            for d, ls in ((cfg.mass_centre_offset_m, "-"), (cfg.mass_centre_offset_m - 0.01, ":"),
                          (cfg.mass_centre_offset_m + 0.01, ":")):
                p = predicted_cross_coupling(force, torque_z, d, inertia)[j, a]
                ax.axhline(p, color=f"C{a}", lw=0.8, ls=ls,
                           label=f"predicted at {d * 100:.0f} cm" if ls == "-" else None)
        ax.set_ylabel(f"{name} coupling")
        legend(ax)
    day_axis(axes[-1])
    min_span(axes[-1], x)
    return {"windows": len(cals)}


@figure("thruster_prediction_residuals", topics=[THRUSTER_FIRINGS], title="Measured − "
        "predicted velocity change per firing", size_in=(10.0, 6.0))
def prediction_residuals_figure(fig, data, truth):
    """Per firing (usable, on-time > 0), measured minus predicted velocity change on its
    thruster's own axis ("/s), by thruster: what an attitude reconstruction modelling across
    the firing is left with."""
    from .inputs import THRUSTER_AXIS
    rows = []
    for b in data[THRUSTER_FIRINGS]:
        thr = np.asarray(b.thruster, int)
        ok = (np.asarray(b.flags) == 0) & (np.asarray(b.on_time_units) > 0) & (thr < 6)
        if not ok.any():
            continue
        meas = np.column_stack([b.dwx_rad_s, b.dwy_rad_s, b.dwz_rad_s])[ok]
        pred = np.column_stack([b.predicted_dwx_rad_s, b.predicted_dwy_rad_s,
                                b.predicted_dwz_rad_s])[ok]
        axis = THRUSTER_AXIS[thr[ok]]
        idx = np.arange(ok.sum())
        rows.append((thr[ok], np.asarray(b.on_time_units)[ok],
                     (meas[idx, axis] - pred[idx, axis]) / ARCSEC_RAD))
    if not rows:
        raise Skip("no usable firing")
    thr, units, resid = (np.concatenate(r) for r in zip(*rows))
    (ax,) = new_axes(fig, 1, sharex=False)
    for k, name in enumerate(THRUSTER_NAMES):
        s = (thr == k) & np.isfinite(resid)
        if s.any():
            ax.plot(units[s], resid[s], ".", ms=4, color=f"C{k}",
                    label=f"{name}: rms {np.sqrt(np.mean(resid[s] ** 2)):.4f}\"/s")
    ax.axhline(0, color="0.4", lw=0.8)
    ax.set_xlabel("on-time (units of 1/75 s)")
    ax.set_ylabel('measured − predicted ("/s)')
    legend(ax)
    return {"firings": int(np.isfinite(resid).sum())}
