"""The gyro node's figures (seed Figure 8.8: drifts per gyro over the span; the noise and
lag-1 per orbit; the calibrated rates) and its tables (per orbit and gyro; the de-storages),
from /hipcal/gyro/calibration, /hipcal/gyro/destorage and /hipcal/gyro/rates (latest
revisions). With the truth: the simulator's per-orbit drifts, noise and lag-1 (the node's
orbit numbers matched to the truth's by the apogees of /hipcal/orbit/events)."""
from __future__ import annotations

import numpy as np

from ...blocks import GyroCalibration
from ...mission.constants import ARCSEC_RAD, FRAME_TICKS, MAS_RAD, OBT_TICK_HZ
from ...report.registry import Skip, Table, figure, table
from ...report.style import day, day_axis, legend, new_axes
from ...topics import ATTITUDE, GYRO_CALIBRATION, GYRO_DESTORAGE, GYRO_RATES, ORBIT_EVENTS
from .accuracy import latest, true_destorages, truth_orbits
from .integrate import integrated_rates
from .panels import quality_text

GYRO_COLOURS = {1: "tab:blue", 2: "tab:orange", 3: "tab:green", 4: "tab:red", 5: "tab:purple"}


def calibrations(data) -> dict[int, list[GyroCalibration]]:
    """Per gyro its latest calibrations with a fit (no QUALITY_NO_DATA), by orbit."""
    best = latest(data[GYRO_CALIBRATION], lambda m: (m.orbit, m.gyro_id))
    out: dict[int, list] = {}
    for (_orbit, gid), c in sorted(best.items()):
        if not int(c.quality) & GyroCalibration.QUALITY_NO_DATA:
            out.setdefault(int(gid), []).append(c)
    if not out:
        raise Skip("no gyro calibration carries a fit (all flagged no data)")
    return out


def _stamp_day(blocks) -> np.ndarray:
    return day(np.array([b.stamp_utc_s for b in blocks]))


def _truth_per_orbit(data, truth, gid, msgs, field):
    """The truth's ``field`` (GyroTruth) at each calibration's orbit, NaN where unknown."""
    if truth is None or int(gid) not in truth.gyros:
        return None
    numbers = truth_orbits(data.get(ORBIT_EVENTS, []), truth)
    g = truth.gyros[int(gid)]
    out = np.full(len(msgs), np.nan)
    for i, m in enumerate(msgs):
        j = np.flatnonzero(g.orbit == numbers.get(int(m.orbit), -1))
        if j.size:
            out[i] = np.asarray(getattr(g, field))[j[0]]
    return out


@figure("gyro_drifts", topics=[GYRO_CALIBRATION], optional=[ORBIT_EVENTS],
        title="Gyro drifts per orbit over the span (cf. seed Figure 8.8)", size_in=(10, 7.5))
def drifts(fig, data, truth):
    """One panel per gyro: the drift of eq. 8.2 (mas/s, the mean over each orbit's readings)
    with its ±1σ formal error, at the end of each orbit (the calibration's stamp); with the
    truth, the simulator's orbit-mean drift (crosses)."""
    cals = calibrations(data)
    axes = new_axes(fig, len(cals))
    plotted: dict[str, int] = {}
    for ax, (gid, msgs) in zip(axes, sorted(cals.items())):
        x = _stamp_day(msgs)
        d = np.array([m.drift_rad_s for m in msgs]) / MAS_RAD
        e = np.array([np.sqrt(max(m.covariance[15], 0.0)) for m in msgs]) / MAS_RAD
        ax.errorbar(x, d, yerr=e, fmt="o-", ms=3, lw=1, color=GYRO_COLOURS.get(gid),
                    label=f"gyro {gid}")
        tr = _truth_per_orbit(data, truth, gid, msgs, "drift_rad_s")
        if tr is not None and np.isfinite(tr).any():
            ax.plot(x, tr / MAS_RAD, "x", color="0.25", label="truth")
        ax.set_ylabel("drift (mas/s)")
        legend(ax)
        plotted[f"gyro {gid}"] = len(msgs)
    day_axis(axes[-1])
    return plotted


