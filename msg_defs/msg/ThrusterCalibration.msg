# Thruster calibration over a rolling window (Table 8.3). Index = thruster 0 +x .. 5 -z.
uint8 QUALITY_CUT_SHORT = 1         # the rolling window was cut short by a stop or the end of the data
uint8 QUALITY_FEW_FIRINGS = 2       # a thruster has fewer firings in the window than its fit needs
uint8 QUALITY_CUT_POINT = 4         # the window is shorter than configured: it may not span a gas-tank change
uint8 QUALITY_NO_DATA = 8           # no usable firing in the window
std_msgs/Header header
uint32 first_orbit          # first orbit of the window
uint32 last_orbit           # last orbit of the window
uint32[6] n_firings         # firings used per thruster
float64[6] gain_rad_s_per_unit      # |delta omega| per unit of on-time beyond the zero point, rad/s per 1/75 s
float64[6] sigma_gain_rad_s_per_unit  # formal error of the gain, rad/s per 1/75 s
float64[6] zero_point_units         # zero point of the on-time, units of 1/75 s
float64[6] sigma_zero_point_units   # formal error of the zero point, units of 1/75 s
float64[6] residual_rad_s           # rms residual of the velocity change, rad/s
float64[6] torque_nm                # torque on the thruster's own axis, N m
float64[2] cross_coupling_plus_z    # x, y velocity change per unit |z velocity change| for +z, signed
float64[2] cross_coupling_minus_z   # x, y velocity change per unit |z velocity change| for -z, signed
float64[6] cov_gain_zero_point     # covariance of gain and zero point, rad/s (per unit x unit)
float64[2] sigma_cross_coupling_plus_z   # formal error of cross_coupling_plus_z
float64[2] sigma_cross_coupling_minus_z  # formal error of cross_coupling_minus_z
uint32 revision             # 0 for the first publication, +1 each time later data changes it
uint8 quality               # QUALITY_* bits above; 0 = nominal
