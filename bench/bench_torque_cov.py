"""Honesty of the torque calibration's formal errors, replayed on kept simulations (issue 22:
1 sigma coverage 68 +- 7 % per group over >= 50 seeds), without re-running the pipeline.

Each CACHE/sim_<seed>_3d/torque_inputs.pkl holds what one `hipcal solve` (orbit .. torque) of
that seed gave the torque stage: ``calls`` (orbit -> the arguments of every
:func:`fit.calibrate_orbit` call, ``args``/``kwargs``, and the additional gyros' ``runs``),
``published`` (orbit -> the TorqueCalibration's term/value/sigma/ratio/sratio/m/sm) and
``truth`` (orbit -> the simulator's terms, ratios, moment). The core is re-run on each call
with the stage's config but ``--covariance`` (default the code's), ``--block-s`` and
``--cross-term-blocks``, the published terms formed
as the stage forms them (:func:`stage.published_terms`: the constants with the additional
gyros' offsets), and every determined coefficient's z = (value - truth) / sigma is pooled by
group (Table 8.4's solar terms, the constants, the remaining z terms, the inertia ratios,
the y and z magnetic moments): within 1 / 2 / 3 sigma and rms z, for the seeds asked and,
with ``--split S``, apart for the seeds below S and from S on (a knob tuned on the first,
held out on the second). ``--check``: the replayed sigmas against the published ones, per
orbit where they differ (the cache's were published by the code of its recording, 6bc5524,
with the jackknife: ``--covariance jackknife --check`` shows what has changed since).

Usage:
    bench_torque_cov.py CACHE [--seeds 200:250] [--covariance NAME] [--block-s S]
                        [--cross-term-blocks N] [--split 225] [--check]
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import pathlib
import pickle
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")     # as `hipcal solve` runs (cli.py)
REPO = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402

from hipcal_ros.calibrations.torque.fit import (  # noqa: E402
    CONSTANT_TERMS,
    EXTRA_Z_TERMS,
    SOLAR_TERMS,
    TorqueConfig,
    calibrate_orbit,
)
from hipcal_ros.calibrations.torque.stage import published_terms  # noqa: E402

GROUPS = {"solar (Table 8.4)": set(SOLAR_TERMS), "constants": set(CONSTANT_TERMS),
          "remaining z": set(EXTRA_Z_TERMS)}
ALL_GROUPS = (*GROUPS, "inertia ratios", "moments y, z")


def seed_range(text: str) -> list[int]:
    lo, _, hi = text.partition(":")
    return list(range(int(lo), int(hi))) if hi else [int(lo)]


def published(sol, call) -> dict:
    """The TorqueCalibration's numbers the stage would publish from ``sol``."""
    utc = np.asarray(call["args"][1], float)
    terms, values, sigmas = published_terms(sol, call.get("runs") or [],
                                            float(utc[-1] - utc[0]) if utc.size > 1 else 0.0)
    n = len(sol.term)
    return {"term": terms[:n], "value": values[:n], "sigma": sigmas[:n],
            "ratio": np.asarray(sol.inertia_ratio, float),
            "sratio": np.asarray(sol.inertia_ratio_sigma, float),
            "m": np.asarray(sol.magnetic_moment_am2, float),
            "sm": np.asarray(sol.magnetic_moment_sigma_am2, float)}


def z_values(pub: dict, truth: dict) -> dict[str, list]:
    """z of every determined coefficient of one orbit, by group."""
    out: dict[str, list] = {g: [] for g in ALL_GROUPS}
    for t, v, s in zip(pub["term"], pub["value"], pub["sigma"]):
        tv = truth["terms"].get(t, np.nan)
        if np.isfinite(v) and np.isfinite(s) and np.isfinite(tv):
            for g, names in GROUPS.items():
                if t in names:
                    out[g].append((v - tv) / s)
    zr = (pub["ratio"] - np.asarray(truth["ratio"], float)) / pub["sratio"]
    out["inertia ratios"] += list(zr[np.isfinite(zr)])
    zm = (pub["m"][1:] - np.asarray(truth["m"], float)[1:]) / pub["sm"][1:]
    out["moments y, z"] += list(zm[np.isfinite(zm)])
    return out


