"""``hipcal reprocess BAG --out DIR``: replay a bag through every calibration node over DDS as
fast as they take it, record every solution topic, and exit 0 when all ended cleanly.

The run is wired from what each node class declares it consumes and publishes
(``flow_inputs`` / ``flow_outputs``): every producer is told which consumers to wait for, the
recorder records every flow-controlled output and exits once each has ended (FlowEnd with its
count, every message recorded). Nothing ends a node that still has work: the data's end
travels down the chain. A node that dies is reported with its name and status, the others
are stopped upstream first and the run exits non-zero. A signal stops replay; what was
played still flows through the chain into the bag, and the run exits 130/143.

Across hosts (``part``): ``replay`` on the host that has the bag, ``nodes`` (the calibration
nodes and the recorder) on another, the same plan on both (the same nodes, params file and
--record-raw) in one ROS_DOMAIN_ID of the user's, DDS on the hosts' network
(``HIPCAL_DDS_INTERFACES``, rosenv). Each half waits for the other as for its own nodes.
"""
from __future__ import annotations

import json
import os
import pathlib
import shutil
import signal
import sys
import tempfile
import threading
import time
from typing import Callable

from . import rosenv, stacks
from .checks import check_run
from .launch import NodeSpec, ProcessGroup
from .nodes.registry import NODES
from .playback.player import DAMAGED_INPUT_EXIT
from .replay_params import format_factor, replay_params
from .topics import RAW_TOPICS

#: Nodes that are not calibrations (reprocess starts these itself).
INFRASTRUCTURE = {"replay", "recorder", "monitor"}
SOLUTION_REGEX = r"^/hipcal/(?!flow/)"
RAW_NAMES = tuple(t.name for t in RAW_TOPICS)
#: After a signal, the chain has this long to drain before every node is stopped, s.
DRAIN_AFTER_SIGNAL_S = 10.0
#: A node still up this long after its SIGTERM has its threads' stacks logged and is killed.
KILL_AFTER_SIGTERM_S = 10.0
#: After a node died, the others have this long to stop before a second signal, s.
STOP_AFTER_DEATH_S = 2.0
#: After the recorder has closed the bag, the other nodes have this long to end by themselves
#: (a node stuck before its streams end is named and stopped, not waited for).
LINGER_AFTER_RECORDER_S = 75.0
COMPOSE_VAR = "HIPCAL_COMPOSE_FILE"
#: How long replay and each node wait for their expected consumers to announce themselves, s
#: (unless a params file says otherwise). Every consumer of a run is a process the run
#: watches, whose death ends the run at once, so a long wait costs nothing; a short one made
#: replay give up on a node still starting on a loaded machine (it stops, exit 1, rather than
#: play to a node that would miss the start).
CONSUMER_TIMEOUT_S = 600.0
STATUS_TOPIC = "/replay/status"
#: Topics of a run that shares its domain with another go under this prefix + its pid.
RUN_PREFIX = "/hipcal_run_"
#: ``reprocess(part=...)``: the whole run here, or one half of a run across two hosts.
PARTS = ("all", "replay", "nodes")


class PlanError(ValueError):
    """A run that cannot work (a node's input that nobody publishes, nothing to record)."""


def calibration_nodes() -> list[str]:
    return sorted(n for n in NODES if n not in INFRASTRUCTURE)


def _label(node: str, k: int) -> str:
    return f"cal{k}_{node.split(':')[-1].lower()}" if ":" in node else node


def run_topics(classes) -> list[str]:
    """Every topic a run's nodes talk on: what an isolated run moves under its prefix."""
    from .topics import FLOW_END_TOPIC, FLOW_TOPIC, SOLUTION_TOPICS
    names = set(RAW_NAMES) | {t.name for t in SOLUTION_TOPICS}
    for cls in classes:
        names |= set(cls.flow_inputs) | set(cls.flow_outputs)
    return sorted(names | {FLOW_TOPIC.name, FLOW_END_TOPIC.name, "/diagnostics", STATUS_TOPIC})


def bag_topics(bag) -> set[str]:
    """The topics ``bag`` holds (none when it cannot be read, check_input says why, or when
    there is none here: the nodes' half of a run across hosts)."""
    from .bag import BagReader, BagReadError
    if not bag:
        return set()
    try:
        return set(BagReader(pathlib.Path(bag)).topics)
    except (BagReadError, OSError):
        return set()


