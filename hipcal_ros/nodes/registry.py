"""Nodes of the package: name -> "module:Class". setup.py reads this file (no imports here) to
make one ``hipcal-<name>`` console script per node; nodes register themselves as they land."""

NODES: dict[str, str] = {
    "replay": "hipcal_ros.nodes.replay:ReplayNode",
    "recorder": "hipcal_ros.nodes.recorder:RecorderNode",
    "orbit": "hipcal_ros.nodes.orbit:OrbitNode",
    "timetag": "hipcal_ros.nodes.timetag:TimeTagNode",
    "clock": "hipcal_ros.nodes.clock:ClockNode",
}
