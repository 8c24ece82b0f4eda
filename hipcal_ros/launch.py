"""A small launch system: node descriptions (YAML or code) started as processes, with
parameters, remappings and namespaces, signals forwarded and escalated, deaths reported.

Launch files are in the ros2 launch YAML format (launch_ros's YAML frontend), so that they
move to ``ros2 launch`` unchanged::

    launch:
      - node:
          pkg: hipcal_ros
          exec: hipcal-replay             # the console script, or the node's registry name
          name: replay                    # node name (default: the node's own)
          namespace: /                    # default: /
          param:                          # params files and/or single parameters, in order
            - {from: $(dirname)/../replay.yaml}
            - {name: rate, value: 100.0}
          remap:
            - {from: /hipparcos/tm/gyro, to: /other/gyro}

Substitutions: ``$(dirname)`` (the launch file's directory) and ``$(env NAME [default])``.
``exec`` may also be ``module:Class`` (hipcal launch only). The older format keeps working::

    nodes:
      - node: replay                  # a name of registry.NODES, or module:Class
        name: replay
        namespace: /
        parameters:                   # params files (relative to the launch file) and dicts
          - config/replay.yaml
          - {bag: bags/sample/raw, rate: 100}
        remappings: {/hipparcos/tm/gyro: /other/gyro}

Children end with their parent: each node process asks the kernel for SIGTERM when the
process that started it dies (``PR_SET_PDEATHSIG``, :func:`hipcal_ros.lifeline.die_with_parent`), so a
``kill -9`` of ``hipcal launch`` or ``hipcal reprocess`` still finalises the recorder's bag.
"""
from __future__ import annotations

import dataclasses
import os
import pathlib
import re
import shlex
import signal
import subprocess
import sys
import tempfile
import threading
import time

import yaml

from . import rosenv, stacks
from .lifeline import PARENT_VAR
from .nodes.registry import NODES

#: As ros2 launch: after the forwarded signal, SIGTERM after this long, then SIGKILL.
SIGTERM_TIMEOUT_S = 5.0
SIGKILL_TIMEOUT_S = 5.0
PACKAGE = "hipcal_ros"


@dataclasses.dataclass
class NodeSpec:
    node: str
    name: str = ""
    namespace: str = ""
    parameters: list = dataclasses.field(default_factory=list)
    remappings: dict = dataclasses.field(default_factory=dict)
    ros_args: list = dataclasses.field(default_factory=list)

    def __post_init__(self):
        if self.node not in NODES and ":" not in self.node:
            raise ValueError(f"unknown node '{self.node}': one of {sorted(NODES)} or module:Class")

    @property
    def label(self) -> str:
        return self.name or self.node


# -- launch files ------------------------------------------------------------------------
def load_launch(path) -> list[NodeSpec]:
    """Node specs of a launch YAML: the ros2 launch format (``launch:``) or the older
    ``nodes:`` format. Raises ValueError (with the file and the entry) for anything else."""
    path = pathlib.Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ValueError(f"{path}: not YAML ({exc})") from None
    if not isinstance(doc, dict) or not ({"launch", "nodes"} & set(doc)):
        raise ValueError(f"{path}: a launch file holds 'launch:' (ros2 launch YAML) or 'nodes:'")
    specs = _load_ros2(path, doc["launch"]) if "launch" in doc else _load_nodes(path, doc)
    if not specs:
        raise ValueError(f"{path}: no nodes")
    return specs


def _load_nodes(path: pathlib.Path, doc: dict) -> list[NodeSpec]:
    """The older format; relative params-file paths are relative to the file."""
    specs = []
    for entry in doc.get("nodes") or []:
        entry = dict(entry)
        params = []
        for p in entry.pop("parameters", []) or []:
            if isinstance(p, str) and not pathlib.Path(p).is_absolute():
                candidate = path.parent / p
                p = str(candidate if candidate.exists() else pathlib.Path(p))
            params.append(p)
        unknown = set(entry) - {f.name for f in dataclasses.fields(NodeSpec)}
        if unknown:
            raise ValueError(f"{path}: unknown key(s) {sorted(unknown)} in a node entry")
        specs.append(NodeSpec(parameters=params, **entry))
    return specs