def plan(bag, out, params=None, record_raw=False, nodes=None, single_process=False,
         rate=None, clock_hz=None, notes: list[str] | None = None, prefix: str = ""):
    """NodeSpecs of a reprocess run: (recorder, calibrations, replay), wired by the flow
    topics each node class declares. ``rate`` / ``clock_hz``: ``--rate`` / ``--clock``
    (None: the params file's, else afap / none); one line per replay value the run sets over
    the params file's is appended to ``notes``. ``prefix``: a namespace every topic of the run
    is remapped under (a run sharing its domain with another; the bag is written without it).
    Raises :class:`PlanError` / ValueError."""
    from .nodes.launcher import node_class
    nodes = calibration_nodes() if nodes is None else list(nodes)
    extra = [str(params)] if params else []
    labels = [_label(n, k) for k, n in enumerate(nodes)]
    classes = {label: node_class(n) for label, n in zip(labels, nodes)}
    inputs = {label: set(cls.flow_inputs) for label, cls in classes.items()}
    outputs = {label: set(cls.flow_outputs) for label, cls in classes.items()}
    produced = set(RAW_NAMES).union(*outputs.values())
    # an optional input nobody publishes: the node is told and does not wait for it
    absent = {label: sorted(set(getattr(cls.stage_class, "optional_inputs", ()))
                            & (inputs[label] - produced))
              for label, cls in classes.items() if hasattr(cls, "stage_class")}
    for label, topics in absent.items():
        inputs[label] -= set(topics)
    for label, wanted in inputs.items():
        missing = sorted(wanted - produced)
        if missing:
            raise PlanError(f"node {label} needs {', '.join(missing)}, which no node of this "
                            "run publishes (add the node that does with --node)")
    recorded = set().union(*outputs.values()) | (set(RAW_NAMES) if record_raw else set())
    if not recorded:
        raise PlanError("nothing to record: no calibration node and no --record-raw")

    def consumers(topics: set[str]) -> list[str]:
        names = [f"/{label}" for label in labels if inputs[label] & topics]
        return names + (["/recorder"] if recorded & topics else [])

    from .nodes.recorder import RecorderNode
    from .nodes.replay import ReplayNode
    remaps = ({t: prefix + t for t in run_topics([*classes.values(), RecorderNode, ReplayNode])}
              if prefix else {})
    wait = [{"consumer_timeout": CONSUMER_TIMEOUT_S}]   # before the params file: it wins
    calib = [NodeSpec(node=n, name=label, remappings=remaps, parameters=wait + extra + [
        {"expect_consumers": consumers(outputs[label]) or [""]}
        | ({"absent_inputs": absent[label]} if absent.get(label) else {})])
        for label, n in zip(labels, nodes)]
    recorder = NodeSpec(node="recorder", name="recorder", remappings=remaps, parameters=extra + [{
        "topic_prefix": prefix,
        "output": str(out), "topics": ["/diagnostics"] + sorted(recorded),
        "regex": SOLUTION_REGEX, "flow_topics": sorted(recorded),
        "expect_producers": ["/replay"] + [f"/{label}" for label in labels
                                           if outputs[label] & recorded],
        "exit_when_inputs_end": True, "message_info": not single_process}])
    needed = set(RAW_NAMES) & (set().union(*inputs.values()) | recorded)
    # replay plays a solutions bag's solution topics too: the recorder must be there before
    # the first of them goes out (seen: a bag played in 0.01 s, before it subscribed)
    played_topics = set(RAW_NAMES) | (bag_topics(bag) & recorded)
    played = replay_params(bag, consumers(played_topics), params, rate, clock_hz, needed)
    if notes is not None:
        notes.extend(played.notes)
    replay = NodeSpec(node="replay", name="replay", remappings=remaps,
                      parameters=wait + extra + [played.overrides])
    return recorder, calib, replay


