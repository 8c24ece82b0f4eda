"""The gyro calibration as the framework finds it (:mod:`hipcal_ros.framework.registry`).
Literals only: setup.py reads this file as text."""
from hipcal_ros.framework.registry import Calibration

PLUGIN = Calibration(
    name="gyro",
    stage="hipcal_ros.calibrations.gyro.stage:GyroStage",
    node="hipcal_ros.calibrations.gyro.node:GyroNode",
    report=("hipcal_ros.calibrations.gyro.report",),
    panels=("hipcal_ros.calibrations.gyro.panels",),
    accuracy=("hipcal_ros.calibrations.gyro.accuracy",),
    params="gyro.yaml",
)