_SUBST = re.compile(r"\$\(([^)]*)\)")


def substitute(text, launch_file: pathlib.Path):
    """Expand ``$(dirname)`` and ``$(env NAME [default])`` in a string (other values as
    they are); any other substitution is refused with ValueError."""
    if not isinstance(text, str):
        return text

    def one(match):
        words = match.group(1).split()
        if words == ["dirname"]:
            return str(launch_file.resolve().parent)
        if words and words[0] == "env" and len(words) in (2, 3):
            value = os.environ.get(words[1], words[2] if len(words) == 3 else None)
            if value is None:
                raise ValueError(f"{launch_file}: environment variable {words[1]} is not set")
            return value
        raise ValueError(f"{launch_file}: substitution $({match.group(1)}) is not supported "
                         "by hipcal launch ($(dirname), $(env NAME [default]))")
    return _SUBST.sub(one, text)


def node_of_exec(executable: str) -> str:
    """The registry name of ``exec``: ``hipcal-thruster-cal`` or ``thruster_cal`` (the
    console script or the node name), or a ``module:Class``."""
    if ":" in executable:
        return executable
    name = executable[len("hipcal-"):] if executable.startswith("hipcal-") else executable
    name = name.replace("-", "_")
    if name not in NODES:
        scripts = sorted(f"hipcal-{n.replace('_', '-')}" for n in NODES)
        raise ValueError(f"unknown exec '{executable}': one of {scripts} or module:Class")
    return name


_NODE_KEYS = {"pkg", "exec", "name", "namespace", "param", "remap", "output", "ros_args"}


def _flatten_param(entry: dict, where: str, prefix: str = "") -> dict:
    """A ``{name, value}`` or ``{name, param: [...]}`` entry as {dotted name: value}."""
    unknown = set(entry) - {"name", "value", "param", "type"}
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {sorted(unknown)} in a param entry")
    if "name" not in entry:
        raise ValueError(f"{where}: a param entry needs 'from' or 'name'")
    name = f"{prefix}{entry['name']}"
    if ("value" in entry) == ("param" in entry):
        raise ValueError(f"{where}: param {name} needs either 'value' or nested 'param'")
    if "value" in entry:
        return {name: entry["value"]}
    out = {}
    for child in entry["param"] or []:
        out.update(_flatten_param(child, where, prefix=f"{name}."))
    return out


def _load_ros2(path: pathlib.Path, actions) -> list[NodeSpec]:
    """The ros2 launch YAML format (launch_ros/launch_ros/actions/node.py ``parse``)."""
    if not isinstance(actions, list):
        raise ValueError(f"{path}: 'launch' must be a list of actions")
    specs = []
    for k, action in enumerate(actions):
        where = f"{path}: launch entry {k + 1}"
        if not isinstance(action, dict) or len(action) != 1:
            raise ValueError(f"{where}: each entry is one action, e.g. '- node: {{...}}'")
        (kind, entry), = action.items()
        if kind != "node":
            raise ValueError(f"{where}: action '{kind}' is not supported by hipcal launch "
                             "(only 'node')")
        if not isinstance(entry, dict):
            raise ValueError(f"{where}: a node is a mapping of pkg, exec, name, ...")
        unknown = set(entry) - _NODE_KEYS
        if unknown:
            raise ValueError(f"{where}: unknown key(s) {sorted(unknown)} in a node")
        if "exec" not in entry:
            raise ValueError(f"{where}: a node needs 'exec'")
        pkg = entry.get("pkg", PACKAGE)
        executable = substitute(str(entry["exec"]), path)
        if pkg != PACKAGE and ":" not in executable:
            raise ValueError(f"{where}: pkg '{pkg}': hipcal launch starts {PACKAGE} nodes only")
        params: list = []
        for p in entry.get("param") or []:
            if not isinstance(p, dict):
                raise ValueError(f"{where}: a param entry is {{from: FILE}} or {{name, value}}")
            if "from" in p:
                if set(p) - {"from", "allow_substs"}:
                    raise ValueError(f"{where}: 'from' excludes other keys in a param entry")
                params.append(os.path.abspath(substitute(str(p["from"]), path)))
                continue
            values = {name: substitute(value, path)
                      for name, value in _flatten_param(p, where).items()}
            if params and isinstance(params[-1], dict):
                params[-1].update(values)  # consecutive single parameters: one file
            else:
                params.append(values)
        remaps = {}
        for r in entry.get("remap") or []:
            if not isinstance(r, dict) or set(r) != {"from", "to"}:
                raise ValueError(f"{where}: a remap entry is {{from: NAME, to: NAME}}")
            remaps[substitute(str(r["from"]), path)] = substitute(str(r["to"]), path)
        ros_args = shlex.split(substitute(str(entry.get("ros_args", "")), path))
        specs.append(NodeSpec(node=node_of_exec(executable),
                              name=substitute(str(entry.get("name", "")), path),
                              namespace=substitute(str(entry.get("namespace", "")), path),
                              parameters=params, remappings=remaps, ros_args=ros_args))
    return specs


