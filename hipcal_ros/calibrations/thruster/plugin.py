"""The thruster calibration as the framework finds it (:mod:`hipcal_ros.framework.registry`).
Literals only: setup.py reads this file as text."""
from hipcal_ros.framework.registry import Calibration

PLUGIN = Calibration(
    name="thruster",
    stage="hipcal_ros.calibrations.thruster.stage:ThrusterStage",
    node="hipcal_ros.calibrations.thruster.node:ThrusterNode",
    report=("hipcal_ros.calibrations.thruster.report",),
    panels=("hipcal_ros.calibrations.thruster.panels",),
    accuracy=("hipcal_ros.calibrations.thruster.accuracy",),
    params="thruster.yaml",
)
