"""The clock stage over a long simulated run (seed 8.2 accuracy): offset and per-orbit mean
rate against the truth with the fraction within 3 sigma, per orbit and over all formats,
the fractions within 1/2/3 sigma over every format (those inside a heater shift's
transition too) and over every untagged OBT of the spans (each format counter in a gap),
heater breaks found / located within one format / sized within 10 % / false, spline against
cubic residual rms on the orbits with long eclipses, and formats per second through the stage.

The run starts on 1990-03-10 (mission day 433: the eclipse season with the mission's longest
eclipses) and raises the rate of random heater anomalies to 36 a year (the default, 1.5 a
year, gives none in most 30-day runs) so that a few breaks of 1-10 ms are in it; everything
else is the default scenario. Inputs come from the orbit and time tagging stages run on the
bag (no DDS). Usage: bench_clock.py [DAYS] [SEED] [KEEP_DIR] [TAG_NOISE_US]  (default 30 days,
seed 1; KEEP_DIR keeps the run, and a run kept there is reused; TAG_NOISE_US replaces the
scenario's assumed 200 us white noise of a ground time tag, to see how the errors scale).
"""
import pathlib
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tests"))
from helpers.clock_data import latest, run_clock, upstream  # noqa: E402
from hipcal_ros.calibrations.clock.accuracy import clock_accuracy  # noqa: E402
from hipcal_ros.clock_model import offset_s  # noqa: E402
from hipcal_ros.estimators.clock import TAGGED_TOPIC  # noqa: E402
from hipcal_ros.mission.constants import OBT_TICK_HZ  # noqa: E402
from hipcal_ros.sim.run import simulate  # noqa: E402
from hipcal_ros.sim.truth_reader import load_truth  # noqa: E402

START = "1990-03-10"
BREAKS = {"clock": {"heater_anomaly_rate_per_year": 36.0}}


def per_orbit_fit(solution, corrected, truth) -> float | None:
    """Fraction of the orbit's calibrated formats whose fit error (against truth + the
    format's remaining delay error) is within 3 sigma."""
    fig = clock_accuracy([solution], corrected, truth)
    return fig.get("fit_within_3_sigma")


