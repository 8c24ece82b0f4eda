"""hipcal export-sclk: clock solutions fitted to realistic offsets, written to a real bag,
exported by the CLI and read back by SPICE itself (spiceypy: furnsh, sct2e / scs2e, unitim)
against ClockModel on a dense grid, breaks and partition edges included."""
import dataclasses

import numpy as np
import pytest
import spiceypy as spice

from hipcal_ros import cli, sclk
from hipcal_ros.bag import BagWriter, cdr
from hipcal_ros.blocks import ClockSolution
from hipcal_ros.clock_model import ClockModel
from hipcal_ros.mission.constants import FORMAT_TICKS, OBT_TICK_HZ
from hipcal_ros.topics import SOLUTION_QOS
from tests.helpers.clock_solutions import (
    ORBIT_S,
    ClockTruth,
    fit,
    orbit_solutions,
    write_bag,
    write_lsk,
)

SC = -999


@pytest.fixture
def spice_pool(tmp_path):
    spice.kclear()
    spice.furnsh(str(write_lsk(tmp_path / "naif.tls")))
    yield spice
    spice.kclear()


def no_data(orbit, first, last, stamp):
    return ClockSolution(
        stamp_utc_ns=stamp, orbit=orbit, obt_start_ticks=first, obt_end_ticks=last,
        model="spline", degree=3, knots_obt_s=np.zeros(0), coefficients=np.zeros(0),
        coefficient_sigma_s=np.zeros(0), information_band=np.zeros(0), mean_rate=0.0,
        min_rate=0.0, max_rate=0.0, rms_residual_s=0.0, n_used=0, n_rejected=0, revision=0,
        break_obt_s=np.zeros(0), break_size_s=np.zeros(0),
        quality=ClockSolution.QUALITY_NO_DATA)


@pytest.fixture(scope="module")
def mission():
    """Orbits 1-3 touching, a +3 ms break in orbit 2 and a -2 ms one in orbit 3, orbit 4
    without data (a 2 h gap), orbit 5, then an OBT counter reset and orbits 6-7; orbit 1
    published twice (revision 0 biased by 1 ms, revision 1 right)."""
    truth = ClockTruth(steps=((50_000.0, 3e-3), (90_000.0, -2e-3)))
    first = orbit_solutions(truth, 4, gap_after={3: 7200.0}, seed=1)
    first[3] = dataclasses.replace(first[3], orbit=5)
    gap = no_data(4, first[2].obt_end_ticks + FORMAT_TICKS, first[3].obt_start_ticks
                  - FORMAT_TICKS, first[2].stamp_utc_ns + 1)
    resumed_s = 4 * ORBIT_S + 7200.0 + 600.0            # the counter restarts 10 min later
    second = orbit_solutions(truth, 2, first_orbit=6, obt0_ticks=10_000_000,
                             elapsed0_s=resumed_s, seed=2)
    rev0 = first[0]
    ticks = np.arange(rev0.obt_start_ticks, rev0.obt_end_ticks + 1, 4 * FORMAT_TICKS,
                      dtype=np.int64)
    biased = fit(1, ticks, np.asarray(ClockModel([rev0]).tt_s(ticks)[0]) - ticks / OBT_TICK_HZ
                 + 1e-3, 10e-6, stamp_utc_ns=rev0.stamp_utc_ns - 1)
    revised = dataclasses.replace(rev0, revision=1, stamp_utc_ns=first[1].stamp_utc_ns + 5)
    published = [biased] + first[1:3] + [revised, gap, first[3]] + second
    return published, [revised] + first[1:], second


def export(tmp_path, bag, *extra):
    out = tmp_path / "hip.tsc"
    code = cli.main(["export-sclk", str(bag), "--out", str(out), "--quiet", *extra])
    return code, out


def pool_ints(name):
    return np.array(spice.gdpool(name, 0, 100), float)


def kernel_tt(clock_id, partition, ticks):
    """TDT of counter readings through SPICE: encoded SCLK from the kernel's partitions,
    sct2e, then ET -> TDT."""
    n = abs(clock_id)
    start, end = pool_ints(f"SCLK_PARTITION_START_{n}"), pool_ints(f"SCLK_PARTITION_END_{n}")
    offset = float(np.sum(end[:partition - 1] - start[:partition - 1]))
    encoded = offset + (np.asarray(ticks, np.int64) - int(start[partition - 1])).astype(float)
    return np.array([spice.unitim(spice.sct2e(clock_id, float(e)), "ET", "TDT")
                     for e in encoded])


