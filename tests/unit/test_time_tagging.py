"""The time tagging stage on the stress scenario against the simulator's truth (no DDS):
every lock-in stretch exact, relative delays at hand-overs, Goldstone's jumps, emission UTC;
then each kind of bad input, counted and survived."""
import dataclasses
import pathlib

import numpy as np
import pytest

from helpers.clock_data import station_table
from helpers.stages import drive
from hipcal_ros.bag import BagReader
from hipcal_ros.convert import to_block
from hipcal_ros.estimators.base import config_from
from hipcal_ros.estimators.time_tagging import (
    DELAYS_TOPIC,
    EPHEMERIS_TOPIC,
    FLAG_DELAY_UNCALIBRATED,
    TAGGED_TOPIC,
    TIME_TAGS_TOPIC,
    TimeTagConfig,
    TimeTagStage,
    handover_delay,
    handover_delay_selected,
)
from hipcal_ros.mission.constants import OBT_TICK_HZ
from hipcal_ros.sim.run import simulate
from hipcal_ros.sim.truth_reader import load_truth

REPO = pathlib.Path(__file__).resolve().parents[2]
STRESS = REPO / "hipcal_ros" / "config" / "scenario_stress.yaml"
DAYS = 1.5   # every time-tagging case of the stress scenario falls in its first 1.4 days


def stress_station_table():
    """The station table as the ground knew it for the stress run: its scenario brings
    Goldstone forward to 1989-08-08 (a calendar override)."""
    return station_table(goldstone_from_launch=True)   # the shipped timetag_stress.yaml


def read_blocks(run):
    return [(raw.topic, to_block(msg)) for raw, msg in BagReader(run / "raw").decoded(
        [TIME_TAGS_TOPIC, EPHEMERIS_TOPIC])]


def run_stage(blocks, **params):
    return drive(TimeTagStage, config_from(TimeTagConfig, {"stations": stress_station_table(),
                                                           **params}), blocks)


def latest_per_format(out):
    """format -> (row fields) of the latest revision published for it."""
    latest = {}
    for topic, b in out:
        if topic != TAGGED_TOPIC:
            continue
        for i, f in enumerate(b.format_counter.tolist()):
            if f not in latest or latest[f]["revision"] <= b.revision:
                latest[f] = {"utc": b.utc_emit_s[i], "corr": b.delay_correction_s[i],
                             "lockin": int(b.lockin_seconds[i]), "flags": int(b.flags[i]),
                             "lt": b.light_time_s[i], "tt": b.tt_s[i], "revision": b.revision,
                             "station": str(b.station[i]), "sigma": b.delay_sigma_s[i]}
    return latest


@pytest.fixture(scope="module")
def stress(tmp_path_factory):
    run = tmp_path_factory.mktemp("timetag") / "stress"
    simulate(run, DAYS, 1, scenario_path=STRESS, progress=False)
    blocks = read_blocks(run)
    stage, out, rejected = run_stage(blocks)
    return {"run": run, "truth": load_truth(run), "blocks": blocks, "stage": stage, "out": out,
            "rejected": rejected}


def test_every_lockin_stretch_found_exactly_and_no_false_one(stress):
    truth = stress["truth"].time_tagging
    found = [(s.station, s.first_format, s.last_format, s.seconds) for s in stress["stage"].lockins]
    expected = [(s.station, s.first_format, s.last_format, s.lockin_seconds) for s in truth.lockins]
    assert sorted(s for *_, s in expected) == [-2, -1, 1, 2]   # each size is in the run
    assert found == expected
    assert [(lo, hi) for _, lo, hi, _ in expected] == TRUE_LOCKINS
    assert [n for *_, n in expected] == TRUE_SIZES
    latest = latest_per_format(stress["out"])
    fc = np.array(sorted(latest))
    got = np.array([latest[f]["lockin"] for f in fc])
    np.testing.assert_array_equal(got, truth.lockin_seconds[np.searchsorted(truth.format_counter, fc)])
    per_station = stress["stage"].status()
    assert {k: v for k, v in per_station.items() if k.startswith("lockins.")} == \
        {"lockins.GDS": 1, "lockins.PER": 2, "lockins.KRU": 1}
    # nothing rejected but the tags' outliers (issue 23.4), each one the truth has, flagged
    true_outliers = sum(int(p["n_outliers"]) for p in truth.passes)
    assert true_outliers >= 1
    assert stress["rejected"] == {"tag_outlier": true_outliers}


