"""The torque calibration's numerical core (calibrations/torque) on simulated days: per orbit
the coefficients against the truth (z = error / formal error), the tensor, the moments, the
additional-gyro offsets, and the CPU time of one orbit through the core (accelerations,
geometry, eq. 8.7/8.8; reading the bag and OBT -> UTC excluded).

OBT -> UTC and the de-storage times are the truth's (stand-ins for the clock solution and the
gyro node's GyroDestorage until the stage joins them). Usage:
bench_torque_core.py [DAYS] [SEED]  (default 1 day, seed 3; ~30 s a day to simulate).
"""
import pathlib
import sys
import tempfile
import time

import numpy as np

REPO = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from hipcal_ros.calibrations.torque.effects import gyro_induced_torque_unm  # noqa: E402
from hipcal_ros.calibrations.torque.fit import RATIO_NAMES, TERMS, calibrate_orbit  # noqa: E402
from hipcal_ros.mission.constants import MAS_RAD  # noqa: E402
from hipcal_ros.sim.run import simulate  # noqa: E402
from hipcal_ros.sim.truth_reader import load_truth  # noqa: E402
from tests.helpers.torque_sim import FRAME_S, orbit_inputs, read_raw  # noqa: E402


def main():
    days = float(sys.argv[1]) if len(sys.argv) > 1 else 1.0
    seed = int(sys.argv[2]) if len(sys.argv) > 2 else 3
    with tempfile.TemporaryDirectory() as tmp:
        out = pathlib.Path(tmp) / "sim"
        simulate(out, days, seed, progress=False)
        truth = load_truth(out / "truth")
        raw = read_raw(out / "raw")
        events = (out / "truth" / "events.csv").read_text().splitlines()[1:]
    spins, runs = [], []
    for line in events:
        kind, utc, gyro, _ = line.split(",", 3)
        if kind == "gyro_destorage":
            t = float(utc)
            spins += [(t - 5, t + 65), (t + 3655, t + 3725)]
            runs.append((t + 60, t + 3660))
    ev = truth.orbit_events
    orbits = [o for o, k in zip(ev.orbit, ev.kind) if k == "apogee"][:-1]
    all_z, cpu = [], []
    for orbit in orbits:
        o = orbit_inputs(raw, truth, orbit)
        inside = [r for r in runs if o["start_utc_s"] < r[0] < o["end_utc_s"]]
        args = (orbit, o["utc_s"], o["w"], o["q"], o["pos_m"], o["sunlit"])
        kw = dict(frame_s=FRAME_S, firing_utc_s=o["firing_utc_s"], spin_intervals=spins,
                  gyro_intervals=inside)
        times = []
        for _ in range(5):
            t0 = time.process_time()
            sol = calibrate_orbit(*args, **kw)
            times.append(time.process_time() - t0)
        cpu.append(min(times))
        tt = truth.torques
        skip = ("x:const", "y:const") if inside else ()   # truth holds the rotors' share
        z = {t: (sol.value(t) - tt.value(orbit, t)) / sol.sigma(t) for t in TERMS if t not in skip}
        zz = np.array([v for v in z.values() if np.isfinite(v)])
        all_z += list(zz)
        rel = (sol.inertia_ratio - tt.inertia_ratio) / tt.inertia_ratio
        rz = (sol.inertia_ratio - tt.inertia_ratio) / sol.inertia_ratio_sigma
        print(f"orbit {orbit}: {len(o['utc_s'])} frames, {sol.n_used} used, {sol.n_rejected} "
              f"rejected, quality {sol.quality}, cond {sol.condition_number:.1f}, rms "
              f"{sol.rms_residual_rad_s2 / MAS_RAD:.3f} mas/s^2, CPU {min(times) * 1e3:.0f} ms")
        print(f"  coefficients: rms z {np.sqrt(np.mean(zz**2)):.2f}, max |z| {np.abs(zz).max():.2f} "
              f"({max(z, key=lambda t: abs(z[t]))}), |z|<1 {np.mean(np.abs(zz) < 1):.0%}")
        for k, name in enumerate(RATIO_NAMES):
            print(f"  {name:14s} {sol.inertia_ratio[k]: .6f} +- {sol.inertia_ratio_sigma[k]:.6f}"
                  f"  truth {tt.inertia_ratio[k]: .6f}  rel {rel[k]: .4f}  z {rz[k]: .2f}")
        print(f"  moments {np.round(sol.magnetic_moment_am2, 4)} +- "
              f"{np.round(sol.magnetic_moment_sigma_am2, 4)} (truth {tt.magnetic_moment_am2}), "
              f"eclipse z {sol.eclipse_magnetic_moment_z_am2:.4f} +- "
              f"{sol.eclipse_magnetic_moment_z_sigma_am2:.4f} (truth "
              f"{tt.eclipse_magnetic_moment_z_am2})")
        for g in sol.gyro_offsets:
            print(f"  additional gyro {g['start_utc_s']:.0f}: offsets "
                  f"{np.round(g['offset_rad_s2'] / MAS_RAD, 4)} +- "
                  f"{np.round(g['sigma_rad_s2'] / MAS_RAD, 4)} mas/s^2 -> "
                  f"{np.round(gyro_induced_torque_unm(g['offset_rad_s2'], tt.inertia_kg_m2), 3)} uN m")
    all_z = np.array(all_z)
    print(f"all orbits: {all_z.size} coefficients, rms z {np.sqrt(np.mean(all_z**2)):.2f}, "
          f"|z|<1 {np.mean(np.abs(all_z) < 1):.0%}, |z|>3 {np.sum(np.abs(all_z) > 3)}; "
          f"CPU per orbit {np.median(cpu) * 1e3:.0f} ms (min of 5 runs each)")


if __name__ == "__main__":
    main()
