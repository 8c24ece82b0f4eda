"""hipcal_ros: Hipparcos-style timing and calibrations of chapter 8 as ROS 2 nodes."""
import importlib.util
import pathlib
import sys

from setuptools import find_packages, setup

HERE = pathlib.Path(__file__).resolve().parent


def _node_names() -> list[str]:
    """Every node, read from nodes/registry.py and the calibrations' plugin.py files as text
    (hipcal_ros.framework.registry imports only the standard library: loaded by its path,
    building never imports the package or rclpy)."""
    path = HERE / "hipcal_ros" / "framework" / "registry.py"
    spec = importlib.util.spec_from_file_location("_hipcal_plugin_registry", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module          # dataclasses look their module up
    try:
        spec.loader.exec_module(module)
        return sorted(module.static_nodes(HERE / "hipcal_ros"))
    finally:
        del sys.modules[spec.name]


NODES = _node_names()

setup(
    name="hipcal_ros",
    version="0.1.0",
    description="Reprocess scanning-astrometry telemetry into per-orbit calibrations on ROS 2 topics",
    packages=find_packages(include=["hipcal_ros", "hipcal_ros.*"]),
    package_data={"hipcal_ros": ["config/*.yaml", "config/foxglove/*.json"]},
    data_files=[("share/ament_index/resource_index/packages", ["resource/hipcal_ros"]),
                ("share/hipcal_ros", ["package.xml"])],
    python_requires=">=3.11",
    entry_points={
        "console_scripts": ["hipcal = hipcal_ros.cli:main"]
        + [f"hipcal-{name.replace('_', '-')} = hipcal_ros.nodes.launcher:main_{name}"
           for name in NODES],
    },
)