class Progress:
    """Follows the replay status (for the final report), with a progress bar (data time,
    real-time factor) when ``show_bar``."""

    def __init__(self, env: dict, show_bar: bool, asked_rate: str = "afap",
                 topic: str = STATUS_TOPIC):
        self.show_bar = show_bar
        self.asked = "afap" if asked_rate == "afap" else f"asked {asked_rate}x"
        self.topic = topic
        self.status = None
        #: (node, topic) -> messages published, from each FlowEnd of the run's nodes (the
        #: ends wait for this reader's acknowledgement, unlike the last status)
        self.ends: dict[tuple[str, str], int] = {}
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._env = env

    def start(self):
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        import datetime as dt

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
        bar = tqdm(total=1000, desc="reprocess", unit="", disable=not self.show_bar,
                   bar_format="{desc}: {percentage:3.0f}%|{bar}| {postfix} "
                   "[{elapsed}<{remaining}]")

        def on_status(msg):
            self.status = msg
            bar.n = int(msg.fraction_done * 1000)
            when = dt.datetime.fromtimestamp(msg.data_utc_s, dt.timezone.utc)
            bar.set_postfix_str(f"data {when:%Y-%m-%d %H:%M} UTC, "
                                f"{format_factor(msg.achieved_rate)} real time ({self.asked}), "
                                f"{msg.messages_published} msgs", refresh=True)

        node.create_subscription(ReplayStatus, self.topic, on_status, qos.REPLAY_STATUS)

        def on_end(msg):
            self.ends[(msg.node, msg.topic)] = msg.published

        from hipcal_msgs.msg import FlowEnd

        from .topics import FLOW_END_TOPIC
        prefix = self.topic[:-len(STATUS_TOPIC)] if self.topic.endswith(STATUS_TOPIC) else ""
        node.create_subscription(FlowEnd, prefix + FLOW_END_TOPIC.name, on_end, qos.FLOW_END)
        while not self._stop.is_set():
            executor.spin_once(timeout_sec=0.1)
        bar.close()
        node.destroy_node()
        rclpy.try_shutdown(context=context)

    def stop(self):
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)


def check_part(part: str, bag, out, params, single_process: bool) -> str | None:
    """Why a run of ``part`` (:data:`PARTS`) cannot start (None: it can): each half of a run
    across hosts needs what it uses (replay the bag, the nodes the output) and the domain
    both halves share, which a free id picked here would not be."""
    from .checks import check_input, check_out, check_params_file
    if part not in PARTS:
        return f"part {part!r}: one of {', '.join(PARTS)}"
    if part == "all":
        if bag is None or out is None:
            return "a run needs the input bag and --out"
        return check_run(bag, out, params)
    if single_process:
        return f"--part {part} runs one half of a run across hosts: not with --single-process"
    if rosenv.user_domain_id() is None:
        return (f"--part {part}: both halves of a run across hosts must be in one domain: "
                f"export {rosenv.DOMAIN_VAR}=N (the same N on both hosts)")
    if part == "replay":
        problem = "the replay half needs the input bag" if bag is None else check_input(bag)
    else:
        problem = "the nodes' half needs --out" if out is None else check_out(out)
    return problem or (check_params_file(params) if params else None)


