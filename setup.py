"""hipcal_ros: Hipparcos-style timing and calibration reductions as ROS 2 nodes."""
from setuptools import find_packages, setup

import pathlib

# The node table is plain data; read it without importing the package (and rclpy).
_registry: dict = {}
exec(pathlib.Path(__file__).with_name("hipcal_ros").joinpath("nodes", "registry.py").read_text(),
     _registry)
NODES = sorted(_registry["NODES"])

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
