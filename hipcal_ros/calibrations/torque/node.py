"""torque: the inertia tensor and torque calibration of sections 8.5-8.6 as a node — per orbit
a TorqueCalibration on ``/hipcal/torque/calibration``.

The computation is the ROS-free :class:`~hipcal_ros.calibrations.torque.stage.TorqueStage`;
this shell only names it. Params file: ``config/torque.yaml``.
"""
from __future__ import annotations

from ...nodes.calibration import StageNode
from .stage import TorqueStage


class TorqueNode(StageNode):
    """Attitude, ephemeris, orbit events, clock solutions, firings, de-storages -> torques."""

    stage_class = TorqueStage
