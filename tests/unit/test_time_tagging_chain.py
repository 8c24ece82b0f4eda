"""Goldstone tied to the references through Kourou (issue 23.1): 2.3 days from 1990-06-01
(seed 21), where Goldstone's two passes hand over to Kourou only and Kourou meets Odenwald only
some 30 h later. The hand-over network chains the ties: Goldstone's formats are calibrated,
their emission UTC and corrections within the truth's reach of their formal errors, and the
blocks are re-published as revisions once Kourou's tie arrives."""
import numpy as np
import pytest

from helpers.stages import drive
from hipcal_ros.estimators.base import config_from
from hipcal_ros.estimators.time_tagging import (
    DELAYS_TOPIC,
    FLAG_DELAY_UNCALIBRATED,
    FLAG_REJECTED_OUTLIER,
    TAGGED_TOPIC,
    TimeTagConfig,
    TimeTagStage,
)
from hipcal_ros.sim.run import simulate
from hipcal_ros.sim.truth_reader import load_truth
from unit.test_time_tagging import latest_per_format, read_blocks

HORIZON_S = 3 * 86400.0   # Goldstone's passes are 31-52 h before Kourou's first Odenwald tie


@pytest.fixture(scope="module")
def chain(tmp_path_factory):
    run = tmp_path_factory.mktemp("timetag_chain") / "run"
    simulate(run, 2.3, 21, start="1990-06-01", progress=False)
    blocks = read_blocks(run)
    stage, out, rejected = drive(TimeTagStage, config_from(
        TimeTagConfig, {"revision_horizon_s": HORIZON_S}), blocks)
    return {"truth": load_truth(run), "stage": stage, "out": out, "rejected": rejected}


def test_the_hand_overs_tie_goldstone_only_through_kourou(chain):
    cals = [b for t, b in chain["out"] if t == DELAYS_TOPIC]
    pairs = {(c.reference_station, c.station) for c in cals}
    assert ("GDS", "KRU") in pairs and ("ODW", "KRU") in pairs
    assert not any("GDS" in p and ({"ODW", "PER"} & set(p)) for p in pairs)


def test_goldstone_is_calibrated_through_kourou_within_its_formal_errors(chain):
    tt = chain["truth"].time_tagging
    noise = chain["truth"].scenario["ground"]["tag_noise_s"]
    latest = latest_per_format(chain["out"])
    fc = np.array(sorted(latest))
    k = np.searchsorted(tt.format_counter, fc)
    gds = np.array([latest[f]["station"] == "GDS" for f in fc])
    calibrated = np.array([latest[f]["flags"] & FLAG_DELAY_UNCALIBRATED == 0 for f in fc])
    assert gds.sum() > 3000
    print(f"Goldstone: {calibrated[gds].mean() * 100:.1f} % of {gds.sum()} formats calibrated")
    assert calibrated[gds].mean() > 0.95          # 0 without the network
    # a tag flagged an outlier carries its outlier's error (issue 23.4: 2-20 ms), and each
    # pass has its own noise level: Goldstone's here (0.30 ms, 1.5x the nominal) is the scale
    flagged = np.array([latest[f]["flags"] & FLAG_REJECTED_OUTLIER != 0 for f in fc])
    m = gds & calibrated & ~flagged
    level = max([float(p["tag_noise_s"]) for p in tt.passes if p["station"] == "GDS"] + [noise])
    error = np.array([latest[f]["utc"] for f in fc[m]]) - tt.utc_emit_s[k[m]]
    assert np.sqrt(np.mean(error ** 2)) <= 1.5 * level      # 21 ms off uncalibrated
    m = gds & calibrated
    corr_error = np.array([latest[f]["corr"] for f in fc[m]]) - tt.delay_correction_s[k[m]]
    sigma = np.array([latest[f]["sigma"] for f in fc[m]])
    # the network's sigma: at least the Goldstone-Kourou hand-over's and Kourou's tie's
    cals = [b for t, b in chain["out"] if t == DELAYS_TOPIC]
    gds_kru = min(c.sigma_s for c in cals if c.reference_station == "GDS")
    kru_odw = min(c.sigma_s for c in cals if c.reference_station == "ODW")
    assert sigma.min() > np.hypot(gds_kru, kru_odw) / np.sqrt(len(cals))
    assert (sigma > gds_kru).all()
    assert np.mean(np.abs(corr_error) <= 3 * sigma) >= 0.99


def test_goldstone_blocks_are_published_again_once_the_chain_closes(chain):
    blocks = [b for t, b in chain["out"] if t == TAGGED_TOPIC]
    revised = [b for b in blocks if b.revision > 0 and (b.station == "GDS").any()]
    assert revised
    first = {tuple(b.format_counter.tolist()): b for b in blocks if b.revision == 0}
    for b in revised:
        g = b.station == "GDS"
        was = first[tuple(b.format_counter.tolist())]
        if (b.flags[g] & FLAG_DELAY_UNCALIBRATED == 0).all():
            assert (was.flags[g] & FLAG_DELAY_UNCALIBRATED != 0).any() or \
                not np.array_equal(was.delay_correction_s, b.delay_correction_s)
    stamps = [b.stamp_utc_ns for b in blocks]
    assert stamps == sorted(set(stamps))