def command(spec: NodeSpec, workdir: pathlib.Path) -> list[str]:
    """The command line that starts one node."""
    args = [sys.executable, "-m", "hipcal_ros.nodes.launcher", spec.node, "--ros-args"]
    if spec.name:
        args += ["-r", f"__node:={spec.name}"]
    if spec.namespace:
        args += ["-r", f"__ns:={spec.namespace}"]
    for k, params in enumerate(spec.parameters):
        if isinstance(params, dict):
            file = workdir / f"{spec.label}_{k}.yaml"
            file.write_text(yaml.safe_dump({"/**": {"ros__parameters": params}}))
            params = str(file)
        args += ["--params-file", str(params)]
    for source, target in spec.remappings.items():
        args += ["-r", f"{source}:={target}"]
    args += list(spec.ros_args)
    return args


# -- process groups ------------------------------------------------------------------------
class ProcessGroup:
    """Node processes started together; signals to this process are forwarded to them.

    Every child ends (SIGTERM, then its clean shutdown) when this process dies, even by
    SIGKILL. The kernel sends that signal when the *thread* that started the child ends, so
    start nodes from a thread that lives as long as the group (the main thread, as the CLI
    does). With ``prefix_output`` each line a node prints is prefixed with ``[label]``.
    """

    def __init__(self, env: dict | None = None, log=print, prefix_output: bool = False):
        self.env = env or rosenv.child_env(rosenv.run_domain_id())
        self.procs: dict[str, subprocess.Popen] = {}
        self.log = log
        self.prefix_output = prefix_output
        self._tmp = tempfile.TemporaryDirectory(prefix="hipcal-launch-")
        self.workdir = pathlib.Path(self._tmp.name)
        self.reported: set[str] = set()
        self._pumps: list[threading.Thread] = []
        self._print_lock = threading.Lock()

    def start(self, spec: NodeSpec, stdout=None) -> subprocess.Popen:
        label = spec.label
        if label in self.procs:
            raise ValueError(f"two nodes named {label}")
        env = {**self.env, PARENT_VAR: str(os.getpid())}
        prefix = self.prefix_output and stdout is None
        if prefix:
            env.setdefault("PYTHONUNBUFFERED", "1")  # lines as they are printed
            proc = subprocess.Popen(command(spec, self.workdir), env=env,
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE)
            for pipe, sink in ((proc.stdout, sys.stdout), (proc.stderr, sys.stderr)):
                pump = threading.Thread(target=self._pump, args=(label, pipe, sink),
                                        daemon=True)
                pump.start()
                self._pumps.append(pump)
        else:
            proc = subprocess.Popen(command(spec, self.workdir), env=env, stdout=stdout,
                                    stderr=subprocess.STDOUT if stdout else None)
        self.procs[label] = proc
        return proc

    def _pump(self, label: str, pipe, sink) -> None:
        for raw in iter(pipe.readline, b""):
            line = raw.decode(errors="replace").rstrip("\n")
            with self._print_lock:
                try:
                    print(f"[{label}] {line}", file=sink, flush=True)
                except (BrokenPipeError, ValueError):
                    pass
        pipe.close()

    def signal(self, labels, signum=signal.SIGTERM) -> None:
        for label in labels:
            proc = self.procs[label]
            if proc.poll() is None:
                try:
                    proc.send_signal(signum)
                except ProcessLookupError:
                    pass

    def running(self) -> list[str]:
        return [label for label, proc in self.procs.items() if proc.poll() is None]

    def wait(self, labels, timeout: float | None = None) -> dict[str, int | None]:
        deadline = None if timeout is None else time.monotonic() + timeout
        codes = {}
        for label in labels:
            left = None if deadline is None else max(0.0, deadline - time.monotonic())
            try:
                codes[label] = self.procs[label].wait(timeout=left)
            except subprocess.TimeoutExpired:
                codes[label] = None
        return codes

    def report_deaths(self) -> dict[str, int]:
        """Exit codes of processes that ended since the last call (each reported once)."""
        ended = {}
        for label, proc in self.procs.items():
            code = proc.poll()
            if code is not None and label not in self.reported:
                self.reported.add(label)
                ended[label] = code
                self.log(f"node {label} exited with status {code}")
        return ended

    def stop_all(self, timeout: float = 20.0) -> dict[str, int | None]:
        self.signal(list(self.procs), signal.SIGTERM)
        codes = self.wait(list(self.procs), timeout)
        for label, code in codes.items():
            if code is None:
                self.log(f"node {label} did not stop in {timeout:.0f} s; its threads' stacks "
                         "follow, then it is killed")
                stacks.dump_then_kill(self.procs[label].pid)
                codes[label] = self.procs[label].wait()
        return codes

    def close(self) -> None:
        for pump in self._pumps:
            pump.join(timeout=2.0)
        self._tmp.cleanup()


