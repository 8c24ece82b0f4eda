"""``hipcal reprocess BAG --out DIR``: replay a bag through every calibration node over DDS as
fast as they take it, record every solution topic, and exit 0 when all ended cleanly.

Order of events: the recorder and the calibration nodes start and announce themselves as
flow-controlled consumers; replay waits for them, plays, and ends once every consumer has
processed every message; then the calibration nodes are stopped (each publishes its last
solutions and waits until the recorder has them), and last the recorder, which drains and
closes the bag.
"""
from __future__ import annotations

import os
import pathlib
import signal
import sys
import threading
import time

from . import rosenv
from .launch import NodeSpec, ProcessGroup
from .nodes.registry import NODES
from .topics import RAW_TOPICS

#: Nodes that are not calibrations (reprocess starts these itself).
INFRASTRUCTURE = {"replay", "recorder", "monitor"}
SOLUTION_REGEX = r"^/hipcal/(?!flow/)"


def calibration_nodes() -> list[str]:
    return sorted(n for n in NODES if n not in INFRASTRUCTURE)


def plan(bag, out, params=None, record_raw=False, nodes=None, single_process=False):
    """NodeSpecs of a reprocess run: (recorder, calibrations, replay)."""
    nodes = calibration_nodes() if nodes is None else list(nodes)
    extra = [str(params)] if params else []
    calib = [NodeSpec(node=n, name=f"cal{k}_{n.split(':')[-1].lower()}" if ":" in n else n,
                      parameters=list(extra)) for k, n in enumerate(nodes)]
    topics = ["/diagnostics"] + ([t.name for t in RAW_TOPICS] if record_raw else [])
    recorder = NodeSpec(node="recorder", name="recorder", parameters=extra + [{
        "output": str(out), "topics": topics, "regex": SOLUTION_REGEX,
        "message_info": not single_process}])
    consumers = [f"/{c.name}" for c in calib] + (["/recorder"] if record_raw else [])
    replay = NodeSpec(node="replay", name="replay", parameters=extra + [{
        "bag": str(bag), "rate": "afap", "expect_consumers": consumers or [""],
        "exit_when_done": True}])
    return recorder, calib, replay


class Progress:
    """A progress bar fed by the replay status (data time, real-time factor)."""

    def __init__(self, env: dict, enabled: bool):
        self.enabled = enabled
        self.status = None
        self._stop = threading.Event()
        self._thread = None
        self._env = env

    def start(self):
        if self.enabled:
            self._thread = threading.Thread(target=self._run, daemon=True)
            self._thread.start()

    def _run(self):
        import rclpy
        from hipcal_msgs.msg import ReplayStatus
        from rclpy.executors import SingleThreadedExecutor
        from tqdm import tqdm

        from .nodes import qos
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=int(self._env[rosenv.DOMAIN_VAR]))
        node = rclpy.create_node("reprocess_progress", context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        bar = tqdm(total=1000, desc="reprocess", unit="", bar_format=(
            "{desc}: {percentage:3.0f}%|{bar}| {postfix} [{elapsed}<{remaining}]"))

        def on_status(msg):
            self.status = msg
            bar.n = int(msg.fraction_done * 1000)
            import datetime as dt
            when = dt.datetime.fromtimestamp(msg.data_utc_s, dt.timezone.utc)
            bar.set_postfix_str(f"data {when:%Y-%m-%d %H:%M} UTC, {msg.achieved_rate:,.0f}x real "
                                f"time, {msg.messages_published} msgs", refresh=True)

        node.create_subscription(ReplayStatus, "/replay/status", on_status, qos.REPLAY_STATUS)
        while not self._stop.is_set():
            executor.spin_once(timeout_sec=0.1)
        bar.close()
        node.destroy_node()
        rclpy.try_shutdown(context=context)

    def stop(self):
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)