def reprocess(bag, out, params=None, single_process=False, record_raw=False, nodes=None,
              progress=True, log: Callable[[str], None] | None = None,
              linger_s: float = LINGER_AFTER_RECORDER_S, rate=None,
              clock_hz: float | None = None,
              kill_after_s: float = KILL_AFTER_SIGTERM_S, part: str = "all",
              peer_timeout_s: float | None = None, loops: int | None = None,
              loop_for_s: float | None = None) -> int:
    """Run the whole pipeline on ``bag``; returns the exit status (0: every node ended
    cleanly; 1: a node failed; 2: the run could not start; 130/143: interrupted).
    ``loops`` / ``loop_for_s``: run it that many times, or again while less than that many
    seconds of wall time have passed since the start (the last loop runs to its end); each
    loop is a new run (new nodes, in new processes but with ``single_process``, where the
    one process lives through every loop), so each loop's solutions are the first loop's;
    ``out`` is then a directory of one bag per loop (:func:`loop_dir`) and a line per loop
    in its :data:`LOOPS_FILE`; the first loop that fails or is interrupted is the last.
    ``rate``: replay's pace, a factor of real time or 'afap' (None: the params file's, else
    afap); ``clock_hz``: publish /clock (data time) at this wall rate (None: the params
    file's, else none). ``part``: ``replay`` or ``nodes`` runs one half of a run across two
    hosts (``bag`` or ``out`` may then be None); the other half must show itself within
    ``peer_timeout_s`` (None: replay's consumer_timeout, CONSUMER_TIMEOUT_S unless the
    params file says otherwise), else the run fails, saying so."""
    log = log or (lambda m: print(f"hipcal reprocess: {m}", file=sys.stderr, flush=True))
    problem = check_loops(loops, loop_for_s, part) or check_part(part, bag, out, params,
                                                                 single_process)
    looping = loops is not None or loop_for_s is not None
    if problem is None and part == "all" and peer_timeout_s is not None:
        problem = "--peer-timeout is for a half of a run across hosts (--part replay|nodes)"
    out = pathlib.Path(out) if out is not None else None
    notes: list[str] = []
    prefix = ""
    if problem is None:
        try:
            plan(bag, loop_dir(out, 1) if looping else out, params, record_raw, nodes,
                 single_process, rate, clock_hz, notes)
            env = rosenv.child_env(rosenv.run_domain_id())
            # this process's own participant (the progress bar) on the run's DDS settings
            for var in (rosenv.DISCOVERY_VAR, *rosenv.PROFILES_VARS):
                if var in env:
                    os.environ[var] = env[var]
        except (PlanError, ValueError, ImportError, AttributeError, RuntimeError) as exc:
            problem = str(exc)
    if problem is None and part != "all":
        # the two halves share the domain by design, and a prefix picked on one host would
        # not be the other's: no lock
        recorder, calib, replay = plan(bag, out, params, record_raw, nodes, False, rate,
                                       clock_hz)
        if peer_timeout_s is not None:   # over the params file's, as --rate is
            replay.parameters[-1]["consumer_timeout"] = float(peer_timeout_s)
    elif problem is None:
        holder = rosenv.claim_run_domain(int(env[rosenv.DOMAIN_VAR]))
        if holder is not None:
            # another run's nodes talk on the contract's names in this domain: this one keeps
            # to topics of its own, so that neither takes the other's data or waits for the
            # other's ends (issue 19)
            prefix = f"{RUN_PREFIX}{os.getpid()}"
            log(f"ROS_DOMAIN_ID={env[rosenv.DOMAIN_VAR]} is in use by another hipcal run "
                f"(pid {holder}): this run's topics are under {prefix}/ (the bag has the "
                "contract's names); a monitor of it needs that prefix, or run it in a domain of "
                "its own (unset ROS_DOMAIN_ID to have a free one picked)")
        recorder, calib, replay = plan(bag, loop_dir(out, 1) if looping else out, params,
                                       record_raw, nodes, single_process, rate, clock_hz,
                                       None, prefix)
    if problem is not None:
        log(problem)
        return 2
    for note in notes:
        log(note)
    if looping:
        out.mkdir(parents=True, exist_ok=True)
    played = replay.parameters[-1]   # what reprocess sets over the params file
    where = {"all": "", "replay": "; this host: replay only",
             "nodes": "; this host: the nodes and the recorder, replay elsewhere"}[part]
    log(f"ROS_DOMAIN_ID={env[rosenv.DOMAIN_VAR]}; calibration nodes: "
        f"{', '.join(c.node for c in calib) or 'none'}; "
        f"{'single process' if single_process else 'one process per node'}; "
        f"replay rate {played['rate']}{where}"
        + (f"; DDS on {', '.join(rosenv.interfaces(env))} only" if rosenv.interfaces(env)
           else "")
        + (f"; {_loops_text(loops, loop_for_s)}, a bag each in {out}/" if looping else ""))
    bar = Progress(env, progress, asked_rate=played["rate"], topic=prefix + STATUS_TOPIC)
    signals: list[int] = []
    previous = {s: signal.signal(s, lambda signum, _f: signals.append(signum))
                for s in (signal.SIGINT, signal.SIGTERM)}
    start = time.monotonic()
    try:
        bar.start()
        if single_process:   # the composed process runs every loop itself
            loop_plan = ({"out": str(out), "loops": loops, "loop_for_s": loop_for_s,
                          "started": time.time()} if looping else None)
            return _run_once(env, log, bar, signals, out, [recorder, *calib, replay], part,
                             True, played["rate"], linger_s, kill_after_s, peer_timeout_s,
                             loop_plan=loop_plan)
        k = 1
        while True:
            began = time.time()
            bar.status = None
            bar.ends.clear()
            code = _run_once(env, log, bar, signals, loop_dir(out, k) if looping else out,
                             [recorder, *calib, replay], part, False, played["rate"],
                             linger_s, kill_after_s, peer_timeout_s,
                             label=f"loop {k}: " if looping else "")
            if not looping:
                return code
            status = bar.status
            ends = [n for (node, _t), n in list(bar.ends.items()) if node == "/replay"]
            record_loop(out, {"loop": k, "bag": loop_dir(out, k).name, "started": began,
                              "wall_s": time.time() - began, "status": code,
                              "replayed": sum(ends) if ends else None,
                              "replay_total": status.messages_total if status else None})
            if code != 0 or signals or not _another_loop(k, loops, loop_for_s, start):
                return code
            k += 1
            recorder, calib, replay = plan(bag, loop_dir(out, k), params, record_raw, nodes,
                                           False, rate, clock_hz, None, prefix)
    finally:
        bar.stop()
        for s, handler in previous.items():
            signal.signal(s, handler)