@figure("gyro_noise", topics=[GYRO_CALIBRATION], optional=[ORBIT_EVENTS],
        title="Gyro noise level and lag-1 correlation per orbit", size_in=(10, 6.5))
def noise(fig, data, truth):
    """Top: each gyro's noise level (readout plus quantisation, ″/s) per orbit; bottom: the
    lag-1 correlation of successive readings (about −0.2 from the reset mechanism, towards
    −0.5 where quantisation dominates); with the truth its values dashed."""
    cals = calibrations(data)
    axes = new_axes(fig, 2)
    for gid, msgs in sorted(cals.items()):
        x = _stamp_day(msgs)
        colour = GYRO_COLOURS.get(gid)
        axes[0].plot(x, [m.noise_rad_s / ARCSEC_RAD for m in msgs], "o-", ms=3, color=colour,
                     label=f"gyro {gid}")
        axes[1].plot(x, [m.lag1_correlation for m in msgs], "o-", ms=3, color=colour)
        for ax, field, scale in ((axes[0], "noise_rad_s", ARCSEC_RAD),
                                 (axes[1], "lag1_correlation", 1.0)):
            tr = _truth_per_orbit(data, truth, gid, msgs, field)
            if tr is not None and np.isfinite(tr).any():
                ax.plot(x, tr / scale, "--", color=colour, lw=0.8)
    axes[0].set_ylabel("noise (″/s)")
    axes[1].set_ylabel("lag-1 correlation")
    legend(axes[0])
    day_axis(axes[-1])
    return {f"gyro {gid}": len(msgs) for gid, msgs in cals.items()}


@figure("gyro_rates", topics=[GYRO_RATES], optional=[ATTITUDE],
        title="Calibrated inertial rates, their formal errors and residuals", size_in=(10, 8))
def rates(fig, data, truth):
    """Top: the calibrated inertial rates (″/s, x and y; z minus its median, the scan rate)
    per frame, from the running gyros with the latest calibration published before each
    frame's orbit; middle: their formal errors (mas/s) per axis, the readings' noise and the
    calibration's errors carried through; bottom (when the reconstructed attitude was
    recorded alongside, ``--record-raw``): calibrated minus reconstructed rates, the latter
    integrated over each frame as the gyros read them (mas/s)."""
    blocks = data[GYRO_RATES]
    if not blocks:
        raise Skip("no calibrated rates")
    t = np.concatenate([np.asarray(b.obt_ticks, float) for b in blocks]) / OBT_TICK_HZ
    w = np.column_stack([np.concatenate([np.asarray(getattr(b, f"w{a}_rad_s")) for b in blocks])
                         for a in "xyz"])
    cov = np.concatenate([np.asarray(b.covariance, float).reshape(-1, 6) for b in blocks])
    hours = (t - t[0]) / 3600
    att = data.get(ATTITUDE) or []
    axes = new_axes(fig, 3 if att else 2)
    for k, a in enumerate("xyz"):
        v = w[:, k] - (np.median(w[:, k]) if a == "z" else 0.0)
        axes[0].plot(hours, v / ARCSEC_RAD, ",", label=f"ω{a}" + (" − median" if a == "z" else ""))
        axes[1].plot(hours, np.sqrt(cov[:, (0, 3, 5)[k]]) / MAS_RAD, ",", label=f"σ {a}")
    if att:
        at = np.concatenate([np.asarray(b.obt_ticks, np.int64) for b in att])
        aw = np.column_stack([np.concatenate([np.asarray(getattr(b, f"w{a}_rad_s")) for b in att])
                              for a in "xyz"])
        order = np.argsort(at, kind="stable")
        at, aw = at[order], aw[order]
        first = np.r_[True, np.diff(at) != 0]
        ticks = np.round(t * OBT_TICK_HZ).astype(np.int64)
        omega, valid = integrated_rates(at[first], aw[first], ticks, FRAME_TICKS / OBT_TICK_HZ)
        for k, a in enumerate("xyz"):
            axes[2].plot(hours[valid], (w[valid, k] - omega[valid, k]) / MAS_RAD, ",",
                         label=f"{a}: rms {np.sqrt(np.mean((w[valid, k] - omega[valid, k]) ** 2)) / MAS_RAD:.2f}")
        axes[2].set_ylabel("calibrated − reconstructed\n(mas/s)")
        legend(axes[2])
    axes[0].set_ylabel("rate (″/s)")
    axes[1].set_ylabel("formal error (mas/s)")
    axes[-1].set_xlabel("hours since the first frame (OBT)")
    legend(axes[0])
    legend(axes[1])
    # ("residual" names a truth comparison in the report's conventions: this one is not)
    return {"frames": int(len(t)), **({"minus reconstructed": int(valid.sum())} if att else {})}


