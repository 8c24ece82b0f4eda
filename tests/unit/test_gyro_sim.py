"""The gyro core on a short simulator run (issue 20's accuracy on simulated truth), read back
from the bag by rosbags; the truth only to compare. Two idle gyros tested 4 h and 6 h into the
run, noise bursts at 2 a day, simulation chunks of 2 h (their edges in the data)."""
import csv
import glob

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from hipcal_ros.calibrations.gyro.calibrated import GyroCalibrationTerms, calibrated_rates
from hipcal_ros.calibrations.gyro.destorage import find_destorages
from hipcal_ros.calibrations.gyro.fit import fit_window
from hipcal_ros.calibrations.gyro.integrate import integrated_rates
from hipcal_ros.calibrations.gyro.robust import stretch_mask
from hipcal_ros.mission.constants import ARCSEC_RAD, FRAME_TICKS, MAS_RAD, OBT_TICK_HZ
from hipcal_ros.mission.geometry import quat_conj, quat_mul, quat_to_rotvec
from hipcal_ros.sim.run import simulate
from hipcal_ros.sim.truth_reader import load_truth

CHUNK_S = 7200.0
OVERRIDES = {"chunk_s": CHUNK_S,
             "gyros": {"destorage_first_day_offset": 0.0, "burst_rate_per_day": 2.0}}
#: around each spin interval the reconstructed attitude cannot follow the ramp (60 s knots)
DESTORAGE_MARGIN_S = 120.0
DRIFT_KNOT_S = 3600.0


def _concat(msgs, names, dtype=float):
    return [np.concatenate([np.asarray(getattr(m, n), dtype) for m in msgs]) for n in names]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("gyro") / "run"
    simulate(out, 0.7, 21, overrides=OVERRIDES, progress=False)
    att, gyro, ops = [], {}, []
    with AnyReader([out / "raw"]) as reader:
        topics = ("/hipparcos/att/reconstructed", "/hipparcos/tm/gyro", "/hipparcos/ops/events")
        conns = [c for c in reader.connections if c.topic in topics]
        for c, _, raw in reader.messages(conns):
            m = reader.deserialize(raw, c.msgtype)
            if c.topic == topics[0]:
                att.append(m)
            elif c.topic == topics[1]:
                gyro.setdefault(int(m.gyro_id), []).append(m)
            else:
                ops.append(m)
    t_att, = _concat(att, ["obt_ticks"], np.int64)
    q = np.column_stack(_concat(att, ["qx", "qy", "qz", "qw"]))
    w = np.column_stack(_concat(att, ["wx_rad_s", "wy_rad_s", "wz_rad_s"]))
    o = np.argsort(t_att, kind="stable")
    readings = {}
    for gid, msgs in gyro.items():
        tk, counts = _concat(msgs, ["obt_ticks", "counts"], np.int64)
        k = np.argsort(tk, kind="stable")
        readings[gid] = (tk[k], counts[k] * (msgs[0].quantum_rad / msgs[0].integration_s))
        quantum, integration = msgs[0].quantum_rad, msgs[0].integration_s
    return dict(out=out, att_ticks=t_att[o], q=q[o], w=w[o], readings=readings, ops=ops,
                quantum=quantum, integration=integration, truth=load_truth(out))


