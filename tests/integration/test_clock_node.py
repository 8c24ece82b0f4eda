"""The clock node over real DDS: ``hipcal reprocess --node orbit --node timetag --node clock``
on a stress-scenario bag written by another tool (rosbags, only the contract's fields) gives
the solutions ``hipcal solve`` gives on the simulator's own bag, with the heater break found;
and the node's ``~/obt_to_utc`` service answers from the solutions it published."""

import numpy as np
import pytest
from hipcal_msgs.msg import ClockSolution as ClockSolutionMsg
from hipcal_msgs.srv import ObtToUtc
from rosbags.highlevel import AnyReader

from helpers.rosbags_copy import write_rosbags_copy
from helpers.rosproc import REPO, Spinner, finish, start_node, wait_until
from helpers.rosproc import hipcal_ok as run
from hipcal_ros.clock_model import ClockModel
from hipcal_ros.convert import to_block
from hipcal_ros.nodes import qos
from hipcal_ros.sim.run import simulate
from hipcal_ros.sim.truth_reader import load_truth

STRESS = REPO / "hipcal_ros" / "config" / "scenario_stress.yaml"
SOLUTION = "/hipcal/clock/solution"




def messages(out, topic):
    with AnyReader([out]) as reader:
        wanted = [c for c in reader.connections if c.topic == topic]
        return [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(wanted)]


def plain(msg):
    return {k: (v.tolist() if isinstance(v, np.ndarray) else v)
            for k, v in ((k, getattr(msg, k)) for k in msg.__dataclass_fields__
                         if k not in ("__msgtype__", "header"))}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("clock_dds")
    sim = root / "sim"
    simulate(sim, 1.6, 1, scenario_path=STRESS, progress=False)   # the break is 1.3 days in
    copy = root / "rosbags_copy"
    write_rosbags_copy(sim / "raw", copy)
    params = REPO / "hipcal_ros" / "config" / "timetag_stress.yaml"   # as shipped
    nodes = ("--node", "orbit", "--node", "timetag", "--node", "clock")
    run("reprocess", copy, "--out", root / "dds", *nodes, "--params", params)
    run("solve", sim / "raw", "--out", root / "solve", *nodes, "--params", params)
    return {"root": root, "sim": sim, "truth": load_truth(sim)}


def test_dds_on_a_rosbags_bag_matches_solve_and_finds_the_break(runs):
    # and the corrected stream the clock re-publishes with its bridges (issue 23 item 1)
    for topic in (SOLUTION, "/hipcal/clock/station_delays", "/hipcal/time/corrected"):
        dds = messages(runs["root"] / "dds", topic)
        solve = messages(runs["root"] / "solve", topic)
        assert dds and [plain(m) for m in dds] == [plain(m) for m in solve], topic
    from hipcal_ros.accuracy import evaluate
    lines, figures = evaluate(runs["root"] / "dds", runs["sim"])
    assert "clock:" in lines
    fig = figures["clock"]
    assert fig["breaks_true"] == fig["breaks_found"] == fig["breaks_located"] == 1, lines
    assert fig["breaks_sized"] == 1 and fig["breaks_false"] == 0, lines
    assert fig["fit_within_3_sigma"] >= 0.97, lines


def test_obt_to_utc_answers_from_the_published_solutions(runs, tmp_path):
    # the clock node alone, fed by replay from the recorded tagged times and orbit events
    spinner = Spinner()
    got = []
    spinner.node.create_subscription(ClockSolutionMsg, SOLUTION, got.append, qos.SOLUTION)
    clock = start_node("clock")
    replay = start_node("replay", "-p", f"bag:={runs['root'] / 'solve'}", "-p", "rate:=afap",
                        "-p", "topics:=[/hipcal/time/tagged,/hipcal/orbit/events]",
                        "-p", "expect_consumers:=[/clock]")
    try:
        assert wait_until(lambda: len(got) >= 2, 120), "no clock solution over DDS"
        solutions = [to_block(m) for m in got]
        model = ClockModel(solutions)
        first = model.solutions[0]
        ticks = np.linspace(first.obt_start_ticks, first.obt_end_ticks, 50).astype(np.uint64)
        ticks = np.r_[ticks, np.uint64(5)]                     # and one no solution covers
        request = ObtToUtc.Request(obt_ticks=ticks.tolist())
        response = spinner.call(ObtToUtc, "/clock/obt_to_utc", request)
        utc, sigma = model.utc_s(ticks)
        covered = np.array(response.covered)
        assert covered[:-1].all() and not covered[-1]
        np.testing.assert_allclose(np.array(response.utc_s)[:-1], utc[:-1], rtol=0, atol=1e-7)
        np.testing.assert_allclose(np.array(response.sigma_s)[:-1], sigma[:-1], rtol=1e-9)
        assert np.isnan(response.utc_s[-1]) and response.orbit[-1] == 0
        # no leap second in the sample: the flag is there, False for every tick
        assert list(response.in_leap_second) == [False] * ticks.size
        assert set(np.array(response.orbit)[:-1].tolist()) <= {first.orbit, first.orbit + 1}
        assert response.n_solutions >= 2
        # against the truth: within a stations' delay error (formats of stations not yet tied
        # to a reference lean on free zero points)
        truth = runs["truth"].clock
        true_utc = np.interp(ticks[:-1] / 230400.0, truth.obt_s, truth.utc_s)
        assert np.max(np.abs(np.array(response.utc_s)[:-1] - true_utc)) < 1e-3
        # by orbit, as after a counter reset
        by_orbit = spinner.call(ObtToUtc, "/clock/obt_to_utc", ObtToUtc.Request(
            obt_ticks=ticks[:5].tolist(), orbit=first.orbit, use_orbit=True))
        assert all(by_orbit.covered) and set(by_orbit.orbit) == {first.orbit}
    finally:
        for proc in (replay, clock):
            if proc.poll() is None:
                proc.send_signal(2)
        for proc in (replay, clock):
            finish(proc, 30)
        spinner.close()
