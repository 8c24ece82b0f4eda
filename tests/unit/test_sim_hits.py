"""The simulator's impulsive hits (seed 8.6; sim/hits.py): the random draw follows the seed's
counts over the mission with the scenario's sizes, and a span without a hit gives the raw bag
byte for byte as with hits switched off (the hits draw from a stream of their own)."""
import numpy as np

from hipcal_ros.mission.constants import ARCSEC_RAD, DAY_S
from hipcal_ros.sim.hits import draw_hits
from hipcal_ros.sim.run import simulate
from hipcal_ros.sim.scenario import load
from hipcal_ros.sim.truth_reader import load_truth


def test_random_hits_follow_the_seeds_counts_and_the_scenarios_sizes():
    cfg = load()["impulsive_hits"]
    span = float(cfg["mission_days"]) * DAY_S
    counts = {"major": [], "minor": []}
    sizes = {"major": [], "minor": []}
    for seed in range(400):
        hits = draw_hits(cfg, 0.0, span, np.random.default_rng(seed))
        assert [h.utc_s for h in hits] == sorted(h.utc_s for h in hits)
        assert all(0.0 <= h.utc_s < span for h in hits)
        for kind in counts:
            mine = [h for h in hits if h.kind == kind]
            counts[kind].append(len(mine))
            sizes[kind] += [np.linalg.norm(h.jump_rad_s) / ARCSEC_RAD for h in mine]
    # seed: two major ones and 10 to 15 smaller ones over the mission (Poisson means 2, 12.5)
    assert abs(np.mean(counts["major"]) - 2.0) < 0.25
    assert abs(np.mean(counts["minor"]) - 12.5) < 0.6
    for kind in sizes:
        lo, hi = cfg[f"{kind}_jump_arcsec_s"]
        assert lo - 1e-9 <= min(sizes[kind]) and max(sizes[kind]) <= hi + 1e-9


def test_forced_hits_only_inside_the_span_and_none_when_disabled():
    cfg = {**load()["impulsive_hits"], "major_per_mission": 0.0, "minor_per_mission": 0.0,
           "forced": [{"day_offset": 0.5, "jump_arcsec_s": [0.0, 0.0, 2.0]},
                      {"day_offset": 3.0, "jump_arcsec_s": [2.0, 0.0, 0.0]}]}
    hits = draw_hits(cfg, 100.0, 100.0 + DAY_S, np.random.default_rng(0))
    assert [(h.utc_s, h.kind) for h in hits] == [(100.0 + 0.5 * DAY_S, "forced")]
    assert np.allclose(hits[0].jump_rad_s, [0.0, 0.0, 2.0 * ARCSEC_RAD])
    assert draw_hits({**cfg, "enabled": False}, 100.0, 100.0 + DAY_S, np.random.default_rng(0)) == []


def test_no_hit_in_the_span_leaves_the_raw_bag_as_without_hits(tmp_path):
    # seed 11 draws no random hit in 0.3 days; a forced one falls after the span
    simulate(tmp_path / "on", 0.3, 11, progress=False, overrides={"impulsive_hits": {
        "forced": [{"day_offset": 0.5, "jump_arcsec_s": [2.0, 0.0, 0.0]}]}})
    simulate(tmp_path / "off", 0.3, 11, progress=False,
             overrides={"impulsive_hits": {"enabled": False}})
    assert load_truth(tmp_path / "on").hits.utc_s.size == 0
    for name in ("raw_0.mcap", "metadata.yaml"):
        assert (tmp_path / "on" / "raw" / name).read_bytes() == (
            tmp_path / "off" / "raw" / name).read_bytes(), name
    assert (tmp_path / "on" / "truth" / "firings.csv").read_text() == (
        tmp_path / "off" / "truth" / "firings.csv").read_text()
