"""Speed of the torque stage (issue 22: one orbit, ~18 000 frames, through the stage in
<= 0.1 s on one core), against the bare least-squares solve of eq. 8.7 on the same arrays, in
the same run.

A bag (default the repository's sample, bags/sample/raw: orbit 1294 whole, 1293 and 1295 cut
by the bag's ends) is solved through the orbit, timetag, clock, gyro, thruster and torque
stages once (``hipcal solve``'s chain, no DDS), recording every block the torque stage is
given; then a fresh :class:`TorqueStage` is fed those blocks ``--repeat`` times and its CPU is
taken (``time.process_time``, one BLAS thread as ``hipcal solve`` runs; min and median):
the whole replay, and per orbit the stage's own solve (``_solve``: frames, OBT -> UTC,
positions, firings, the core). The baseline: ``numpy.linalg.lstsq`` of the last pass's
weighted design of the orbit (three axes stacked, the rows the fit kept), as the core built
it. Then the orbit's CPU by component (each function wrapped, one run).

Usage:
    bench_torque_speed.py [--bag DIR] [--repeat N]      (default the sample bag, 5)
"""
from __future__ import annotations

import argparse
import os
import pathlib
import sys
import tempfile
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")     # as `hipcal solve` runs (cli.py)
REPO = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402
from common import cpu, cpu_by_part, stage_inputs  # noqa: E402

from hipcal_ros.calibrations.torque import accelerations as acc_module  # noqa: E402
from hipcal_ros.calibrations.torque import fit as fit_module  # noqa: E402
from hipcal_ros.calibrations.torque import hits as hits_module  # noqa: E402
from hipcal_ros.calibrations.torque import stage as stage_module  # noqa: E402
from hipcal_ros.estimators.base import config_from  # noqa: E402

TorqueStage, TorqueStageConfig = stage_module.TorqueStage, stage_module.TorqueStageConfig
NODES = ["orbit", "timetag", "clock", "gyro", "thruster", "torque"]
#: the parts timed in the breakdown: (module or class, function name)
PARTS = [(TorqueStage, "_solve"), (TorqueStage, "_calibrate"), (TorqueStage, "_utc"),
         (TorqueStage, "_positions"), (TorqueStage, "_firing_frames"),
         (stage_module, "sunlit_fraction"), (stage_module, "sun_geocentric_m"),
         (stage_module, "calibrate_orbit"), (acc_module, "accelerations"),
         (fit_module, "orbit_geometry"), (fit_module, "solve_orbit"), (fit_module, "_build"),
         (fit_module, "_normal"), (fit_module, "_solve"), (fit_module, "_sandwich"),
         (acc_module, "find_hit_list"), (hits_module, "scan"), (hits_module, "measure")]


def run_stage(inputs) -> TorqueStage:
    stage = TorqueStage(config_from(TorqueStageConfig, {}))
    for topic, block in inputs:
        stage.on_block(topic, block)
    stage.on_end()
    return stage


def per_orbit(inputs) -> dict[int, tuple[float, int, int]]:
    """orbit -> (CPU of its _solve, frames, frames used) of one run (the last solve of it)."""
    out: dict[int, tuple[float, int, int]] = {}
    original = TorqueStage._solve

    def timed(self, w):
        t0 = time.process_time()
        result = original(self, w)
        frames = int(w.own(self.att["obt"].astype(float)).sum())
        out[int(w.orbit)] = (time.process_time() - t0, frames,
                             int(result.calibration.n_used))
        return result
    TorqueStage._solve = timed
    try:
        run_stage(inputs)
    finally:
        TorqueStage._solve = original
    return out


def bare_designs(inputs) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Per orbit with numbers: the last pass's design, rows kept and weighted, stacked."""
    captured: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    current: list[int] = []
    original = fit_module._sandwich

    def sandwich(design, x_free_idx, m_inv, res, keep, weights, *args):
        blocks, ys = [], []
        p = len(design.names)
        for axis, (idx, a, y, _s, _ns) in design.rows.items():
            k = keep[axis]
            sw = np.sqrt(weights[axis][k])
            full = np.zeros((int(k.sum()), p))
            full[:, idx] = a[k] * sw[:, None]
            blocks.append(full)
            ys.append(y[k] * sw)
        x = np.vstack(blocks)
        used = np.zeros(p, bool)
        used[x_free_idx] = True
        captured[current[-1]] = (np.ascontiguousarray(x[:, used]), np.concatenate(ys))
        return original(design, x_free_idx, m_inv, res, keep, weights, *args)
    solve_orbit = fit_module.solve_orbit

    def tagged(orbit, *args, **kwargs):
        current.append(int(orbit))
        return solve_orbit(orbit, *args, **kwargs)
    fit_module._sandwich, fit_module.solve_orbit = sandwich, tagged
    try:
        run_stage(inputs)
    finally:
        fit_module._sandwich, fit_module.solve_orbit = original, solve_orbit
    return captured


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bag", type=pathlib.Path, default=REPO / "bags" / "sample" / "raw")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench_torque_speed_") as tmp:
        inputs = stage_inputs(TorqueStage, args.bag, pathlib.Path(tmp) / "solved",
                              NODES)
    replay_s = cpu(lambda: run_stage(inputs), args.repeat)
    runs = [per_orbit(inputs) for _ in range(args.repeat)]
    designs = bare_designs(inputs)
    print(f"torque stage alone on {args.bag}: {len(inputs)} input blocks; CPU of "
          f"{args.repeat} runs, one BLAS thread")
    print(f"  whole replay (every block, every orbit) min {min(replay_s):.3f} s, median "
          f"{np.median(replay_s):.3f} s")
    for orbit in sorted(runs[0]):
        s = [r[orbit][0] for r in runs]
        _, frames, used = runs[0][orbit]
        line = (f"  orbit {orbit}: {frames} frames ({used} used), stage solve min "
                f"{min(s):.3f} s, median {np.median(s):.3f} s")
        if orbit in designs:
            x, y = designs[orbit]
            bare = cpu(lambda x=x, y=y: np.linalg.lstsq(x, y, rcond=None), args.repeat)
            line += (f"; bare lstsq ({x.shape[0]} x {x.shape[1]}) min {min(bare):.3f} s: "
                     f"stage / bare {min(s) / min(bare):.1f}x")
        print(line)
    total, spent = cpu_by_part(PARTS, lambda: run_stage(inputs), qualified=True)
    print(f"  by component (one wrapped run, {total:.3f} s; nested parts inside their "
          "callers: _solve > _calibrate > calibrate_orbit > accelerations, orbit_geometry, "
          "solve_orbit > _build, _normal, _solve, _sandwich; accelerations > find_hit_list (the "
          "hits) > scan, measure):")
    for name, s in sorted(spent.items(), key=lambda kv: -kv[1]):
        print(f"    {name:<28} {s:6.3f} s  {s / total:6.1%}")
    return 0


if __name__ == "__main__":
    status = main()
    if status:
        sys.exit(status)
