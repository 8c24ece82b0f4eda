"""The gyro node's accuracy check of :mod:`hipcal_ros.accuracy` (``hipcal demo``, benchmarks,
reports): GyroCalibration per orbit and gyro against the simulator's truth (``GyroTruth``:
response, orbit-mean drift, effective noise and lag-1), and the de-storages found against the
true spin-up / spin-down times (``truth/events.csv`` and the scenario's spin and run lengths).
Never used by the pipeline itself. Only whole orbits with a calibration (no QUALITY_NO_DATA,
QUALITY_CUT_SHORT) and a gyro in use for most of the orbit (``active_fraction`` > 0.9, outside
bursts ``nominal_noise_fraction`` > 0.9) are compared."""
from __future__ import annotations

import csv
import pathlib

import numpy as np

from ...accuracy import check
from ...blocks import GyroCalibration
from ...mission.constants import MAS_RAD, OBT_TICK_HZ
from ...topics import GYRO_CALIBRATION, GYRO_DESTORAGE, GYRO_RATES, ORBIT_EVENTS

SKIP = GyroCalibration.QUALITY_NO_DATA | GyroCalibration.QUALITY_CUT_SHORT


def latest(messages, key) -> dict:
    best: dict = {}
    for m in messages:
        k = key(m)
        if k not in best or m.revision >= best[k].revision:
            best[k] = m
    return best


def truth_orbits(events, truth) -> dict[int, int]:
    """The node's orbit number -> the truth's, by the apogee (OBT) that opens each orbit
    (the orbit node numbers orbits from its own start)."""
    t = truth.orbit_events
    apogee = np.array([k == "apogee" for k in t.kind], bool)
    ticks, numbers = t.obt_ticks[apogee].astype(float), t.orbit[apogee]
    out = {}
    for e in events:
        if e.kind == "apogee" and ticks.size:
            k = int(np.argmin(np.abs(ticks - float(e.obt_ticks))))
            if abs(ticks[k] - float(e.obt_ticks)) < 60 * OBT_TICK_HZ:
                out[int(e.orbit)] = int(numbers[k])
    return out


def compare_calibrations(calibrations, truth, events=()) -> list[dict]:
    """Per compared (orbit, gyro): the estimate's errors in sigmas and absolute."""
    rows = []
    numbers = truth_orbits(events, truth)
    for (orbit, gid), c in sorted(latest(calibrations, lambda m: (m.orbit, m.gyro_id)).items()):
        g = truth.gyros.get(int(gid))
        if g is None or int(c.quality) & SKIP or orbit not in numbers:
            continue
        hit = np.flatnonzero(g.orbit == numbers[orbit])
        if not hit.size:
            continue
        j = int(hit[0])
        if g.active_fraction[j] < 0.9 or g.nominal_noise_fraction[j] < 0.9:
            continue
        err = np.sqrt(np.diag(np.asarray(c.covariance, float).reshape(4, 4)))
        resp = np.asarray(c.response, float) - g.response[j]
        rows.append({"orbit": orbit, "gyro": int(gid), "z_response": resp / err[:3],
                     "d_response": resp, "z_drift": (c.drift_rad_s - g.drift_rad_s[j]) / err[3],
                     "d_drift": c.drift_rad_s - g.drift_rad_s[j],
                     "noise_rel": c.noise_rad_s / g.noise_rad_s[j] - 1,
                     "d_lag1": c.lag1_correlation - g.lag1_correlation[j]})
    return rows


def true_destorages(truth) -> dict[int, np.ndarray]:
    """Per tested gyro the four true times (OBT ticks) of its de-storages, (n, 4)."""
    root = pathlib.Path(truth.directory)
    path = root / "events.csv" if (root / "events.csv").exists() else root / "truth" / "events.csv"
    if not path.exists():
        return {}
    cfg = truth.scenario.get("gyros", {})
    spin, run = float(cfg.get("destorage_spin_s", 60.0)), float(cfg.get("destorage_run_s", 3600.0))
    # UTC -> OBT: the dense clock truth, else the orbit events' (no series kept)
    if len(truth.clock.utc_s):
        utc_axis, obt_ticks = truth.clock.utc_s, truth.clock.obt_s * OBT_TICK_HZ
    else:
        utc_axis = truth.orbit_events.utc_s
        obt_ticks = truth.orbit_events.obt_ticks.astype(float)
    if len(utc_axis) < 2:
        return {}
    # a line through them: the tests may lie beyond the events (np.interp would clamp)
    slope, offset = np.polyfit(np.asarray(utc_axis, float) - utc_axis[0], obt_ticks, 1)
    out: dict[int, list] = {}
    with open(path) as f:
        for r in csv.DictReader(f):
            if r["kind"] != "gyro_destorage":
                continue
            u = float(r["utc_s"])
            utc = np.array([u, u + spin, u + spin + run, u + 2 * spin + run])
            out.setdefault(int(r["gyro_id"]), []).append(
                offset + slope * (utc - utc_axis[0]))
    return {g: np.array(v) for g, v in out.items()}


