"""The timetag node over real DDS (``hipcal reprocess --node orbit --node timetag``) on a
stress-scenario bag written by another tool (rosbags, only the contract's fields), against the
simulator's truth and against ``hipcal solve`` on the simulator's own bag."""

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from helpers.rosbags_copy import write_rosbags_copy
from helpers.rosproc import REPO
from helpers.rosproc import hipcal_ok as run
from hipcal_ros.sim.run import simulate
from hipcal_ros.sim.truth_reader import load_truth

STRESS = REPO / "hipcal_ros" / "config" / "scenario_stress.yaml"



def messages(out):
    by_topic = {}
    with AnyReader([out]) as reader:
        wanted = [c for c in reader.connections if c.topic.startswith("/hipcal/")]
        for conn, _, raw in reader.messages(connections=wanted):
            by_topic.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
    return by_topic


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("timetag_dds")
    sim = root / "sim"
    simulate(sim, 1.5, 2, scenario_path=STRESS, progress=False)
    copy = root / "rosbags_copy"
    write_rosbags_copy(sim / "raw", copy)
    # the ground's station table for this run, as shipped: Goldstone from the launch on
    params = REPO / "hipcal_ros" / "config" / "timetag_stress.yaml"
    run("reprocess", copy, "--out", root / "dds", "--node", "orbit", "--node", "timetag",
        "--params", params)
    run("solve", sim / "raw", "--out", root / "solve", "--params", params)
    return {"truth": load_truth(sim), "dds": messages(root / "dds"), "root": root,
            "solve": messages(root / "solve")}


def plain(msg):
    out = {}
    for k in msg.__dataclass_fields__:
        if k == "__msgtype__":
            continue
        v = getattr(msg, k)
        out[k] = v.tolist() if isinstance(v, np.ndarray) else (
            plain(v) if hasattr(v, "__dataclass_fields__") else v)
    return out


def test_dds_run_on_a_rosbags_bag_matches_solve_on_the_simulators_bag(runs):
    # the time tagging alone: its tagged stream, no corrected one (the clock publishes that)
    assert "/hipcal/time/corrected" not in runs["dds"]
    for topic in ("/hipcal/time/tagged", "/hipcal/time/station_delays"):
        assert [plain(m) for m in runs["dds"][topic]] == [plain(m) for m in runs["solve"][topic]]


def test_dds_results_against_the_truth(runs):
    truth = runs["truth"]
    tt = truth.time_tagging
    latest = {}
    for m in runs["dds"]["/hipcal/time/tagged"]:
        for i, f in enumerate(m.format_counter.tolist()):
            if f not in latest or latest[f][-1] <= m.revision:
                latest[f] = (m.utc_emit_s[i], int(m.lockin_seconds[i]), int(m.flags[i]),
                             m.revision)
    fc = np.array(sorted(latest))
    k = np.searchsorted(tt.format_counter, fc)
    lockin = np.array([latest[f][1] for f in fc])
    np.testing.assert_array_equal(lockin, tt.lockin_seconds[k])     # every stretch, exactly
    assert len(tt.lockins) == 4 and fc.size == tt.tagged.sum()
    calibrated = np.array([latest[f][2] & 4 == 0 for f in fc])
    error = np.array([latest[f][0] for f in fc]) - tt.utc_emit_s[k]
    noise = truth.scenario["ground"]["tag_noise_s"]
    assert np.sqrt(np.mean(error[calibrated] ** 2)) <= 3 * noise
    cals = runs["dds"]["/hipcal/time/station_delays"]
    assert cals
    for c in cals:
        true = tt.relative_delay_s(c.station, c.reference_station, c.utc_s + 1.0)
        assert abs(c.relative_delay_s - true) <= 3 * c.sigma_s
    # what hipcal demo prints about the node
    from hipcal_ros.accuracy import evaluate
    lines, figures = evaluate(runs["root"] / "dds", runs["root"] / "sim")
    assert "time tagging:" in lines
    tagging = figures["time tagging"]
    assert tagging["lockins_found"] == tagging["lockins_injected"] == 4
    assert tagging["lockins_false"] == 0 and tagging["handover_within_3_sigma"] == 1.0
    assert tagging["utc_emit_rms_s"] <= 3 * noise
