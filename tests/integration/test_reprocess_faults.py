"""Faults of a reprocess run: a signal stops replay first and what was played still reaches
the bag; a killed recorder ends the run with a pointer to recovery; parameters with any
character survive composition; an old run's diagnostics are not replayed."""
import os
import signal
import subprocess
import sys
import threading
import time

from helpers.chain import MID_RUN
from helpers.rosproc import SAMPLE, children, cmdline, hipcal, popen, recorded, wait_until
from hipcal_ros.bag import BagReader

N_TAGS = BagReader(SAMPLE).topics["/hipparcos/tm/time_tags"].message_count


def chain_run(tmp_path, delay_s, *extra, window=16):
    out = tmp_path / "out"
    params = tmp_path / "chain.yaml"
    params.write_text("/**:\n  ros__parameters:\n"
                      f"    delay_s: {delay_s}\n    output_window: 8\n    window: {window}\n")
    proc = popen([sys.executable, "-m", "hipcal_ros.cli", "reprocess", str(SAMPLE), "--out",
                  str(out), "--quiet", "--node", "helpers.chain:ChainA",
                  "--node", "helpers.chain:ChainB", "--params", str(params), *extra],
                 stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines: list[str] = []
    threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True).start()
    return out, proc, lines


def test_a_signal_stops_replay_first_and_what_was_played_reaches_the_bag(tmp_path):
    out, proc, lines = chain_run(tmp_path, delay_s=0.03)   # ~7 s of work for B
    # mid-run: once B has passed 20 blocks on (B needs ~7 s for all 232; credits keep
    # replay within a few windows of it); a sleep from start-up had once signalled before any
    # message went out
    assert wait_until(lambda: any(MID_RUN in line for line in lines), 60), "".join(lines)
    assert wait_until(lambda: out.exists(), 30)
    proc.send_signal(signal.SIGINT)
    signalled = time.monotonic()
    proc.wait(60)
    took = time.monotonic() - signalled
    log = "".join(lines)
    print(log)   # whole, for a failure's report (the assertion's text is cut)
    assert proc.returncode == 130, log
    # the chain drained and ended by itself: within the drain allowance, after which reprocess
    # would have sent SIGTERM (the bag was closed 0.6 s after the signal in a loaded CI run
    # whose processes then took 2.4 s more to exit: a wall-time bound tighter than the
    # design's own raced the machine's load)
    from hipcal_ros.reprocess import DRAIN_AFTER_SIGNAL_S
    assert took < DRAIN_AFTER_SIGNAL_S, (took, log)
    got = recorded(out)
    played = len(got["/test/a"])
    assert 0 < played < N_TAGS, log               # stopped mid-run...
    assert len(got["/test/b"]) == played, log     # ...and nothing played was lost downstream
    assert "replay stopped:" in log and f"of {BagReader(SAMPLE).message_count} messages" in log


def test_a_killed_recorder_ends_the_run_within_seconds_and_points_to_recovery(tmp_path):
    out, proc, lines = chain_run(tmp_path, delay_s=0.05)
    assert wait_until(lambda: any("recorder" in cmdline(c) and "RecorderNode" not in cmdline(c)
                                  for c in children(proc.pid)), 60)
    assert wait_until(lambda: any("replay: 6 topic(s)" in line for line in lines), 60)
    kids = children(proc.pid)
    recorder = next(c for c in kids if " recorder " in cmdline(c) + " ")
    # mid-run: data has gone through the chain to the recorder's inputs
    assert wait_until(lambda: any(MID_RUN in line for line in lines), 60), "".join(lines)
    os.kill(recorder, signal.SIGKILL)
    killed = time.monotonic()
    proc.wait(60)
    took = time.monotonic() - killed
    log = "".join(lines)
    assert proc.returncode == 1, log
    assert "node recorder died with status -9 (SIGKILL)" in log
    assert f"hipcal bag recover {out}" in log and "solutions in" not in log
    assert took < 10.0, (took, log)
    assert not [c for c in kids if cmdline(c)], log   # no orphans


