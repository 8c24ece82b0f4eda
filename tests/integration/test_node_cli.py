"""Nodes and commands as a new user meets them: --help, bad parameters, bad inputs — one
clear line and exit 2, never a traceback; params files list every declared parameter."""
import pathlib
import subprocess
import sys

import pytest
import yaml

from helpers.rosproc import REPO, SAMPLE
from hipcal_ros.nodes.registry import NODES

BIN = pathlib.Path(sys.executable).parent
CONFIG = REPO / "hipcal_ros" / "config"


def run(*cmd, timeout=60):
    return subprocess.run([str(c) for c in cmd], capture_output=True, text=True,
                          timeout=timeout)


def declared_parameters(node):
    """Parameter names of ``hipcal-<node> --help``."""
    out = run(BIN / f"hipcal-{node}", "--help").stdout
    return {line.split()[0] for line in out.splitlines()
            if line.startswith("  ") and not line.startswith("      ")}


@pytest.mark.parametrize("node", sorted(NODES))
def test_help_lists_every_parameter_with_type_default_description_and_starts_nothing(node):
    result = run(BIN / f"hipcal-{node}", "--help", timeout=30)
    assert result.returncode == 0, result.stderr
    assert "parameters:" in result.stdout and "Traceback" not in result.stderr
    assert "diagnostics_period_s (float, default 1.0)" in result.stdout
    assert "simulating" not in result.stdout + result.stderr


def test_shipped_params_and_launch_files_are_what_hipcal_params_writes():
    # the files are generated from the declarations (a stage's config dataclass, the shell's
    # own parameters); one that is edited by hand, or not regenerated, fails here
    result = run(BIN / "hipcal", "params", "--check", timeout=300)
    assert result.returncode == 0, result.stderr + result.stdout


@pytest.mark.parametrize("node", ["clock", "replay"])
def test_hipcal_params_prints_exactly_the_parameters_the_node_declares(node):
    printed = run(BIN / "hipcal", "params", node)
    assert printed.returncode == 0, printed.stderr
    doc = yaml.safe_load(printed.stdout)
    assert set(doc) == {node}
    in_file = set(doc[node]["ros__parameters"])
    declared = declared_parameters(node) - {"start_type_description_service", "use_sim_time"}
    assert in_file == declared, (sorted(in_file - declared), sorted(declared - in_file))
    assert printed.stdout == (CONFIG / f"{node}.yaml").read_text()


def test_the_reprocess_launch_file_runs_every_calibration_of_the_registry(monkeypatch):
    monkeypatch.delenv("HIPCAL_OUT", raising=False)
    from hipcal_ros.framework.registry import calibrations
    from hipcal_ros.launch import load_launch
    specs = load_launch(CONFIG / "launch" / "reprocess.yaml")
    assert [s.node for s in specs] == ["recorder", *calibrations(), "replay"]
    recorder = next(s for s in specs if s.node == "recorder")
    assert recorder.parameters[0]["output"] == "out/launch_reprocess"   # $(env HIPCAL_OUT ...)


@pytest.mark.parametrize("args, says", [
    (["hipcal-replay", "--ros-args", "-p", "rate:=fast"], "parameter rate"),
    (["hipcal-replay", "--ros-args", "-p", "bag:=/nope"], "/nope"),
    (["hipcal-replay", "--ros-args", "-p", "window:=abc"], "parameter window"),
    (["hipcal-recorder"], "parameter 'output'"),
    (["hipcal-orbit", "--ros-args", "-p", "first_orbit:=-3"], "parameter first_orbit"),
])
def test_bad_parameters_give_one_line_and_exit_2(args, says):
    result = run(BIN / args[0], *args[1:])
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr and says in result.stderr
    assert len([l for l in result.stderr.splitlines() if "error" in l]) == 1, result.stderr


def test_reprocess_checks_its_inputs_before_starting_anything(tmp_path):
    hipcal = BIN / "hipcal"
    cases = [
        ([tmp_path / "nonexistent", "--out", tmp_path / "o1" / "x"], "no such"),
        ([tmp_path / "empty", "--out", tmp_path / "o2"], ""),
        ([SAMPLE, "--out", tmp_path / "o3", "--node", "bogus"], "unknown node 'bogus'"),
        ([SAMPLE, "--out", tmp_path / "o4", "--params", tmp_path / "none.yaml"], "params file"),
    ]
    (tmp_path / "empty").mkdir()
    for args, says in cases:
        result = run(hipcal, "reprocess", *args, "--quiet")
        assert result.returncode == 2, result.stderr
        assert "Traceback" not in result.stderr and says in result.stderr, result.stderr
        assert len(result.stderr.strip().splitlines()) == 1, result.stderr
    for name in ("o1", "o2", "o3", "o4"):
        assert not (tmp_path / name).exists()   # nothing left behind


def test_sigusr1_makes_a_node_write_its_threads_stacks_and_it_goes_on():
    # what a supervisor sends before it kills a node that does not stop (hipcal_ros.stacks):
    # the log then says where the node was stuck, even inside C code
    import signal

    from helpers.rosproc import Spinner, finish, start_node, wait_until
    spinner = Spinner("stacks_test")
    try:
        orbit = start_node("orbit")
        assert wait_until(lambda: "orbit" in spinner.node.get_node_names(), 60)
        orbit.send_signal(signal.SIGUSR1)
        assert not wait_until(lambda: orbit.poll() is not None, 1.0), "SIGUSR1 ended the node"
        orbit.send_signal(signal.SIGINT)
        log, code = finish(orbit, 30)
        assert code == 0, log
        assert "thread 0x" in log.lower() and "(most recent call first)" in log, log
        assert "hipcal_ros/nodes/base.py" in log, log    # where its main thread was
    finally:
        spinner.close()