@pytest.fixture(scope="module")
def solved(run):
    """De-storages found, then eq. 8.2 per gyro and orbit window, as the stage will run it."""
    gids = sorted(run["readings"])
    common = run["readings"][gids[0]][0]
    for g in gids[1:]:
        common = np.intersect1d(common, run["readings"][g][0])
    rates = {g: run["readings"][g][1][np.searchsorted(run["readings"][g][0], common)] for g in gids}
    tested = [int(e.gyro_id) for e in run["ops"] if e.kind == "gyro_destorage"]
    sig = [0.01 * ARCSEC_RAD] * len(gids)          # a starting guess: the medians set the scale
    found = find_destorages(tested, common, [rates[g] for g in gids], sig, run["integration"],
                            running_ids=gids)
    exclude = np.zeros(len(common), bool)
    for d in found:
        for lo, hi in d.intervals_obt_ticks():
            margin = DESTORAGE_MARGIN_S * OBT_TICK_HZ
            exclude |= (common >= lo - margin) & (common < hi + margin)
    omega, valid = integrated_rates(run["att_ticks"], run["w"], common, run["integration"])
    ev = run["truth"].orbit_events
    apogee = np.array([k == "apogee" for k in ev.kind])
    edges = ev.obt_ticks[apogee]
    numbers = ev.orbit[apogee]
    inside = (edges > common[0]) & (edges < common[-1])
    bounds = np.r_[common[0], edges[inside], common[-1] + 1]
    first = numbers[inside][0] - 1 if inside.any() else numbers[0]
    fits = {}
    for k, (lo, hi) in enumerate(zip(bounds[:-1], bounds[1:])):
        sel = (common >= lo) & (common < hi)
        for g in gids:
            fits[(int(first + k), g)] = (sel, fit_window(
                common[sel], rates[g][sel], omega[sel], integration_s=run["integration"],
                quantum_rad=run["quantum"], exclude=exclude[sel] | ~valid[sel],
                drift_knot_s=DRIFT_KNOT_S))
    return dict(common=common, rates=rates, found=found, exclude=exclude, fits=fits, gids=gids)


def _destorage_truth(run):
    rows = [r for r in csv.DictReader(open(run["out"] / "truth" / "events.csv"))
            if r["kind"] == "gyro_destorage"]
    cfg = run["truth"].scenario["gyros"]
    spin, run_s = float(cfg["destorage_spin_s"]), float(cfg["destorage_run_s"])
    clock = run["truth"].clock
    out = {}
    for r in rows:
        u = float(r["utc_s"])
        utc = np.array([u, u + spin, u + spin + run_s, u + 2 * spin + run_s])
        out[int(r["gyro_id"])] = np.interp(utc, clock.utc_s, clock.obt_s) * OBT_TICK_HZ
    return out


