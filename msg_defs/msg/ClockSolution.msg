# On-board-time model of one orbit: offset(obt_s) = tt_emit_s - obt_s (TT s since J2000 at emission,
# so a leap second is no break) as scipy BSpline(knots_obt_s, coefficients, degree). A break is
# a knot of multiplicity degree + 1: the pieces either side share no coefficient.
uint8 QUALITY_FEW_TAGS = 1          # fewer tags than the model needs over part of the span
uint8 QUALITY_SINGLE_STATION = 2    # one station only: a delay jump cannot be told from a break
uint8 QUALITY_COUNTER_RESET = 4     # the OBT counter was reset; the fit stops at the reset
uint8 QUALITY_OUTLIERS = 8          # more than the configured fraction of tags rejected
uint8 QUALITY_NO_DATA = 16          # no usable tag in the orbit; the solution carries no model
uint8 QUALITY_CUT_SHORT = 32        # the orbit's window was cut short by a stop of the run (signal, replay's
                                    # ~/stop, a consumer gone): fitted from the part that had come, not nominal
std_msgs/Header header
uint32 orbit                # orbit number of the solution
uint64 obt_start_ticks      # first OBT covered, ticks
uint64 obt_end_ticks        # last OBT covered, ticks
string model                # spline | cubic
uint8 degree                # spline degree
float64[] knots_obt_s       # full knot vector, OBT s (obt_ticks / 230400)
float64[] coefficients      # B-spline coefficients of the offset, s
float64[] coefficient_sigma_s  # formal error of each coefficient, s
float64[] information_band   # inverse covariance of the coefficients, s^-2: its upper band, LAPACK 'U' banded
                             # storage, (degree + 1) rows x len(coefficients) columns, row-major
float64[] covariance_s2      # covariance of the coefficients, s^2: its upper triangle row by row, n (n + 1) / 2
                             # values; when given it supersedes information_band (exact where eliminated
                             # zero points make the information dense)
float64 mean_rate           # mean of d(OBT - UTC)/dt over the span, dimensionless
float64 mean_rate_sigma     # formal error of mean_rate (0: not given)
float64 min_rate            # minimum of d(OBT - UTC)/dt, dimensionless
float64 max_rate            # maximum of d(OBT - UTC)/dt, dimensionless
float64 rms_residual_s      # rms of the fit residuals, s
uint32 n_used               # time tags used
uint32 n_rejected           # time tags rejected
uint32 revision             # 0 for the first publication, +1 at each revision
float64[] break_obt_s       # OBT of each discontinuity, s
float64[] break_size_s      # offset just after minus offset just before each discontinuity, s
float64[] break_size_sigma_s  # formal error of each break_size_s, s (empty: not given)
uint8 quality               # QUALITY_* bits above; 0 = nominal