def test_relative_delays_at_hand_overs_within_3_sigma_of_truth(stress):
    truth = stress["truth"].time_tagging
    cals = [b for t, b in stress["out"] if t == DELAYS_TOPIC]
    assert len(cals) == 3     # the three hand-overs of the run (the other changes are after gaps)
    full = 2 * 0.95 * 1800 / (2_457_600 / 230_400)   # both sides a whole handover_span_s
    for c in cals:
        # the hand-over instant is the new station's first format; truth is looked up just after
        true = truth.relative_delay_s(c.station, c.reference_station, c.utc_s + 1.0)
        assert abs(c.relative_delay_s - true) <= 3 * c.sigma_s, (c, true)
        print(f"{c.reference_station}->{c.station}: {c.relative_delay_s * 1e3:+.4f} ms, truth "
              f"{true * 1e3:+.4f}, sigma {c.sigma_s * 1e6:.1f} us, n {c.n_samples}")
        # the bounds hold for the nominal 0.2 ms of tag noise; each pass has its own level
        # now (issue 23.4): scaled by the noisier of the two passes
        scale = max(1.0, max(float(p["tag_noise_s"]) for p in truth.passes
                             if p["station"] in (c.station, c.reference_station)
                             and float(p["start_utc_s"]) - 3600 <= c.utc_s
                             <= float(p["end_utc_s"]) + 3600) / 0.0002)
        if c.n_samples >= full:
            assert c.sigma_s <= 50e-6 * scale
        else:   # one side cut short by a delay jump or clock shift just before the switch
            assert c.sigma_s <= 100e-6 * scale
    assert sum(c.n_samples >= full for c in cals) >= 1


def test_goldstone_jumps_inside_a_pass_located_and_sized(stress):
    truth = stress["truth"].time_tagging
    gds = [s for s in truth.segments if s.station == "GDS"]
    inside = [(b.first_format, b.delay_correction_s - a.delay_correction_s)
              for a, b in zip(gds, gds[1:])
              if b.first_format == a.last_format + 1 and b.delay_correction_s != a.delay_correction_s]
    assert len(inside) == 2
    changes = [c for c in stress["stage"].delay_changes if c.station == "GDS"]
    assert len(changes) == len(inside)            # no false one
    for (first, size), c in zip(inside, changes):
        assert c.first_format == first            # to the format, well within one pass
        assert abs(c.size_s - size) <= 1e-3
    assert not [c for c in stress["stage"].delay_changes if c.station != "GDS"]


def test_emission_utc_within_3x_tag_noise_where_the_delays_are_calibrated(stress):
    truth = stress["truth"]
    tt = truth.time_tagging
    noise = truth.scenario["ground"]["tag_noise_s"]
    latest = latest_per_format(stress["out"])
    fc = np.array(sorted(latest))
    k = np.searchsorted(tt.format_counter, fc)
    assert np.array_equal(tt.format_counter[k], fc) and tt.tagged[k].all()
    utc = np.array([latest[f]["utc"] for f in fc])
    calibrated = np.array([latest[f]["flags"] & FLAG_DELAY_UNCALIBRATED == 0 for f in fc])
    error = utc - tt.utc_emit_s[k]
    rms = np.sqrt(np.mean(error[calibrated] ** 2))
    print(f"emission UTC: rms {rms * 1e3:.3f} ms on {calibrated.sum()} calibrated formats "
          f"(tag noise {noise * 1e3:.1f} ms); percentiles 50/90/99 of |error| "
          f"{np.percentile(np.abs(error[calibrated]), [50, 90, 99]) * 1e3} ms")
    assert rms <= 3 * noise
    assert calibrated.sum() > 0.5 * calibrated.size
    # light time against the simulator's (emission-side, exact orbit) to 0.5 us
    lt = np.array([latest[f]["lt"] for f in fc])
    assert np.abs(lt - tt.light_time_s[k]).max() < 0.5e-6
    # what is left uncalibrated is what no hand-over ties to a reference station: Goldstone's
    # first pass (handed over to Kourou only) and Kourou (never handed over to ODW/PER here)
    stations = np.array([latest[f]["station"] for f in fc])
    assert set(stations[~calibrated]) <= {"GDS", "KRU"}
    assert (stations[calibrated] == "GDS").sum() > 0    # Goldstone's second pass is
    # step 5 flags the formats tagged with the satellite just below the horizon, keeps them
    below = np.array([latest[f]["flags"] & 1 for f in fc], bool)
    assert 0 < below.sum() < 50