def true_rates(truth):
    """(frame OBT ticks, true mean rates (n, 3)) from the truth series, or None."""
    root = pathlib.Path(truth.directory)
    series = root / "series" if (root / "series").is_dir() else root / "truth" / "series"
    files = sorted(series.glob("*.npz")) if series.is_dir() else []
    frames, rates = [], []
    for f in files:
        with np.load(f) as d:
            if "frame_obt_ticks" in d.files and "w_true_rad_s" in d.files:
                frames.append(d["frame_obt_ticks"].astype(np.int64))
                rates.append(d["w_true_rad_s"].astype(float))
    if not frames:
        return None
    return np.concatenate(frames), np.concatenate(rates)


def compare_rates(blocks, truth):
    """Calibrated rates minus the true rates of the same frames: (residuals (n, 3), their
    formal sigmas (n, 3)), or None without the truth series."""
    tr = true_rates(truth)
    if tr is None or not blocks:
        return None
    frames, w = tr
    t = np.concatenate([np.asarray(b.obt_ticks, np.int64) for b in blocks])
    est = np.column_stack([np.concatenate([np.asarray(getattr(b, f"w{a}_rad_s"), float)
                                           for b in blocks]) for a in "xyz"])
    cov = np.concatenate([np.asarray(b.covariance, float).reshape(-1, 6) for b in blocks])
    k = np.clip(np.searchsorted(frames, t), 0, len(frames) - 1)
    hit = frames[k] == t
    return (est - w[k])[hit], np.sqrt(cov[hit][:, [0, 3, 5]])


@check("gyro")
def gyro_accuracy(solutions, truth):
    lines: list[str] = []
    figures: dict[str, float] = {}
    rows = compare_calibrations(solutions.get(GYRO_CALIBRATION, []), truth,
                                solutions.get(ORBIT_EVENTS, []))
    if rows:
        z = np.array([np.r_[r["z_response"], r["z_drift"]] for r in rows])
        figures["orbits_compared"] = float(len(rows))
        figures["within_3_sigma"] = float(np.mean(np.all(np.abs(z) < 3, axis=1)))
        figures["rms_z"] = float(np.sqrt(np.mean(z ** 2)))
        figures["max_response_error"] = float(max(np.max(np.abs(r["d_response"])) for r in rows))
        figures["max_drift_error_mas_s"] = float(max(abs(r["d_drift"]) for r in rows) / MAS_RAD)
        figures["max_noise_rel_error"] = float(max(abs(r["noise_rel"]) for r in rows))
        figures["max_lag1_error"] = float(max(abs(r["d_lag1"]) for r in rows))
        lines.append(f"{len(rows)} orbit calibration(s) compared: {100 * figures['within_3_sigma']:.0f} % "
                     f"with response and drift within 3 sigma (rms z {figures['rms_z']:.2f}), "
                     f"response error max {figures['max_response_error']:.2e}, drift error max "
                     f"{figures['max_drift_error_mas_s']:.3f} mas/s, noise max "
                     f"{100 * figures['max_noise_rel_error']:.1f} %, lag-1 max "
                     f"{figures['max_lag1_error']:.3f}")
    else:
        lines.append("no whole-orbit gyro calibration to compare")
    rates = compare_rates(solutions.get(GYRO_RATES, []), truth)
    if rates is not None and len(rates[0]):
        d, sig = rates
        z_rms = np.sqrt(np.mean((d / sig) ** 2, axis=0))
        rms = np.sqrt(np.mean(d ** 2, axis=0)) / MAS_RAD
        for a, zr, r in zip("xyz", z_rms, rms):
            figures[f"rates_z_rms_{a}"] = float(zr)
            figures[f"rates_rms_{a}_mas_s"] = float(r)
        lines.append(f"calibrated rates of {len(d)} frames against the true rates: rms "
                     f"{', '.join(f'{r:.2f}' for r in rms)} mas/s (x, y, z), error/sigma rms "
                     f"{', '.join(f'{z:.2f}' for z in z_rms)}")
    found = latest(solutions.get(GYRO_DESTORAGE, []), lambda m: (m.gyro_id,
                                                                 m.spin_up_start_obt_ticks // 10**9))
    true = true_destorages(truth)
    n_true = sum(len(v) for v in true.values())
    hits, worst = 0, 0.0
    for d in found.values():
        t = np.array([d.spin_up_start_obt_ticks, d.spin_up_end_obt_ticks,
                      d.spin_down_start_obt_ticks, d.spin_down_end_obt_ticks], float)
        cands = true.get(int(d.gyro_id), np.zeros((0, 4)))
        if not len(cands):
            continue
        miss = np.abs(cands - t).max(axis=1) / OBT_TICK_HZ
        k = int(np.argmin(miss))
        if miss[k] < 60.0:
            hits += 1
            worst = max(worst, float(miss[k]))
    figures["destorages_true"] = float(n_true)
    figures["destorages_found"] = float(hits)
    figures["destorages_false"] = float(len(found) - hits)
    if hits:
        figures["destorage_max_error_s"] = worst
    lines.append(f"de-storages: {hits} of {n_true} found ({len(found) - hits} unmatched), "
                 f"four times within {worst:.2f} s")
    return lines, figures
