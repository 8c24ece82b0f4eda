"""The calibration framework: stages, windows, plugins and their registry (no rclpy in this package)."""