def main(days: float, seed: int, tag_noise_us: float | None = None) -> None:
    overrides = {**BREAKS}
    if tag_noise_us is not None:
        overrides["ground"] = {"tag_noise_s": tag_noise_us * 1e-6}
    with tempfile.TemporaryDirectory() as tmp:
        run = pathlib.Path(sys.argv[3]) if len(sys.argv) > 3 else pathlib.Path(tmp) / "run"
        t0 = time.perf_counter()
        if (run / "raw").exists():   # a kept run of an earlier call
            print(f"  reusing the simulated run in {run}", flush=True)
        else:
            simulate(run, days, seed, start=START, overrides=overrides, progress=False)
            print(f"  simulated {days:g} d from {START} in {time.perf_counter() - t0:.0f} s",
                  flush=True)
        t0 = time.perf_counter()
        blocks = upstream(run, goldstone_from_launch=False)
        print(f"  orbit + timetag stages in {time.perf_counter() - t0:.0f} s", flush=True)
        truth = load_truth(run)
    n_formats = sum(len(b) for t, b in blocks if t == TAGGED_TOPIC)
    t0 = time.perf_counter()
    stage, out, rejected = run_clock(blocks)
    wall = time.perf_counter() - t0
    print(f"  clock stage: {n_formats} corrected formats (all revisions) in {wall:.1f} s: "
          f"{n_formats / wall:.0f} formats/s; {len(out)} solutions, {stage.revisions} "
          f"revisions; rejected {rejected or 'none'}")
    corrected = [b for t, b in blocks if t == TAGGED_TOPIC]
    fig = clock_accuracy(out, corrected, truth)
    print(f"  breaks: {fig['breaks_true']:.0f} true (sizes "
          f"{np.round(np.sort(np.abs(truth.clock.break_size_s)) * 1e3, 1).tolist()} ms), "
          f"{fig['breaks_found']:.0f} found, {fig['breaks_located']:.0f} within one format "
          f"({fig['breaks_located_in_gap']:.0f} of them in the gap of the data where it fell; "
          f"worst {fig.get('break_location_error_max_s', float('nan')):.1f} s), "
          f"{fig['breaks_sized']:.0f} sized within 10 %, size within 3 sigma "
          f"{fig['breaks_size_within_3_sigma']:.0f}, {fig['breaks_false']:.0f} false")
    for sol in sorted(latest(out).values(), key=lambda s: s.orbit):
        for b, v, e in zip(sol.break_obt_s, sol.break_size_s, sol.break_size_sigma_s):
            print(f"    orbit {sol.orbit}: break at OBT {b:.1f} s, size {v * 1e3:+.3f} "
                  f"+- {e * 1e3:.3f} ms")
    print(f"  offset vs truth over all formats: rms {fig['offset_rms_s'] * 1e6:.1f} us, within "
          f"3 sigma {fig['offset_within_3_sigma'] * 100:.1f} % (sigma median "
          f"{fig['sigma_median_s'] * 1e6:.1f} us); the delay error left in the corrected times "
          f"{fig['delay_residual_rms_s'] * 1e6:.0f} us rms")
    for key, what in (("offset", "every format"),
                      ("untagged", "every untagged OBT (format counters in the gaps)")):
        if f"{key}_n" in fig:
            print(f"  {what}: {fig[f'{key}_n']:.0f}, within 1/2/3 sigma "
                  f"{fig[f'{key}_within_1_sigma'] * 100:.1f} / "
                  f"{fig[f'{key}_within_2_sigma'] * 100:.1f} / "
                  f"{fig[f'{key}_within_3_sigma'] * 100:.1f} %, rms z {fig[f'{key}_rms_z']:.2f}, "
                  f"max |z| {fig[f'{key}_max_abs_z']:.1f}")
    if "untagged_rms_s" in fig:
        print(f"  untagged OBT vs truth: rms {fig['untagged_rms_s'] * 1e6:.1f} us (sigma median "
              f"{fig['untagged_sigma_median_s'] * 1e6:.1f} us)")
    print(f"  fit vs truth + that delay error: rms {fig['fit_rms_s'] * 1e6:.1f} us, within "
          f"3 sigma {fig['fit_within_3_sigma'] * 100:.1f} %")
    if "offset_calibrated_rms_s" in fig:
        print(f"  formats of calibrated delay (hand-over errors as zero-point priors): rms "
              f"{fig['offset_calibrated_rms_s'] * 1e6:.0f} us, chi2 per format "
              f"{fig['offset_calibrated_chi2']:.2f}, within 3 sigma "
              f"{fig['offset_calibrated_within_3_sigma'] * 100:.1f} %")
    if "offset_uncalibrated_rms_s" in fig:
        print(f"  formats of uncalibrated delay (level bridged from calibrated passes): rms "
              f"{fig['offset_uncalibrated_rms_s'] * 1e6:.0f} us, chi2 per format "
              f"{fig['offset_uncalibrated_chi2']:.2f}")
    print(f"  mean rate per orbit: error rms {fig['mean_rate_error_rms']:.2e}, max "
          f"{fig['mean_rate_error_max']:.2e}; within 3 sigma in "
          f"{fig.get('mean_rate_within_3_sigma', float('nan')) * 100:.0f} % of orbits (sigma "
          f"median {fig.get('mean_rate_sigma_median', float('nan')):.1e})")
    if "mean_rate_calibrated_error_rms" in fig:
        print(f"  mean rate on the {fig['mean_rate_calibrated_orbits']:.0f} orbits (quality 0) "
              f"whose every format has a calibrated delay: error rms "
              f"{fig['mean_rate_calibrated_error_rms']:.2e}, max "
              f"{fig['mean_rate_calibrated_error_max']:.2e}")
    if "orbits_within_3_sigma" in fig:
        print(f"  one z per orbit and yardstick (offset at a calibrated and at an uncalibrated "
              f"format, mean rate): orbits with every |z| <= 3: "
              f"{fig['orbits_within_3_sigma'] * 100:.1f} % of {fig['orbits_judged']:.0f}")
    best = latest(out)
    fractions = []
    for o, s in sorted(best.items()):
        f = per_orbit_fit(s, corrected, truth)
        if f is not None:
            fractions.append(f)
    fractions = np.array(fractions)
    print(f"  per orbit ({fractions.size}): fraction of formats within 3 sigma median "
          f"{np.median(fractions) * 100:.1f} %, worst {fractions.min() * 100:.1f} %; orbits with "
          f">= 99 %: {(fractions >= 0.99).mean() * 100:.0f} %, >= 95 %: "
          f"{(fractions >= 0.95).mean() * 100:.0f} %")
    quality = {}
    for s in best.values():
        quality[s.quality] = quality.get(s.quality, 0) + 1
    print(f"  quality bits per orbit: {quality}")
    long = [(o, v) for o, v in sorted(stage.rms_by_orbit.items()) if v[2] >= 3600.0]
    if long:
        spl = np.array([v[0] for _, v in long])
        cub = np.array([v[1] for _, v in long])
        print(f"  {len(long)} orbits with eclipses >= 60 min: residual rms spline median "
              f"{np.median(spl) * 1e6:.0f} us (max {spl.max() * 1e6:.0f}), cubic median "
              f"{np.median(cub) * 1e6:.0f} us (max {cub.max() * 1e6:.0f}); spline below cubic on "
              f"{(spl < cub).sum()} of {len(long)}")
        for o, (a, b, e) in long[:6]:
            print(f"    orbit {o}: eclipse {e / 60:.0f} min, spline {a * 1e6:.0f} us, cubic "
                  f"{b * 1e6:.0f} us")
    spans = [s for s in best.values() if len(s.coefficients)]
    if spans:
        s = spans[len(spans) // 2]
        x = np.linspace(s.obt_start_ticks, s.obt_end_ticks, 5) / OBT_TICK_HZ
        print(f"  e.g. orbit {s.orbit}: sigma at 5 points "
              f"{np.round(offset_s(s, x)[1] * 1e6, 1).tolist()} us; knots "
              f"{len(s.knots_obt_s)}; rates {s.min_rate:.3e}..{s.max_rate:.3e}")


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 30.0,
         int(sys.argv[2]) if len(sys.argv) > 2 else 1,
         float(sys.argv[4]) if len(sys.argv) > 4 else None)