def grid(solutions, per_orbit=300):
    """Dense ticks over each solution's span plus the ticks around its breaks and ends."""
    out = []
    for s in solutions:
        a, b = int(s.obt_start_ticks), int(s.obt_end_ticks)
        ticks = [np.linspace(a, b, per_orbit).astype(np.int64), [a, a + 1, b - 1, b]]
        for br in s.break_obt_s:
            t = sclk.first_tick_at_or_after(float(br))
            ticks.append(np.arange(t - 3, t + 4))
        out.append(np.concatenate(ticks))
    ticks = np.unique(np.concatenate(out))
    return ticks


def test_kernel_read_by_spice_follows_the_model_within_the_stated_maximum(
        tmp_path, mission, spice_pool, capsys):
    published, part1, part2 = mission
    bag = write_bag(tmp_path / "solutions", published)
    code, out = export(tmp_path, bag)
    printed = capsys.readouterr()
    assert code == 0, printed.err
    assert "max deviation from the clock model" in printed.out
    stated = float(printed.out.split("max deviation from the clock model ")[1].split(" us")[0])
    rounding = float(printed.out.split("+ up to ")[1].split(" us")[0])
    assert 0 < stated and stated + rounding <= 1.0
    assert rounding == pytest.approx(3 * np.spacing(3.07e8) * 1e6, abs=1e-3)
    text = out.read_text()
    assert "Achieved maximum over" in text and f"{stated:.3f} us" in text
    spice.furnsh(str(out))
    assert spice.gdpool("SCLK_PARTITION_START_999", 0, 10).size == 2   # the reset
    worst = 0.0
    for partition, sols in ((1, part1), (2, part2)):
        model = ClockModel(sols)                 # one partition: no recurring tick
        ticks = grid(sols)
        expected, _ = model.tt_s(ticks.astype(np.uint64))
        inside = np.isfinite(expected)
        assert inside.mean() > 0.95
        got = kernel_tt(SC, partition, ticks[inside])
        error = np.abs(got - expected[inside])
        worst = max(worst, error.max())
        assert error.max() <= 1e-6, (partition, ticks[inside][np.argmax(error)], error.max())
    # SPICE's figure is within the one the export states (its TDT <-> ET rounding added;
    # our ET -> TDT back through unitim rounds once more)
    assert worst <= (stated + rounding) * 1e-6 + np.spacing(3.1e8)
    assert worst > 0.5 * stated * 1e-6            # and the statement is no loose bound
    # the breaks are in the kernel: +3 ms and -2 ms between the tick before and the break
    for s, size in ((part1[1], 3e-3), (part1[2], -2e-3)):
        t = sclk.first_tick_at_or_after(float(s.break_obt_s[0]))
        before, after = kernel_tt(SC, 1, [t - 1, t])
        assert after - before - 1 / OBT_TICK_HZ == pytest.approx(size, abs=2e-5)
    # the revised orbit 1 counts, not the biased first publication
    t = part1[0].obt_start_ticks + 1000 * FORMAT_TICKS
    assert kernel_tt(SC, 1, [t])[0] == pytest.approx(ClockModel([part1[0]]).tt_s(
        np.array([t], np.uint64))[0][0], abs=1e-6)