class Escalation:
    """ros2 launch's shutdown of its processes: the signal received is forwarded; a node
    still running ``sigterm_timeout`` later gets SIGTERM, and ``sigkill_timeout`` after that
    SIGKILL. :meth:`poll` does the next step when it is due."""

    def __init__(self, group: ProcessGroup, sigterm_timeout: float = SIGTERM_TIMEOUT_S,
                 sigkill_timeout: float = SIGKILL_TIMEOUT_S, clock=time.monotonic):
        self.group = group
        self.sigterm_timeout = sigterm_timeout
        self.sigkill_timeout = sigkill_timeout
        self.clock = clock
        self.signum: int | None = None
        self.step = 0            # 0 none, 1 forwarded, 2 SIGTERM sent, 3 SIGKILL sent
        self.since = 0.0

    def begin(self, signum: int) -> None:
        if self.step:
            return
        self.signum, self.step, self.since = signum, 1, self.clock()
        self.group.signal(self.group.running(), signum)

    def poll(self) -> None:
        running = self.group.running()
        if not self.step or not running:
            return
        waited = self.clock() - self.since
        if self.step == 1 and waited >= self.sigterm_timeout:
            self.group.log(f"node(s) {', '.join(running)} still running "
                           f"{self.sigterm_timeout:g} s after "
                           f"{signal.Signals(self.signum).name}; sending SIGTERM")
            self.group.signal(running, signal.SIGTERM)
            self.step, self.since = 2, self.clock()
        elif self.step == 2 and waited >= self.sigkill_timeout:
            self.group.log(f"node(s) {', '.join(running)} still running "
                           f"{self.sigkill_timeout:g} s after SIGTERM; sending SIGKILL")
            self.group.signal(running, signal.SIGKILL)
            self.step = 3