def test_each_correction_carries_its_formal_error_and_the_truth_lies_within_it(stress):
    # a station calibrated at a hand-over carries that hand-over's error (and its partner's,
    # and each in-pass step's): the clock node weighs its level by it; a reference carries its
    # a-priori error (issue 23.4: its true delay is off by tens of us a pass, which the node
    # cannot see), and so does every delay tied through it
    tt = stress["truth"].time_tagging
    latest = latest_per_format(stress["out"])
    fc = np.array(sorted(latest))
    k = np.searchsorted(tt.format_counter, fc)
    stations = np.array([latest[f]["station"] for f in fc])
    sigma = np.array([latest[f]["sigma"] for f in fc])
    calibrated = np.array([latest[f]["flags"] & FLAG_DELAY_UNCALIBRATED == 0 for f in fc])
    error = tt.delay_correction_s[k] - np.array([latest[f]["corr"] for f in fc])
    reference = np.isin(stations, ["ODW", "PER"])
    a_priori = dict(zip(TimeTagConfig().reference_stations,
                        TimeTagConfig().reference_delay_sigma_s))
    assert all((sigma[stations == c] == a_priori[c]).all() for c in ("ODW", "PER"))
    assert (np.array([latest[f]["corr"] for f in fc])[reference] == 0).all()
    assert np.abs(error[reference]).max() > 1e-6    # the world's reference error is there
    assert np.mean(np.abs(error[reference]) <= 3 * sigma[reference]) >= 0.99
    assert (sigma[~calibrated] == 0).all()          # flag bit 2 says it: not known at all
    tied = calibrated & ~reference
    assert tied.sum() > 500
    cals = [b for t, b in stress["out"] if t == DELAYS_TOPIC]
    assert sigma[tied].min() >= min(c.sigma_s for c in cals) > 0
    assert np.mean(np.abs(error[tied]) <= 3 * sigma[tied]) >= 0.99
    assert np.sqrt(np.mean(error[tied] ** 2)) <= 3 * np.sqrt(np.mean(sigma[tied] ** 2))


def test_a_revised_correction_is_published_again_with_the_same_formats(stress):
    blocks = [b for t, b in stress["out"] if t == TAGGED_TOPIC]
    first = {tuple(b.format_counter.tolist()): b for b in blocks if b.revision == 0}
    revised = [b for b in blocks if b.revision > 0]
    assert revised
    for b in revised:
        original = first[tuple(b.format_counter.tolist())]
        assert b.stamp_utc_ns > original.stamp_utc_ns   # stamped where the revising data end
        assert not np.array_equal(b.delay_correction_s, original.delay_correction_s)
    stamps = [b.stamp_utc_ns for b in blocks]
    assert stamps == sorted(set(stamps))     # increasing in publication order
    inputs = [b for t, b in stress["blocks"] if t == TIME_TAGS_TOPIC]
    assert len(first) == len(inputs)       # one corrected block per input block


def test_results_do_not_depend_on_how_the_two_inputs_interleave(stress):
    tags = [x for x in stress["blocks"] if x[0] == TIME_TAGS_TOPIC]
    eph = [x for x in stress["blocks"] if x[0] == EPHEMERIS_TOPIC]
    _, out, _ = run_stage(eph + tags)      # the whole ephemeris first
    _, out2, _ = run_stage(tags + eph)     # every tag held until the ephemeris comes

    def plain(o):
        return [(t, {f.name: (v.tolist() if isinstance(v, np.ndarray) else v)
                     for f in dataclasses.fields(b) for v in [getattr(b, f.name)]})
                for t, b in o]
    assert plain(out) == plain(stress["out"]) == plain(out2)


# -- bad input ----------------------------------------------------------------------------

#: the stress run's lock-in stretches (first, last format), as its truth lists them (checked
#: against load_truth in the first test of this module)
TRUE_LOCKINS = [(407076, 407750), (408759, 409265), (412994, 413077), (415884, 416171)]
TRUE_SIZES = [2, 1, -1, -2]


