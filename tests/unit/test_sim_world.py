"""The simulator's world is richer than the estimators' assumptions (issue 23.4): each
imperfection is a scenario parameter, on by default, and here tested on its own, fast."""
import numpy as np
import pytest

from hipcal_ros.mission.timescales import utc_s_from_iso
from hipcal_ros.sim.orbit import EphemerisError, TruthOrbit, rtn_axes
from hipcal_ros.sim.scenario import load

START = utc_s_from_iso("1991-03-05")


@pytest.fixture(scope="module")
def orbit():
    sc = load()
    return TruthOrbit(sc["orbit"], START, START + 3 * 86400.0, utc_s_from_iso(sc["mission_start_utc"]))


def derivative(fn, t, h=1.0):
    """Five-point central difference at whole-second t (t +- h exact in a double)."""
    return (8 * (fn(t + h) - fn(t - h)) - (fn(t + 2 * h) - fn(t - 2 * h))) / (12 * h)


def test_truth_velocity_is_the_derivative_of_the_position(orbit):
    # the element rates (period decay, perigee height swing) were left out: 11 mm/s off
    t = START + np.round(np.linspace(0.0, 2 * 86400.0, 1500)) + 7.0
    _, v = orbit.state(t)
    v_num = derivative(lambda x: orbit.state(x)[0], t)
    assert np.abs(v - v_num).max() < 5e-4


def test_apsides_are_the_extremes_of_the_distance(orbit):
    apogees = orbit.apogees(START, START + 2 * 86400.0)
    perigees = orbit.perigees(START, START + 2 * 86400.0)
    assert len(apogees) >= 4 and len(perigees) >= 4
    for times in (apogees, perigees):
        # d|r|/dt = 0 there, within 1 ms of motion (r'' ~ 0.2 m/s^2 at apogee; M = pi was
        # 31 ms off the largest |r| at this date)
        rdot = derivative(lambda x: np.linalg.norm(orbit.state(x)[0], axis=-1), times)
        assert np.all(np.abs(rdot) < 1e-3 * 0.16)
    # the orbit number steps exactly there
    assert np.all(orbit.orbit_number(apogees + 1e-3) - orbit.orbit_number(apogees - 1e-3) == 1)


def test_published_ephemeris_is_off_by_metres_with_consistent_velocities(orbit):
    cfg = load()["orbit"]["ephemeris_error"]
    assert cfg["enabled"]
    eph = EphemerisError(cfg, orbit, np.random.default_rng(3))
    t = START + np.round(np.linspace(0.0, 2 * 86400.0, 1500)) + 7.0
    r_pub, v_pub = eph.published(t)
    r, v = orbit.state(t)
    rtn = np.einsum("...ji,...j->...i", rtn_axes(r, v), r_pub - r)
    rms = np.sqrt(np.mean(rtn**2, axis=0))
    assert np.all(rms > 0.1) and np.all(rms < 30.0) and rms.max() > 1.0   # metres, not mm or km
    # smooth: a minute's change is small against the error itself
    step = np.linalg.norm(np.diff(eph.published(START + np.arange(0.0, 3600.0, 60.0))[0]
                                  - orbit.state(START + np.arange(0.0, 3600.0, 60.0))[0], axis=0), axis=1)
    assert step.max() < 0.5
    # the published velocity is the derivative of the published position, not the truth's
    v_num = derivative(lambda x: eph.published(x)[0], t)
    assert np.abs(v_pub - v_num).max() < 5e-4
    assert np.abs(v_pub - v).max() > 1e-4


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    """A day of the default world (seed 4), tables only."""
    from hipcal_ros.sim.run import simulate
    out = tmp_path_factory.mktemp("world") / "run"
    simulate(out, 1.0, 4, overrides={"truth_series": False}, progress=False)
    return out


def rows(path):
    import csv
    with open(path) as f:
        return list(csv.DictReader(f))


def test_reference_stations_delays_are_off_by_microseconds_per_pass(short_run):
    sigma = load()["ground"]["reference_delay_error_s"]
    passes = [p for p in rows(short_run / "truth" / "passes.csv") if p["station"] in sigma]
    assert len(passes) >= 2
    error = np.array([float(p["delay_correction_s"]) for p in passes])   # their nominal is 0
    assert np.all(error != 0.0) and len(np.unique(error)) == len(error)  # one draw per pass
    assert np.all(np.abs(error) < 5 * max(sigma.values()))
    # the tags carry it: the truth's per-format correction of those passes is the pass's error
    segments = [s for s in rows(short_run / "truth" / "tag_segments.csv") if s["station"] in sigma]
    assert {round(float(s["delay_correction_s"]), 6) for s in segments} <= set(np.round(error, 6))


def test_tag_noise_has_a_level_per_pass_and_outliers(short_run):
    g = load()["ground"]
    passes = rows(short_run / "truth" / "passes.csv")
    levels = np.array([float(p["tag_noise_s"]) for p in passes])
    assert len(np.unique(levels)) == len(levels)                       # one level per pass
    assert np.all((levels > g["tag_noise_s"] / 4) & (levels < g["tag_noise_s"] * 4))
    assert sum(int(p["n_outliers"]) for p in passes) >= 1              # ~1.5 a day


def test_isolated_spikes_are_not_steps_or_ramps():
    from hipcal_ros.estimators.time_tagging import isolated_spikes
    rng = np.random.default_rng(1)
    y = 1e-6 * 10.0 * np.arange(60) + rng.normal(0.0, 2e-4, 60)    # drift and 0.2 ms noise
    y[20] += 0.008                                                   # a spike beyond the 5 ms jump
    y[40:] += 0.03                                                   # a Goldstone-like step
    y[50:56] += np.linspace(0.0, 0.005, 6)                           # a heater-like ramp...
    y[56:] += 0.005                                                  # ...and its new level
    found = isolated_spikes(y, 6.0, 5e-4)
    assert np.flatnonzero(found).tolist() == [20]