def run_launch(path, sigterm_timeout: float = SIGTERM_TIMEOUT_S,
               sigkill_timeout: float = SIGKILL_TIMEOUT_S) -> int:
    """``hipcal launch FILE``: start every node (output prefixed with its name), forward
    SIGINT/SIGTERM and escalate as ros2 launch does, report deaths; exit when all have ended
    (status: the worst node status, 0 when all ended cleanly)."""
    specs = load_launch(path)
    group = ProcessGroup(log=lambda m: print(f"hipcal launch: {m}", file=sys.stderr, flush=True),
                         prefix_output=True)
    escalation = Escalation(group, sigterm_timeout, sigkill_timeout)
    received: list[int] = []

    def forward(signum, _frame):
        received.append(signum)

    previous = {s: signal.signal(s, forward) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        print(f"hipcal launch: ROS_DOMAIN_ID={group.env[rosenv.DOMAIN_VAR]}, "
              f"{len(specs)} node(s)", file=sys.stderr, flush=True)
        for spec in specs:
            group.start(spec)
        codes: dict[str, int] = {}
        while len(codes) < len(group.procs):
            if received:
                escalation.begin(received[0])
            escalation.poll()
            codes.update(group.report_deaths())
            time.sleep(0.05)
        return 0 if all(c == 0 for c in codes.values()) else max(abs(c) or 1 for c in codes.values() if c)
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        if group.running():
            group.stop_all(timeout=sigterm_timeout + sigkill_timeout)
        group.close()


# -- launch files written from a plan ------------------------------------------------------
#: the launch file `hipcal params --write` writes from the registry (reprocess's plan)
REPROCESS_LAUNCH = pathlib.Path(__file__).with_name("config") / "launch" / "reprocess.yaml"


def launch_yaml(specs: list[NodeSpec], header: list[str]) -> str:
    """NodeSpecs (single parameters only, no params files) as a ros2 launch YAML file."""
    lines = [f"# {line}" if line else "#" for line in header]
    lines += ["# ros2 launch YAML format (launch_ros): the same file runs under `ros2 launch`.",
              "launch:"]
    for spec in specs:
        lines += ["  - node:", f"      pkg: {PACKAGE}",
                  f"      exec: hipcal-{spec.node.replace('_', '-')}"]
        if spec.name:
            lines.append(f"      name: {spec.name}")
        values: dict = {}
        for params in spec.parameters:
            if not isinstance(params, dict):
                raise ValueError(f"node {spec.label}: a params file cannot go into the file")
            values.update(params)
        if values:
            lines.append("      param:")
            lines += ["        - " + yaml.safe_dump({"name": k, "value": v},
                                                    default_flow_style=True,
                                                    width=10 ** 6).strip()
                      for k, v in values.items()]
    return "\n".join(lines) + "\n"


def reprocess_launch_text() -> str:
    """What ``config/launch/reprocess.yaml`` holds: the run `hipcal reprocess` starts (every
    calibration of the registry, wired by its flow topics), the input bag and the output
    directory taken from the environment."""
    from .reprocess import plan
    recorder, calibrations, replay = plan("$(env HIPCAL_BAG bags/sample/raw)",
                                          "$(env HIPCAL_OUT out/launch_reprocess)")
    header = [
        "Reprocess a bag as fast as the pipeline takes it (what `hipcal reprocess` starts), "
        "by hand:",
        "  HIPCAL_BAG=bags/sample/raw HIPCAL_OUT=out/run1 hipcal launch "
        "hipcal_ros/config/launch/reprocess.yaml",
        "(defaults: the sample bag into out/launch_reprocess, which must not hold a bag yet).",
        "The recorder starts first; every producer waits for its consumers (expect_consumers),",
        "the recorder exits once every flow topic has ended. Stop with Ctrl-C: the recorder",
        "finalises its bag.",
        "Written by `hipcal params --write` from the calibrations' registry (reprocess.plan);",
        "do not edit: a test keeps it equal to what would be written.",
    ]
    return launch_yaml([recorder, *calibrations, replay], header)
