"""Honesty of the thruster core's formal errors over simulated seeds (issue 21: 1 sigma
coverage 68 +- 7 % per parameter over >= 50 seeds; run fewer for a first look): each seed
simulates DAYS (default 2), solves one window from the bag's arrays and compares zero points,
gains and couplings with the truth; the residual noise against the firing noise alone and
with the measured - true changes' rms in quadrature (what the seed's figure, measured on
reconstructed attitude, holds), the thrusters' own noise estimate; and per thruster the
Cramer-Rao bound of the zero point from the window's on-times and that noise (ideal: the
firing noise alone, as if the rates were exact), with the fraction within 0.05 units it
implies. Usage: bench_thruster_mc.py [SEEDS] [DAYS]."""
from __future__ import annotations

import pathlib
import sys
import tempfile

import numpy as np
from scipy.special import erf

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tests"))
from helpers.thruster_sim import load_run, true_event_changes  # noqa: E402
from hipcal_ros.calibrations.thruster.inputs import THRUSTER_AXIS  # noqa: E402
from hipcal_ros.calibrations.thruster.window import solve_window  # noqa: E402
from hipcal_ros.sim.run import simulate  # noqa: E402


def one(seed: int, days: float):
    with tempfile.TemporaryDirectory() as tmp:
        run = pathlib.Path(tmp) / "run"
        simulate(run, days, seed, progress=False)
        d = load_run(run)
    res = solve_window(d["ticks"], d["rates"], d["f_ticks"], d["f_thr"], d["f_units"],
                       destorage_spins=d["spins"])
    f, ev, ch = res.fit, res.events, res.changes
    day = sorted({int(r["mission_day"]) for r in d["daily"]})[len({r["mission_day"] for r in d["daily"]}) // 2]
    rows = {int(r["thruster"]): r for r in d["daily"] if int(r["mission_day"]) == day}
    zp = np.array([float(rows[k]["zero_point_units"]) for k in range(6)])
    g = np.array([float(rows[k]["gain_rad_s_per_unit"]) for k in range(6)])
    cfg = d["scenario"]["thrusters"]
    c = np.concatenate([cfg["cross_coupling_plus_z"], cfg["cross_coupling_minus_z"]])
    est_c = np.concatenate([f.cross_coupling_plus_z, f.cross_coupling_minus_z])
    sig_c = np.concatenate([f.sigma_cross_coupling_plus_z, f.sigma_cross_coupling_minus_z])
    noise = float(rows[0]["noise_rad_s"])
    err = ch.dw_rad_s - true_event_changes(ev, d["true_fire"])
    used = ch.measured & ~ev.artificial
    used[f.outliers] = False
    e_rms, crb, crb_ideal = np.full(6, np.nan), np.full(6, np.nan), np.full(6, np.nan)
    for k in range(6):
        sel = used & (ev.units[:, k] > 0) & np.isfinite(err[:, THRUSTER_AXIS[k]])
        u = ev.units[sel, k].astype(float)
        e_rms[k] = np.sqrt(np.mean(err[sel, THRUSTER_AXIS[k]]**2))
        # x-intercept of a line in the on-time: sigma/gain sqrt(1/n + (mean u - zp)^2 / Sxx)
        lever = np.sqrt(1 / u.size + (u.mean() - zp[k])**2 / np.sum((u - u.mean())**2))
        crb[k] = np.hypot(noise, e_rms[k]) / g[k] * lever
        crb_ideal[k] = noise / g[k] * lever
    return {"residual_alone": f.residual_rad_s / noise,
            "residual_expected": f.residual_rad_s / np.hypot(noise, e_rms),
            "own_noise": f.own_noise_rad_s / noise, "crb": crb, "crb_ideal": crb_ideal,
            "zp_err": f.zero_point_units - zp, "sigma_zp": f.sigma_zero_point_units, "zp_z": (f.zero_point_units - zp) / f.sigma_zero_point_units,
            "gain_rel": f.gain_rad_s_per_unit / g - 1,
            "gain_z": (f.gain_rad_s_per_unit - g) / f.sigma_gain_rad_s_per_unit,
            "c_err": est_c - c, "c_z": (est_c - c) / sig_c, "noise": f.noise_rad_s,
            "noise_true": float(rows[0]["noise_rad_s"])}


def main():
    seeds = int(sys.argv[1]) if len(sys.argv) > 1 else 10
    days = float(sys.argv[2]) if len(sys.argv) > 2 else 2.0
    out = []
    for s in range(seeds):
        r = one(100 + s, days)
        out.append(r)
        print(f"seed {100 + s}: |dzp| max {np.max(np.abs(r['zp_err'])):.3f} units, |z| max "
              f"{np.max(np.abs(r['zp_z'])):.1f}; |dgain| max {np.max(np.abs(r['gain_rel'])) * 100:.2f} %; "
              f"|dc| max {np.max(np.abs(r['c_err'])):.4f}", flush=True)
    for key in ("zp_z", "gain_z", "c_z"):
        z = np.array([r[key] for r in out])
        print(f"{key}: rms {np.sqrt(np.mean(z**2)):.2f}, within 1 sigma {np.mean(np.abs(z) < 1) * 100:.0f} %,"
              f" within 3 sigma {np.mean(np.abs(z) < 3) * 100:.0f} % ({z.size} values)")
    zp = np.array([r["zp_err"] for r in out])
    print(f"zero points within 0.05 units: {np.mean(np.abs(zp) < 0.05) * 100:.0f} %; rms error "
          f"{np.sqrt(np.mean(zp**2)):.3f} units")
    g = np.array([r["gain_rel"] for r in out])
    print(f"gains within 0.5 %: {np.mean(np.abs(g) < 0.005) * 100:.0f} %; rms {np.sqrt(np.mean(g**2)) * 100:.2f} %")
    c = np.array([r["c_err"] for r in out])
    print(f"couplings within 0.003: {np.mean(np.abs(c) < 0.003) * 100:.0f} %; rms {np.sqrt(np.mean(c**2)):.4f}")
    n = np.array([r["noise"] / r["noise_true"] for r in out])
    print(f"scatter per axis / firing noise: mean {np.round(n.mean(0), 2)}")
    ra, re, own = (np.array([r[k] for r in out]) for k in ("residual_alone", "residual_expected",
                                                            "own_noise"))
    print(f"residual / firing noise: median {np.median(ra):.2f}; / (firing noise (+) measured - "
          f"true rms): median {np.median(re):.2f}, within 10 % {np.mean(np.abs(re - 1) <= 0.1) * 100:.0f} %;"
          f" own noise / firing noise: median {np.median(own):.2f}")
    crb, ideal, sig = (np.array([r[k] for r in out]) for k in ("crb", "crb_ideal", "sigma_zp"))
    print(f"zero point Cramer-Rao sigma per window: median {np.median(crb):.3f} units (range "
          f"{crb.min():.3f}-{crb.max():.3f}; formal sigma median {np.median(sig):.3f}), within 0.05 "
          f"implied {np.mean(erf(0.05 / (np.sqrt(2) * crb))) * 100:.0f} %; ideal (exact rates) "
          f"{np.median(ideal):.3f} units, {np.mean(erf(0.05 / (np.sqrt(2) * ideal))) * 100:.0f} %")


if __name__ == "__main__":
    main()
