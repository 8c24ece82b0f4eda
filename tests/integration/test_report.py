"""`hipcal report` on a real solutions bag (issue 12): the sample bag through `hipcal solve`
(no DDS), plus clock solutions fitted by least squares from its corrected time (the clock
node's input) and written to a real bag. Every figure exists as a sane PNG and was drawn
from the number of points recounted from the bag with rosbags; the summary's numbers are
the bag's; the truth adds residual panels and the accuracy; missing topics are skipped and
listed; bad input is one line and exit 2."""
import collections
import dataclasses
import pathlib
import re
import shutil
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image
from rosbags.highlevel import AnyReader

from helpers.clock_fit import fit_solutions
from hipcal_ros.bag import BagReader, BagWriter, cdr
from hipcal_ros.convert import to_block
from hipcal_ros.mission.constants import OBT_TICK_HZ
from hipcal_ros.report.build import build_report
from hipcal_ros.report.registry import FIGURES, TABLES, figure
from hipcal_ros.solve import solve
from hipcal_ros.topics import BY_NAME

REPO = pathlib.Path(__file__).resolve().parents[2]
SAMPLE = REPO / "bags" / "sample"
CLOCK = "/hipcal/clock/solution"


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    """(solutions bag of `hipcal solve` on the sample, the same with clock solutions)."""
    root = tmp_path_factory.mktemp("report")
    solutions = root / "solutions"
    # without the clock node: the clock solutions are the helper's (one break where wanted)
    assert solve(SAMPLE / "raw", solutions,
                 nodes=["orbit", "timetag", "gyro", "thruster", "torque"], progress=False,
                 log=lambda m: None) == 0
    reader = BagReader(solutions)
    blocks = collections.defaultdict(list)
    raws = []
    for raw, msg in reader.decoded():
        raws.append((raw, msg))
        if raw.topic.startswith("/hipcal/"):
            blocks[raw.topic].append(to_block(msg))
    apogees = [(e.orbit, e.utc_s) for e in blocks["/hipcal/orbit/events"] if e.kind == "apogee"]
    clock = fit_solutions(blocks["/hipcal/time/tagged"], apogees,
                          break_in_orbit=apogees[0][0])
    assert len(clock) >= 2 and sum(len(s.break_obt_s) for s in clock) == 1
    with_clock = root / "with_clock"
    with BagWriter(with_clock) as writer:
        for topic, info in reader.topics.items():
            writer.add_topic(topic, info.type, info.qos)
        writer.add_topic(CLOCK, BY_NAME[CLOCK].type, [BY_NAME[CLOCK].qos])
        for raw, _ in raws:
            writer.write(raw.topic, raw.data, raw.log_time_ns)
        for s in clock:   # canonical CDR as `hipcal solve` writes (rclpy's has junk bytes)
            fields = {f.name: getattr(s, f.name) for f in dataclasses.fields(s)
                      if f.name != "stamp_utc_ns"}
            writer.write(CLOCK, cdr.encode(BY_NAME[CLOCK].type, stamp_ns=s.stamp_utc_ns,
                                           **fields), s.stamp_utc_ns)
    return solutions, with_clock


@pytest.fixture(scope="module")
def reports(bags, tmp_path_factory):
    """The report of the bag with clock solutions (and the raw bag's ephemeris), without and
    with the truth."""
    _, with_clock = bags
    root = tmp_path_factory.mktemp("reports")
    return {"plain": build_report(with_clock, root / "plain", raw_bag=SAMPLE / "raw"),
            "truth": build_report(with_clock, root / "truth", raw_bag=SAMPLE / "raw",
                                  truth_dir=SAMPLE / "truth")}


def rosbags_messages(bag):
    """topic -> messages, decoded by rosbags (an independent reader) with the bag's schemas."""
    out = collections.defaultdict(list)
    with AnyReader([pathlib.Path(bag)]) as reader:
        for conn, _, data in reader.messages():
            out[conn.topic].append(reader.deserialize(data, conn.msgtype))
    return out