@pytest.fixture(scope="module")
def first_hours(stress):
    """The first ~8 hours: tags and ephemeris blocks."""
    tags = [b for t, b in stress["blocks"] if t == TIME_TAGS_TOPIC][:80]
    eph = [b for t, b in stress["blocks"] if t == EPHEMERIS_TOPIC][:12]
    return tags, eph


def test_bad_input_is_counted_and_never_stops_the_stage(first_hours):
    tags, eph = first_hours
    t = [dataclasses.replace(b) for b in tags]
    # unknown station; NaN in a tag; a repeated block; formats out of order
    t[5] = dataclasses.replace(t[5], station=np.array(["XYZ"] * len(t[5])))
    gst = t[8].gst_utc_s.copy()
    gst[3] = np.nan
    t[8] = dataclasses.replace(t[8], gst_utc_s=gst)
    t.insert(12, tags[11])
    t.insert(20, tags[15])
    # an ephemeris gap (two blocks missing) and the first tags before the ephemeris starts
    e = list(eph)
    first_eph = e[0]
    e[0] = first_eph.select(slice(3, None))
    del e[4:6]
    # a NaN in an ephemeris sample, and an ephemeris block repeated
    x = e[2].x_m.copy()
    x[7] = np.nan
    e[2] = dataclasses.replace(e[2], x_m=x)
    e.insert(3, e[1])
    blocks = [(EPHEMERIS_TOPIC, b) for b in e] + [(TIME_TAGS_TOPIC, b) for b in t]
    stage, out, rejected = run_stage(blocks)
    assert rejected["unknown_station"] == len(tags[5])
    assert rejected["nan_values"] == 2                     # one tag, one ephemeris sample
    assert rejected["ephemeris_not_increasing"] == len(e[1])
    assert rejected["format_repeated_or_out_of_order"] == len(tags[11]) + len(tags[15])
    assert rejected["before_ephemeris"] > 0
    assert rejected["ephemeris_gap"] > 0
    corrected = [b for tp, b in out if tp == TAGGED_TOPIC and b.revision == 0]
    done = sum(len(b) for b in corrected)
    refused_tags = (1 + rejected["unknown_station"] + rejected["before_ephemeris"]
                    + rejected["ephemeris_gap"])
    assert done == sum(len(b) for b in tags) - refused_tags   # every other format published
    # the lock-ins are still found on every format published, and nothing else
    published = np.concatenate([b.format_counter for b in corrected]).astype(np.int64)
    lockin = np.concatenate([b.lockin_seconds for b in corrected])
    truth_lockin = np.zeros(published.size, int)
    for (lo, hi), n in zip(TRUE_LOCKINS, TRUE_SIZES):
        truth_lockin[(published >= lo) & (published <= hi)] = n
    np.testing.assert_array_equal(lockin, truth_lockin)
    assert truth_lockin.any()
    for s in stage.lockins:     # each stretch found lies inside a true one
        assert any(lo <= s.first_format <= s.last_format <= hi for lo, hi in TRUE_LOCKINS)


def test_an_obt_counter_reset_restarts_the_model_without_false_lockins(first_hours):
    tags, eph = first_hours
    reset = 2_457_600 * 400_000
    t = [b if i < 40 else dataclasses.replace(b, obt_ticks=b.obt_ticks - np.uint64(reset))
         for i, b in enumerate(tags)]
    stage, out, rejected = run_stage([(EPHEMERIS_TOPIC, b) for b in eph]
                                     + [(TIME_TAGS_TOPIC, b) for b in t])
    assert rejected == {"obt_counter_reset": 1}
    last = max(int(b.format_counter[-1]) for b in tags)
    assert [(s.first_format, s.last_format) for s in stage.lockins] == \
        [(lo, hi) for lo, hi in TRUE_LOCKINS if lo <= last]
    assert sum(len(b) for tp, b in out if tp == TAGGED_TOPIC and b.revision == 0) == \
        sum(len(b) for b in tags)


def test_memory_is_bounded_by_the_revision_horizon(stress):
    stage = stress["stage"]
    horizon = stage.config.revision_horizon_s
    kept = sum(len(r.format_counter) for r in stage.records)
    assert kept <= horizon / (2_457_600 / 230_400) + 30 < stage.formats_done
    assert stage.eph_t.size <= (horizon + 3600.0) / 60.0
    assert not len(stage.held) and not stage.handovers



