"""The gyro calibration of seed section 8.3: its numerical core, plain functions over numpy arrays
(no rclpy), on which the stage and node are wired.

- :mod:`.inputs`: readings sorted, unique, unsaturated; what is left out counted by reason.
- :mod:`.integrate`: the reconstructed inertial rate integrated over each reading's own interval.
- :mod:`.noise`: the MA(1) noise model of the readings (reset mechanism plus quantisation) and
  the banded generalised least-squares solve.
- :mod:`.fit`: eq. 8.2 per gyro and orbit window, iterated with robust reweighting, bursts and
  a periodic residual found on the way.
- :mod:`.robust`: noise bursts, periodic residuals, the noise trend of a failing gyro.
- :mod:`.destorage`: the four times of an idle gyro's test (spin-up, spin-down) from the data.
- :mod:`.information`: W_n of section 8.3 and the share of gyro information.
- :mod:`.calibrated`: per-frame inertial rates from the running gyros with a given calibration.
"""
