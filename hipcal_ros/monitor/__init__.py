"""``hipcal monitor``: a live terminal view (and a Foxglove bridge) of the solution topics.

``registry`` (panels: one function per topic, message -> rows; each calibration's own, in
``calibrations/<name>/panels.py``, found through its plugin), ``model`` (what the monitor knows, ROS-free), ``view`` (rich rendering, ROS-free),
``node`` (the rclpy shell), ``foxglove`` (the WebSocket bridge).
"""
