# Thruster firings with the velocity change measured across each and the one predicted by the
# latest thruster calibration. Satellite axes; thruster 0 +x, 1 -x, 2 +y, 3 -y, 4 +z, 5 -z.
uint8 FLAG_ARTIFICIAL = 1           # an artificial firing at a de-storage time
uint8 FLAG_UNUSABLE = 2             # inside an unusable stretch (burst, gap, spin-up/down)
uint8 QUALITY_CUT_SHORT = 1         # published after a stop of the run (signal, replay's ~/stop, a producer
                                    # gone): the block's firings came from windows the stop cut short, not nominal
std_msgs/Header header
uint64[] obt_ticks                  # frame start of each firing, OBT ticks (1/230400 s)
uint8[] thruster                    # thruster fired, 0..5
uint16[] on_time_units              # on-time, units of 1/75 s
float64[] dwx_rad_s                 # measured change of the x rate across the firing, rad/s
float64[] dwy_rad_s                 # measured change of the y rate across the firing, rad/s
float64[] dwz_rad_s                 # measured change of the z rate across the firing, rad/s
float64[] sigma_dw_rad_s            # formal error of dwx, dwy, dwz: 3 per firing, rad/s
float64[] predicted_dwx_rad_s       # x change predicted by the latest calibration, rad/s
float64[] predicted_dwy_rad_s       # y change predicted by the latest calibration, rad/s
float64[] predicted_dwz_rad_s       # z change predicted by the latest calibration, rad/s
float64[] sigma_predicted_dw_rad_s  # formal error of the predicted x, y, z changes: 3 per firing, rad/s
                                    # (the calibration's covariance propagated, plus its firing scatter)
uint8[] flags                       # FLAG_* bits above; 0 = usable
uint64 obt_end_ticks                # the block holds every firing before this OBT not in an earlier
                                    # block (the end of the window that published it), OBT ticks
uint8 quality                       # QUALITY_CUT_SHORT or 0 (nominal)