def test_a_node_still_up_after_the_bag_is_closed_is_stopped_and_named(tmp_path):
    # a node that never ends held `hipcal reprocess` forever (once seen in CI, which node
    # unknown): it now gets --linger seconds, then it is stopped and named
    out = tmp_path / "out"
    log, code = hipcal("reprocess", SAMPLE, "--out", out, "--quiet", "--linger", "5",
                       "--node", "helpers.chain:ChainLinger", timeout=120)
    assert code == 1, log
    assert "node(s) cal0_chainlinger still running 5 s after the recorder closed the bag" in log
    assert len(recorded(out)["/test/a"]) == N_TAGS      # the bag is whole


def test_a_node_deaf_to_signals_is_killed_after_writing_where_it_is_stuck(tmp_path):
    out = tmp_path / "out"
    log, code = hipcal("reprocess", SAMPLE, "--out", out, "--quiet", "--linger", "2",
                       "--kill-after", "3", "--node", "helpers.chain:ChainDeaf", timeout=120)
    # (--kill-after 3: the kill 3 s after the second SIGTERM instead of the default 10)
    assert code == 1, log
    assert "node cal0_chaindeaf did not stop; its threads' stacks follow" in log, log
    assert "(most recent call first)" in log and "in finish" in log, log
    assert len(recorded(out)["/test/a"]) == N_TAGS      # the bag is whole


def test_single_process_passes_parameters_with_any_character(tmp_path):
    params = tmp_path / "odd.yaml"
    params.write_text('/**:\n  ros__parameters:\n    note: "a|b\\"c\'d"\n')
    out = tmp_path / "out"
    log, code = hipcal("reprocess", SAMPLE, "--out", out, "--quiet", "--single-process",
                       "--node", "timetag", "--node", "orbit", "--params", params)
    assert code == 0, log
    assert "/hipcal/orbit/events" in recorded(out)


def test_replaying_a_solutions_bag_does_not_replay_its_diagnostics(tmp_path):
    first = tmp_path / "first"
    log, code = hipcal("reprocess", SAMPLE, "--out", first, "--quiet", "--node", "timetag")
    assert code == 0, log
    old = {m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
           for m in recorded(first)["/diagnostics"]}
    assert old
    # the solutions bag as input: its corrected times replay, its diagnostics do not (the
    # timetag node: its inputs are raw only, so no node of the run ends on the bag's copy of
    # a topic another node of the run publishes too)
    second = tmp_path / "second"
    log, code = hipcal("reprocess", first, "--out", second, "--quiet", "--node", "timetag")
    assert code == 0, log
    new = {m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
           for m in recorded(second).get("/diagnostics", [])}
    assert not (old & new)


def plain(value):
    """A decoded (rosbags) message as nested plain values, to compare field by field."""
    if hasattr(value, "__dataclass_fields__"):
        return {k: plain(getattr(value, k)) for k in value.__dataclass_fields__
                if k != "__msgtype__"}
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, list):
        return [plain(v) for v in value]
    return value