def _run_once(env, log, bar: Progress, signals: list[int], out, specs: list[NodeSpec],
              part: str, single_process: bool, rate_text: str, linger_s: float,
              kill_after_s: float, peer_timeout_s: float | None, label: str = "",
              loop_plan: dict | None = None) -> int:
    """One run of the plan ``specs`` (recorder, calibrations..., replay) into ``out``: start
    the processes, supervise them to their end, say how it went; returns the exit status.
    ``loop_plan`` (single process): the composed process runs the loops it says."""
    recorder, *calib, replay = specs
    group = ProcessGroup(env=env, log=log)
    start = time.monotonic()
    compose_dir = None
    try:
        if single_process:
            compose_dir = tempfile.mkdtemp(prefix="hipcal-compose-")
            specs_file = pathlib.Path(compose_dir) / "nodes.json"
            composed_specs = [dataclass_dict(s) for s in [recorder, *calib, replay]]
            specs_file.write_text(json.dumps(composed_specs if loop_plan is None else
                                             {"specs": composed_specs, **loop_plan}))
            composed = NodeSpec(node="hipcal_ros.reprocess:ComposedPipeline", name="pipeline")
            group.env = {**env, COMPOSE_VAR: str(specs_file)}
            group.start(composed)
            order = [composed.label]
        else:
            mine = {"all": [replay, *calib, recorder], "replay": [replay],
                    "nodes": [*calib, recorder]}[part]
            for spec in [recorder, *calib, replay]:   # the recorder first, replay last
                if spec in mine:
                    group.start(spec)
            order = [spec.label for spec in mine]
        watch = (_replay_seen(bar, start, _peer_timeout(replay, peer_timeout_s), env)
                 if part == "nodes" else None)
        codes, failed = _supervise(group, order, signals, log, linger_s, kill_after_s, watch)
        elapsed = time.monotonic() - start
        if bar.status is not None:
            log(f"{label}{bar.status.messages_published} of {bar.status.messages_total} "
                f"messages replayed in {elapsed:.1f} s, "
                f"{format_factor(bar.status.achieved_rate)} real time (rate {rate_text})")
        recorder_code = codes.get(order[-1])
        if out is None:   # the replay half: the bag is written on the other host
            pass
        elif recorder_code not in (0, None) and not single_process:
            log(f"{label}the recorder ended with status {recorder_code}: {out} may be torn; "
                f"`hipcal bag recover {out}` copies every complete chunk into a finished bag")
        elif out.exists() and (failed or signals):
            log(f"{label}solutions so far in {out}: the run did not complete "
                f"({'interrupted' if signals else 'a node failed, see above'})")
        elif out.exists():
            log(f"{label}solutions in {out}")
        if signals:
            return 128 + signals[0]
        return 1 if failed else 0
    finally:
        if any(p.poll() is None for p in group.procs.values()):
            group.stop_all()
        group.close()
        if compose_dir:
            shutil.rmtree(compose_dir, ignore_errors=True)


# -- loops --------------------------------------------------------------------------------
#: ``reprocess --loop``: one JSON line per loop done, in the --out directory.
LOOPS_FILE = "loops.jsonl"


