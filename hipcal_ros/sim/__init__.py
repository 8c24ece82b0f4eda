"""The mission simulator: the truth model (physics) and what the ground receives.

It may use hipcal_ros.mission, never hipcal_ros.estimators. It writes raw telemetry as a
rosbag2 bag and the truth beside it; estimators never read the truth.
"""
