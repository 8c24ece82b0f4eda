"""Issue 26: the per-format corrected-time product (hipcal_ros.corrected_times) on blocks
made here: each format's delay source, the bridged correction applied to its emission UTC,
the latest revision of an orbit's bridges in force, and the CSV it writes."""
import csv

import numpy as np
import pytest

from hipcal_ros.blocks import FLAG_DELAY_UNCALIBRATED, StationDelayCalibration, TimeCorrectionBlock
from hipcal_ros.corrected_times import (
    COLUMNS,
    delay_sources,
    format_times,
    latest_bridges,
    latest_formats,
    source_shares,
    write_times,
)

T0 = 650_000_000.0


def block(fc, station, utc, correction, sigma, uncalibrated, revision=0):
    n = len(fc)
    return TimeCorrectionBlock(
        stamp_utc_ns=0, format_counter=np.asarray(fc, np.uint64),
        obt_ticks=np.asarray(fc, np.uint64) * 2457600, utc_emit_s=np.asarray(utc, float),
        tt_s=np.asarray(utc, float), light_time_s=np.zeros(n),
        delay_correction_s=np.asarray(correction, float), lockin_seconds=np.zeros(n, np.int8),
        station=np.asarray(station, object),
        flags=np.where(uncalibrated, FLAG_DELAY_UNCALIBRATED, 0).astype(np.uint8),
        delay_sigma_s=np.asarray(sigma, float), revision=revision)


def bridge(station, lo, hi, value, sigma, orbit, revision):
    return StationDelayCalibration(
        stamp_utc_ns=0, reference_station="ODW", station=station, utc_s=lo,
        relative_delay_s=value, sigma_s=sigma, n_samples=10, method="clock_bridge",
        valid_from_utc_s=lo, valid_to_utc_s=hi, orbit=orbit, revision=revision)


def formats():
    """ODW (reference) 0-3, GDS hand-over-calibrated 4-5, GDS uncalibrated 6-9 (stale
    correction 0.021 s), KRU uncalibrated 10-11."""
    fc = np.arange(12)
    utc = T0 + 10.0 * fc
    station = ["ODW"] * 4 + ["GDS"] * 6 + ["KRU"] * 2
    unc = fc >= 6
    correction = np.r_[np.zeros(4), np.full(6, 0.021), np.zeros(2)]
    sigma = np.r_[np.zeros(4), np.full(2, 4e-5), np.zeros(6)]
    return block(fc, station, utc, correction, sigma, unc)


def test_each_format_gets_its_delay_source_and_a_bridge_moves_its_emission_time():
    b = formats()
    bridges = latest_bridges([bridge("GDS", T0 + 60.0, T0 + 90.0, 0.048, 8e-5, 3, 0)])
    t = delay_sources(latest_formats([b]), bridges)
    assert t["delay_source"].tolist() == (["reference"] * 4 + ["handover"] * 2
                                          + ["clock_bridge"] * 4 + ["none"] * 2)
    # a bridged delay 0.027 s larger than the one applied: emission 0.027 s earlier
    assert np.allclose(t["utc_emit_s"][6:10] - b.utc_emit_s[6:10], -0.027, atol=1e-9)
    assert np.array_equal(t["utc_emit_s"][:6], b.utc_emit_s[:6])
    assert t["delay_correction_s"][6:10].tolist() == [0.048] * 4
    assert t["delay_sigma_s"][:4].tolist() == [0.0] * 4 and np.isnan(t["delay_sigma_s"][10:]).all()
    assert t["delay_sigma_s"][6] == 8e-5
    shares = source_shares(t)
    assert shares["GDS"]["clock_bridge"] == pytest.approx(4 / 6)
    assert shares["KRU"]["none"] == 1.0 and shares["ODW"]["formats"] == 4


def test_the_latest_revision_of_an_orbits_bridges_supersedes_its_earlier_ones_whole():
    old = [bridge("GDS", T0 + 60.0, T0 + 70.0, 0.040, 1e-4, 3, 0),
           bridge("GDS", T0 + 80.0, T0 + 90.0, 0.041, 1e-4, 3, 0)]
    new = [bridge("GDS", T0 + 60.0, T0 + 90.0, 0.048, 8e-5, 3, 1)]
    other = [bridge("KRU", T0 + 100.0, T0 + 110.0, -0.0004, 9e-5, 4, 0)]
    got = latest_bridges(old + other + new)
    assert [(b.orbit, b.revision, b.relative_delay_s) for b in got] == [(3, 1, 0.048),
                                                                         (4, 0, -0.0004)]
    # the hand-over's own messages are never bridges
    handover = dataclass_replace(new[0], method="handover", orbit=0)
    assert latest_bridges([handover]) == []


def dataclass_replace(obj, **kw):
    import dataclasses
    return dataclasses.replace(obj, **kw)


def test_a_later_revision_of_a_format_decides_its_source():
    b = formats()
    # the GDS formats 6-9 calibrated later by a hand-over (revision 1): no longer bridged
    revised = block(np.arange(6, 10), ["GDS"] * 4, b.utc_emit_s[6:10] - 0.027,
                    np.full(4, 0.048), np.full(4, 5e-5), np.zeros(4, bool), revision=1)
    t = delay_sources(latest_formats([b, revised]),
                      latest_bridges([bridge("GDS", T0 + 60.0, T0 + 90.0, 0.048, 8e-5, 3, 0)]))
    assert t["delay_source"][6:10].tolist() == ["handover"] * 4
    assert t["delay_sigma_s"][6:10].tolist() == [5e-5] * 4


def test_the_product_is_written_as_csv_and_parquet_needs_pyarrow(tmp_path):
    times = format_times([formats()], [bridge("GDS", T0 + 60.0, T0 + 90.0, 0.048, 8e-5, 3, 0)])
    # no clock solution given: no clock-model UTC
    assert np.isnan(times["utc_clock_s"]).all()
    out = write_times(times, tmp_path / "t.csv")
    rows = list(csv.DictReader(open(out)))
    assert tuple(rows[0]) == COLUMNS and len(rows) == 12
    assert rows[6]["delay_source"] == "clock_bridge"
    assert float(rows[6]["utc_emit_s"]) == times["utc_emit_s"][6]    # full precision
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        with pytest.raises(ValueError, match="pyarrow"):
            write_times(times, tmp_path / "t.parquet")
