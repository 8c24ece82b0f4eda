# Inertia-tensor ratios and torques over one orbit (eqs. 8.3-8.8, Table 8.4).
# inertia_ratio order: (Izz-Iyy)/Ixx, Ixy/Ixx, (Ixx-Izz)/Iyy, Ixy/Iyy, Iyz/Izz, Ixz/Izz (eq. 8.7)
uint8 QUALITY_CUT_SHORT = 1         # the orbit's window was cut short by a stop or the end of the data
uint8 QUALITY_FEW_SAMPLES = 2       # fewer acceleration samples than the terms need
uint8 QUALITY_MISSING_INPUT = 4     # a joined input (de-storage, thruster or clock solution) was not there: solved without it
uint8 QUALITY_NO_DATA = 8           # no usable sample in the orbit
uint8 QUALITY_UNDETERMINED = 16     # some coefficients the orbit cannot determine are NaN (the eclipse moment: too little eclipse)
uint8 QUALITY_SUN_POINTING = 32     # sun-pointing mode in the orbit (solar torques reduced)
uint8 QUALITY_ILL_CONDITIONED = 64  # condition number of the fit beyond max_condition
uint8 QUALITY_NAN_RATES = 128       # frames with NaN rates or attitude were dropped
std_msgs/Header header
uint32 orbit                # orbit number
string[] term               # term names, e.g. x:sin1, y:cos2, z:sin3, y:const, z:mag
float64[] value_rad_s2      # coefficient of each term, rad/s^2 (solar terms normalised to 1 AU)
float64[] sigma_rad_s2      # formal error of each coefficient, rad/s^2
float64[6] inertia_ratio    # the six ratios of eq. 8.7 in the order above, dimensionless
float64[6] sigma_inertia_ratio  # formal errors of inertia_ratio, dimensionless
float64[3] magnetic_moment_am2  # satellite magnetic moment, satellite axes, A m^2
float64 eclipse_magnetic_moment_z_am2  # extra z moment during eclipses, A m^2
float64[3] sigma_magnetic_moment_am2  # formal errors of magnetic_moment_am2, A m^2
float64 sigma_eclipse_magnetic_moment_z_am2  # formal error of the eclipse moment, A m^2
float64 rms_residual_rad_s2 # rms residual of the accelerations, rad/s^2
uint32 n_used               # acceleration samples used
float64[] hit_utc_s         # impulsive hits found in the orbit and cut from the fit (seed 8.6): UTC s between the two frames
float64[] hit_jump_rad_s    # 3 per hit (x, y, z, satellite axes): rate after - rate before, rad/s
float64[] sigma_hit_jump_rad_s  # 3 per hit: formal error of each component of hit_jump_rad_s, rad/s
uint32 revision             # 0 for the first publication, +1 each time later data changes it
uint8 quality               # QUALITY_* bits above; 0 = nominal
