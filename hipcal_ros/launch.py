"""A small launch system: node descriptions (YAML or code) started as processes, with
parameters, remappings and namespaces, signals forwarded, deaths reported.

A launch file::

    nodes:
      - node: replay                  # a name of registry.NODES, or module:Class
        name: replay                  # node name (default: the node's own)
        namespace: /                  # default: /
        parameters:                   # params files and/or inline dicts, in order
          - config/replay.yaml
          - {bag: bags/sample/raw, rate: 100}
        remappings: {/hipparcos/tm/gyro: /other/gyro}
"""
from __future__ import annotations

import dataclasses
import pathlib
import signal
import subprocess
import sys
import tempfile
import time

import yaml

from . import rosenv
from .nodes.registry import NODES


@dataclasses.dataclass
class NodeSpec:
    node: str
    name: str = ""
    namespace: str = ""
    parameters: list = dataclasses.field(default_factory=list)
    remappings: dict = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        if self.node not in NODES and ":" not in self.node:
            raise ValueError(f"unknown node '{self.node}': one of {sorted(NODES)} or module:Class")

    @property
    def label(self) -> str:
        return self.name or self.node


def load_launch(path) -> list[NodeSpec]:
    """Node specs of a launch YAML; relative params-file paths are relative to the file."""
    path = pathlib.Path(path)
    doc = yaml.safe_load(path.read_text()) or {}
    specs = []
    for entry in doc.get("nodes", []):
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
    if not specs:
        raise ValueError(f"{path}: no nodes")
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
    return args


class ProcessGroup:
    """Node processes started together; signals to this process are forwarded to them."""

    def __init__(self, env: dict | None = None, log=print):
        self.env = env or rosenv.child_env(rosenv.run_domain_id())
        self.procs: dict[str, subprocess.Popen] = {}
        self.log = log
        self._tmp = tempfile.TemporaryDirectory(prefix="hipcal-launch-")
        self.workdir = pathlib.Path(self._tmp.name)
        self.reported: set[str] = set()

    def start(self, spec: NodeSpec, stdout=None) -> subprocess.Popen:
        label = spec.label
        if label in self.procs:
            raise ValueError(f"two nodes named {label}")
        proc = subprocess.Popen(command(spec, self.workdir), env=self.env, stdout=stdout,
                                stderr=subprocess.STDOUT if stdout else None)
        self.procs[label] = proc
        return proc

    def signal(self, labels, signum=signal.SIGTERM) -> None:
        for label in labels:
            proc = self.procs[label]
            if proc.poll() is None:
                proc.send_signal(signum)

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
                self.log(f"node {label} did not stop in {timeout:.0f} s; killing it")
                self.procs[label].kill()
                codes[label] = self.procs[label].wait()
        return codes

    def close(self) -> None:
        self._tmp.cleanup()


def run_launch(path) -> int:
    """``hipcal launch FILE``: start every node, forward SIGINT/SIGTERM, report deaths; exit
    when all have ended (status: the worst node status, 0 when all ended cleanly)."""
    specs = load_launch(path)
    group = ProcessGroup(log=lambda m: print(f"hipcal launch: {m}", file=sys.stderr, flush=True))
    stopping = []

    def forward(signum, _frame):
        stopping.append(signum)
        group.signal(list(group.procs), signum)

    previous = {s: signal.signal(s, forward) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        print(f"hipcal launch: ROS_DOMAIN_ID={group.env[rosenv.DOMAIN_VAR]}, "
              f"{len(specs)} node(s)", file=sys.stderr, flush=True)
        for spec in specs:
            group.start(spec)
        codes = {}
        while len(codes) < len(group.procs):
            codes.update(group.report_deaths())
            time.sleep(0.1)
        return 0 if all(c == 0 for c in codes.values()) else max(abs(c) or 1 for c in codes.values() if c)
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        group.close()
