"""The clock calibration as the framework finds it (:mod:`hipcal_ros.framework.registry`).
Literals only: setup.py reads this file as text."""
from hipcal_ros.framework.registry import Calibration

PLUGIN = Calibration(
    name="clock",
    stage="hipcal_ros.estimators.clock:ClockStage",
    node="hipcal_ros.nodes.clock:ClockNode",
    report=("hipcal_ros.calibrations.clock.report",),
    panels=("hipcal_ros.calibrations.clock.panels",),
    accuracy=("hipcal_ros.calibrations.clock.accuracy",),
    params="clock.yaml",
)
