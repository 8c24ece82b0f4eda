"""Nodes of the package: name -> "module:Class". The calibration nodes come from their
plugins (:mod:`hipcal_ros.framework.registry`); only the nodes that are not calibrations are
listed here. setup.py reads SERVICE_NODES as text (keep it a plain literal) to make one
``hipcal-<name>`` console script per node."""
from __future__ import annotations

from ..framework.registry import calibrations

#: Nodes that are not calibrations (playback and recording).
SERVICE_NODES: dict[str, str] = {
    "replay": "hipcal_ros.nodes.replay:ReplayNode",
    "recorder": "hipcal_ros.nodes.recorder:RecorderNode",
}

#: Every node: the service nodes, then each calibration's node shell.
NODES: dict[str, str] = {**SERVICE_NODES,
                         **{name: c.node for name, c in calibrations().items()}}
