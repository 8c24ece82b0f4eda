"""The time tagging calibration as the framework finds it
(:mod:`hipcal_ros.framework.registry`). Literals only: setup.py reads this file as text."""
from hipcal_ros.framework.registry import Calibration

PLUGIN = Calibration(
    name="timetag",
    stage="hipcal_ros.estimators.time_tagging:TimeTagStage",
    node="hipcal_ros.nodes.timetag:TimeTagNode",
    report=("hipcal_ros.calibrations.timetag.report",),
    panels=("hipcal_ros.calibrations.timetag.panels",),
    accuracy=("hipcal_ros.calibrations.timetag.accuracy",),
    params="timetag.yaml",
)
