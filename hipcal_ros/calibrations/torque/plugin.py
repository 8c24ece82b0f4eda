"""The torque calibration as the framework finds it (:mod:`hipcal_ros.framework.registry`).
Literals only: setup.py reads this file as text."""
from hipcal_ros.framework.registry import Calibration

PLUGIN = Calibration(
    name="torque",
    stage="hipcal_ros.calibrations.torque.stage:TorqueStage",
    node="hipcal_ros.calibrations.torque.node:TorqueNode",
    report=("hipcal_ros.calibrations.torque.report",),
    panels=("hipcal_ros.calibrations.torque.panels",),
    accuracy=("hipcal_ros.calibrations.torque.accuracy",),
    params="torque.yaml",
)
