"""`hipcal reprocess --loop N` (the soak's loops, bench/bench_soak.py): each loop a new run
through real DDS, its own bag, a line in loops.jsonl; every loop replays all of the bag and
records the same solutions as the first, byte for byte per topic; the first loop that fails
ends the looping. The time tagging alone on the sample bag keeps it short."""
import json

import pytest

from helpers.rosproc import SAMPLE, hipcal
from hipcal_ros.bag import BagReader

NODES = ("--node", "timetag")


def recorded(bag):
    """topic -> the CDR bytes of its messages, in the bag's order (diagnostics aside: they
    hold wall times)."""
    out: dict = {}
    reader = BagReader(bag)
    for m in reader.messages([t for t in reader.topics if t != "/diagnostics"]):
        out.setdefault(m.topic, []).append(bytes(m.data))
    return out


@pytest.mark.parametrize("mode", [[], ["--single-process"]], ids=["processes", "composed"])
def test_two_loops_replay_everything_and_record_the_first_loops_solutions(tmp_path, mode):
    out = tmp_path / "loops"
    log, code = hipcal("reprocess", SAMPLE, "--out", out, "--loop", "2", "--quiet", *NODES,
                       *mode)
    assert code == 0, log
    loops = [json.loads(line) for line in (out / "loops.jsonl").read_text().splitlines()]
    assert [e["loop"] for e in loops] == [1, 2] and all(e["status"] == 0 for e in loops)
    total = BagReader(SAMPLE).message_count   # replay plays every raw topic of the bag
    assert [e["replayed"] for e in loops] == [total, total], loops
    if mode:   # the composed process frees each loop's nodes before the next (they hold
        # reference cycles: left to the garbage collector, loops' nodes piled up, the soak)
        assert [e["nodes_alive_after"] for e in loops] == [0, 0], loops
    first, second = recorded(out / "loop_0001"), recorded(out / "loop_0002")
    assert first["/hipcal/time/tagged"] and first["/hipcal/time/station_delays"]
    assert {t: len(m) for t, m in second.items()} == {t: len(m) for t, m in first.items()}
    assert second == first
    assert sorted(p.name for p in out.iterdir()) == ["loop_0001", "loop_0002", "loops.jsonl"]


def test_loop_options_are_checked_before_anything_starts(tmp_path):
    for args, said in ((["--loop", "0"], "--loop must be at least 1"),
                       (["--loop", "2", "--loop-for", "5"], "not allowed with argument"),
                       (["--loop", "2", "--part", "replay"], "not with --part")):
        log, code = hipcal("reprocess", SAMPLE, "--out", tmp_path / "x", *args, "--quiet")
        assert code == 2 and said in log, log
        assert not (tmp_path / "x").exists()
