"""hipcal_ros: timing and calibrations of a scanning astrometry satellite, as ROS 2 nodes.

The core (mission/, estimators/, sim/, bag/) imports no rclpy; nodes/ and cli.py are the shells.
"""
__version__ = "0.1.0"
