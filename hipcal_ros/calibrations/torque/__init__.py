"""Inertia tensor and torque calibration (seed 8.5-8.6): the numerical core, no rclpy.

- :mod:`.accelerations`: accelerations from the reconstructed rates by a local polynomial
  derivative inside stretches free of firings, de-storage spins, gaps and impulsive hits
  (found here), with their noise.
- :mod:`.fit`: the spin phase, eq. 8.7 per orbit as one weighted linear least-squares problem
  in two passes (eq. 8.8), the result in TorqueCalibration's terms.
- :mod:`.effects`: section 8.6 (an additional gyro's induced torque) and the mission trends
  of Table 8.4.
"""