def test_timetag_stage_flags_and_counts_the_outliers_without_false_steps(short_run):
    from hipcal_ros.bag import BagReader
    from hipcal_ros.convert import to_block
    from hipcal_ros.estimators.base import config_from
    from hipcal_ros.estimators.time_tagging import (
        EPHEMERIS_TOPIC,
        FLAG_REJECTED_OUTLIER,
        TIME_TAGS_TOPIC,
        TimeTagConfig,
        TimeTagStage,
    )
    stage = TimeTagStage(config_from(TimeTagConfig, {}))
    out = []
    for raw, msg in BagReader(short_run / "raw").decoded([TIME_TAGS_TOPIC, EPHEMERIS_TOPIC]):
        out += stage.on_block(raw.topic, to_block(msg))
    out += stage.on_end()
    passes = rows(short_run / "truth" / "passes.csv")
    true_outliers = sum(int(p["n_outliers"]) for p in passes)
    assert true_outliers >= 2                       # seed 4: 3 (KRU, GDS, PER)
    flagged = {}
    for _, b in out:
        if hasattr(b, "flags"):
            for f, fl in zip(b.format_counter.tolist(), b.flags.tolist()):
                flagged[f] = bool(fl & FLAG_REJECTED_OUTLIER)
    # an outlier at a block's last format has no right neighbour: at most one of them missed
    assert true_outliers - 1 <= stage.rejected.get("tag_outlier", 0) <= true_outliers
    assert sum(flagged.values()) == stage.rejected.get("tag_outlier", 0)
    # no in-pass delay change from a spike (this run has no true Goldstone change inside a pass)
    assert not [c for c in stage.delay_changes if c.kind == "in_pass"]


def test_an_outlier_at_a_blocks_last_format_is_flagged_not_a_delay_change(short_run):
    # the last format of a block has no right neighbour yet: a 2-20 ms spike there was taken
    # as a delay change (and its correction 11.6 ms off, default 2.5-day run, seed 3); now a
    # jump onto a block's last format is flagged, a real change found at the next block's first
    import dataclasses

    from hipcal_ros.bag import BagReader
    from hipcal_ros.convert import to_block
    from hipcal_ros.estimators.base import config_from
    from hipcal_ros.estimators.time_tagging import (
        EPHEMERIS_TOPIC,
        FLAG_REJECTED_OUTLIER,
        TAGGED_TOPIC,
        TIME_TAGS_TOPIC,
        TimeTagConfig,
        TimeTagStage,
    )
    blocks = [(raw.topic, to_block(msg)) for raw, msg in BagReader(short_run / "raw").decoded(
        [TIME_TAGS_TOPIC, EPHEMERIS_TOPIC])]
    # a Kourou block in the middle of a pass (its neighbours Kourou's too): its last tag 8 ms off
    tags = [i for i, (t, b) in enumerate(blocks) if t == TIME_TAGS_TOPIC]
    k = next(i for a, i, c in zip(tags, tags[1:], tags[2:])
             if all(set(blocks[j][1].station.tolist()) == {"KRU"} for j in (a, i, c)))
    hit = blocks[k][1]
    gst = hit.gst_utc_s.copy()
    gst[-1] += 0.008
    blocks[k] = (TIME_TAGS_TOPIC, dataclasses.replace(hit, gst_utc_s=gst))
    stage = TimeTagStage(config_from(TimeTagConfig, {}))
    out = []
    for topic, b in blocks:
        out += stage.on_block(topic, b)
    out += stage.on_end()
    last = {}
    for t, b in out:
        if t == TAGGED_TOPIC:
            for f, fl, c in zip(b.format_counter.tolist(), b.flags.tolist(),
                                b.delay_correction_s.tolist()):
                last[f] = (fl, c)
    f = int(hit.format_counter[-1])
    assert last[f][0] & FLAG_REJECTED_OUTLIER
    assert last[f][1] == last[f - 1][1] == last[f + 1][1]      # the pass' one correction
    assert not [c for c in stage.delay_changes if c.kind == "in_pass"]


def test_an_unreported_heater_anomaly_is_found_by_the_clock(tmp_path):
    """A 4-ms shift half a day in that no operations event announces (issue 23.4): the clock
    finds it from the tags alone, as a break of that size, and none false."""
    from helpers.clock_data import run_clock, upstream
    from hipcal_ros.calibrations.clock.accuracy import clock_accuracy
    from hipcal_ros.estimators.clock import TAGGED_TOPIC
    from hipcal_ros.sim.run import simulate
    from hipcal_ros.sim.truth_reader import load_truth
    out = tmp_path / "run"
    simulate(out, 1.0, 6, overrides={"truth_series": False, "clock": {
        "heater_anomaly_rate_per_year": 0.0,
        "heater_anomalies": [{"day_offset": 0.45, "size_s": 0.004, "reported": False}]}},
        progress=False)
    truth = load_truth(out)
    assert truth.clock.break_kind == ("heater_anomaly_unreported",)
    assert not [e for e in rows(out / "truth" / "events.csv") if e["kind"] == "heater_anomaly"]
    blocks = upstream(out, goldstone_from_launch=False)
    _, solutions, _ = run_clock(blocks)
    fig = clock_accuracy(solutions, [b for t, b in blocks if t == TAGGED_TOPIC], truth)
    assert fig["breaks_true"] == 1 and fig["breaks_found"] == 1 and fig["breaks_false"] == 0
    assert fig["breaks_size_within_3_sigma"] == 1
