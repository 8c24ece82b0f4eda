"""Faults of a reprocess run as a hostile user makes them (issue 19): a node paused past
Fast DDS's default lease, a consumer gone for good, two runs in one domain, an interrupted
run. Every bag is compared with `hipcal solve` of the same input, message by message."""
import os
import signal
import subprocess
import sys
import threading
import time

import pytest

from helpers.compare import solutions
from helpers.rosproc import SAMPLE, children, cmdline, hipcal, popen_session, wait_until
from hipcal_ros.bag import BagReader, BagWriter

#: Fast DDS's own participant lease, s: what a paused node used to be dropped after.
FAST_DDS_DEFAULT_LEASE_S = 20.0


def cut_short(message: dict) -> bool:
    """The message carries its type's QUALITY_CUT_SHORT bit (each type names its own)."""
    return bool(message.get("quality", 0) & message.get("QUALITY_CUT_SHORT", 0))




def counts(got, reference):
    return {t: f"{len(got.get(t, []))}/{len(m)}" for t, m in sorted(reference.items())}


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("solve") / "solve"
    log, code = hipcal("solve", SAMPLE, "--out", out, "--quiet")
    assert code == 0, log
    ref = solutions(out)
    assert ref and all(ref.values())
    return ref


@pytest.fixture
def spinner():
    from helpers.rosproc import Spinner
    s = Spinner("flow_faults_probe")
    yield s
    s.close()


