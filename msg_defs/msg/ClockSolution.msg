# On-board-time model: offset(obt_s) = utc_emit - obt_s as scipy BSpline(knots, coefficients, degree).
std_msgs/Header header
uint32 orbit                # orbit number of the solution
uint64 obt_start_ticks      # first OBT covered, ticks
uint64 obt_end_ticks        # last OBT covered, ticks
string model                # spline | cubic
uint8 degree                # spline degree
float64[] knots_obt_s       # full knot vector, OBT s (obt_ticks / 230400)
float64[] coefficients      # B-spline coefficients of the offset, s
float64[] coefficient_sigma_s  # formal error of each coefficient, s
float64 mean_rate           # mean of d(OBT - UTC)/dt over the span, dimensionless
float64 min_rate            # minimum of d(OBT - UTC)/dt, dimensionless
float64 max_rate            # maximum of d(OBT - UTC)/dt, dimensionless
float64 rms_residual_s      # rms of the fit residuals, s
uint32 n_used               # time tags used
uint32 n_rejected           # time tags rejected
uint32 revision             # 0 for the first publication, +1 at each revision
float64[] break_obt_s       # OBT of each discontinuity, s
float64[] break_size_s      # offset just after minus offset just before each discontinuity, s
