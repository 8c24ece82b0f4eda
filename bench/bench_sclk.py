"""`hipcal export-sclk` over a long run of fitted clock solutions: records per orbit for
several stated maxima, export time, kernel size, SPICE load time and SPICE's deviation from
the clock model on a dense grid.

    .venv/bin/python bench/bench_sclk.py [DAYS] [TAG_NOISE_US] [KNOT_SPACING_S]

Solutions are least-squares splines (tests/helpers/clock_solutions.py) fitted to realistic
TT - OBT offsets (drift 1e-6, orbit and spin modulation, eclipse cooling, two heater
shifts of +3 and -2 ms) with white tag noise on every format; the clock node's own
solutions replace them once it runs on the simulator.
"""
import pathlib
import subprocess
import sys
import tempfile
import time

import numpy as np
import spiceypy as spice

REPO = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from hipcal_ros.clock_model import ClockModel  # noqa: E402
from tests.helpers.clock_solutions import (  # noqa: E402
    ORBIT_S,
    ClockTruth,
    orbit_solutions,
    write_bag,
    write_lsk,
)


def main() -> None:
    days = float(sys.argv[1]) if len(sys.argv) > 1 else 30.0
    noise_us = float(sys.argv[2]) if len(sys.argv) > 2 else 200.0
    spacing_s = float(sys.argv[3]) if len(sys.argv) > 3 else 3600.0
    orbits = int(days * 86400 / ORBIT_S)
    truth = ClockTruth(steps=((days * 86400 * 0.3, 3e-3), (days * 86400 * 0.7, -2e-3)))
    t0 = time.perf_counter()
    solutions = orbit_solutions(truth, orbits, sigma_s=noise_us * 1e-6, seed=1,
                                knot_spacing_s=spacing_s)
    fit_s = time.perf_counter() - t0
    model = ClockModel(solutions)
    ticks = np.unique(np.concatenate([np.linspace(s.obt_start_ticks, s.obt_end_ticks, 200)
                                      for s in solutions]).astype(np.int64))
    expected, sigma = model.tt_s(ticks.astype(np.uint64))
    print(f"  {orbits} orbits ({days:g} d) fitted in {fit_s:.1f} s: tag noise {noise_us:g} us, "
          f"knots every {spacing_s:g} s, median formal error of the model "
          f"{np.nanmedian(sigma) * 1e6:.2f} us")
    with tempfile.TemporaryDirectory() as tmp:
        tmp_path = pathlib.Path(tmp)
        bag = write_bag(tmp_path / "solutions", solutions)
        lsk = write_lsk(tmp_path / "naif.tls")
        for max_us in (1.0, 2.0, 5.0):
            out = tmp_path / f"hip_{max_us:g}.tsc"
            t0 = time.perf_counter()
            result = subprocess.run([sys.executable, "-m", "hipcal_ros.cli", "export-sclk",
                                     str(bag), "--out", str(out), "--quiet",
                                     "--max-error-us", f"{max_us:g}"],
                                    capture_output=True, text=True)
            export_s = time.perf_counter() - t0
            if result.returncode != 0:
                print(f"  max {max_us:g} us: export failed: {result.stderr.strip()}")
                continue
            records = int(result.stdout.split(" records")[0].split(", ")[-1])
            stated = float(result.stdout.split("clock model ")[1].split(" us")[0])
            spice.kclear()
            spice.furnsh(str(lsk))
            t0 = time.perf_counter()
            spice.furnsh(str(out))
            load_s = time.perf_counter() - t0
            start = int(solutions[0].obt_start_ticks)
            t0 = time.perf_counter()
            got = np.array([spice.unitim(spice.sct2e(-999, float(t - start)), "ET", "TDT")
                            for t in ticks])
            per_call_us = (time.perf_counter() - t0) / ticks.size * 1e6
            error = np.abs(got - expected)
            print(f"  max {max_us:g} us: {records} records ({records / orbits:.0f}/orbit, "
                  f"{records / orbits * 3 * 2800 / 1e3:.0f}k pool values for 2800 orbits), "
                  f"kernel {out.stat().st_size / 1e6:.2f} MB, export {export_s:.1f} s "
                  f"(process included); achieved max {stated:.3f} us (kernel arithmetic); "
                  f"SPICE: furnsh {load_s:.2f} s, sct2e+unitim {per_call_us:.0f} us/call, |kernel - model| "
                  f"max {error.max() * 1e6:.3f} us, rms {np.sqrt(np.mean(error ** 2)) * 1e6:.3f}"
                  f" us over {ticks.size} ticks")
        spice.kclear()


if __name__ == "__main__":
    main()