def loop_dir(out, k: int) -> pathlib.Path:
    """The bag directory of loop ``k`` (1, 2, ...) of a looping run into ``out``."""
    return pathlib.Path(out) / f"loop_{k:04d}"


def record_loop(out, entry: dict) -> None:
    """Append one loop's summary (loop, bag, started: POSIX s, wall_s, status, replayed,
    replay_total) to ``out``/LOOPS_FILE."""
    with open(pathlib.Path(out) / LOOPS_FILE, "a", encoding="utf-8") as f:
        f.write(json.dumps(entry) + "\n")


def read_loops(out) -> list[dict]:
    """The loops of a looping run into ``out``, as :func:`record_loop` wrote them."""
    path = pathlib.Path(out) / LOOPS_FILE
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def _another_loop(k: int, loops: int | None, loop_for_s: float | None, start: float) -> bool:
    """After loop ``k``: start another? ``loops`` in all, or (``loop_for_s``) while less than
    that many seconds have passed since ``start`` (time.monotonic)."""
    if loops is not None:
        return k < loops
    return loop_for_s is not None and time.monotonic() - start < loop_for_s


def _loops_text(loops: int | None, loop_for_s: float | None) -> str:
    return (f"{loops} loop(s)" if loops is not None
            else f"loops for {loop_for_s:g} s of wall time")


def check_loops(loops: int | None, loop_for_s: float | None, part: str) -> str | None:
    """Why ``--loop`` / ``--loop-for`` cannot be honoured (None: they can)."""
    if loops is not None and loop_for_s is not None:
        return "--loop N and --loop-for S: one or the other"
    if loops is not None and loops < 1:
        return f"--loop must be at least 1, not {loops}"
    if loop_for_s is not None and not loop_for_s > 0:
        return f"--loop-for must be > 0 s, not {loop_for_s:g}"
    if (loops is not None or loop_for_s is not None) and part != "all":
        return "--loop / --loop-for run the whole pipeline here: not with --part"
    return None


def _peer_timeout(replay: NodeSpec, peer_timeout_s: float | None) -> float:
    """How long the nodes' half waits for the replay half: ``peer_timeout_s``, else the
    consumer_timeout replay has in this plan (the params file's, else CONSUMER_TIMEOUT_S)."""
    if peer_timeout_s is not None:
        return float(peer_timeout_s)
    timeout = CONSUMER_TIMEOUT_S
    for params in replay.parameters:
        if isinstance(params, dict):
            timeout = float(params.get("consumer_timeout", timeout))
        else:
            from .replay_params import file_section
            timeout = float(file_section(params).get("consumer_timeout", timeout))
    return timeout


def _replay_seen(bar: Progress, start: float, timeout_s: float, env: dict):
    """For the nodes' half of a run across hosts: a check that fails (the reason) when no
    replay status has come within ``timeout_s`` — the replay half is not running, is in
    another domain, or no network joins the hosts' interfaces; nodes that wait for their
    inputs would otherwise wait forever."""
    def check() -> str | None:
        if bar.status is not None or time.monotonic() - start < timeout_s:
            return None
        where = (f" through {', '.join(rosenv.interfaces(env))}" if rosenv.interfaces(env)
                 else f" ({rosenv.DISCOVERY_VAR}={env.get(rosenv.DISCOVERY_VAR)})")
        return (f"no replay in ROS_DOMAIN_ID={env[rosenv.DOMAIN_VAR]}{where} after "
                f"{timeout_s:g} s: is the replay half (--part replay) running, in this domain, "
                "on a network this host reaches?")
    return check