def latest_formats(corrected):
    """format -> (station, delay, lock-in) of its latest revision, from rosbags messages."""
    best = {}
    for m in corrected:
        for i, f in enumerate(np.asarray(m.format_counter).tolist()):
            if f not in best or best[f][0] <= m.revision:
                best[f] = (m.revision, m.station[i], float(m.delay_correction_s[i]),
                           int(m.lockin_seconds[i]))
    return best


def check_png(path):
    assert path.stat().st_size > 15_000, path
    with Image.open(path) as image:
        image.verify()
    with Image.open(path) as image:
        w, h = image.size
        assert image.format == "PNG"
        assert 800 <= w <= 2000 and 500 <= h <= 1600, (path, image.size)
        # something was drawn: not a blank canvas
        assert len(image.convert("L").getcolors(1 << 16)) > 20


def test_every_figure_is_drawn_from_the_points_of_the_bag(bags, reports):
    _, with_clock = bags
    result = reports["plain"]
    assert result.skipped == {}, result.skipped
    assert set(result.figures) == {f.name for f in FIGURES}
    assert set(result.tables) == {t.name for t in TABLES}
    for f in result.figures.values():
        check_png(f.path)
    msgs = rosbags_messages(with_clock)
    events = {(e.orbit, e.kind): e for e in msgs["/hipcal/orbit/events"]}
    kinds = collections.Counter(k for _, k in events)
    complete = [e for (_, k), e in events.items() if k == "apogee" and e.period_s > 0]
    p = result.figures["orbit_period_perigee"].plotted
    assert p == {"period": len(complete), "perigee_height": kinds["perigee"]}
    assert p["period"] >= 1 and p["perigee_height"] >= 2
    p = result.figures["eclipses_exposure"].plotted
    assert p == {"eclipse_length": sum(e.eclipse_duration_s > 0 for (_, k), e in events.items()
                                       if k == "eclipse_exit"),
                 "exposure_factor": sum(e.exposure_factor > 0 for e in complete)}
    assert result.figures["perigee_longitude_local_time"].plotted["local_time"] == kinds["perigee"]
    formats = latest_formats(msgs["/hipcal/time/tagged"])
    per_station = collections.Counter(v[1] for v in formats.values())
    assert result.figures["station_delay_corrections"].plotted == dict(per_station)
    locked = collections.Counter(v[1] for v in formats.values() if v[3] != 0)
    assert result.figures["lockins"].plotted == {s: locked.get(s, 0) for s in per_station}
    pairs = collections.Counter(f"{c.station}-{c.reference_station}"
                                for c in msgs["/hipcal/time/station_delays"])
    assert result.figures["handover_delays"].plotted == dict(pairs)
    clock = msgs[CLOCK]
    grid = sum(max(2, int(np.ceil((s.obt_end_ticks - s.obt_start_ticks) / OBT_TICK_HZ / 60)) + 1)
               for s in clock)
    p = result.figures["clock_offset_rate_span"].plotted
    assert p["orbit_rates"] == len(clock)
    assert p["breaks"] == sum(len(s.break_obt_s) for s in clock) == 1
    assert grid - len(clock) <= p["offset"] == p["rate"] <= grid
    p = result.figures["clock_within_orbits"].plotted
    assert p["orbits"] == min(4, len(clock)) and p["breaks"] == 1
    assert p["perigees"] >= 1 and p["eclipses"] >= 1
    html = result.index.read_text()
    md = result.summary.read_text()
    for f in result.figures.values():
        assert f"src='{f.path.name}'" in html and f"]({f.path.name})" in md


def table_rows(md: str, title: str):
    """The rows of the markdown table under '## title', as lists of cells."""
    part = md.split(f"## {title}\n", 1)[1].split("\n## ", 1)[0]
    lines = [line for line in part.splitlines() if line.startswith("| ")]
    return [[c.strip() for c in line.strip("|").split("|")] for line in lines[1:]]


