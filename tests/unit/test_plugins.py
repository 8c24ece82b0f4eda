"""A calibration is one plugin: ``calibrations/<name>/plugin.py`` declares it, the registry
finds it (nothing lists it), setup.py reads the same table as text, and reading the registry
imports no rclpy."""
import pathlib
import shutil
import subprocess
import sys

import pytest

from hipcal_ros.framework import registry
from hipcal_ros.framework.registry import Calibration, PluginError

PACKAGE_DIR = pathlib.Path(registry.__file__).resolve().parents[1]


def test_the_registry_finds_each_calibration_from_its_plugin_file():
    found = registry.calibrations()
    assert {"orbit", "timetag", "clock"} <= set(found)
    for name, plugin in found.items():
        assert plugin.name == name and plugin.params == f"{name}.yaml"
        assert plugin.stage_class().name == name          # the stage carries the node's name
        assert (PACKAGE_DIR / "config" / plugin.params).is_file()
    assert registry.modules("report") == [f"hipcal_ros.calibrations.{n}.report" for n in found]


def test_setup_reads_the_same_node_table_as_text_as_the_package_imports():
    from hipcal_ros.nodes.registry import NODES
    assert registry.static_calibrations() == registry.calibrations()
    assert registry.static_nodes() == NODES
    assert {"replay", "recorder", "orbit", "timetag", "clock"} <= set(NODES)


def test_a_new_calibration_package_is_found_without_editing_anything(tmp_path):
    root = tmp_path / "hipcal_ros"
    shutil.copytree(PACKAGE_DIR / "nodes", root / "nodes",
                    ignore=shutil.ignore_patterns("*.pyc", "__pycache__"))
    (root / "calibrations" / "gyro").mkdir(parents=True)
    (root / "calibrations" / "gyro" / "plugin.py").write_text(
        "from hipcal_ros.framework.registry import Calibration\n"
        "PLUGIN = Calibration(name='gyro', stage='x.gyro:GyroStage', node='x.gyro:GyroNode',\n"
        "                     report='x.gyro_report')\n")
    nodes = registry.static_nodes(root)
    assert nodes["gyro"] == "x.gyro:GyroNode" and "replay" in nodes
    plugin = registry.static_calibrations(root)["gyro"]
    assert plugin.report == ("x.gyro_report",) and plugin.params == "gyro.yaml"


@pytest.mark.parametrize("text, says", [
    ("PLUGIN = Calibration(name='g', stage=STAGE, node='a:B')\n", "literals only"),
    ("PLUGIN = dict(name='g')\n", "no PLUGIN = Calibration"),
    ("PLUGIN = Calibration(name='g', stage='nocolon', node='a:B')\n", "not 'module:Class'"),
])
def test_a_plugin_file_that_setup_cannot_read_is_refused_naming_it(tmp_path, text, says):
    (tmp_path / "calibrations" / "bad").mkdir(parents=True)
    (tmp_path / "calibrations" / "bad" / "plugin.py").write_text(text)
    with pytest.raises(PluginError, match=says):
        registry.static_calibrations(tmp_path)


def test_reading_the_registry_and_loading_every_stage_report_and_check_imports_no_rclpy():
    code = (
        "import sys\n"
        "from hipcal_ros.framework.registry import calibrations, import_modules\n"
        "[c.stage_class() for c in calibrations().values()]\n"
        "import_modules('report'); import_modules('accuracy')\n"
        "from hipcal_ros.accuracy import checks\n"
        "from hipcal_ros.solve import stage_classes\n"
        "from hipcal_ros.report.build import wanted_topics\n"
        "from hipcal_ros.monitor.registry import panels\n"
        "print(len(stage_classes()), len(checks()), len(wanted_topics()), len(panels()))\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] == 'rclpy'))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    counts, rclpy = out.stdout.splitlines()
    assert rclpy == "[]"
    stages, checks, topics, panels = map(int, counts.split())
    assert stages >= 3 and checks >= 3 and topics >= 4 and panels >= 4


def test_calibration_names_must_be_identifiers():
    with pytest.raises(PluginError, match="identifier"):
        Calibration(name="gyro-cal", stage="a:B", node="a:C")


def test_every_output_of_every_calibration_can_be_flagged_cut_short():
    # after a stop, a node flushes what its stage still holds, each message marked with its
    # type's QUALITY_CUT_SHORT (nodes/calibration.py mark_cut_short); a type without the bit
    # went out as if nominal (the corrected times and hand-over delays flushed at a SIGINT
    # differed from solve's, unflagged, in a CI run of the interrupt test)
    from hipcal_ros.framework.registry import calibrations, resolve
    from hipcal_ros.nodes.calibration import topic_type
    for name, plugin in calibrations().items():
        for topic in resolve(plugin.stage).outputs:
            cls = topic_type(topic)
            assert isinstance(getattr(cls, "QUALITY_CUT_SHORT", None), int), (name, topic)
            assert "quality" in cls.get_fields_and_field_types(), (name, topic)