def _supervise(group: ProcessGroup, order: list[str], signals: list[int], log,
               linger_s: float = LINGER_AFTER_RECORDER_S,
               kill_after_s: float = KILL_AFTER_SIGTERM_S,
               watch: Callable[[], str | None] | None = None):
    """Wait until every process has ended; returns (exit codes, whether any failed).
    ``watch``: called each round; a reason it returns fails the run as a node's death does.

    ``order`` runs upstream to downstream (replay first, the recorder last). The run ends
    normally when the recorder ends. A process that exits non-zero is reported and the
    others are stopped, upstream first; a signal stops replay first and lets the chain
    drain (at most DRAIN_AFTER_SIGNAL_S), a second signal stops everything at once.
    """
    codes: dict[str, int | None] = {}
    failed = False
    damaged: list[str] = []
    stopping_since: float | None = None
    escalated = 0
    signalled = 0
    recorder_done_at: float | None = None
    while True:
        for label in order:
            if label in codes:
                continue
            code = group.procs[label].poll()
            if code is None:
                continue
            codes[label] = code
            if code == DAMAGED_INPUT_EXIT and label == order[0]:
                # replay played all it could read: the chain goes on; the run fails at the end
                damaged.append(label)
                log("the input bag is damaged: replay skipped what it could not read "
                    "(its DAMAGED INPUT line above says what)")
            elif code != 0:
                failed = True
                log(f"node {label} {'died' if code < 0 else 'exited'} with status {code}"
                    + (f" ({signal.Signals(-code).name})" if code < 0 else ""))
        alive = [label for label in order if label not in codes]
        if not alive:
            return codes, failed or bool(damaged)
        reason = watch() if watch is not None and not failed else None
        if reason:
            failed = True
            log(reason)
        now = time.monotonic()
        if codes.get(order[-1]) == 0 and recorder_done_at is None:
            recorder_done_at = now
        if (recorder_done_at is not None and stopping_since is None
                and now - recorder_done_at > linger_s):
            # the bag is complete; a node that does not end must not hold the run forever
            failed = True
            log(f"node(s) {', '.join(alive)} still running {linger_s:g} s "
                "after the recorder closed the bag (which is complete); stopping them")
        if len(signals) > signalled:
            signalled = len(signals)
            if signalled == 1:
                log(f"{signal.Signals(signals[0]).name}: stopping replay; what was played "
                    "goes on into the bag")
                group.signal([order[0]], signal.SIGINT)
                stopping_since = now
            else:
                group.signal(alive, signal.SIGTERM)
                group.signal(alive, signal.SIGTERM)  # a second signal: each node ends now
        if failed and stopping_since is None:
            group.signal(alive, signal.SIGTERM)  # upstream first: `alive` is in order
            stopping_since = now
        if stopping_since is not None:
            limit = STOP_AFTER_DEATH_S if failed else DRAIN_AFTER_SIGNAL_S
            if escalated == 0 and now - stopping_since > limit:
                group.signal(alive, signal.SIGTERM)
                if failed:
                    group.signal(alive, signal.SIGTERM)
                escalated = 1
            elif escalated == 1 and now - stopping_since > limit + kill_after_s:
                for label in alive:
                    log(f"node {label} did not stop; its threads' stacks follow, then it is "
                        "killed")
                    stacks.dump_then_kill(group.procs[label].pid)
                escalated = 2
        time.sleep(0.02)


def dataclass_dict(spec: NodeSpec) -> dict:
    return {"node": spec.node, "name": spec.name, "parameters": spec.parameters,
            "remappings": spec.remappings}


def _compose(specs: list[dict]) -> list:
    """The nodes of ``specs`` (:func:`dataclass_dict` of each NodeSpec), constructed in this
    process."""
    from rclpy.parameter import Parameter

    from .nodes.launcher import node_class
    nodes = []
    for spec in specs:
        cli_args = ["--ros-args", "-r", f"__node:={spec['name']}"]
        for source, target in spec.get("remappings", {}).items():
            cli_args += ["-r", f"{source}:={target}"]
        overrides = []
        for params in spec["parameters"]:
            if isinstance(params, dict):
                overrides += [Parameter(k, value=v) for k, v in params.items()]
            else:
                cli_args += ["--params-file", params]
        nodes.append(node_class(spec["node"])(cli_args=cli_args, parameter_overrides=overrides))
    return nodes


def _loop_specs(specs: list[dict], out: pathlib.Path) -> list[dict]:
    """``specs`` with the recorder writing to ``out``."""
    def moved(spec):
        if spec["name"] != "recorder":
            return spec
        params = [dict(p, output=str(out)) if isinstance(p, dict) and "output" in p else p
                  for p in spec["parameters"]]
        return {**spec, "parameters": params}
    return [moved(s) for s in specs]