def test_summary_numbers_are_the_numbers_of_the_bag(bags, reports):
    _, with_clock = bags
    result = reports["plain"]
    md = result.summary.read_text()
    msgs = rosbags_messages(with_clock)
    events = {(e.orbit, e.kind): e for e in msgs["/hipcal/orbit/events"]}
    rows = {int(r[0]): r for r in table_rows(md, "Orbits (orbit node)")}
    assert set(rows) == {o for o, k in events if k == "apogee"}
    # the ephemeris (--raw) adds the perigee's longitude and local time
    assert "| perigee longitude (deg E) | perigee local time (h) |" in md
    local = [float(r[8]) for o, r in rows.items() if (o, "perigee") in events and r[8] != "–"]
    assert len(local) == result.figures["perigee_longitude_local_time"].plotted["local_time"]
    assert all(0 <= h < 24 for h in local)
    for (o, k), e in events.items():
        if k == "apogee" and e.period_s > 0:
            row = rows[o - 1]
            assert float(row[2]) == pytest.approx(e.period_s, abs=5e-4)
            assert float(row[6]) == pytest.approx(e.exposure_factor, abs=5e-7)
            assert float(row[4]) == pytest.approx(e.eclipse_s / 60, abs=5e-3)
        if k == "perigee":
            assert float(rows[o][3]) == pytest.approx(e.altitude_m / 1e3, abs=5e-4)
    rows = table_rows(md, "Clock solutions per orbit (latest revision)")
    clock = sorted(msgs[CLOCK], key=lambda s: s.orbit)
    assert [int(r[0]) for r in rows] == [s.orbit for s in clock]
    for r, s in zip(rows, clock):
        assert int(r[3]) == s.n_used and int(r[4]) == s.n_rejected
        assert float(r[5]) == pytest.approx(s.rms_residual_s * 1e6, abs=0.05)
        assert float(r[6]) == pytest.approx(s.mean_rate * 1e6, abs=5e-6)
        assert float(r[8]) == pytest.approx(s.max_rate * 1e6, abs=5e-6)
    rows = table_rows(md, "Hand-over delay calibrations")
    cals = msgs["/hipcal/time/station_delays"]
    assert len(rows) == len(cals) >= 1
    for r, c in zip(rows, cals):
        assert (r[0], r[1]) == (c.station, c.reference_station)
        assert float(r[3]) == pytest.approx(c.relative_delay_s * 1e3, abs=5e-4)
        assert int(r[5]) == c.n_samples
    # the message counts in the summary's head
    for topic, messages in msgs.items():
        if topic.startswith("/hipcal/"):
            assert f"{topic} {len(messages)}" in md


def test_truth_adds_residual_panels_and_the_accuracy(reports):
    plain, result = reports["plain"], reports["truth"]
    assert not any("residual" in k for f in plain.figures.values() for k in f.plotted)
    for name, key in (("orbit_period_perigee", "period_residual"),
                      ("orbit_period_perigee", "perigee_height_residual"),
                      ("eclipses_exposure", "exposure_factor_residual"),
                      ("handover_delays", None),
                      ("clock_offset_rate_span", "orbit_rate_residual")):
        plotted = result.figures[name].plotted
        keys = [k for k in plotted if "residual" in k] if key is None else [key]
        assert keys and all(plotted[k] >= 1 for k in keys), (name, plotted)
        check_png(result.figures[name].path)
    assert result.figures["orbit_period_perigee"].plotted["period_residual"] == \
        plain.figures["orbit_period_perigee"].plotted["period"]
    md = result.summary.read_text()
    assert "## Accuracy against the truth" in md
    assert "orbit events:" in md and "time tagging:" in md
    assert any(line.startswith("  apogee:") for line in result.accuracy)
    # the truth columns of the clock table are the simulator's per-orbit rates (orbits.csv)
    import csv
    with open(SAMPLE / "truth" / "orbits.csv") as f:
        true_means = {f"{float(o['clock_rate_mean']) * 1e6:.5f}" for o in csv.DictReader(f)}
    rows = table_rows(md, "Clock solutions per orbit (latest revision)")
    filled = [r for r in rows if r[-2] != "–"]
    assert filled and all(r[-2] in true_means for r in filled), (rows, true_means)
    for r in filled:
        assert float(r[-1]) == pytest.approx((float(r[6]) - float(r[-2])) * 1e3, abs=0.02)


