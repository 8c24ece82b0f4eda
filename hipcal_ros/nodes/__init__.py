"""Thin ROS 2 shells: each node declares parameters, converts messages with hipcal_ros.convert,
calls the core and publishes. Scaffolding shared by all of them lives in base.py."""