def ComposedPipeline():  # noqa: N802 — a node factory, used like a class by the launcher
    """Every node of a reprocess run in one process, on one executor (``--single-process``);
    the specs come from the JSON file named by HIPCAL_COMPOSE_FILE (set by
    :func:`reprocess`)."""
    plan = json.loads(pathlib.Path(os.environ[COMPOSE_VAR]).read_text())
    return _compose(plan["specs"] if isinstance(plan, dict) else plan)


def release_nodes(nodes: list) -> int:
    """Free the nodes of a finished loop of the composed process now, before the next loop
    makes its own; empties ``nodes`` (which must hold the only references left) and returns
    how many of them are still alive after (0: every one freed). loops.jsonl has that count
    and the process's RSS after (``nodes_alive_after``, ``rss_after_mb``).

    A hipcal node is in reference cycles of its own (closures and bound methods it keeps:
    its stage's ``report=self.reject``, its diagnostics timer's callback...; a bare rclpy node
    is freed by its reference count), so a destroyed one is freed by the cyclic garbage
    collector only, with all it holds (its stage's arrays, its messages). A loop leaves
    ~5 600 such objects beside the ~95 000 the process keeps, and Python's full collection
    waits until the survivors of the young collections reach a quarter of the old objects:
    ~4 loops. So up to 4 loops' nodes were held at once, and the composed soak's per-loop
    peak RSS went 222 -> 310 MB and back and forth (bench/README.md "Soak").
    ``gc.collect()`` here frees them every loop; ``malloc_trim`` then gives the heap the
    loop freed back to the system (~50 MB that glibc keeps otherwise), so each loop starts
    from the same RSS. MALLOC_ARENA_MAX=2 made no difference (the same soak, 2026-12-18)."""
    import gc
    import weakref
    refs = [weakref.ref(n) for n in nodes]
    nodes.clear()
    gc.collect()
    _malloc_trim()
    return sum(r() is not None for r in refs)


def rss_mb() -> float | None:
    """This process's resident set now, MB (2^20 bytes; None where /proc is not Linux's)."""
    try:
        pages = int(pathlib.Path("/proc/self/statm").read_text().split()[1])
    except (OSError, IndexError, ValueError):
        return None
    return round(pages * os.sysconf("SC_PAGE_SIZE") / 2**20, 1)


def _malloc_trim() -> None:
    """glibc's malloc_trim(0) where there is one (not on musl, macOS: nothing to do)."""
    import ctypes
    import ctypes.util
    try:
        ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):
        pass


def _composed_main(args: list[str] | None) -> int:
    """The composed process (``--single-process``): one run, or with a loop plan (the JSON
    holds ``specs``, ``out``, ``loops`` or ``loop_for_s``, ``started``) one run after the
    other in this same process, new nodes each loop, until the plan's end or a loop that
    does not complete (a failure, a stop)."""
    from .nodes.base import run
    from .nodes.replay import ReplayNode
    plan = json.loads(pathlib.Path(os.environ[COMPOSE_VAR]).read_text())
    if not isinstance(plan, dict) or plan.get("out") is None:
        return run(ComposedPipeline, args, restore_signals=False)
    out = pathlib.Path(plan["out"])
    start = time.monotonic() - (time.time() - float(plan["started"]))
    k = 1
    while True:
        made: list = []

        def factory(k=k, made=made):
            made.extend(_compose(_loop_specs(plan["specs"], loop_dir(out, k))))
            return made

        began = time.time()
        last = plan["loops"] is not None and k >= plan["loops"]
        # the last loop's process exits after it: its teardown is guarded, as a node's is
        code = run(factory, args, restore_signals=not last)
        replay = next((n for n in made if isinstance(n, ReplayNode)), None)
        complete = (code == 0 and replay is not None
                    and replay.player.end_reason == "complete")
        entry = {"loop": k, "bag": loop_dir(out, k).name, "started": began,
                 "wall_s": time.time() - began, "status": code,
                 "replayed": replay.player.published if replay else None,
                 "replay_total": replay.source.total if replay else None}
        replay = None
        entry["nodes_alive_after"] = release_nodes(made)
        entry["rss_after_mb"] = rss_mb()
        record_loop(out, entry)
        if not complete or not _another_loop(k, plan["loops"], plan["loop_for_s"], start):
            return code if complete or code else 1
        k += 1


ComposedPipeline.process_main = _composed_main  # type: ignore[attr-defined]