def pipeline_env(**extra):
    """The tests' environment without their 3 s lease profile: the run's own lease (what a
    user gets) unless ``extra`` sets HIPCAL_DDS_LEASE_S."""
    from helpers.rosproc import env
    e = {k: v for k, v in env().items()
         if k not in ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")}
    e.update(extra)
    return e


class Run:
    """A `hipcal reprocess` of ``bag`` whose output lines are collected as they come."""

    def __init__(self, out, bag=SAMPLE, environ=None, args=()):
        self.out = out
        self.proc = popen_session([sys.executable, "-m", "hipcal_ros.cli", "reprocess",
                                   str(bag), "--out", str(out), "--quiet", *map(str, args)],
                                  environ=environ, stdout=subprocess.PIPE,
                                  stderr=subprocess.STDOUT, text=True)
        self.lines: list[str] = []
        self._reader = threading.Thread(target=lambda: self.lines.extend(self.proc.stdout),
                                        daemon=True)
        self._reader.start()

    def saw(self, text):
        return any(text in line for line in list(self.lines))

    def node_pid(self, node):
        assert wait_until(lambda: self._find(node) is not None, 60), self.log()
        return self._find(node)

    def _find(self, node):
        return next((c for c in children(self.proc.pid)
                     if f" {node} " in cmdline(c) + " " and "launcher" in cmdline(c)), None)

    def pause(self, nodes, until):
        """SIGSTOP ``nodes`` (a name or several) once replay plays, SIGCONT them when
        ``until()`` holds (a wait for the event the pause must cause, never a timer), then the
        run's (exit code, seconds from SIGCONT to the end, log)."""
        assert wait_until(lambda: self.saw("[replay]: playing:"), 120), self.log()
        pids = [self.node_pid(n) for n in ([nodes] if isinstance(nodes, str) else nodes)]
        for pid in pids:
            os.kill(pid, signal.SIGSTOP)
        try:
            assert until(), self.log()
        finally:
            for pid in pids:
                os.kill(pid, signal.SIGCONT)
        resumed = time.monotonic()
        code = self.wait()
        log = self.log()
        print(log)
        return code, time.monotonic() - resumed, log

    def wait(self, timeout=240):
        try:
            self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            # every process of the run writes its threads' stacks first (SIGUSR1,
            # hipcal_ros.stacks): a run that once hung after its last line (load 12, s33)
            # had left no trace of where
            from hipcal_ros.stacks import dump_then_kill
            dump_then_kill(self.proc.pid, group=True)
            self._reader.join(10)
            raise AssertionError(f"reprocess did not end in {timeout} s:\n{self.log()}") from None
        self._reader.join(10)
        return self.proc.returncode

    def log(self):
        return "".join(self.lines)


def test_nodes_paused_past_fast_dds_default_lease_lose_nothing(tmp_path, reference):
    """The recorder and the clock node paused together (the issue's two cases in one run: the
    recorder was dropped by its producers, the clock's run never ended)."""
    run = Run(tmp_path / "out", environ=pipeline_env())
    # the pause is the fault itself (not a wait for an event): longer than the lease that
    # used to drop a paused node from the graph, with every message it had not taken
    code, took, log = run.pause(("recorder", "clock"),
                                lambda: time.sleep(FAST_DDS_DEFAULT_LEASE_S + 5.0) or True)
    got = solutions(run.out)
    print(f"paused recorder and clock: exit {code} {took:.1f} s after SIGCONT; "
          f"{counts(got, reference)}")
    assert code == 0, log
    assert "consumer_vanished" not in log and "is gone" not in log, log
    assert sorted(got) == sorted(reference)
    for topic, messages in reference.items():
        assert len(got[topic]) == len(messages), (topic, counts(got, reference))
        assert got[topic] == messages, topic


def test_a_consumer_gone_past_the_lease_fails_the_run_loudly(tmp_path):
    # a lease of 3 s for the recorder alone: paused, it is gone for its producers (as a
    # crashed one); the others keep the run's lease (with 3 s for all, a node starved of CPU
    # at load 23 was once declared gone too)
    run = Run(tmp_path / "out", environ=pipeline_env(HIPCAL_DDS_LEASE_S="recorder=3"))
    code, took, log = run.pause(
        "recorder", lambda: wait_until(lambda: run.saw("consumer /recorder is gone"), 120))
    print(f"recorder gone: exit {code} {took:.1f} s after SIGCONT")
    assert code == 1, log
    assert "its outputs are incomplete: this node exits with status 1" in log
    assert "the run did not complete" in log and "solutions in" not in log.replace(
        "solutions so far in", ""), log


def test_a_producer_gone_past_the_lease_fails_the_run_loudly(tmp_path):
    # replay paused mid-play for longer than a 3 s lease: its consumers never get its end of
    # stream; they used to wait for it forever
    params = tmp_path / "windows.yaml"
    params.write_text("/**:\n  ros__parameters:\n    window: 4\n    output_window: 4\n")
    run = Run(tmp_path / "out", environ=pipeline_env(HIPCAL_DDS_LEASE_S="replay=3"),
              args=("--params", params))
    code, took, log = run.pause(
        "replay", lambda: wait_until(lambda: run.saw("producer /replay of"), 120))
    print(f"replay gone: exit {code} {took:.1f} s after SIGCONT")
    assert code == 1, log
    assert "is gone (left the DDS graph before ending its stream" in log
    assert "the run did not complete" in log


def first_orbit_bag(path):
    """The sample bag up to the middle of its data: another input, with solutions of its
    own."""
    reader = BagReader(SAMPLE)
    stamps = [m.log_time_ns for m in reader.messages()]
    cut = (min(stamps) + max(stamps)) // 2
    with BagWriter(path) as writer:
        for name, info in reader.topics.items():
            writer.add_topic(name, info.type, info.qos)
        for m in reader.messages(end_ns=cut):
            writer.write(m.topic, m.data, m.log_time_ns, m.publish_time_ns)
    return path


def test_two_runs_in_one_domain_each_record_their_own_solutions(tmp_path, reference):
    other = first_orbit_bag(tmp_path / "half")
    log, code = hipcal("solve", other, "--out", tmp_path / "half_solve", "--quiet")
    assert code == 0, log
    other_reference = solutions(tmp_path / "half_solve")
    assert counts(other_reference, reference) != counts(reference, reference)
    environ = pipeline_env()   # ROS_DOMAIN_ID is exported (the tests' domain): both use it
    # started together, so that both play at once
    first = Run(tmp_path / "a", environ=environ)
    second = Run(tmp_path / "b", bag=other, environ=environ)
    started = time.monotonic()
    codes = [first.wait(), second.wait()]
    took = time.monotonic() - started
    print(first.log(), second.log())
    print(f"two runs: exits {codes} in {took:.1f} s")
    for run, ref in ((first, reference), (second, other_reference)):
        got = solutions(run.out)
        print(f"{run.out.name}: {counts(got, ref)}")
    assert codes == [0, 0], first.log() + second.log()
    for run, ref in ((first, reference), (second, other_reference)):
        got = solutions(run.out)
        assert sorted(got) == sorted(ref), (run.out, counts(got, ref))
        for topic, messages in ref.items():
            assert got[topic] == messages, (run.out, topic, counts(got, ref))
    # one took the domain's lock, the other moved its topics under a prefix of its own
    moved = [run for run in (first, second) if run.saw("is in use by another hipcal run")]
    assert len(moved) == 1 and moved[0].saw("/hipcal_run_"), first.log() + second.log()


@pytest.mark.parametrize("fraction", [0.1, 0.5, 0.9])
def test_an_interrupted_run_records_a_clean_prefix_and_flags_what_the_stop_cut_short(
        tmp_path, reference, fraction, spinner):
    from hipcal_msgs.msg import ReplayStatus

    from hipcal_ros.nodes import qos
    statuses = []
    spinner.node.create_subscription(ReplayStatus, "/replay/status", statuses.append,
                                     qos.REPLAY_STATUS)
    # small windows: the sample bag plays in many steps, so that a stop lands mid-play
    params = tmp_path / "windows.yaml"
    params.write_text("/**:\n  ros__parameters:\n    window: 4\n    output_window: 4\n")
    run = Run(tmp_path / "out", environ=pipeline_env(), args=("--params", params))
    assert wait_until(lambda: statuses and statuses[-1].fraction_done >= fraction, 180), \
        run.log()
    run.proc.send_signal(signal.SIGINT)
    at = statuses[-1].fraction_done
    signalled = time.monotonic()
    code = run.wait()
    took = time.monotonic() - signalled
    log = run.log()
    print(log)
    got = solutions(run.out)
    print(f"SIGINT at {100 * at:.0f} %: exit {code} after {took:.1f} s; "
          f"{counts(got, reference)}")
    assert code == 130, log
    from hipcal_ros.reprocess import DRAIN_AFTER_SIGNAL_S, KILL_AFTER_SIGTERM_S
    # the drain, then SIGTERM (each node: STOP_GRACE_S to end); a node stuck in DDS teardown
    # (an rclpy hang, README "Tests") is killed 10 s after the SIGTERM, its stacks logged
    assert took < DRAIN_AFTER_SIGNAL_S + KILL_AFTER_SIGTERM_S + 5.0, (took, log)
    assert "the run did not complete (interrupted)" in log
    for topic, messages in got.items():
        # what is recorded is the reference's start (whatever its flags: a window cut short by
        # the start or the end of the data is flagged in solve's output too), then only what
        # the stop cut short, each flagged: never a solution solve does not give as nominal
        ref = reference[topic]
        differs = next((k for k, m in enumerate(messages) if k >= len(ref) or m != ref[k]),
                       len(messages))
        assert all(cut_short(m) for m in messages[differs:]), (topic, counts(got, reference))


def test_replay_stops_when_its_expected_recorder_never_comes(tmp_path):
    # a launch whose recorder exited at start-up (its --out existed): replay used to play to
    # nobody after consumer_timeout and end 0
    from helpers.rosproc import finish, start_node, tag_bag
    bag = tag_bag(tmp_path / "tags", 20)
    replay = start_node("replay", "-p", f"bag:={bag}", "-p", "expect_consumers:=[/recorder]",
                        "-p", "consumer_timeout:=2.0")
    started = time.monotonic()
    log, code = finish(replay, 60)
    print(f"never announced: exit {code} after {time.monotonic() - started:.1f} s")
    assert code == 1, log
    assert "expected consumer(s) /recorder never announced in 2 s" in log, log
    assert "stopping replay" in log


def test_replay_stops_when_its_expected_recorder_leaves_mid_play(tmp_path, spinner):
    from helpers.rosproc import finish, replay_status, start_node, tag_bag
    bag = tag_bag(tmp_path / "tags", 600, spacing_s=1.0)
    status = replay_status(spinner)
    recorder = start_node("recorder", "-p", f"output:={tmp_path / 'rec'}",
                          "-p", "topics:=[/hipparcos/tm/time_tags]")
    # 600 s of data at 20x: 30 s of playing, of which the recorder sees only the start
    replay = start_node("replay", "-p", f"bag:={bag}", "-p", "expect_consumers:=[/recorder]",
                        "-p", "rate:=20.0")
    assert wait_until(lambda: status and status[-1].messages_published >= 20, 120), status[-1:]
    recorder.send_signal(signal.SIGINT)   # closes its bag, sends its final credits
    left = time.monotonic()
    log, code = finish(replay, 60)
    took = time.monotonic() - left
    finish(recorder)
    print(f"recorder left: replay exit {code} {took:.1f} s after")
    assert code == 1, log
    assert "expected consumer(s) /recorder left (final credit) before the end of playback" \
        in log, log
    assert status[-1].messages_published < 600
    assert took < 20.0, log
