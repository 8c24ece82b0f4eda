"""`hipcal export-sclk` as a process: a real solutions bag in, a kernel SPICE loads out, the
figures on stdout, and one line with exit 2 for input it cannot use."""
import subprocess
import sys

import numpy as np
import spiceypy as spice

from hipcal_ros.clock_model import ClockModel
from hipcal_ros.mission.constants import OBT_TICK_HZ
from tests.helpers.clock_solutions import ClockTruth, orbit_solutions, write_bag, write_lsk

HIPCAL = [sys.executable, "-m", "hipcal_ros.cli"]


def run(*args):
    return subprocess.run([*HIPCAL, "export-sclk", *map(str, args)], capture_output=True,
                          text=True, timeout=120)


def test_export_process_writes_a_kernel_spice_evaluates_like_the_model(tmp_path):
    solutions = orbit_solutions(ClockTruth(steps=((20_000.0, 4e-3),)), 2, seed=7)
    bag = write_bag(tmp_path / "solutions", solutions)
    out = tmp_path / "hip.tsc"
    result = run(bag, "--out", out, "--max-error-us", "0.5", "--spacecraft-id", "-1989")
    assert result.returncode == 0, result.stderr
    assert "stated maximum 0.5 us" in result.stdout and "SCLK ID -1989" in result.stdout
    spice.kclear()
    try:
        spice.furnsh(str(write_lsk(tmp_path / "naif.tls")))
        spice.furnsh(str(out))
        ticks = np.linspace(solutions[0].obt_start_ticks, solutions[1].obt_end_ticks,
                            500).astype(np.int64)
        expected, _ = ClockModel(solutions).tt_s(ticks.astype(np.uint64))
        got = [spice.unitim(spice.scs2e(-1989, f"1/{t // 230400}:{t % 230400}"), "ET", "TDT")
               for t in ticks]
        assert np.max(np.abs(np.array(got) - expected)) <= 0.5e-6
        assert ticks[-1] - ticks[0] > 2 * 38_000 * OBT_TICK_HZ * 0.99
    finally:
        spice.kclear()


def test_unusable_input_is_one_line_and_exit_2(tmp_path):
    for args in ((tmp_path / "nothing", "--out", tmp_path / "k.tsc"),
                 (tmp_path, "--out", tmp_path / "k.tsc")):            # a folder, no bag
        result = run(*args)
        assert result.returncode == 2
        assert len(result.stderr.strip().splitlines()) == 1, result.stderr
        assert result.stderr.startswith("hipcal export-sclk: ")
        assert "Traceback" not in result.stderr
    assert not (tmp_path / "k.tsc").exists()


def test_a_directory_as_out_is_refused_and_nothing_is_left_in_the_working_directory(tmp_path):
    bag = write_bag(tmp_path / "solutions", orbit_solutions(ClockTruth(), 1, seed=3))
    (tmp_path / "kernels").mkdir()
    for out in ("kernels/", "kernels"):
        result = subprocess.run([*HIPCAL, "export-sclk", str(bag), "--out", out],
                                capture_output=True, text=True, timeout=120, cwd=tmp_path)
        assert result.returncode == 2, result.stderr
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and "is a directory; name the kernel file" in lines[0], lines
    assert sorted(p.name for p in tmp_path.iterdir()) == ["kernels", "solutions"]
    assert not any((tmp_path / "kernels").iterdir())
