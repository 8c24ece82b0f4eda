# Calibration of one gyro over one orbit (eq. 8.2): gyro rate = response . omega + drift.
uint8 QUALITY_CUT_SHORT = 1         # the orbit's window was cut short by a stop or the end of the data
uint8 QUALITY_FEW_READINGS = 2      # fewer usable readings than the fit needs over part of the orbit
uint8 QUALITY_EXCLUDED = 4          # more than the configured share of readings excluded (bursts, spin-up/down)
uint8 QUALITY_NO_DATA = 8           # no usable reading in the orbit; the solution carries no calibration
uint8 QUALITY_FAILING = 16          # the gyro's noise has risen orbit after orbit (a failing gyro, seed 8.3)
std_msgs/Header header
uint32 orbit                # orbit number
uint8 gyro_id               # gyro number, 1..5
float64[3] response         # response to omega_x, omega_y, omega_z, dimensionless
float64 drift_rad_s         # drift, rad/s
float64[16] covariance      # 4x4 row-major covariance of (response0, response1, response2, drift); units 1 and rad/s
float64 noise_rad_s         # rms of the reading noise, rad/s
float64 lag1_correlation    # correlation of successive residuals, dimensionless
uint32 n_used               # readings used
uint32 n_rejected           # readings rejected
float64[] excluded_start_obt_s  # start of each excluded stretch (burst, spin-up/down), OBT s
float64[] excluded_end_obt_s    # end of each excluded stretch, OBT s
uint32 revision             # 0 for the first publication, +1 each time later data changes it
uint8 quality               # QUALITY_* bits above; 0 = nominal
