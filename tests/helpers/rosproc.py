"""Helpers for tests that start node processes and talk to them over real DDS."""
import os
import pathlib
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor

from hipcal_ros import stacks
from hipcal_ros.bag import BagWriter, cdr
from hipcal_ros.topics import RAW_QOS

REPO = pathlib.Path(__file__).resolve().parents[2]
SAMPLE = REPO / "bags" / "sample" / "raw"
TAGS = "/hipparcos/tm/time_tags"
BASE_S = 631_152_000.0


def env():
    e = dict(os.environ)
    e["PYTHONPATH"] = os.pathsep.join([str(REPO / "tests"), e.get("PYTHONPATH", "")])
    return e


#: Every process a test started; conftest ends the ones still running after each test.
STARTED: list[subprocess.Popen] = []


def popen(cmd, **kwargs):
    """subprocess.Popen in a session of its own (its children end with it), tracked."""
    return popen_session(cmd, **kwargs)


def popen_session(cmd, environ=None, **kwargs):
    """subprocess.Popen in a session of its own, tracked (``environ``: default the tests')."""
    proc = subprocess.Popen(cmd, env=environ if environ is not None else env(),
                            start_new_session=True, **kwargs)
    STARTED.append(proc)
    return proc


def end_started() -> None:
    """Kill what a test left running, with its children (a failed test must not leave nodes
    that later tests would discover)."""
    import signal as _signal
    while STARTED:
        proc = STARTED.pop()
        if proc.poll() is None:
            try:
                os.killpg(proc.pid, _signal.SIGKILL)
            except ProcessLookupError:
                pass
            proc.wait()


def start_node(node, *ros_args, log=None):
    """Start ``node`` (registry name or module:Class) as a process."""
    cmd = [sys.executable, "-m", "hipcal_ros.nodes.launcher", node, "--ros-args", *ros_args]
    return popen(cmd, stdout=log or subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def finish(proc, timeout=60):
    """Output and exit code of a process (killed if it overstays)."""
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        # the whole session: a child left behind keeps the pipe open, and reading it to the
        # end would then hang the run (seen: a reprocess overstayed and its nodes lived on);
        # each process first writes where it is stuck (hipcal_ros.stacks)
        stacks.dump_then_kill(proc.pid, group=True)
        try:
            out, _ = proc.communicate(timeout=15)
        except subprocess.TimeoutExpired:
            out = "(output unreadable: a process outside the session holds its pipe)"
        raise AssertionError(f"process did not end in {timeout} s:\n{out}") from None
    return out, proc.returncode


def outputs(*procs):
    """What each process has written so far, for an assertion's message and printed (each is killed,
    with its session, so that its pipe reads to the end): '--- args\noutput' per process."""
    parts = []
    for proc in procs:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        try:
            out, _ = proc.communicate(timeout=15)
        except subprocess.TimeoutExpired:
            out = "(output unreadable)"
        parts.append(f"--- {' '.join(map(str, proc.args[-6:]))}\n{out}")
    text = "\n".join(parts)
    print(text)   # in full under "Captured stdout" (an assertion's message is cut short)
    return text


def tag_bag(path, n, spacing_s=1.0):
    """A bag of ``n`` one-format TimeTagBlocks ``spacing_s`` apart (format counter = index)."""
    with BagWriter(path) as writer:
        writer.add_topic(TAGS, "hipcal_msgs/msg/TimeTagBlock", [RAW_QOS])
        for k in range(n):
            t = BASE_S + k * spacing_s
            writer.write(TAGS, cdr.encode(
                "hipcal_msgs/msg/TimeTagBlock", stamp_utc_s=t, format_counter=[k],
                obt_ticks=[k * 2457600], gst_utc_s=[t], reported_delay_s=[0.01],
                station=["ODW"]), int(t * 1e9))
    return path


class Spinner:
    """An rclpy node of the test process, spun in a background thread."""

    def __init__(self, name="tester"):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._clients: dict = {}
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.01)

    #: Services whose request must not go twice (each call changes the state again).
    NOT_IDEMPOTENT = ("/replay/play_next", "/replay/toggle_paused")
    #: An unanswered idempotent request goes again after this long, s.
    RESEND_AFTER_S = 10.0

    def call(self, srv_type, name, request=None, timeout=40.0):
        """Call service ``name``. The client is kept for the next call (as an rclpy user
        keeps it: only a new client's match can lag). An idempotent request unanswered after
        RESEND_AFTER_S goes again: a server that has not yet matched a new client's reply
        reader drops the reply after its writer's max_blocking_time (seen at load 12:
        /replay/resume unanswered for 20 s)."""
        client = self._clients.get((srv_type, name))
        if client is None:
            client = self._clients[(srv_type, name)] = self.node.create_client(srv_type, name)
        assert client.wait_for_service(timeout_sec=timeout), f"no service {name}"
        request = request or srv_type.Request()
        deadline = time.monotonic() + timeout
        future = client.call_async(request)
        resend_at = time.monotonic() + self.RESEND_AFTER_S
        while not future.done() and time.monotonic() < deadline:
            if name not in self.NOT_IDEMPOTENT and time.monotonic() > resend_at:
                future = client.call_async(request)
                resend_at = time.monotonic() + self.RESEND_AFTER_S
            time.sleep(0.005)
        assert future.done(), f"{name} did not answer in {timeout:g} s"
        return future.result()

    def close(self):
        self._stop.set()
        self.thread.join(timeout=5)

        def teardown():
            self.node.destroy_node()
            rclpy.try_shutdown(context=self.context)
        # Fast DDS has been seen to block for minutes deleting a writer at teardown on a
        # loaded machine (after every assertion of the test passed): bound it, say so
        done = threading.Thread(target=teardown, daemon=True)
        done.start()
        done.join(timeout=15)
        if done.is_alive():
            import warnings
            warnings.warn("rclpy teardown of the test node still blocked after 15 s",
                          stacklevel=2)


