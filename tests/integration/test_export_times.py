"""`hipcal export-times` (issue 26) on the solutions of `hipcal solve` on the sample bag: one
row per format with its emission UTC from the clock model, its formal error and its delay
source, the bridged formats being those of the clock's /hipcal/clock/station_delays (flag
bit 3 of the corrected stream); bad arguments exit 2 with one line."""
import csv

import numpy as np
import pytest

from helpers.compare import solutions
from helpers.rosproc import SAMPLE, hipcal


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    out = tmp_path_factory.mktemp("export") / "solutions"
    log, code = hipcal("solve", SAMPLE, "--out", out, "--node", "orbit", "--node", "timetag",
                       "--node", "clock", "--quiet")
    assert code == 0, log
    return out


def test_export_times_writes_every_format_with_its_time_sigma_and_delay_source(solved, tmp_path):
    csv_path = tmp_path / "times.csv"
    log, code = hipcal("export-times", solved, "--out", csv_path)
    assert code == 0, log
    rows = list(csv.DictReader(open(csv_path)))
    msgs = solutions(solved)
    fcs = {f for b in msgs["/hipcal/time/corrected"] for f in b["format_counter"]}
    assert sorted(int(r["format_counter"]) for r in rows) == sorted(fcs)
    bridges = msgs["/hipcal/clock/station_delays"]
    assert bridges and all(b["method"] == "clock_bridge" for b in bridges)
    assert all(h["method"] == "handover" and h["valid_to_utc_s"] >= h["valid_from_utc_s"]
               for h in msgs["/hipcal/time/station_delays"])
    bridged = [r for r in rows if r["delay_source"] == "clock_bridge"]
    assert bridged
    # the corrected stream carries the bridges itself (issue 23 item 1): the formats of flag
    # bit 3 (its latest revision) are those export-times calls clock_bridge, none of bit 2
    # is left that a bridge covers, and the tagged stream has the same formats
    from hipcal_ros.blocks import FLAG_DELAY_BRIDGED, FLAG_DELAY_UNCALIBRATED
    latest = {}
    for b in msgs["/hipcal/time/corrected"]:
        for f, fl in zip(b["format_counter"], b["flags"]):
            if f not in latest or latest[f][1] <= b["revision"]:
                latest[f] = (fl, b["revision"])
    assert {int(r["format_counter"]) for r in bridged} == \
        {f for f, (fl, _) in latest.items() if fl & FLAG_DELAY_BRIDGED}
    assert {int(r["format_counter"]) for r in rows if r["delay_source"] == "none"} == \
        {f for f, (fl, _) in latest.items() if fl & FLAG_DELAY_UNCALIBRATED}
    assert {f for b in msgs["/hipcal/time/tagged"] for f in b["format_counter"]} == fcs
    for r in bridged:   # inside a bridge of its station, carrying its correction and sigma
        t = float(r["utc_emit_s"])
        hit = [b for b in bridges if b["station"] == r["station"]
               and b["valid_from_utc_s"] - 1 <= t <= b["valid_to_utc_s"] + 1]
        assert len(hit) == 1
        assert float(r["delay_correction_s"]) == hit[0]["relative_delay_s"]
        assert float(r["delay_sigma_s"]) == hit[0]["sigma_s"]
    # a reference: its correction 0 (taken as correct), its sigma the a-priori error of its
    # delay (issue 23.4: reference_delay_sigma_s), not 0
    from hipcal_ros.estimators.time_tagging import TimeTagConfig
    a_priori = dict(zip(TimeTagConfig().reference_stations,
                        TimeTagConfig().reference_delay_sigma_s))
    refs = [r for r in rows if r["delay_source"] == "reference"]
    assert refs and all(float(r["delay_correction_s"]) == 0
                        and float(r["delay_sigma_s"]) == a_priori[r["station"]] for r in refs)
    utc = np.array([float(r["utc_clock_s"]) for r in rows])
    sigma = np.array([float(r["utc_clock_sigma_s"]) for r in rows])
    emit = np.array([float(r["utc_emit_s"]) for r in rows])
    covered = np.isfinite(utc)
    assert covered.mean() > 0.95 and (sigma[covered] > 0).all()
    # the clock model and the tags' emission times agree to the tag noise and the delays
    assert np.median(np.abs(utc - emit)[covered]) < 1e-3
    assert "KRU:" in log and "clock_bridge" in log


def test_export_times_refuses_what_it_cannot_write(solved, tmp_path):
    log, code = hipcal("export-times", solved, "--out", tmp_path / "times.txt")
    assert code == 2 and ".csv or .parquet" in log
    log, code = hipcal("export-times", tmp_path / "nothing", "--out", tmp_path / "t.csv")
    assert code == 2 and "hipcal export-times:" in log