def test_reconstructed_rates_agree_with_their_quaternions(run):
    """One reconstruction (issue 20): the rotation between successive attitude samples over
    their interval against the mean of their two rates, <= 0.05 mas/s rms overall, across
    firings and across the simulation's chunk edges (was 2.9 mas/s rms, up to 536 mas/s).
    Intervals in TT/UTC seconds: over OBT intervals the clock rate (~1e-6) alone makes 0.19
    mas/s in z. The rotation vector, not 2 vec(q): that is off by theta^2/24 (0.02 mas/s in z).
    The spin intervals of de-storages are left out: there the rate's slope jumps and a
    two-point mean is not its integral (the truth itself shows 17 mas/s there)."""
    series = sorted(glob.glob(str(run["out"] / "truth" / "series" / "*.npz")))
    data = [np.load(f) for f in series]
    frame = np.concatenate([d["frame_obt_ticks"] for d in data])
    utc = np.concatenate([d["mid_utc_s"] for d in data])
    t, q, w = run["att_ticks"], run["q"], run["w"]
    u = utc[np.searchsorted(frame + FRAME_TICKS // 2, t)]
    rel = quat_mul(quat_conj(q[:-1]), q[1:])
    d = (quat_to_rotvec(rel) / np.diff(u)[:, None] - 0.5 * (w[1:] + w[:-1])) / MAS_RAD
    ok = np.diff(t) == FRAME_TICKS
    boundary = t[:-1] + FRAME_TICKS // 2                 # the frame start between two samples
    for ticks in _destorage_truth(run).values():
        ok &= ~((boundary > ticks[0] - 60 * OBT_TICK_HZ) & (boundary < ticks[1] + 60 * OBT_TICK_HZ))
        ok &= ~((boundary > ticks[2] - 60 * OBT_TICK_HZ) & (boundary < ticks[3] + 60 * OBT_TICK_HZ))
    firings = np.array([int(r["frame_obt_ticks"]) for r in csv.DictReader(
        open(run["out"] / "truth" / "firings.csv"))], np.int64)
    near = np.zeros(len(boundary), bool)
    for k in range(-5, 6):
        near |= np.isin(boundary + k * FRAME_TICKS, firings)
    chunk_frames = int(CHUNK_S / (FRAME_TICKS / OBT_TICK_HZ))
    edge = ((boundary - frame[0]) // FRAME_TICKS) % chunk_frames == 0
    assert near[ok].sum() > 200 and edge[ok].sum() >= 6
    for part in (ok, ok & near, ok & edge):
        rms = np.sqrt(np.mean(d[part] ** 2, axis=0))
        assert np.all(rms <= 0.05), rms


def test_destorage_four_times_found_within_a_frame(run, solved):
    truth = _destorage_truth(run)
    assert sorted(d.gyro_id for d in solved["found"]) == sorted(truth)
    frame_s = FRAME_TICKS / OBT_TICK_HZ
    for d in solved["found"]:
        got = np.array([d.spin_up.start_obt_ticks, d.spin_up.end_obt_ticks,
                        d.spin_down.start_obt_ticks, d.spin_down.end_obt_ticks])
        err = np.array([d.spin_up.start_err_s, d.spin_up.end_err_s, d.spin_down.start_err_s,
                        d.spin_down.end_err_s])
        miss = (got - truth[d.gyro_id]) / OBT_TICK_HZ
        assert np.all(np.abs(miss) < frame_s), miss
        # the simulator applies the rotor torque on a quarter-frame grid (0.53 s): within
        # 3 sigma of that grid's reach
        assert np.all(np.abs(miss) < 3 * err + 0.27), (miss, err)
        assert np.all(err < frame_s / 2)


def test_orbit_calibrations_against_truth(run, solved):
    """Per orbit window (>= 8 000 readings) and running gyro: responses, drift and z response
    within 3 sigma, the rate at the mean scan velocity within 0.5 mas/s, noise within 5 %,
    lag-1 within 3 sigma and 0.05 (issue: 0.03; the estimate's own error for gyro 2 is
    0.015-0.02, so 0.03 holds on this seed but not on every one: seed 3 gives 0.041, 2.3
    sigma); the correlation of drift and z response with and without w_z centred."""
    series = sorted(glob.glob(str(run["out"] / "truth" / "series" / "*.npz")))
    data = [np.load(f) for f in series]
    frame = np.concatenate([d["frame_obt_ticks"] for d in data])
    checked = 0
    lag_misses: list = []
    for (orbit, gid), (sel, f) in solved["fits"].items():
        if sel.sum() < 8000:
            continue
        g = run["truth"].gyros[gid]
        j = int(np.flatnonzero(g.orbit == orbit)[0])
        # the true drift's mean over the window's readings (not over telemetry gaps, where the
        # data say nothing of a drift that changes with temperature)
        drift_true = np.concatenate([d[f"gyro{gid}_drift_rad_s"] for d in data]).astype(float)
        drift = float(np.mean(drift_true[np.searchsorted(frame, solved["common"][sel])]))
        err = f.errors
        assert np.all(np.abs(f.response - g.response[j]) < 3 * err[:3]), (orbit, gid)
        assert abs(f.drift_rad_s - drift) < 3 * err[3]
        predicted = g.response[j, 2] * f.mean_scan_rate_rad_s + drift
        assert abs(f.predicted_rate_rad_s - predicted) < 0.5 * MAS_RAD
        assert abs(f.predicted_rate_rad_s - predicted) < 3 * f.predicted_rate_err_rad_s
        assert abs(f.noise.sigma_rad_s / g.noise_rad_s[j] - 1) < 0.05, (orbit, gid)
        miss = abs(f.noise.lag1 - g.lag1_correlation[j])
        assert miss < 0.05 and miss < 3 * f.noise.lag1_err, (orbit, gid, miss)
        lag_misses.append(miss)
        assert abs(f.drift_z_correlation) > 0.999 and abs(f.drift_z_correlation_centred) < 0.1
        # the reconstructed rates' own errors are in the residuals, not in the noise estimate
        assert f.residual_rms_rad_s > f.noise.sigma_rad_s
        checked += 1
    assert checked >= 3 * len(solved["gids"]) - 3
    assert max(lag_misses) < 0.03          # the target, on this run


def test_noise_bursts_found_to_the_frame(run, solved):
    """Every burst of a running gyro found: its start within a frame, its end within two (the
    reading after a burst carries the burst's last reset error: the stretch holds it, and the
    change point lands on it or one beyond); a burst across a window edge is found in both
    windows and joined here. Normal data flagged below 0.1 %."""
    frame = FRAME_TICKS
    clock = run["truth"].clock
    n_true = 0
    for gid in solved["gids"]:
        pieces = sorted((b.start_obt_ticks, b.end_obt_ticks) for (o, g), (_, f)
                        in solved["fits"].items() if g == gid for b in f.bursts)
        joined: list = []
        for lo_b, hi_b in pieces:
            if joined and lo_b - joined[-1][1] <= frame:
                joined[-1][1] = max(joined[-1][1], hi_b)
            else:
                joined.append([lo_b, hi_b])
        for lo, hi in run["truth"].gyros[gid].bursts:
            lo_t, hi_t = np.interp([lo, hi], clock.utc_s, clock.obt_s) * OBT_TICK_HZ
            if lo_t < solved["common"][0] + frame or hi_t > solved["common"][-1] - frame:
                continue
            n_true += 1
            match = [b for b in joined if abs(b[0] + frame / 2 - lo_t) <= 1.5 * frame]
            assert match, (gid, lo_t)
            assert abs(match[0][1] - frame / 2 - hi_t) <= 2.5 * frame
    assert n_true >= 1
    # normal data taken for a burst: below 0.1 %
    flagged = total = 0
    for gid in solved["gids"]:
        bursts = run["truth"].gyros[gid].bursts
        for (_, g), (sel, f) in solved["fits"].items():
            if g != gid:
                continue
            tk = solved["common"][sel]
            mine = stretch_mask(tk, f.bursts)
            utc = np.interp(tk / OBT_TICK_HZ, clock.obt_s, clock.utc_s)
            true = np.zeros(len(tk), bool)
            for lo, hi in bursts:
                true |= (utc >= lo - 3) & (utc < hi + 3)
            flagged += int((mine & ~true).sum())
            total += len(tk)
    assert flagged / total < 1e-3, flagged / total


def test_calibrated_rates_within_their_covariance(run, solved):
    """Rates from the three running gyros with each orbit's calibration, against the true
    rates: z rms <= 1.2 per axis (issue 20)."""
    series = sorted(glob.glob(str(run["out"] / "truth" / "series" / "*.npz")))
    data = [np.load(f) for f in series]
    frame = np.concatenate([d["frame_obt_ticks"] for d in data])
    w_true = np.concatenate([d["w_true_rad_s"] for d in data])
    gids = solved["gids"]
    zs = []
    for orbit in sorted({o for o, _ in solved["fits"]}):
        sel = solved["fits"][(orbit, gids[0])][0]
        if sel.sum() < 8000:
            continue
        fits = [solved["fits"][(orbit, g)][1] for g in gids]
        terms = [GyroCalibrationTerms(g, f.response, f.drift_rad_s, f.covariance, f.noise.sigma_rad_s)
                 for g, f in zip(gids, fits)]
        tk = solved["common"][sel]
        g = np.column_stack([solved["rates"][k][sel] for k in gids])
        usable = np.column_stack([f.used for f in fits])
        out = calibrated_rates(tk, g, usable, terms)
        ok = np.isfinite(out.omega_rad_s[:, 0])
        truth = w_true[np.searchsorted(frame, tk)]
        resid = (out.omega_rad_s - truth)[ok]
        zs.append(resid / np.sqrt(out.cov_rad2_s2[ok, :3]))
    z = np.concatenate(zs)
    rms = np.sqrt(np.mean(z ** 2, axis=0))
    assert np.all(rms <= 1.2) and np.all(rms > 0.7), rms
