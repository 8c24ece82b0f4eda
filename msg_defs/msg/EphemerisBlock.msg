# Satellite state samples (geocentric, J2000 axes). All arrays have equal length.
std_msgs/Header header
float64[] utc_s             # sample epoch, UTC POSIX s
float64[] x_m               # geocentric position x, J2000 axes, m
float64[] y_m               # geocentric position y, J2000 axes, m
float64[] z_m               # geocentric position z, J2000 axes, m
float64[] vx_m_s            # geocentric velocity x, J2000 axes, m/s
float64[] vy_m_s            # geocentric velocity y, J2000 axes, m/s
float64[] vz_m_s            # geocentric velocity z, J2000 axes, m/s
