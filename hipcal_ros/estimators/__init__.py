"""Estimators: one module per calibration, numpy/scipy/pyerfa only (no rclpy)."""