def coverage(z) -> str:
    z = np.asarray(z, float)
    z = z[np.isfinite(z)]
    if not z.size:
        return "no values"
    a = np.abs(z)
    return (f"{np.mean(a < 1) * 100:5.1f} / {np.mean(a < 2) * 100:5.1f} / "
            f"{np.mean(a < 3) * 100:5.1f} %  rms z {np.sqrt(np.mean(z**2)):.2f}  ({z.size})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("cache", type=pathlib.Path)
    ap.add_argument("--seeds", default="200:250")
    ap.add_argument("--covariance", default=TorqueConfig().covariance,
                    help="fit's covariance option (default: the code's default; the kept "
                    "configs predate the option and would take it too)")
    ap.add_argument("--block-s", type=float, default=None)
    ap.add_argument("--cross-term-blocks", type=float, default=None,
                    help="covariance shrunk's knob (default the code's)")
    ap.add_argument("--split", type=int, default=None)
    ap.add_argument("--check", action="store_true",
                    help="compare the replayed sigmas with the published ones")
    args = ap.parse_args()
    per_seed: dict[int, dict[str, list]] = {}
    worst = 0.0
    n_orbits = 0
    n_fallback = 0
    n_differ = 0
    t0 = time.process_time()
    for seed in seed_range(args.seeds):
        path = args.cache / f"sim_{seed}_3d" / "torque_inputs.pkl"
        if not path.exists():
            print(f"seed {seed}: no {path}")
            continue
        with open(path, "rb") as fh:
            kept = pickle.load(fh)
        zs: dict[str, list] = {g: [] for g in ALL_GROUPS}
        for orbit, call in sorted(kept["calls"].items()):
            kwargs = dict(call["kwargs"])
            cfg = kwargs.pop("config")
            changes = {"covariance": args.covariance}
            if args.block_s is not None:
                changes["block_s"] = args.block_s
            if args.cross_term_blocks is not None:
                changes["cross_term_blocks"] = args.cross_term_blocks
            cfg = dataclasses.replace(cfg, **changes)
            sol = calibrate_orbit(*call["args"], config=cfg, **kwargs)
            pub = published(sol, call)
            n_fallback += int(sol.n_cov_fallback)
            if args.check and orbit in kept["published"]:
                old = kept["published"][orbit]
                for key in ("sigma", "sratio", "sm"):
                    b = pub[key]
                    a = np.asarray(old[key], float)[:b.size]
                    both = np.isfinite(a) & np.isfinite(b)
                    if both.any():
                        diff = float(np.max(np.abs(a[both] / b[both] - 1)))
                        worst = max(worst, diff)
                        if diff > 1e-9:
                            n_differ += 1
                            print(f"seed {seed} orbit {orbit}: {key} differs by {diff:.1e}")
                    if not np.array_equal(np.isfinite(a), np.isfinite(b)):
                        print(f"seed {seed} orbit {orbit}: {key} determined differs")
            truth = kept["truth"].get(orbit)
            if truth is None or not np.isfinite(pub["value"]).any():
                continue
            n_orbits += 1
            for g, v in z_values(pub, truth).items():
                zs[g] += v
        per_seed[seed] = zs
        print(f"seed {seed}: " + ", ".join(
            f"{g.split()[0]} {np.mean(np.abs(np.asarray(v)) < 1) * 100:.0f} %"
            for g, v in zs.items() if v), flush=True)
    cpu = time.process_time() - t0
    label = args.covariance
    print(f"\ncovariance: {label}; {len(per_seed)} seeds, {n_orbits} orbits, "
          f"{cpu:.0f} s CPU ({cpu / max(n_orbits, 1):.3f} s per orbit, core with accelerations); "
          f"{n_fallback} coefficients given the jackknife's variance")
    if args.check:
        print(f"replayed vs published sigmas: max relative difference {worst:.2e}, "
              f"{n_differ} (orbit, sigma kind) pairs beyond 1e-9")
    parts = [("all", list(per_seed))]
    if args.split is not None:
        parts = [(f"seeds < {args.split}", [s for s in per_seed if s < args.split]),
                 (f"seeds >= {args.split}", [s for s in per_seed if s >= args.split])] + parts
    for name, seeds in parts:
        if not seeds:
            continue
        print(f"{name} ({len(seeds)} seeds): fraction of |z| within 1 / 2 / 3 sigma "
              "(Gaussian 68.3 / 95.4 / 99.7 %)")
        for g in ALL_GROUPS:
            print(f"  {g:18s} {coverage(sum((per_seed[s][g] for s in seeds), []))}")


if __name__ == "__main__":
    main()