def test_a_missing_topic_is_skipped_and_listed(bags, reports, tmp_path):
    """(Into a copy of a full report: a rerun replaces a previous report whole.)"""
    solutions, _ = bags
    shutil.copytree(reports["plain"].out, tmp_path / "r")
    result = build_report(solutions, tmp_path / "r")
    assert set(result.skipped) == {"clock_offset_rate_span", "clock_within_orbits",
                                   "clock_table", "perigee_longitude_local_time"}
    assert "no /hipcal/clock/solution in the input" == result.skipped["clock_table"]
    assert "/hipparcos/orbit/ephemeris" in result.skipped["perigee_longitude_local_time"]
    md = result.summary.read_text()
    skipped = md.split("## Skipped\n", 1)[1]
    for name in result.skipped:
        assert f"- {name}: " in skipped and name in result.index.read_text()
    assert not (tmp_path / "r" / "clock_within_orbits.png").exists()
    assert "perigee longitude" not in md     # no ephemeris, no such columns
    assert (tmp_path / "r" / "orbit_period_perigee.png").exists()


def test_a_figure_registers_itself_without_editing_the_framework(bags, tmp_path):
    solutions, _ = bags

    @figure("test_extra", topics=["/hipcal/orbit/events"], title="extra")
    def extra(fig, data, truth):
        ax = fig.subplots()
        ax.plot([e.utc_s for e in data["/hipcal/orbit/events"]], "o")
        return {"events": len(data["/hipcal/orbit/events"])}
    try:
        result = build_report(solutions, tmp_path / "r")
        assert result.figures["test_extra"].plotted["events"] == \
            len(rosbags_messages(solutions)["/hipcal/orbit/events"])
    finally:
        FIGURES[:] = [f for f in FIGURES if f.name != "test_extra"]


def test_invalid_messages_are_counted_not_dropped_silently(bags, tmp_path):
    """A tagged-time block whose arrays differ in length is rejected with the reason,
    in the summary; the rest of the report is made."""
    solutions, _ = bags
    reader = BagReader(solutions)
    bad = tmp_path / "bad"
    with BagWriter(bad) as writer:
        for topic, info in reader.topics.items():
            writer.add_topic(topic, info.type, info.qos)
        for raw, _ in reader.decoded():
            writer.write(raw.topic, raw.data, raw.log_time_ns)
        broken = next(m for r, m in reader.decoded(["/hipcal/time/tagged"]))
        broken.flags = broken.flags[:-1]
        writer.write_message("/hipcal/time/tagged", broken, raw.log_time_ns + 1)
    result = build_report(bad, tmp_path / "r")
    ((topic, reason), n), = result.rejected.items()
    assert topic == "/hipcal/time/tagged" and n == 1 and "flags" in reason
    assert "REJECTED 1 message(s) of /hipcal/time/tagged" in result.summary.read_text()
    assert "station_delay_corrections" in result.figures


def run_report(*args):
    return subprocess.run([sys.executable, "-m", "hipcal_ros.cli", "report", *map(str, args)],
                          capture_output=True, text=True, timeout=120)


