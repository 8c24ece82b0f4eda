"""Thruster calibration (seed section 8.4): the velocity change of each firing measured from the
reconstructed rates, a least-squares line per thruster (zero point in units of 1/75 s, gain,
z cross-coupling, residual noise), de-storage steps as artificial firings, torques, the
out-of-margin stretches that cannot be used, and the changes a calibration predicts per firing.

Plain functions and frozen dataclasses over numpy arrays (no rclpy): ``measure`` (velocity
changes), ``model`` (the fit and the predictions), ``geometry`` (torques, predicted
cross-coupling), ``recovery`` (unusable stretches), ``inputs`` (checks of the firing records).
"""