def reprocess(bag, out, params=None, single_process=False, record_raw=False, nodes=None,
              progress=True, log=None, timeout_s: float | None = None) -> int:
    """Run the whole pipeline on ``bag``; returns the exit status (0: every node clean)."""
    log = log or (lambda m: print(f"hipcal reprocess: {m}", file=sys.stderr, flush=True))
    out = pathlib.Path(out)
    if out.exists() and any(out.iterdir()):
        log(f"{out} exists and is not empty")
        return 2
    env = rosenv.child_env(rosenv.run_domain_id())
    recorder, calib, replay = plan(bag, out, params, record_raw, nodes, single_process)
    log(f"ROS_DOMAIN_ID={env[rosenv.DOMAIN_VAR]}; calibration nodes: "
        f"{', '.join(c.node for c in calib) or 'none yet'}; "
        f"{'single process' if single_process else 'one process per node'}")
    group = ProcessGroup(env=env, log=log)
    bar = Progress(env, progress)
    interrupted = []

    def on_signal(signum, _frame):
        interrupted.append(signum)

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    start = time.monotonic()
    try:
        bar.start()
        if single_process:
            composed = NodeSpec(node="hipcal_ros.reprocess:ComposedPipeline")
            group.env = {**env, "HIPCAL_COMPOSE": "|".join(
                _spec_text(s) for s in [recorder, *calib, replay])}
            group.start(composed)
            codes = _wait(group, [composed.label], interrupted, timeout_s, start)
        else:
            group.start(recorder)
            for spec in calib:
                group.start(spec)
            group.start(replay)
            codes = _wait(group, ["replay"], interrupted, timeout_s, start)
            for name, code in codes.items():
                if code not in (0, None):
                    log(f"node {name} exited with status {code}")
            group.signal([c.label for c in calib])
            codes.update(group.wait([c.label for c in calib], timeout=60))
            group.signal(["recorder"])
            codes.update(group.wait(["recorder"], timeout=60))
        leftovers = [k for k, v in codes.items() if v is None]
        if leftovers:
            codes.update(group.stop_all())
        bad = {k: v for k, v in codes.items() if v != 0}
        for name, code in bad.items():
            log(f"node {name} ended with status {code}")
        elapsed = time.monotonic() - start
        if bar.status is not None:
            log(f"{bar.status.messages_published} messages replayed in {elapsed:.1f} s")
        log(f"solutions in {out}")
        return 0 if not bad and not interrupted else (130 if interrupted else 1)
    finally:
        bar.stop()
        for s, handler in previous.items():
            signal.signal(s, handler)
        if any(p.poll() is None for p in group.procs.values()):
            group.stop_all()
        group.close()


def _wait(group, labels, interrupted, timeout_s, start):
    while True:
        codes = {label: group.procs[label].poll() for label in labels}
        if all(c is not None for c in codes.values()):
            return codes
        dead = {k: p.poll() for k, p in group.procs.items() if p.poll() not in (None, 0)}
        if dead or interrupted or (timeout_s and time.monotonic() - start > timeout_s):
            return {**codes, **dead}
        time.sleep(0.05)


def _spec_text(spec: NodeSpec) -> str:
    import json
    return json.dumps({"node": spec.node, "name": spec.name, "parameters": spec.parameters})


def ComposedPipeline():  # noqa: N802 — a node factory, used like a class by the launcher
    """Every node of a reprocess run in one process, on one executor (``--single-process``);
    the specs come from HIPCAL_COMPOSE (set by :func:`reprocess`)."""
    import json

    from rclpy.parameter import Parameter

    from .nodes.launcher import node_class
    nodes = []
    for text in os.environ["HIPCAL_COMPOSE"].split("|"):
        spec = json.loads(text)
        cli_args = ["--ros-args", "-r", f"__node:={spec['name']}"]
        overrides = []
        for params in spec["parameters"]:
            if isinstance(params, dict):
                overrides += [Parameter(k, value=v) for k, v in params.items()]
            else:
                cli_args += ["--params-file", params]
        nodes.append(node_class(spec["node"])(cli_args=cli_args, parameter_overrides=overrides))
    return nodes
