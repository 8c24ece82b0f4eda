"""The orbit calibration as the framework finds it (:mod:`hipcal_ros.framework.registry`).
Literals only: setup.py reads this file as text."""
from hipcal_ros.framework.registry import Calibration

PLUGIN = Calibration(
    name="orbit",
    stage="hipcal_ros.estimators.orbit_events:OrbitStage",
    node="hipcal_ros.nodes.orbit:OrbitNode",
    report=("hipcal_ros.calibrations.orbit.report",),
    panels=("hipcal_ros.calibrations.orbit.panels",),
    accuracy=("hipcal_ros.calibrations.orbit.accuracy",),
    params="orbit.yaml",
)
