# Calibrated inertial rates of consecutive frames, from the gyro readings and the gyro
# calibration in force (the latest published before the frame's orbit). Satellite axes.
uint8 QUALITY_CUT_SHORT = 1         # published after a stop of the run (signal, replay's ~/stop, a producer
                                    # gone): the block's frames came from windows the stop cut short, not nominal
std_msgs/Header header
uint64[] obt_ticks                  # start of each frame, OBT ticks (1/230400 s)
float64[] wx_rad_s                  # mean inertial rate about x over the frame, rad/s
float64[] wy_rad_s                  # mean inertial rate about y over the frame, rad/s
float64[] wz_rad_s                  # mean inertial rate about z over the frame, rad/s
float64[] covariance                # 6 per frame: xx, xy, xz, yy, yz, zz, rad^2/s^2
uint32 calibration_orbit            # orbit of the gyro calibration applied
uint8[] gyro_ids                    # gyros used (not per frame)
uint8 quality                       # QUALITY_CUT_SHORT or 0 (nominal)
