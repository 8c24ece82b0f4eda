"""thruster: the thruster calibration of section 8.4 — one ThrusterCalibration per rolling
window (and its revisions) on ``/hipcal/thruster/calibration``, the firings with their
measured and predicted velocity changes on ``/hipcal/thruster/firings``.

The computation is the ROS-free :class:`~hipcal_ros.calibrations.thruster.stage.ThrusterStage`;
this shell names it. Params file: ``config/thruster.yaml``.
"""
from __future__ import annotations

from ...nodes.calibration import StageNode
from .stage import ThrusterStage


class ThrusterNode(StageNode):
    """Firings, attitude, orbit events, ops reports, de-storages -> thruster calibrations."""

    stage_class = ThrusterStage