def test_clock_strings_name_the_partition_and_et_to_sclk_inverts_away_from_negative_jumps(
        tmp_path, mission, spice_pool):
    published, part1, part2 = mission
    code, out = export(tmp_path, write_bag(tmp_path / "s.mcap", published))
    assert code == 0
    spice.furnsh(str(out))
    for partition, s in ((1, part1[3]), (2, part2[0])):
        tick = int(s.obt_start_ticks) + 12_345_678
        text = f"{partition}/{tick // 230400}:{tick % 230400}"
        tdt = spice.unitim(spice.scs2e(SC, text), "ET", "TDT")
        assert tdt == pytest.approx(kernel_tt(SC, partition, [tick])[0], abs=1e-9)
        assert spice.scdecd(SC, spice.scencd(SC, text)).replace(" ", "") == \
            f"{partition}/{tick // 230400:010d}:{tick % 230400:06d}"
    # ET -> SCLK gives the tick back (within half a tick), away from the -2 ms break's
    # overlap: SPICE's search copes with the one place where TT runs backwards
    model = ClockModel(part1)
    start = part1[0].obt_start_ticks
    broken = sclk.first_tick_at_or_after(float(part1[2].break_obt_s[0]))
    ticks = np.r_[np.linspace(start + 10 ** 6, part1[2].obt_end_ticks, 80).astype(np.int64),
                  broken - 300, broken - 3000, broken, broken + 1, broken + 300, broken + 3000]
    # the 2 ms of TT after the break were also reached in the 2 ms before it
    overlap = np.abs(ticks - broken) < 2e-3 * OBT_TICK_HZ * 1.01
    tt, _ = model.tt_s(ticks.astype(np.uint64))
    for tick, value in zip(ticks[~overlap], tt[~overlap]):
        encoded = spice.sce2c(SC, spice.unitim(value, "TDT", "ET"))
        assert encoded == pytest.approx(tick - start, abs=0.5)
    # inside the overlap it answers with one of the two readings of that TT
    for tick, value in zip(ticks[overlap], tt[overlap]):
        encoded = spice.sce2c(SC, spice.unitim(value, "TDT", "ET"))
        assert spice.unitim(spice.sct2e(SC, encoded), "ET", "TDT") == pytest.approx(
            value, abs=1e-6)
        twin = encoded - (tick - start)
        assert abs(twin) < 0.5 or abs(abs(twin) - 2e-3 * OBT_TICK_HZ) < 0.01 * OBT_TICK_HZ
    # in the 2 h gap after orbit 3 the kernel interpolates linearly between the spans
    a, b = int(part1[2].obt_end_ticks), int(part1[3].obt_start_ticks)
    ends = np.array([a, b], np.uint64)
    tt_a, tt_b = ClockModel(part1).tt_s(ends)[0]
    middle = (a + b) // 2
    assert kernel_tt(SC, 1, [middle])[0] == pytest.approx(
        tt_a + (tt_b - tt_a) * (middle - a) / (b - a), abs=1e-6)


def test_negative_jumps_and_gaps_are_documented_in_the_kernel(tmp_path, mission):
    published, part1, _ = mission
    code, out = export(tmp_path, write_bag(tmp_path / "s", published))
    text = out.read_text()
    jumps = text.split("Discontinuities")[1].split("Gaps")[0]
    rows = [line.split() for line in jumps.splitlines() if line.strip()[:1].isdigit()]
    table = [(float(r[2]), r[4], r[-1] == "NEGATIVE") for r in rows]
    breaks = [(size, negative) for size, kind, negative in table if kind == "break"]
    assert len(breaks) == 2
    assert 2.9 < breaks[0][0] < 3.1 and not breaks[0][1]
    assert -2.1 < breaks[1][0] < -1.9 and breaks[1][1]
    # the reset: TT runs on by the 10 min the counter was off (less the tick between)
    assert [size for size, kind, _ in table if kind == "reset"] == [pytest.approx(600e3, abs=1)]
    gaps = text.split("\nGaps")[1].split("Partitions")[0]
    assert "3-5 chord" in gaps, gaps          # the 2 h without data after orbit 3
    assert "\n  4 " not in text.split("Orbits (")[1]   # the no-data orbit is no record


def test_same_bag_same_kernel_bytes_directory_or_bare_file(tmp_path, mission):
    published, _, _ = mission
    bag_dir = write_bag(tmp_path / "dir", published)
    bag_file = write_bag(tmp_path / "bare.mcap", published)
    a = cli.main(["export-sclk", str(bag_dir), "--out", str(tmp_path / "a.tsc"), "--quiet"])
    b = cli.main(["export-sclk", str(bag_dir), "--out", str(tmp_path / "b.tsc"), "--quiet"])
    c = cli.main(["export-sclk", str(bag_file), "--out", str(tmp_path / "c.tsc"), "--quiet"])
    assert a == b == c == 0
    assert (tmp_path / "a.tsc").read_bytes() == (tmp_path / "b.tsc").read_bytes()
    strip = lambda p: [x for x in p.read_text().splitlines() if str(tmp_path) not in x]  # noqa
    assert strip(tmp_path / "a.tsc") == strip(tmp_path / "c.tsc")


