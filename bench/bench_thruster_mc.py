"""Honesty of the thruster core's formal errors over simulated seeds (issue 21: 1 sigma
coverage 68 +- 7 % per parameter over >= 50 seeds; run fewer for a first look): each seed
simulates DAYS (default 2), solves one window from the bag's arrays and compares zero points,
gains and couplings with the truth. Usage: bench_thruster_mc.py [SEEDS] [DAYS]."""
from __future__ import annotations

import pathlib
import sys
import tempfile

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tests"))
from helpers.thruster_sim import load_run  # noqa: E402
from hipcal_ros.calibrations.thruster.window import solve_window  # noqa: E402
from hipcal_ros.sim.run import simulate  # noqa: E402


def one(seed: int, days: float):
    with tempfile.TemporaryDirectory() as tmp:
        run = pathlib.Path(tmp) / "run"
        simulate(run, days, seed, progress=False)
        d = load_run(run)
    f = solve_window(d["ticks"], d["rates"], d["f_ticks"], d["f_thr"], d["f_units"],
                     destorage_spins=d["spins"]).fit
    day = sorted({int(r["mission_day"]) for r in d["daily"]})[len({r["mission_day"] for r in d["daily"]}) // 2]
    rows = {int(r["thruster"]): r for r in d["daily"] if int(r["mission_day"]) == day}
    zp = np.array([float(rows[k]["zero_point_units"]) for k in range(6)])
    g = np.array([float(rows[k]["gain_rad_s_per_unit"]) for k in range(6)])
    cfg = d["scenario"]["thrusters"]
    c = np.concatenate([cfg["cross_coupling_plus_z"], cfg["cross_coupling_minus_z"]])
    est_c = np.concatenate([f.cross_coupling_plus_z, f.cross_coupling_minus_z])
    sig_c = np.concatenate([f.sigma_cross_coupling_plus_z, f.sigma_cross_coupling_minus_z])
    return {"zp_err": f.zero_point_units - zp, "zp_z": (f.zero_point_units - zp) / f.sigma_zero_point_units,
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


if __name__ == "__main__":
    main()