class FlowCounter:
    """A flow-controlled consumer in the test process (the FlowAck protocol by hand): keeps
    (arrival wall time, message) pairs and credits each one, so that replay (told to expect
    ``/tester``) waits for it and never outruns it. ``sent_ns`` holds each message's DDS
    source timestamp (the publisher's wall clock when it wrote it: the pacing of the
    publisher itself, which this process's own lag under load does not stretch)."""

    def __init__(self, spinner, msg_type, topic):
        from hipcal_msgs.msg import FlowAck

        from hipcal_ros.nodes import qos
        from hipcal_ros.topics import FLOW_TOPIC
        self.got = []
        self.sent_ns: list[int] = []
        self.topic = topic
        self.name = spinner.node.get_fully_qualified_name()
        self._ack = spinner.node.create_publisher(FlowAck, FLOW_TOPIC.name, qos.FLOW)
        sub = spinner.node.create_subscription(msg_type, topic, self._on, qos.RAW)
        self._make = lambda: FlowAck(node=self.name, topic=topic, processed=len(self.got),
                                     matched_publishers=sub.get_publisher_count(), inputs=1)
        spinner.node.create_timer(0.2, lambda: self._ack.publish(self._make()))

    def _on(self, msg, info):
        self.got.append((time.monotonic(), msg))
        self.sent_ns.append(int(info["source_timestamp"]))
        self._ack.publish(self._make())

    def stamps(self):
        return stamps([m for _, m in self.got])


def replay_status(spinner):
    """The latest /replay/status (a list that fills as statuses arrive)."""
    from hipcal_msgs.msg import ReplayStatus

    from hipcal_ros.nodes import qos
    statuses = []
    spinner.node.create_subscription(ReplayStatus, "/replay/status", statuses.append,
                                     qos.REPLAY_STATUS)
    return statuses


def wait_until(condition, timeout=30.0, step=0.01):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(step)
    return condition()


def stamps(messages):
    return np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in messages])


def hipcal(*args, timeout=240):
    """Run ``hipcal ARGS`` as a tracked process; (combined output, exit status)."""
    proc = popen([sys.executable, "-m", "hipcal_ros.cli", *map(str, args)],
                 stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    return finish(proc, timeout)


def hipcal_ok(*args, timeout=300):
    """``hipcal ARGS --quiet``, which must succeed; its combined output."""
    log, code = hipcal(*args, "--quiet", timeout=timeout)
    assert code == 0, log
    return log


def children(pid):
    """Process ids of the children of ``pid`` (empty once it has ended)."""
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as f:
            return [int(p) for p in f.read().split()]
    except FileNotFoundError:
        return []


def cmdline(pid):
    """The command line of ``pid`` ('' once it has ended)."""
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            return f.read().replace(b"\0", b" ").decode()
    except FileNotFoundError:
        return ""


def recorded(bag):
    """topic -> messages of a bag, decoded by an independent reader (rosbags, with the
    bag's own schemas), in log-time order."""
    from rosbags.highlevel import AnyReader
    by_topic = {}
    with AnyReader([pathlib.Path(bag)]) as reader:
        for conn, _, raw in reader.messages():
            by_topic.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
    return by_topic