def cubic_orbits(n, first_orbit=1, obt0=5_000_000_000, seed=3):
    """Many cheap orbits: FAST-style cubics on every 8th format."""
    truth = ClockTruth()
    rng = np.random.default_rng(seed)
    out = []
    step = 8 * FORMAT_TICKS
    for k in range(n):
        ticks = obt0 + int(k * ORBIT_S * OBT_TICK_HZ) // step * step + step * np.arange(
            int(ORBIT_S * OBT_TICK_HZ // step) + 1, dtype=np.int64)
        elapsed = (ticks - obt0) / OBT_TICK_HZ
        offset = truth.tt0_s + elapsed - ticks / OBT_TICK_HZ + truth.offset(elapsed)
        sol = fit(first_orbit + k, ticks, offset + rng.normal(0, 1e-5, ticks.size), 1e-5,
                  knot_spacing_s=1e9, stamp_utc_ns=int(1e18) + k)
        out.append(dataclasses.replace(sol, model="cubic"))
    return out


def test_edge_cases_parse_in_spice_single_orbit_many_orbits_many_partitions(
        tmp_path, spice_pool):
    cases = {
        "single": cubic_orbits(1),
        "many": cubic_orbits(60),
        # a reset after every orbit: ticks restart at the same value
        "resets": [dataclasses.replace(s, orbit=10 + k) for k, s in enumerate(
            cubic_orbits(1) + cubic_orbits(1, seed=4) + cubic_orbits(1, seed=5))],
    }
    for name, sols in cases.items():
        bag = write_bag(tmp_path / f"{name}.mcap", sols)
        out = tmp_path / f"{name}.tsc"
        assert cli.main(["export-sclk", str(bag), "--out", str(out), "--quiet",
                         "--spacecraft-id", "-123"]) == 0
        spice.kclear()
        spice.furnsh(str(write_lsk(tmp_path / "naif.tls")))
        spice.furnsh(str(out))                       # parsed without error
        partitions = spice.gdpool("SCLK_PARTITION_START_123", 0, 1000).size
        assert partitions == (3 if name == "resets" else 1)
        for p in range(1, partitions + 1):
            sols_p = [sols[p - 1]] if name == "resets" else sols
            ticks = grid(sols_p, per_orbit=20)
            expected, _ = ClockModel(sols_p).tt_s(ticks.astype(np.uint64))
            got = kernel_tt(-123, p, ticks)
            assert np.nanmax(np.abs(got - expected)) <= 1e-6, name


def test_orbit_range_and_looser_maximum_make_fewer_records(tmp_path, mission, capsys):
    published, _, _ = mission
    bag = write_bag(tmp_path / "s.mcap", published)
    sizes = {}
    for extra in ((), ("--max-error-us", "5"), ("--orbits", "2:3")):
        out = tmp_path / f"k{len(sizes)}.tsc"
        assert cli.main(["export-sclk", str(bag), "--out", str(out), "--quiet", *extra]) == 0
        sizes[extra] = int(capsys.readouterr().out.split(" records")[0].split(", ")[-1])
    assert sizes[("--max-error-us", "5")] < sizes[()] / 1.8     # chords ~ sqrt(error)
    assert sizes[("--orbits", "2:3")] < sizes[()] / 2


# -- bad input ------------------------------------------------------------------------

def one_line_error(capsys):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("hipcal export-sclk: "), err
    return err[0]


def test_no_clock_solution_no_bag_not_mcap_and_bad_options_exit_2(tmp_path, mission, capsys):
    other = tmp_path / "events.mcap"
    with BagWriter(other) as writer:
        writer.add_topic("/hipcal/orbit/events", "hipcal_msgs/msg/OrbitEvent", [SOLUTION_QOS])
        writer.write("/hipcal/orbit/events", cdr.encode(
            "hipcal_msgs/msg/OrbitEvent", stamp_utc_s=1e9, kind="apogee", utc_s=1e9,
            obt_ticks=5), int(1e18))
    code, out = export(tmp_path, other)
    assert code == 2 and "no hipcal_msgs/msg/ClockSolution message" in one_line_error(capsys)
    assert not out.exists()
    code, _ = export(tmp_path, tmp_path / "missing")
    assert code == 2 and one_line_error(capsys)
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not a bag at all")
    code, _ = export(tmp_path, junk)
    assert code == 2 and "not an MCAP file" in one_line_error(capsys)
    published, _, _ = mission
    bag = write_bag(tmp_path / "ok.mcap", published[:3])
    for extra, text in ((("--max-error-us", "0.3"), "at least 0.5 us"),
                        (("--max-error-us", "nan"), "--max-error-us"),
                        (("--orbits", "a:b"), "--orbits"),
                        (("--orbits", "50:60"), "no ClockSolution of orbits 50..60"),
                        (("--id", "0"), "negative NAIF codes"),
                        (("--spacecraft-id", "77"), "negative NAIF codes")):
        code, out = export(tmp_path, bag, *extra)
        assert code == 2 and text in one_line_error(capsys), extra
        assert not out.exists()
    code = cli.main(["export-sclk", str(bag), "--out", str(tmp_path / "no" / "k.tsc")])
    assert code == 2 and "no directory" in one_line_error(capsys)


def test_only_no_data_solutions_exit_2_and_bad_messages_are_refused_and_listed(
        tmp_path, mission, capsys):
    published, part1, _ = mission
    empty = write_bag(tmp_path / "empty.mcap", [no_data(1, 0, 10 ** 9, 1)])
    code, _ = export(tmp_path, empty)
    assert code == 2 and "no clock solution carries a model" in one_line_error(capsys)
    broken = dataclasses.replace(part1[1], orbit=77, knots_obt_s=part1[1].knots_obt_s[:-2],
                                 stamp_utc_ns=part1[1].stamp_utc_ns + 3)
    bag = write_bag(tmp_path / "mixed.mcap", published + [broken])
    code, out = export(tmp_path, bag)
    captured = capsys.readouterr()
    assert code == 1                                  # written, but not all input used
    assert "refused" in captured.err and "orbit 77" in captured.err
    text = out.read_text()
    assert "Rejected input" in text and "orbit 77" in text.split("Rejected input")[1]
    assert "\n     77 " not in text.split("Orbits (")[1].split("Rejected")[0]


def test_a_damaged_chunk_is_skipped_reported_and_the_rest_exported(tmp_path, mission,
                                                                   capsys):
    published, _, _ = mission
    bag = write_bag(tmp_path / "s.mcap", published, chunk_size=1, compression="none")
    data = bytearray(bag.read_bytes())
    middle = len(data) // 2
    data[middle:middle + 64] = bytes(b ^ 0xFF for b in data[middle:middle + 64])
    bag.write_bytes(bytes(data))
    code, out = export(tmp_path, bag)
    captured = capsys.readouterr()
    assert code == 1, captured.err
    assert "DAMAGED INPUT" in captured.err and "CRC" in captured.err
    used = int(captured.out.split(" ClockSolution message(s)")[0].split()[-1])
    assert used == len(published) - 1 and out.exists()     # the damaged chunk's one lost
    assert "damaged input: " in out.read_text().split("Rejected input")[1]


def test_a_kernel_beyond_the_kernel_pool_is_refused(mission):
    _, part1, _ = mission
    with pytest.raises(sclk.SclkError, match="kernel pool takes at most 100"):
        sclk.build_table(part1[:1], 1e-6, pool_limit=100)


def test_overlapping_spans_follow_clock_model_and_a_flagged_reset_inside_a_span_partitions(
        tmp_path, spice_pool):
    a, = cubic_orbits(1, first_orbit=1, seed=6)
    b, = cubic_orbits(1, first_orbit=2, obt0=a.obt_start_ticks + 4_000_000_000, seed=7)
    c, = cubic_orbits(1, first_orbit=3, obt0=b.obt_start_ticks + 2_000_000_000, seed=8)
    b = dataclasses.replace(b, stamp_utc_ns=a.stamp_utc_ns + 1)
    # the counter was reset before orbit 3 to a value inside orbit 2's span
    c = dataclasses.replace(c, quality=ClockSolution.QUALITY_COUNTER_RESET,
                            stamp_utc_ns=a.stamp_utc_ns + 2)
    assert a.obt_start_ticks < b.obt_start_ticks < a.obt_end_ticks
    assert b.obt_start_ticks < c.obt_start_ticks < b.obt_end_ticks
    bag = write_bag(tmp_path / "overlap.mcap", [a, b, c])
    code, out = export(tmp_path, bag)
    assert code == 0
    spice.furnsh(str(out))
    assert spice.gdpool("SCLK_PARTITION_START_999", 0, 10).size == 2
    for partition, sols in ((1, [a, b]), (2, [c])):
        ticks = grid(sols, per_orbit=200)
        expected, _ = ClockModel(sols).tt_s(ticks.astype(np.uint64))
        got = kernel_tt(SC, partition, ticks)
        assert np.max(np.abs(got - expected)) <= 1e-6
    # in the overlap orbit 2 holds the ticks, as in ClockModel
    tick = (b.obt_start_ticks + a.obt_end_ticks) // 2
    by_b = ClockModel([b]).tt_s(np.array([tick], np.uint64))[0][0]
    by_a = ClockModel([a]).tt_s(np.array([tick], np.uint64))[0][0]
    assert abs(by_a - by_b) > 5e-6                     # the two models differ there
    assert kernel_tt(SC, 1, [tick])[0] == pytest.approx(by_b, abs=1e-6)