def test_a_recorder_killed_mid_run_loses_only_its_last_seconds(tmp_path):
    """kill -9 of the recorder once a chunk holding solutions is in its file: `bag recover`
    gets every solution but those of the last max_chunk_age (2 s) of wall time, and what it
    gets is a prefix, topic by topic, of `hipcal solve`'s solutions (issue 19, item 6)."""
    log, code = hipcal("solve", SAMPLE, "--out", tmp_path / "ref", "--quiet")
    assert code == 0, log
    reference = {t: m for t, m in recorded(tmp_path / "ref").items() if t.startswith("/hipcal/")}
    out = tmp_path / "out"
    proc = popen([sys.executable, "-m", "hipcal_ros.cli", "reprocess", str(SAMPLE), "--out",
                  str(out), "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                 text=True)
    lines: list[str] = []
    threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True).start()
    torn = out / "out_0.mcap"

    def solutions_on_disk():
        try:   # the file being written: read to its last complete chunk
            return sum(m.topic.startswith("/hipcal/") for m in BagReader(torn).messages())
        except Exception:   # noqa: BLE001 - not there yet, or no chunk yet
            return 0
    # the event: a chunk with solutions has reached the file (the recorder closes one at
    # least every max_chunk_age of wall time, messages or not)
    assert wait_until(lambda: solutions_on_disk() > 0 or proc.poll() is not None, 180)
    assert proc.poll() is None, "".join(lines)
    on_disk = solutions_on_disk()
    recorder = next(c for c in children(proc.pid) if " recorder " in cmdline(c) + " ")
    os.kill(recorder, signal.SIGKILL)
    killed = time.monotonic()
    proc.wait(60)
    took = time.monotonic() - killed
    assert proc.returncode == 1, "".join(lines)
    recovered = tmp_path / "recovered"
    log, code = hipcal("bag", "recover", torn, "--out", recovered)
    assert code == 1 and "truncated" in log, log     # the torn end is lost data: exit 1
    got = {t: m for t, m in recorded(recovered).items() if t.startswith("/hipcal/")}
    total = sum(len(m) for m in got.values())
    assert total >= on_disk > 0
    assert total < sum(len(m) for m in reference.values())   # killed mid-run
    for topic, messages in got.items():
        first = reference[topic][:len(messages)]
        assert len(first) == len(messages), topic
        for ours, theirs in zip(messages, first):
            assert plain(ours) == plain(theirs), topic
    print(f"killed recorder: run exit {proc.returncode} {took:.1f} s after the kill; "
          f"{total} of {sum(len(m) for m in reference.values())} solution messages "
          f"recovered ({on_disk} on disk when killed), each a prefix of solve's: "
          + ", ".join(f"{t} {len(m)}/{len(reference[t])}" for t, m in sorted(got.items())))


def test_the_last_burst_before_a_silence_reaches_the_disk_within_max_chunk_age(tmp_path):
    """A chunk used to be closed only by the next message after max_chunk_age: the solutions
    of a burst followed by silence stayed in memory, and a SIGKILL lost every one. The
    recorder now closes a chunk by age on a timer: the burst is on disk within about
    max_chunk_age (2 s) though nothing follows, and `bag recover` returns all of it."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    from helpers.rosproc import Spinner, start_node
    out = tmp_path / "rec"
    topic = "/test/burst"
    spinner = Spinner("burst_publisher")
    try:
        pub = spinner.node.create_publisher(String, topic, QoSProfile(
            depth=100, reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL))   # a late reader gets them all
        recorder = start_node("recorder", "-p", f"output:={out}", "-p", f"topics:=[{topic}]")
        assert wait_until(lambda: pub.get_subscription_count() > 0, 60), "no recorder"
        for k in range(20):
            pub.publish(String(data=f"m{k}"))
        sent = time.monotonic()

        def on_disk():
            try:
                return sum(1 for _ in BagReader(out / "rec_0.mcap").messages())
            except Exception:   # noqa: BLE001 - no chunk yet
                return 0
        assert wait_until(lambda: on_disk() == 20, 30), on_disk()
        took = time.monotonic() - sent
        assert recorder.poll() is None
        recorder.kill()
        recorder.wait(30)
    finally:
        spinner.close()
    log, code = hipcal("bag", "recover", out / "rec_0.mcap", "--out", tmp_path / "back")
    assert code == 1 and "recovered 20 message(s)" in log, log
    assert [m.data for m in recorded(tmp_path / "back")[topic]] == [f"m{k}" for k in range(20)]
    print(f"a burst of 20 on disk {took:.1f} s after it was published, nothing following")
