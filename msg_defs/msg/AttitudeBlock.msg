# Reconstructed attitude and inertial rates. All arrays have equal length.
std_msgs/Header header
uint64[] obt_ticks          # sample time, OBT ticks
float64[] qx                # attitude quaternion J2000 -> satellite axes, x (scalar last)
float64[] qy                # attitude quaternion, y
float64[] qz                # attitude quaternion, z
float64[] qw                # attitude quaternion, w (scalar)
float64[] wx_rad_s          # inertial angular rate about satellite x, rad/s
float64[] wy_rad_s          # inertial angular rate about satellite y, rad/s
float64[] wz_rad_s          # inertial angular rate about satellite z, rad/s
