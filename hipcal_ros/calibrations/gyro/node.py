"""gyro: the gyro calibration of section 8.3 as a node — per orbit and gyro a GyroCalibration on
``/hipcal/gyro/calibration``, each de-storage found on ``/hipcal/gyro/destorage``, the
calibrated inertial rates on ``/hipcal/gyro/rates``.

The computation is the ROS-free :class:`~hipcal_ros.calibrations.gyro.stage.GyroStage`; this
shell only names it. Params file: ``config/gyro.yaml``.
"""
from __future__ import annotations

from ...nodes.calibration import StageNode
from .stage import GyroStage


class GyroNode(StageNode):
    """Gyro readings, reconstructed attitude, orbit and operations events -> calibrations."""

    stage_class = GyroStage