@table("gyro_table", topics=[GYRO_CALIBRATION],
       title="Gyro calibrations per orbit and gyro (latest revision)")
def gyro_table(data, truth) -> Table:
    """One row per orbit and gyro: responses, drift (mas/s) with its error, the correlation
    of drift and z response, noise (″/s), lag-1, readings used and rejected, quality."""
    best = latest(data[GYRO_CALIBRATION], lambda m: (m.orbit, m.gyro_id))
    if not best:
        raise Skip("no gyro calibration")
    rows: list[tuple[str, ...]] = []
    values: list[tuple] = []
    for (orbit, gid), c in sorted(best.items()):
        cov = np.asarray(c.covariance, float).reshape(4, 4)
        e = np.sqrt(np.maximum(np.diag(cov), 0.0))
        corr = cov[2, 3] / (e[2] * e[3]) if e[2] > 0 and e[3] > 0 else np.nan
        v = (orbit, gid, *map(float, c.response), c.drift_rad_s / MAS_RAD, e[3] / MAS_RAD,
             corr, c.noise_rad_s / ARCSEC_RAD, c.lag1_correlation, int(c.n_used),
             int(c.n_rejected), quality_text(int(c.quality)))
        values.append(v)
        rows.append((str(orbit), str(gid), f"{v[2]:.6f}", f"{v[3]:.6f}", f"{v[4]:.6f}",
                     f"{v[5]:.3f}", f"{v[6]:.3f}", f"{v[7]:.4f}", f"{v[8]:.4f}", f"{v[9]:.3f}",
                     str(v[10]), str(v[11]), v[12]))
    return Table(("orbit", "gyro", "A x", "A y", "A z", "drift mas/s", "σ drift",
                  "corr(drift, A z)", "noise ″/s", "lag-1", "used", "rejected", "quality"),
                 rows, values)


@table("gyro_destorages", topics=[GYRO_DESTORAGE],
       title="De-storages of the idle gyros found in the data")
def destorage_table(data, truth) -> Table:
    """One row per de-storage (latest revision): the four times (OBT s), the spin and run
    durations, the formal error; with the truth, the largest error of the four times."""
    best = latest(data[GYRO_DESTORAGE], lambda m: (m.gyro_id, m.spin_up_start_obt_ticks // 10**9))
    if not best:
        raise Skip("no de-storage found")
    true = true_destorages(truth) if truth is not None else {}
    rows: list[tuple[str, ...]] = []
    values: list[tuple] = []
    for _key, d in sorted(best.items(), key=lambda kv: kv[1].spin_up_start_obt_ticks):
        t = np.array([d.spin_up_start_obt_ticks, d.spin_up_end_obt_ticks,
                      d.spin_down_start_obt_ticks, d.spin_down_end_obt_ticks], float)
        miss = np.nan
        cands = true.get(int(d.gyro_id))
        if cands is not None and len(cands):
            miss = float(np.min(np.abs(cands - t).max(axis=1)) / OBT_TICK_HZ)
        s = t / OBT_TICK_HZ
        v = (int(d.gyro_id), *s, s[1] - s[0], (s[2] - s[1]) / 60, s[3] - s[2], d.sigma_s,
             int(d.revision), miss)
        values.append(v)
        rows.append((str(v[0]), *(f"{x:.2f}" for x in s), f"{v[5]:.2f}", f"{v[6]:.2f}",
                     f"{v[7]:.2f}", f"{v[8]:.2f}", str(v[9]),
                     "" if not np.isfinite(miss) else f"{miss:.2f}"))
    return Table(("gyro", "spin-up start", "spin-up end", "spin-down start", "spin-down end",
                  "spin-up s", "running min", "spin-down s", "σ s", "revision",
                  "error vs truth s"), rows, values)
