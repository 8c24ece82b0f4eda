"""`hipcal launch` reads the ros2 launch YAML format (launch_ros's frontend: pkg, exec, name,
namespace, param from/name-value, remap from/to) as well as its older format, and the shipped
launch files are in the ros2 format (issue 8, item 15). No DDS."""
import pathlib

import pytest

from hipcal_ros.launch import NodeSpec, command, load_launch, node_of_exec

CONFIG = pathlib.Path(__file__).resolve().parents[2] / "hipcal_ros" / "config"


def test_ros2_launch_format_gives_the_same_command_as_the_old_format(tmp_path):
    params = tmp_path / "p.yaml"
    params.write_text("/**:\n  ros__parameters: {rate: 2.0}\n")
    ros2 = tmp_path / "ros2.yaml"
    ros2.write_text("""launch:
  - node:
      pkg: hipcal_ros
      exec: hipcal-replay
      name: player
      namespace: /ground
      param:
        - {from: $(dirname)/p.yaml}
        - {name: bag, value: bags/sample/raw}
        - {name: expect_consumers, value: [/ground/recorder]}
        - {name: qos, param: [{name: depth, value: 5}]}
      remap:
        - {from: /hipparcos/tm/gyro, to: /other/gyro}
""")
    old = tmp_path / "old.yaml"
    old.write_text("""nodes:
  - node: replay
    name: player
    namespace: /ground
    parameters:
      - p.yaml
      - {bag: bags/sample/raw, expect_consumers: [/ground/recorder], qos.depth: 5}
    remappings: {/hipparcos/tm/gyro: /other/gyro}
""")
    (new,), (was,) = load_launch(ros2), load_launch(old)
    assert new.node == was.node == "replay"
    assert (new.name, new.namespace, new.remappings) == (was.name, was.namespace,
                                                         was.remappings)
    assert new.parameters[0] == str(params) and was.parameters[0] == str(params)
    assert new.parameters[1] == was.parameters[1]
    work = tmp_path / "w"
    work.mkdir()
    assert command(new, work) == command(was, work)


@pytest.mark.parametrize("exec_name,node", [("hipcal-replay", "replay"), ("recorder", "recorder"),
                                            ("helpers.passthrough:PassThrough",
                                             "helpers.passthrough:PassThrough")])
def test_exec_is_the_console_script_or_the_node_name(exec_name, node):
    assert node_of_exec(exec_name) == node


@pytest.mark.parametrize("body,message", [
    ("launch:\n  - node: {pkg: hipcal_ros, exec: hipcal-bogus}\n", "unknown exec"),
    ("launch:\n  - node: {pkg: demo_nodes_cpp, exec: talker}\n", "hipcal_ros nodes only"),
    ("launch:\n  - include: {file: x.yaml}\n", "action 'include' is not supported"),
    ("launch:\n  - node: {exec: hipcal-replay, parameters: []}\n", "unknown key"),
    ("launch:\n  - node: {exec: hipcal-replay, param: [{name: rate}]}\n", "needs either"),
    ("launch:\n  - node: {exec: hipcal-replay, remap: [{from: /a}]}\n", "remap entry"),
    ("launch:\n  - node: {exec: $(find-pkg-share hipcal_ros)}\n", "not supported"),
    ("just: text\n", "launch:"),
])
def test_bad_launch_files_are_refused_with_the_reason(tmp_path, body, message):
    path = tmp_path / "bad.yaml"
    path.write_text(body)
    with pytest.raises(ValueError, match=message):
        load_launch(path)


def test_env_substitution(tmp_path, monkeypatch):
    monkeypatch.setenv("HIPCAL_TEST_OUT", str(tmp_path / "o"))
    path = tmp_path / "env.yaml"
    path.write_text("launch:\n  - node:\n      exec: recorder\n      param:\n"
                    "        - {name: output, value: $(env HIPCAL_TEST_OUT)}\n"
                    "        - {name: regex, value: $(env HIPCAL_UNSET_VAR ^/hipcal/)}\n")
    (spec,) = load_launch(path)
    assert spec.parameters == [{"output": str(tmp_path / "o"), "regex": "^/hipcal/"}]


def test_shipped_launch_files_are_in_the_ros2_format():
    import yaml
    files = sorted((CONFIG / "launch").glob("*.yaml"))
    assert files
    for path in files:
        doc = yaml.safe_load(path.read_text())
        assert set(doc) == {"launch"}, path
        for action in doc["launch"]:
            assert set(action) == {"node"}
            node = action["node"]
            assert node["pkg"] == "hipcal_ros" and node["exec"].startswith("hipcal-")
            assert set(node) <= {"pkg", "exec", "name", "namespace", "param", "remap"}
        for spec in load_launch(path):
            assert isinstance(spec, NodeSpec)
            for params in spec.parameters:
                if isinstance(params, str):
                    assert pathlib.Path(params).is_file(), f"{path}: {params}"