def test_bad_input_is_one_line_and_exit_2(bags, tmp_path):
    solutions, _ = bags
    text = tmp_path / "notes.mcap"
    text.write_text("not a bag\n")
    empty = tmp_path / "empty"
    with BagWriter(empty) as writer:
        writer.add_topic("/hipcal/orbit/events", "hipcal_msgs/msg/OrbitEvent")
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "mine.txt").write_text("keep")
    cases = [((text, "--out", tmp_path / "a"), "not an MCAP file"),
             ((empty, "--out", tmp_path / "b"), "no solution topic"),
             ((tmp_path / "nothing", "--out", tmp_path / "c"), "no such bag"),
             ((solutions, "--out", busy), "not empty"),
             ((solutions, "--truth", tmp_path, "--out", tmp_path / "d"), "truth")]
    for args, words in cases:
        result = run_report(*args)
        assert result.returncode == 2, (args, result.stderr)
        assert "Traceback" not in result.stderr
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and words in lines[0], (args, result.stderr)
    assert (busy / "mine.txt").read_text() == "keep"
    assert not any((tmp_path / n).exists() for n in "abcd")


def test_command_writes_the_report_and_says_where(bags, tmp_path):
    solutions, _ = bags
    out = tmp_path / "r"
    result = run_report(solutions, "--truth", SAMPLE / "truth", "--out", out)
    assert result.returncode == 0, result.stderr
    assert "report: reading" in result.stderr and "Traceback" not in result.stderr
    assert str(out / "index.html") in result.stdout
    # the orbit, timetag, gyro, thruster and torque figures and tables of the sample's solutions
    # (timetag: with Figure 8.4 of hand-overs and bridges, and the delay-source table; torque:
    # Figures 8.11-8.16, the Table 8.4 trends, the additional gyros' induced torques and the
    # impulsive hits)
    assert re.search(r"report: 19 figure\(s\), 11 table\(s\)", result.stdout), result.stdout
    assert "skipped clock_table: no /hipcal/clock/solution in the input" in result.stdout
    assert len(list(out.glob("*.png"))) == 19


def test_raw_topics_recorded_alongside_are_read_only_when_a_figure_needs_them(bags, tmp_path):
    """A solutions bag recorded with the raw input (reprocess --record-raw): the ephemeris
    comes from it (no --raw needed), the other raw topics are not decoded."""
    from hipcal_ros.report.build import wanted_topics
    from hipcal_ros.report.data import read_input
    solutions, _ = bags
    both = tmp_path / "both"
    with BagWriter(both) as writer:
        for bag in (solutions, SAMPLE / "raw"):
            reader = BagReader(bag)
            for topic, info in reader.topics.items():
                writer.add_topic(topic, info.type, info.qos)
            for raw in reader.messages():
                writer.write(raw.topic, raw.data, raw.log_time_ns)
    data = read_input(both, wanted=wanted_topics())
    counts = {t: len(b) for t, b in data.blocks.items()}
    with AnyReader([both]) as reader:
        # the ephemeris for the orbit figure, the attitude for the gyro rates' residuals
        expected = {c.topic: c.msgcount for c in reader.connections
                    if c.topic.startswith("/hipcal/") or c.topic in (
                        "/hipparcos/orbit/ephemeris", "/hipparcos/att/reconstructed")}
    assert counts == expected
    assert "/hipparcos/tm/gyro" not in data.blocks


def test_a_bag_whose_only_chunk_fails_its_crc_is_no_report_and_exit_2(bags, tmp_path):
    solutions, _ = bags
    reader = BagReader(solutions)
    events = [raw for raw in reader.messages(["/hipcal/orbit/events"])]
    bag = tmp_path / "one_chunk.mcap"
    with BagWriter(bag, compression="none") as writer:     # one chunk, bytes as written
        writer.add_topic("/hipcal/orbit/events", "hipcal_msgs/msg/OrbitEvent")
        for raw in events:
            writer.write(raw.topic, raw.data, raw.log_time_ns)
    data = bytearray(bag.read_bytes())
    at = data.find(events[0].data) + 16
    data[at] ^= 0xFF                                        # a flipped bit: the CRC fails
    bag.write_bytes(bytes(data))
    assert len(BagReader(bag).verify()) == 1
    result = run_report(bag, "--out", tmp_path / "r")
    assert result.returncode == 2, result.stderr
    assert "no solution message could be read" in result.stderr
    assert "1 damaged chunk(s) skipped" in result.stderr and "Traceback" not in result.stderr
    assert not (tmp_path / "r").exists()