@pytest.fixture(scope="module")
def long_eclipses(tmp_path_factory):
    """The true clock of 1.5 days from 1990-03-10 (the mission's longest eclipses)."""
    run = tmp_path_factory.mktemp("timetag") / "long_eclipses"
    simulate(run, 1.5, 1, start="1990-03-10", progress=False)
    return load_truth(run).clock


def test_the_hand_over_polynomial_bends_as_far_as_the_clock_does(long_eclipses):
    # the seed's second-order polynomial over a hand-over stretch: where the clock bends more
    # (eclipse cooling, perigee heating) than the tag noise hides, it leaves a bias in the zero
    # points that its error does not hold; the degree of least Bayesian information score (up
    # to handover_max_degree) follows the bend. Hand-overs built on the true clock, one an hour,
    # with 20 us of tag noise and a known relative delay.
    clock = long_eclipses
    rng = np.random.default_rng(7)
    span, step, noise, relative = 1800.0, 2_457_600 / OBT_TICK_HZ, 20e-6, 0.005
    top = TimeTagConfig().handover_max_degree
    z2, z = [], []
    for centre in np.arange(clock.obt_s[0] + span, clock.obt_s[-1] - span, 3600.0):
        x = np.arange(centre - span, centre + span, step)
        second = x >= centre
        y = clock.offset_at(x) + np.where(second, relative, 0.0) + rng.normal(0, noise, x.size)
        rel, sigma, _ = handover_delay(x, y, second, centre, 2)
        z2.append((rel - relative) / sigma)
        rel, sigma, _ = handover_delay_selected(x, y, second, centre, 2, top)
        z.append((rel - relative) / sigma)
    rms2, rms = np.sqrt(np.mean(np.square(z2))), np.sqrt(np.mean(np.square(z)))
    print(f"{len(z)} hand-overs: rms z {rms2:.2f} at second order, {rms:.2f} chosen; within "
          f"3 sigma {np.mean(np.abs(z2) <= 3):.2f}, {np.mean(np.abs(z) <= 3):.2f}")
    assert len(z) >= 30
    assert rms2 > 2.0                                  # the case: second order is biased
    assert rms < 0.7 * rms2 and rms < 1.8
    assert np.mean(np.abs(z) <= 3) >= 0.9


def test_the_stress_run_gives_the_solutions_recorded_before_the_windows_component(stress):
    # tests/data/reference_stress.npz: `hipcal solve` of this run (--params timetag_stress.yaml)
    # before the clock and the time tagging's holding queue moved onto framework/windows.py;
    # the orbit, time tagging and clock stages chained as solve chains them
    from helpers import reference
    out = reference.solve_chain(stress["run"] / "raw", goldstone_from_launch=True)
    clock = [b for t, b in out if t == reference.CLOCK_TOPIC]
    assert len(clock) == 4 and sum(s.break_obt_s.size for s in clock) >= 1   # the heater break
    assert reference.differences(reference.DATA / "reference_stress.npz", out,
                                 reference.TOPICS) == []
    # issue 23 item 1: the corrected stream carries the clock's bridges, so that the share of
    # Goldstone formats left with a stale delay (flag bit 2) in it is what export-times' rule
    # (the tagged stream, the bridges of /hipcal/clock/station_delays applied) leaves with none
    from hipcal_ros.blocks import FLAG_DELAY_UNCALIBRATED
    from hipcal_ros.corrected_times import (
        delay_sources,
        latest_bridges,
        latest_formats,
        source_shares,
    )
    from hipcal_ros.estimators.clock import BRIDGES_TOPIC

    def stale_goldstone(topic):
        f = latest_formats([b for t, b in out if t == topic])
        gds = f["station"].astype(str) == "GDS"
        return float(np.mean((f["flags"][gds] & FLAG_DELAY_UNCALIBRATED) != 0))
    bridges = latest_bridges([b for t, b in out if t == BRIDGES_TOPIC])
    tagged = latest_formats([b for t, b in out if t == reference.TAGGED_TOPIC])
    none = source_shares(delay_sources(tagged, bridges))["GDS"]["none"]
    assert stale_goldstone(reference.TAGGED_TOPIC) > 0.5      # no hand-over ties most of it
    assert stale_goldstone(reference.CORRECTED_TOPIC) == none < 0.05
